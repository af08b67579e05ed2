#include "semfuse/eval/timing.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>

namespace semfuse::eval {

double quantile(std::vector<double> values, double q) {
  if (values.empty()) return 0.0;
  std::sort(values.begin(), values.end());
  const double pos = std::clamp(q, 0.0, 1.0) * static_cast<double>(values.size() - 1);
  const auto lo = static_cast<std::size_t>(std::floor(pos));
  const std::size_t hi = std::min(lo + 1, values.size() - 1);
  const double f = pos - static_cast<double>(lo);
  return values[lo] * (1.0 - f) + values[hi] * f;
}

StageTiming summarize_stage(const std::string& name, const std::vector<double>& latencies_ms,
                            std::uint64_t processed, std::uint64_t drops, std::uint64_t failures,
                            double cpu_seconds, double wall_seconds) {
  StageTiming t;
  t.name = name;
  t.processed = processed;
  t.drops = drops;
  t.failures = failures;
  t.latency_ms_median = quantile(latencies_ms, 0.5);
  t.latency_ms_p95 = quantile(latencies_ms, 0.95);
  if (wall_seconds > 0) {
    t.rate_hz = static_cast<double>(t.processed) / wall_seconds;
    t.cpu_percent = 100.0 * cpu_seconds / wall_seconds;
  }
  if (t.processed > 0) t.cpu_ms_per_item = 1e3 * cpu_seconds / static_cast<double>(t.processed);
  return t;
}

EndToEndTiming summarize_end_to_end(const std::vector<double>& latencies_ms, std::uint64_t clouds,
                                    double first_delivery_s, double last_delivery_s) {
  EndToEndTiming t;
  t.clouds = clouds;
  t.latency_ms_median = quantile(latencies_ms, 0.5);
  t.latency_ms_p95 = quantile(latencies_ms, 0.95);
  t.latency_ms_p99 = quantile(latencies_ms, 0.99);
  const double span = last_delivery_s - first_delivery_s;
  if (t.clouds >= 2 && span > 0) t.rate_hz = static_cast<double>(t.clouds - 1) / span;
  return t;
}

std::string timing_table_text(const std::vector<StageTiming>& stages) {
  std::string out =
      fmt::format("{:<18} {:>9} {:>7} {:>10} {:>10} {:>9} {:>10} {:>8}\n", "stage", "processed",
                  "drops", "median ms", "p95 ms", "rate Hz", "CPU ms/it", "CPU %");
  for (const auto& s : stages) {
    out += fmt::format("{:<18} {:>9} {:>7} {:>10.2f} {:>10.2f} {:>9.2f} {:>10.2f} {:>8.1f}\n",
                       s.name, s.processed, s.drops, s.latency_ms_median, s.latency_ms_p95,
                       s.rate_hz, s.cpu_ms_per_item, s.cpu_percent);
  }
  return out;
}

std::string timing_table_markdown(const std::vector<StageTiming>& stages) {
  std::string out =
      "| stage | processed | drops | latency median (ms) | latency p95 (ms) | rate (Hz) | CPU "
      "ms/item | CPU load (%) |\n|---|---:|---:|---:|---:|---:|---:|---:|\n";
  for (const auto& s : stages) {
    out += fmt::format("| {} | {} | {} | {:.2f} | {:.2f} | {:.2f} | {:.2f} | {:.1f} |\n", s.name,
                       s.processed, s.drops, s.latency_ms_median, s.latency_ms_p95, s.rate_hz,
                       s.cpu_ms_per_item, s.cpu_percent);
  }
  return out;
}

}  // namespace semfuse::eval
