#pragma once
/// A sink that watches a long run: per interval of wall time, the scan-to-cloud latency (p50, p99,
/// max), the scan rate, the drops, the process's resident memory and CPU load, written as a CSV
/// that is replaced atomically after every row (a soak can be read while it runs). See
/// docs/soak.md.

#include <chrono>
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "semfuse/pipeline/sink.hpp"

namespace semfuse::pipeline {

/// Options of the RunMonitor.
struct MonitorOptions {
  std::filesystem::path csv;  ///< rewritten (atomically) after every row; empty: no file
  double interval_s = 60.0;   ///< one row per interval of wall time
  bool log = true;            ///< one info line per row
};

/// One interval of a monitored run.
struct MonitorRow {
  double wall_s = 0.0;  ///< end of the interval, since the run started
  double data_s = 0.0;  ///< data time of the last scan delivered, since the first one
  std::uint64_t scans = 0, frames = 0;  ///< delivered in the interval
  double scan_rate_hz = 0.0;
  double latency_p50_ms = 0.0, latency_p99_ms = 0.0, latency_max_ms = 0.0;  ///< scan-to-cloud
  std::uint64_t drops = 0;        ///< inputs dropped in the interval (all stages)
  std::uint64_t drops_total = 0;  ///< since the start
  double rss_mib = 0.0;           ///< resident set size at the end of the interval
  double cpu_percent = 0.0;       ///< process CPU time / wall time in the interval (100 = 1 core)
  double load1 = 0.0;             ///< the machine's 1-minute load average
};

/// Collects MonitorRows from the sink calls (on the runtime's sink thread).
class RunMonitor final : public Sink {
 public:
  explicit RunMonitor(MonitorOptions options);
  void on_scan(const FusedScan& scan) override;
  void on_frame(const FusedFrame& frame) override;
  void on_stats(const StageTable& table) override;
  void on_finish(const RunEnd& end) override;
  [[nodiscard]] const std::vector<MonitorRow>& rows() const { return rows_; }
  /// The CSV text of the rows (header first).
  [[nodiscard]] std::string csv() const;

 private:
  void add_row(const StageTable& table);

  MonitorOptions options_;
  std::vector<MonitorRow> rows_;
  std::vector<double> latencies_ms_;  ///< of the current interval
  std::uint64_t scans_ = 0, frames_ = 0, drops_total_ = 0;
  std::optional<Stamp> first_stamp_;
  Stamp last_stamp_ = 0;
  double last_wall_s_ = 0.0, last_cpu_s_ = 0.0;
};

/// Resident set size of this process in bytes (VmRSS of /proc/self/status); nullopt where unknown.
[[nodiscard]] std::optional<std::uint64_t> resident_set_bytes();

}  // namespace semfuse::pipeline
