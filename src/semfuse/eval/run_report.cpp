#include "semfuse/eval/run_report.hpp"

#include <fmt/format.h>

#include <cmath>

namespace semfuse::eval {

namespace {

std::string num(double v, const char* f = "{:.1f}") {
  return std::isfinite(v) ? fmt::format(fmt::runtime(f), v) : std::string("n/a");
}

double real_time_factor(const RunTiming& t) { return t.wall_s > 0 ? t.data_s / t.wall_s : 0.0; }

void rows_to_json(const std::vector<IouRow>& rows, const Taxonomy& taxonomy, io::Json& out) {
  for (const auto& row : rows) out[row.name] = iou_to_json(row.result, taxonomy);
}

/// "end to end: …" (one line, no newline): rate, latency and camera coverage of the fused clouds.
std::string end_to_end_line(const RunTiming& t, const RunCounts& c) {
  const EndToEndTiming& e = t.scan_to_cloud;
  std::string s =
      fmt::format("{} fused clouds at {} Hz, scan-to-cloud latency median {} ms (p95 {}, p99 {})",
                  e.clouds, num(e.rate_hz, "{:.2f}"), num(e.latency_ms_median),
                  num(e.latency_ms_p95), num(e.latency_ms_p99));
  if (t.scan_to_map.clouds > 0) {
    s += fmt::format("; map updated {} ms after the scan (median)",
                     num(t.scan_to_map.latency_ms_median));
  }
  if (c.coverage_counted) {
    s += fmt::format("; a camera informed {} % of the points in the RGB cameras' view",
                     num(100 * c.fov_camera_coverage()));
  }
  return s;
}

}  // namespace

double RunCounts::fov_camera_coverage() const {
  return coverage_counted && fov_points > 0
             ? static_cast<double>(fov_points_covered) / static_cast<double>(fov_points)
             : std::nan("");
}

std::vector<IouRow> CloudScores::rows() const {
  std::vector<IouRow> r = {{"lidar_only", lidar_only},
                           {"lidar_only_fov", lidar_only_fov},
                           {"fused", fused},
                           {"fused_fov", fused_fov},
                           {"image_overlay_fov", image_overlay_fov}};
  if (!reference_name.empty()) {
    r.push_back({reference_name, reference});
    r.push_back({reference_name + "_fov", reference_fov});
  }
  return r;
}

std::vector<IouRow> MapScores::rows() const {
  return {{"map_infinite", infinite}, {"map_window", window}};
}

std::vector<IouRow> ImageScores::rows() const { return {{"raw", raw}, {"fused", fused}}; }

io::Json RunReport::to_json(const Taxonomy& taxonomy) const {
  io::Json m = io::Json::object();
  m["perception"] = perception;
  m["modules"] = modules;
  m["data"] = data;
  m["mode"] = mode;
  m["threads"] = threads;
  rows_to_json(cloud.rows(), taxonomy, m["cloud"]);
  m["cloud"]["fov_camera_coverage"] = counts.fov_camera_coverage();
  rows_to_json(cloud_voxel.rows(), taxonomy, m["cloud_voxel"]);
  io::Json& mp = m["map"];
  mp["infinite"] = iou_to_json(map.infinite, taxonomy);
  mp["window"] = iou_to_json(map.window, taxonomy);
  mp["voxels"] = map.voxels;
  io::Json& im = m["image"];
  im["raw"] = iou_to_json(image.raw, taxonomy);
  im["fused"] = iou_to_json(image.fused, taxonomy);
  im["label_flip_rate_raw"] = image.flip_rate_raw;
  im["label_flip_rate_fused"] = image.flip_rate_fused;
  im["frames_evaluated"] = image.frames_evaluated;
  io::Json& tm = m["timing"];
  tm["stages"] = timing_to_json(timing.stages);
  tm["wall_s"] = timing.wall_s;
  tm["data_s"] = timing.data_s;
  tm["process_cpu_percent"] = timing.process_cpu_percent;
  const EndToEndTiming& e2e = timing.scan_to_cloud;
  tm["fused_clouds"] = e2e.clouds;
  tm["fused_cloud_rate_hz"] = e2e.rate_hz;
  tm["scan_to_cloud_latency_ms_median"] = e2e.latency_ms_median;
  tm["scan_to_cloud_latency_ms_p95"] = e2e.latency_ms_p95;
  tm["scan_to_cloud_latency_ms_p99"] = e2e.latency_ms_p99;
  if (timing.scan_to_map.clouds > 0) {
    const EndToEndTiming& m2 = timing.scan_to_map;
    tm["map_updates"] = m2.clouds;
    tm["scan_to_map_latency_ms_median"] = m2.latency_ms_median;
    tm["scan_to_map_latency_ms_p95"] = m2.latency_ms_p95;
    tm["scan_to_map_latency_ms_p99"] = m2.latency_ms_p99;
  }
  io::Json& c = m["counts"];
  c["scans"] = counts.scans;
  c["images"] = counts.images;
  c["skipped_inputs"] = counts.skipped_inputs;
  c["failed_messages"] = counts.failed_messages;
  c["points_skipped"] = counts.points_skipped;
  c["clouds_written"] = counts.clouds_written;
  c["images_written"] = counts.images_written;
  c["fov_points"] = counts.fov_points;
  c["fov_points_covered"] = counts.fov_points_covered;
  io::Json& w = m["warnings"];
  w = io::Json::array();
  for (const auto& s : warnings) w.push_back(s);
  return m;
}

std::string RunReport::to_text() const {
  std::string out;
  out += fmt::format("data:       {}\n", data);
  out += fmt::format("perception: {}\n", perception);
  out += fmt::format("modules:    {}\n", modules);
  out += fmt::format(
      "processed:  {} scans, {} images in {:.1f} s ({:.1f} s of data, {:.2f}x real "
      "time), process CPU {:.0f} %\n",
      counts.scans, counts.images, timing.wall_s, timing.data_s, real_time_factor(timing),
      timing.process_cpu_percent);
  out += "end to end: " + end_to_end_line(timing, counts) + "\n";
  if (counts.skipped_inputs + counts.failed_messages > 0) {
    out += fmt::format("skipped:    {} damaged input files, {} failed messages\n",
                       counts.skipped_inputs, counts.failed_messages);
  }
  if (counts.points_skipped > 0) {
    out += fmt::format("skipped:    {} points in the map (NaN / Inf or out of range)\n",
                       counts.points_skipped);
  }
  if (has_ground_truth) {
    out += "\nsemantic clouds vs GT points (mIoU %):\n";
    out += iou_summary_text(cloud.rows());
    out += "semantic map vs GT voxel map (mIoU %):\n";
    out += iou_summary_text(map.rows());
    out += "images vs GT pixels (mIoU %):\n";
    out += iou_summary_text(image.rows());
    out += fmt::format("  label flips between frames on static structure: raw {} %, fused {} %\n",
                       num(100 * image.flip_rate_raw, "{:.2f}"),
                       num(100 * image.flip_rate_fused, "{:.2f}"));
  }
  out += "\nstages:\n" + timing_table_text(timing.stages);
  if (!warnings.empty()) {
    out += fmt::format("\n{} warning(s), first: {}\n", warnings.size(), warnings.front());
  }
  return out;
}

namespace {

std::string ground_truth_markdown(const RunReport& r, const Taxonomy& taxonomy) {
  std::string md = "## Semantic point clouds vs ground-truth point labels (IoU %)\n\n";
  md +=
      "`_fov`: only points inside an RGB camera's field of view. `image_overlay_fov`: the "
      "cloud labelled by projecting the image segmentation only (no LiDAR, no boxes).\n\n";
  md += iou_table_markdown(r.cloud.rows(), taxonomy) + "\n";
  bool voxel = false;
  for (const auto& row : r.cloud_voxel.rows()) voxel = voxel || row.result.evaluated > 0;
  if (voxel) {
    md += "### Against the GT voxel map (each point takes its GT voxel's label)\n\n";
    md += iou_table_markdown(r.cloud_voxel.rows(), taxonomy) + "\n";
  }
  md += "## Semantic map vs ground-truth voxel map (IoU %)\n\n";
  md += iou_table_markdown(r.map.rows(), taxonomy) + "\n";
  md += "## Images vs ground-truth pixels (IoU %)\n\n";
  md += iou_table_markdown(r.image.rows(), taxonomy) + "\n";
  md += fmt::format(
      "Temporal jitter (fraction of pixels on static structure whose label flips between "
      "consecutive frames, compared through the depth warp): raw segmentation **{} %**, fused "
      "(temporal smoothing, eq. 4) **{} %**.\n\n",
      num(100 * r.image.flip_rate_raw, "{:.2f}"), num(100 * r.image.flip_rate_fused, "{:.2f}"));
  return md;
}

}  // namespace

std::string RunReport::to_markdown(const Taxonomy& taxonomy, const std::string& title,
                                   const std::string& extra_md, bool map_png) const {
  std::string md = "# " + title + "\n\n";
  md += fmt::format("- Data: {}\n- Perception: **{}**\n- Modules: {}\n", data, perception, modules);
  md += fmt::format(
      "- Processed {} LiDAR scans and {} camera images in {:.1f} s wall time ({:.1f} s of data, "
      "{:.2f}x real time); whole-process CPU load {:.0f} % (100 % = one core).\n",
      counts.scans, counts.images, timing.wall_s, timing.data_s, real_time_factor(timing),
      timing.process_cpu_percent);
  md += "- End to end: " + end_to_end_line(timing, counts) + ".\n";
  if (counts.skipped_inputs + counts.failed_messages > 0) {
    md += fmt::format("- Skipped {} damaged input files and {} failed messages (see warnings).\n",
                      counts.skipped_inputs, counts.failed_messages);
  }
  md += "- Metrics: [metrics.json](metrics.json) (IoU in percent).\n\n";
  if (has_ground_truth) md += ground_truth_markdown(*this, taxonomy);
  md += "## Stages (latency, rate, CPU load, drops)\n\n";
  md += timing_table_markdown(timing.stages) + "\n![timing](timing.png)\n\n";
  if (map_png) md += "## Semantic map (top-down)\n\n![map](map_topdown.png)\n\n";
  if (!extra_md.empty()) md += extra_md + "\n";
  if (!warnings.empty()) {
    md += "## Warnings\n\n";
    for (const auto& w : warnings) md += "- " + w + "\n";
    md += "\n";
  }
  md +=
      "## Files\n\n- `clouds/<frame>.ply`: fused semantic clouds (LiDAR frame; label, colour, "
      "confidence, sources)\n- `images/<camera>/<frame>_overlay.png`, `_labels.png`: fused "
      "image segmentation\n- `map.ply`, `map.semfuse-map`, `map_topdown.png`: the semantic "
      "voxel map\n";
  return md;
}

}  // namespace semfuse::eval
