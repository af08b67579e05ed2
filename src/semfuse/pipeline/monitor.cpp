#include "semfuse/pipeline/monitor.hpp"

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cstdlib>
#include <fstream>

#include "semfuse/eval/timing.hpp"
#include "semfuse/io/atomic_file.hpp"
#include "semfuse/pipeline/stage_stats.hpp"

namespace semfuse::pipeline {

std::optional<std::uint64_t> resident_set_bytes() {
  std::ifstream in("/proc/self/status");
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind("VmRSS:", 0) != 0) continue;
    const std::uint64_t kib = std::strtoull(line.c_str() + 6, nullptr, 10);  // "VmRSS: 123 kB"
    return kib * 1024;
  }
  return std::nullopt;
}

RunMonitor::RunMonitor(MonitorOptions options) : options_(std::move(options)) {
  last_cpu_s_ = process_cpu_seconds();
}

void RunMonitor::on_scan(const FusedScan& scan) {
  ++scans_;
  latencies_ms_.push_back(scan.latency_ms);
  if (scan.scan == nullptr) return;
  const Stamp t = scan.scan->cloud.stamp;
  if (!first_stamp_) first_stamp_ = t;
  last_stamp_ = std::max(last_stamp_, t);
}

void RunMonitor::on_frame(const FusedFrame& /*frame*/) { ++frames_; }

void RunMonitor::on_stats(const StageTable& table) {
  if (table.wall_s - last_wall_s_ >= options_.interval_s) add_row(table);
}

void RunMonitor::on_finish(const RunEnd& end) {
  // The last, shorter interval (the final on_stats came just before).
  if (scans_ > 0 || frames_ > 0 || rows_.empty()) add_row(end.stats);
}

void RunMonitor::add_row(const StageTable& table) {
  MonitorRow r;
  const double dt = std::max(table.wall_s - last_wall_s_, 1e-9);
  r.wall_s = table.wall_s;
  r.data_s = first_stamp_ ? to_seconds(last_stamp_ - *first_stamp_) : 0.0;
  r.scans = scans_;
  r.frames = frames_;
  r.scan_rate_hz = static_cast<double>(scans_) / dt;
  r.latency_p50_ms = eval::quantile(latencies_ms_, 0.5);
  r.latency_p99_ms = eval::quantile(latencies_ms_, 0.99);
  r.latency_max_ms =
      latencies_ms_.empty() ? 0.0 : *std::max_element(latencies_ms_.begin(), latencies_ms_.end());
  std::uint64_t drops = 0;
  for (const auto& s : table.stages) drops += s.drops;
  r.drops = drops - std::min(drops, drops_total_);
  r.drops_total = drops_total_ = drops;
  r.rss_mib = static_cast<double>(resident_set_bytes().value_or(0)) / (1024.0 * 1024.0);
  const double cpu = process_cpu_seconds();
  r.cpu_percent = 100.0 * (cpu - last_cpu_s_) / dt;
  double load[1] = {0.0};
  if (getloadavg(load, 1) == 1) r.load1 = load[0];
  last_cpu_s_ = cpu;
  last_wall_s_ = table.wall_s;
  scans_ = frames_ = 0;
  latencies_ms_.clear();
  rows_.push_back(r);
  if (!options_.csv.empty()) io::write_file_atomic(options_.csv, csv());
  if (options_.log) {
    spdlog::info(
        "monitor: {:.0f} s wall, {:.0f} s data: {:.1f} scans/s, scan-to-cloud p50 {:.0f} ms p99 "
        "{:.0f} ms, {} drops, RSS {:.0f} MiB, CPU {:.0f} %",
        r.wall_s, r.data_s, r.scan_rate_hz, r.latency_p50_ms, r.latency_p99_ms, r.drops, r.rss_mib,
        r.cpu_percent);
  }
}

std::string RunMonitor::csv() const {
  std::string out =
      "wall_s,data_s,scans,frames,scan_rate_hz,latency_p50_ms,latency_p99_ms,latency_max_ms,"
      "drops,drops_total,rss_mib,cpu_percent,load1\n";
  for (const MonitorRow& r : rows_) {
    out += fmt::format(
        "{:.1f},{:.1f},{},{},{:.2f},{:.1f},{:.1f},{:.1f},{},{},{:.1f},{:.1f},{:.2f}\n", r.wall_s,
        r.data_s, r.scans, r.frames, r.scan_rate_hz, r.latency_p50_ms, r.latency_p99_ms,
        r.latency_max_ms, r.drops, r.drops_total, r.rss_mib, r.cpu_percent, r.load1);
  }
  return out;
}

}  // namespace semfuse::pipeline
