#pragma once
/// A bounded multi-producer / multi-consumer queue for pipeline stages: blocking push for offline
/// mode (back-pressure, nothing lost), drop-oldest push for real-time mode (a stage that falls
/// behind works on the newest data and counts what it skipped).

#include <condition_variable>
#include <cstddef>
#include <deque>
#include <functional>
#include <iterator>
#include <mutex>
#include <optional>
#include <utility>

namespace semfuse::pipeline {

/// Bounded FIFO queue; close() wakes every waiter and makes pop() drain then return nullopt.
/// With a `priority` function it has lanes: items of a higher priority are popped before the
/// others (each lane in FIFO order), and a full drop-oldest push drops the oldest item of the
/// lowest priority first (the real-time sink: a fused cloud does not wait behind map updates
/// and images, and is the last to be dropped).
template <typename T>
class BoundedQueue {
 public:
  explicit BoundedQueue(std::size_t capacity, std::function<int(const T&)> priority = {})
      : capacity_(capacity < 1 ? 1 : capacity), priority_(std::move(priority)) {}

  /// Waits while the queue is full, then appends. Returns false when the queue was closed.
  bool push_blocking(T item) {
    std::unique_lock lock(mutex_);
    not_full_.wait(lock, [&] { return closed_ || items_.size() < capacity_; });
    if (closed_) return false;
    items_.push_back(std::move(item));
    not_empty_.notify_one();
    return true;
  }

  /// Appends without waiting; when full, the oldest item is removed first and handed to
  /// `on_drop` (called under no lock). Returns the number of items dropped (0 or 1).
  template <typename OnDrop>
  std::size_t push_drop_oldest(T item, OnDrop&& on_drop) {
    std::optional<T> dropped;
    {
      std::lock_guard lock(mutex_);
      if (closed_) return 0;
      if (items_.size() >= capacity_) {
        auto victim = items_.begin();
        if (priority_) victim = first_of(std::less<>{});  // the oldest of the lowest priority
        dropped.emplace(std::move(*victim));
        items_.erase(victim);
      }
      items_.push_back(std::move(item));
    }
    not_empty_.notify_one();
    if (dropped) {
      on_drop(std::move(*dropped));
      return 1;
    }
    return 0;
  }

  /// Waits for an item; std::nullopt once the queue is closed and empty.
  std::optional<T> pop() {
    std::unique_lock lock(mutex_);
    not_empty_.wait(lock, [&] { return closed_ || !items_.empty(); });
    if (items_.empty()) return std::nullopt;
    auto next = items_.begin();
    if (priority_) next = first_of(std::greater<>{});  // the oldest of the highest priority
    T item = std::move(*next);
    items_.erase(next);
    not_full_.notify_one();
    shrunk_.notify_all();
    return item;
  }

  /// Waits while the queue holds more than `n` items (returns at once when closed): a producer
  /// upstream of an unbounded queue holds back until its consumer catches up.
  void wait_until_at_most(std::size_t n) {
    std::unique_lock lock(mutex_);
    shrunk_.wait(lock, [&] { return closed_ || items_.size() <= n; });
  }

  /// No more pushes; consumers drain what is left.
  void close() {
    std::lock_guard lock(mutex_);
    closed_ = true;
    not_empty_.notify_all();
    not_full_.notify_all();
    shrunk_.notify_all();
  }

  [[nodiscard]] std::size_t size() const {
    std::lock_guard lock(mutex_);
    return items_.size();
  }
  [[nodiscard]] std::size_t capacity() const { return capacity_; }

 private:
  /// The first item whose priority no other item's beats under `better` (lock held, not empty).
  template <typename Better>
  typename std::deque<T>::iterator first_of(Better better) {
    auto best = items_.begin();
    int best_p = priority_(*best);
    for (auto it = std::next(best); it != items_.end(); ++it) {
      const int p = priority_(*it);
      if (better(p, best_p)) {
        best = it;
        best_p = p;
      }
    }
    return best;
  }

  const std::size_t capacity_;
  const std::function<int(const T&)> priority_;
  mutable std::mutex mutex_;
  std::condition_variable not_empty_, not_full_, shrunk_;
  std::deque<T> items_;
  bool closed_ = false;
};

}  // namespace semfuse::pipeline
