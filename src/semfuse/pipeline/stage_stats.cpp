#include "semfuse/pipeline/stage_stats.hpp"

#include <ctime>

namespace semfuse::pipeline {

namespace {
double clock_seconds(clockid_t id) {
  timespec ts{};
  if (clock_gettime(id, &ts) != 0) return 0.0;
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}
}  // namespace

double thread_cpu_seconds() { return clock_seconds(CLOCK_THREAD_CPUTIME_ID); }
double process_cpu_seconds() { return clock_seconds(CLOCK_PROCESS_CPUTIME_ID); }

void StageStats::record(double latency_ms, double cpu_seconds) {
  std::lock_guard lock(mutex_);
  ++processed_;
  cpu_seconds_ += cpu_seconds;
  if (latencies_ms_.size() < kLatencySample) {
    latencies_ms_.push_back(latency_ms);
    return;
  }
  // Reservoir sampling (Vitter's algorithm R): input n replaces a kept one with chance k / n.
  std::uniform_int_distribution<std::uint64_t> pick(0, processed_ - 1);
  const std::uint64_t j = pick(sample_rng_);
  if (j < kLatencySample) latencies_ms_[j] = latency_ms;
}

void StageStats::add_drop(std::uint64_t n) {
  std::lock_guard lock(mutex_);
  drops_ += n;
}

void StageStats::add_failure() {
  std::lock_guard lock(mutex_);
  ++failures_;
}

std::uint64_t StageStats::drops() const {
  std::lock_guard lock(mutex_);
  return drops_;
}

std::uint64_t StageStats::failures() const {
  std::lock_guard lock(mutex_);
  return failures_;
}

std::uint64_t StageStats::processed() const {
  std::lock_guard lock(mutex_);
  return processed_;
}

std::vector<double> StageStats::latency_sample() const {
  std::lock_guard lock(mutex_);
  return latencies_ms_;
}

eval::StageTiming StageStats::summary(double wall_seconds) const {
  std::lock_guard lock(mutex_);
  return eval::summarize_stage(name_, latencies_ms_, processed_, drops_, failures_, cpu_seconds_,
                               wall_seconds);
}

WorkTime Stopwatch::elapsed() const {
  return {
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - wall0_).count(),
      thread_cpu_seconds() - cpu0_};
}

void StageTimer::finish() {
  if (done_) return;
  done_ = true;
  const WorkTime t = watch_.elapsed();
  stats_.record(t.wall_ms + extra_.wall_ms, t.cpu_seconds + extra_.cpu_seconds);
}

}  // namespace semfuse::pipeline
