#pragma once
/// Report building blocks: IoU tables (JSON and Markdown), the timing chart and the top-down map
/// render (PNG, drawn with OpenCV).

#include <opencv2/core.hpp>
#include <string>
#include <utility>
#include <vector>

#include "semfuse/core/semantic_cloud.hpp"
#include "semfuse/core/taxonomy.hpp"
#include "semfuse/eval/confusion.hpp"
#include "semfuse/eval/timing.hpp"
#include "semfuse/io/json_writer.hpp"

namespace semfuse::eval {

/// {"miou": m, "iou": {"<class>": v, ...}, "evaluated": n} — classes with NaN IoU are left out.
[[nodiscard]] io::Json iou_to_json(const IouResult& r, const Taxonomy& taxonomy);
/// {"<stage>": {"latency_ms_median", "latency_ms_p95", "rate_hz", "cpu_percent", "drops", ...}}.
[[nodiscard]] io::Json timing_to_json(const std::vector<StageTiming>& stages);

/// A named row of an IoU table.
struct IouRow {
  std::string name;
  IouResult result;
};
/// Markdown table: one row per entry, one column per evaluated class, then mIoU.
[[nodiscard]] std::string iou_table_markdown(const std::vector<IouRow>& rows,
                                             const Taxonomy& taxonomy);
/// Plain-text summary: one line per row with its mIoU and sample count.
[[nodiscard]] std::string iou_summary_text(const std::vector<IouRow>& rows);

/// Horizontal bar chart of per-stage latency (median and p95) and CPU load, as a BGR image.
[[nodiscard]] cv::Mat render_timing_chart(const std::vector<StageTiming>& stages);

/// Options of render_top_down().
struct TopDownConfig {
  double pixel_size_m = 0.25;  ///< ground size of one pixel
  int max_size_px = 2000;      ///< larger maps are rendered coarser
};
/// Top-down view of a semantic cloud (e.g. the map's voxels): the highest point of each pixel
/// gives its colour, shaded by height; BGR image, north (+y) up.
[[nodiscard]] cv::Mat render_top_down(const SemanticCloud& cloud, const Taxonomy& taxonomy,
                                      const TopDownConfig& config = {});

}  // namespace semfuse::eval
