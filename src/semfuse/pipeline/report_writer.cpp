#include <fmt/format.h>

#include <cmath>

#include "semfuse/core/atomic_file.hpp"
#include "semfuse/io/image_io.hpp"
#include "semfuse/pipeline/pipeline.hpp"

namespace semfuse::pipeline {
namespace fs = std::filesystem;

namespace {
std::string num(double v, const char* f = "{:.1f}") {
  return std::isfinite(v) ? fmt::format(fmt::runtime(f), v) : std::string("n/a");
}
}  // namespace

std::string summary_text(const RunSummary& s) {
  std::string out;
  out += fmt::format("data:       {}\n", s.data);
  out += fmt::format("perception: {}\n", s.perception);
  out += fmt::format("modules:    {}\n", s.modules);
  out += fmt::format(
      "processed:  {} scans, {} images in {:.1f} s ({:.1f} s of data, {:.2f}x real "
      "time), process CPU {:.0f} %\n",
      s.scans, s.images, s.wall_seconds, s.data_seconds,
      s.wall_seconds > 0 ? s.data_seconds / s.wall_seconds : 0.0, s.process_cpu_percent);
  if (s.skipped_inputs + s.failed_messages > 0) {
    out += fmt::format("skipped:    {} damaged input files, {} failed messages\n", s.skipped_inputs,
                       s.failed_messages);
  }
  if (s.has_ground_truth) {
    out += "\nsemantic clouds vs GT points (mIoU %):\n";
    out += eval::iou_summary_text(s.cloud_rows);
    out += "semantic map vs GT voxel map (mIoU %):\n";
    out += eval::iou_summary_text(s.map_rows);
    out += "images vs GT pixels (mIoU %):\n";
    out += eval::iou_summary_text(s.image_rows);
    out +=
        fmt::format("  label flips between frames on static structure: raw {} %, fused {} %\n",
                    num(100 * s.flip_rate_raw, "{:.2f}"), num(100 * s.flip_rate_fused, "{:.2f}"));
  }
  out += "\nstages:\n" + eval::timing_table_text(s.stages);
  if (!s.warnings.empty()) {
    out += fmt::format("\n{} warning(s), first: {}\n", s.warnings.size(), s.warnings.front());
  }
  return out;
}

void write_report(const fs::path& dir, const RunSummary& s, const Taxonomy& taxonomy,
                  const std::string& title, const std::string& extra_md) {
  fs::create_directories(dir);
  write_file_atomic(dir / "metrics.json", s.metrics.dump(2));
  io::write_png(dir / "timing.png", eval::render_timing_chart(s.stages));
  std::string md = "# " + title + "\n\n";
  md += fmt::format("- Data: {}\n- Perception: **{}**\n- Modules: {}\n", s.data, s.perception,
                    s.modules);
  md += fmt::format(
      "- Processed {} LiDAR scans and {} camera images in {:.1f} s wall time ({:.1f} s of data, "
      "{:.2f}x real time); whole-process CPU load {:.0f} % (100 % = one core).\n",
      s.scans, s.images, s.wall_seconds, s.data_seconds,
      s.wall_seconds > 0 ? s.data_seconds / s.wall_seconds : 0.0, s.process_cpu_percent);
  if (s.skipped_inputs + s.failed_messages > 0) {
    md += fmt::format("- Skipped {} damaged input files and {} failed messages (see warnings).\n",
                      s.skipped_inputs, s.failed_messages);
  }
  md += "- Metrics: [metrics.json](metrics.json) (IoU in percent).\n\n";
  if (s.has_ground_truth) {
    md += "## Semantic point clouds vs ground-truth point labels (IoU %)\n\n";
    md +=
        "`_fov`: only points inside an RGB camera's field of view. `image_overlay_fov`: the "
        "cloud labelled by projecting the image segmentation only (no LiDAR, no boxes).\n\n";
    md += eval::iou_table_markdown(s.cloud_rows, taxonomy) + "\n";
    bool voxel = false;
    for (const auto& r : s.cloud_voxel_rows) voxel = voxel || r.result.evaluated > 0;
    if (voxel) {
      md += "### Against the GT voxel map (each point takes its GT voxel's label)\n\n";
      md += eval::iou_table_markdown(s.cloud_voxel_rows, taxonomy) + "\n";
    }
    md += "## Semantic map vs ground-truth voxel map (IoU %)\n\n";
    md += eval::iou_table_markdown(s.map_rows, taxonomy) + "\n";
    md += "## Images vs ground-truth pixels (IoU %)\n\n";
    md += eval::iou_table_markdown(s.image_rows, taxonomy) + "\n";
    md += fmt::format(
        "Temporal jitter (fraction of pixels on static structure whose label flips between "
        "consecutive frames, compared through the depth warp): raw segmentation **{} %**, fused "
        "(temporal smoothing, eq. 4) **{} %**.\n\n",
        num(100 * s.flip_rate_raw, "{:.2f}"), num(100 * s.flip_rate_fused, "{:.2f}"));
  }
  md += "## Stages (latency, rate, CPU load, drops)\n\n";
  md += eval::timing_table_markdown(s.stages) + "\n![timing](timing.png)\n\n";
  if (fs::exists(dir / "map_topdown.png")) {
    md += "## Semantic map (top-down)\n\n![map](map_topdown.png)\n\n";
  }
  if (!extra_md.empty()) md += extra_md + "\n";
  if (!s.warnings.empty()) {
    md += "## Warnings\n\n";
    for (const auto& w : s.warnings) md += "- " + w + "\n";
    md += "\n";
  }
  md +=
      "## Files\n\n- `clouds/<frame>.ply`: fused semantic clouds (LiDAR frame; label, colour, "
      "confidence, sources)\n- `images/<camera>/<frame>_overlay.png`, `_labels.png`: fused "
      "image segmentation\n- `map.ply`, `map.semfuse-map`, `map_topdown.png`: the semantic "
      "voxel map\n";
  write_file_atomic(dir / "report.md", md);
}

}  // namespace semfuse::pipeline
