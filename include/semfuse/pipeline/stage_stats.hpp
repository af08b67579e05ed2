#pragma once
/// Measurements of one pipeline stage: wall latency per input, thread CPU time, drops, failures.

#include <chrono>
#include <cstdint>
#include <mutex>
#include <random>
#include <string>
#include <vector>

#include "semfuse/eval/timing.hpp"

namespace semfuse::pipeline {

/// CPU time consumed by the calling thread so far (CLOCK_THREAD_CPUTIME_ID), in seconds.
[[nodiscard]] double thread_cpu_seconds();
/// CPU time of the whole process (all threads), in seconds.
[[nodiscard]] double process_cpu_seconds();

/// Thread-safe accumulator of one stage's measurements. Memory is bounded: the latencies are
/// all kept up to kLatencySample inputs (exact quantiles), then a uniform reservoir sample of
/// that size (a run of hours keeps a fixed-size sample, and a summary sorts at most that many).
class StageStats {
 public:
  /// Latencies kept for the quantiles (≈ 14 min of 10 Hz scans exactly).
  static constexpr std::size_t kLatencySample = 8192;

  explicit StageStats(std::string name) : name_(std::move(name)) {}
  /// One processed input: wall latency and CPU time of the processing thread(s).
  void record(double latency_ms, double cpu_seconds);
  void add_drop(std::uint64_t n = 1);
  void add_failure();
  [[nodiscard]] const std::string& name() const { return name_; }
  [[nodiscard]] std::uint64_t drops() const;
  [[nodiscard]] std::uint64_t failures() const;
  [[nodiscard]] std::uint64_t processed() const;
  /// The latencies kept (all, or the uniform sample once there are more than kLatencySample).
  [[nodiscard]] std::vector<double> latency_sample() const;
  /// Summary over a run of `wall_seconds`.
  [[nodiscard]] eval::StageTiming summary(double wall_seconds) const;

 private:
  std::string name_;
  mutable std::mutex mutex_;
  std::vector<double> latencies_ms_;  ///< all latencies, or a reservoir sample of them
  std::uint64_t processed_ = 0;
  std::minstd_rand sample_rng_{20260117};  ///< fixed seed: a run's summary is reproducible
  double cpu_seconds_ = 0.0;
  std::uint64_t drops_ = 0, failures_ = 0;
};

/// Wall and thread CPU time of some work.
struct WorkTime {
  double wall_ms = 0.0;
  double cpu_seconds = 0.0;
};

/// Wall and thread CPU time since construction.
class Stopwatch {
 public:
  Stopwatch() : wall0_(std::chrono::steady_clock::now()), cpu0_(thread_cpu_seconds()) {}
  [[nodiscard]] WorkTime elapsed() const;

 private:
  std::chrono::steady_clock::time_point wall0_;
  double cpu0_;
};

/// Measures wall and thread CPU time of a scope and records it into a StageStats on finish().
class StageTimer {
 public:
  explicit StageTimer(StageStats& stats) : stats_(stats) {}
  /// Adds work done for the same input before this timer started (e.g. on another thread): it is
  /// recorded with this scope's time by finish().
  void include(const WorkTime& t) {
    extra_.wall_ms += t.wall_ms;
    extra_.cpu_seconds += t.cpu_seconds;
  }
  /// Records the measurement (once).
  void finish();

 private:
  StageStats& stats_;
  Stopwatch watch_;
  WorkTime extra_;
  bool done_ = false;
};

}  // namespace semfuse::pipeline
