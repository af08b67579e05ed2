#include "message_buffer.hpp"

namespace semfuse::ros1 {

void MessageBuffer::add_stream(const std::string& name) { streams_[name]; }

AddResult MessageBuffer::add(const std::string& stream, data::SourceMessage message,
                             Stamp needs_poses_until) {
  const Stamp t = message.stamp;
  // Compared with what went out (or, before that, with the newest message held).
  const bool have_reference = released_any_ || any_;
  const Stamp reference = released_any_ ? last_released_ : newest_;
  if (have_reference && t < reference - from_seconds(config_.jump_back_s)) {
    return AddResult::kTimeJump;
  }
  if (released_any_ && t < last_released_) return AddResult::kLate;
  Stream& s = streams_[stream];
  s.seen = true;
  s.last = std::max(s.last, t);
  if (!any_) first_ = t;
  newest_ = any_ ? std::max(newest_, t) : t;
  any_ = true;
  queue_.emplace(t, Entry{std::move(message), needs_poses_until, std::chrono::steady_clock::now()});
  return AddResult::kQueued;
}

bool MessageBuffer::live(const Stream& s) const {
  return s.seen && newest_ - s.last <= from_seconds(config_.stale_after_s);
}

bool MessageBuffer::streams_reached(Stamp t) const {
  const bool starting = newest_ - first_ < from_seconds(config_.startup_s);
  for (const auto& [name, s] : streams_) {
    // While starting, every declared stream is waited for; later only the live ones.
    const bool wait = starting ? true : live(s);
    if (wait && (!s.seen || s.last < t)) return false;
  }
  return true;
}

Released MessageBuffer::take(Stamp poses_until, bool wait_for_streams) {
  Released out;
  const auto now = std::chrono::steady_clock::now();
  const std::chrono::duration<double> max_wait(config_.max_wait_s);
  while (!queue_.empty()) {
    auto head = queue_.begin();
    const Stamp t = head->first;
    if (wait_for_streams && !streams_reached(t)) break;
    if (head->second.needs_poses_until > poses_until) {
      if (wait_for_streams && now - head->second.arrived <= max_wait) break;
      if (out.dropped_without_pose++ == 0) out.first_uncovered = head->second.needs_poses_until;
      queue_.erase(head);
      continue;
    }
    out.messages.push_back(std::move(head->second.message));
    last_released_ = t;
    released_any_ = true;
    queue_.erase(head);
  }
  return out;
}

Released MessageBuffer::release(Stamp poses_until) { return take(poses_until, true); }

Released MessageBuffer::flush(Stamp poses_until) { return take(poses_until, false); }

void MessageBuffer::clear() {
  queue_.clear();
  for (auto& [name, s] : streams_) s = Stream{};
  any_ = released_any_ = false;
  first_ = newest_ = last_released_ = 0;
}

std::vector<std::string> MessageBuffer::stale_streams() const {
  std::vector<std::string> out;
  const bool starting = !any_ || newest_ - first_ < from_seconds(config_.startup_s);
  for (const auto& [name, s] : streams_) {
    if (!starting && !live(s)) out.push_back(name);
  }
  return out;
}

}  // namespace semfuse::ros1
