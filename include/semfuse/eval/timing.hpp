#pragma once
/// Per-stage timing figures (the paper's Table II): latency, output rate, CPU time and load, drops.

#include <cstdint>
#include <string>
#include <vector>

namespace semfuse::eval {

/// Summary of one pipeline stage over a run.
struct StageTiming {
  std::string name;
  std::uint64_t processed = 0;     ///< inputs that produced an output
  std::uint64_t drops = 0;         ///< inputs dropped (real-time mode, stage behind)
  std::uint64_t failures = 0;      ///< inputs whose processing threw (reported and skipped)
  double latency_ms_median = 0.0;  ///< processing time per input (wall clock on its thread)
  double latency_ms_p95 = 0.0;
  double rate_hz = 0.0;          ///< outputs per second of wall time of the run
  double cpu_ms_per_item = 0.0;  ///< thread CPU time per output
  double cpu_percent = 0.0;      ///< thread CPU time / wall time of the run × 100 (100 = 1 core)
};

/// From a LiDAR scan's arrival (Runtime::push) to its fused cloud reaching the sinks: the delay
/// and the output rate a robot sees, whatever the stages in between.
struct EndToEndTiming {
  std::uint64_t clouds = 0;  ///< fused clouds delivered
  double latency_ms_median = 0.0;
  double latency_ms_p95 = 0.0;
  double latency_ms_p99 = 0.0;
  /// Fused clouds per second of wall time between the first and the last delivery (0 for fewer
  /// than two clouds): start-up and the final drain do not dilute it.
  double rate_hz = 0.0;
};

/// The q-quantile (0–1) of `values` with linear interpolation; 0 for an empty list.
[[nodiscard]] double quantile(std::vector<double> values, double q);

/// Builds a StageTiming from raw measurements: `latencies_ms` holds every processed input's
/// latency or a uniform sample of them (`processed` counts them all).
[[nodiscard]] StageTiming summarize_stage(const std::string& name,
                                          const std::vector<double>& latencies_ms,
                                          std::uint64_t processed, std::uint64_t drops,
                                          std::uint64_t failures, double cpu_seconds,
                                          double wall_seconds);

/// Builds an EndToEndTiming for `clouds` delivered clouds from their latencies (all of them, or a
/// uniform sample) and the wall times (s) of the first and the last delivery.
[[nodiscard]] EndToEndTiming summarize_end_to_end(const std::vector<double>& latencies_ms,
                                                  std::uint64_t clouds, double first_delivery_s,
                                                  double last_delivery_s);

/// A plain-text table (fixed-width columns) of the stages, for the terminal.
[[nodiscard]] std::string timing_table_text(const std::vector<StageTiming>& stages);
/// The same as a Markdown table.
[[nodiscard]] std::string timing_table_markdown(const std::vector<StageTiming>& stages);

}  // namespace semfuse::eval
