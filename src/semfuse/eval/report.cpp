#include "semfuse/eval/report.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <opencv2/imgproc.hpp>

namespace semfuse::eval {

io::Json iou_to_json(const IouResult& r, const Taxonomy& taxonomy) {
  io::Json j = io::Json::object();
  j["miou"] = r.miou_percent;
  io::Json& per = j["iou"];
  per = io::Json::object();
  for (std::size_t c = 0; c < r.iou_percent.size() && c < taxonomy.size(); ++c) {
    if (std::isfinite(r.iou_percent[c])) per[taxonomy[c].name] = r.iou_percent[c];
  }
  j["evaluated"] = r.evaluated;
  j["accuracy"] = r.accuracy_percent;
  return j;
}

io::Json timing_to_json(const std::vector<StageTiming>& stages) {
  io::Json j = io::Json::object();
  for (const auto& s : stages) {
    io::Json& st = j[s.name];
    st["latency_ms_median"] = s.latency_ms_median;
    st["latency_ms_p95"] = s.latency_ms_p95;
    st["rate_hz"] = s.rate_hz;
    st["cpu_percent"] = s.cpu_percent;
    st["drops"] = s.drops;
    st["processed"] = s.processed;
    st["failures"] = s.failures;
    st["cpu_ms_per_item"] = s.cpu_ms_per_item;
  }
  return j;
}

std::string iou_table_markdown(const std::vector<IouRow>& rows, const Taxonomy& taxonomy) {
  std::vector<std::size_t> cols;
  for (std::size_t c = 0; c < taxonomy.size(); ++c) {
    if (taxonomy[c].ignore_in_eval) continue;
    bool any = false;
    for (const auto& r : rows)
      any = any || (c < r.result.iou_percent.size() && std::isfinite(r.result.iou_percent[c]));
    if (any) cols.push_back(c);
  }
  std::string out = "| |";
  for (const auto c : cols) out += fmt::format(" {} |", taxonomy[c].name);
  out += " **mIoU** |\n|---|";
  for (std::size_t k = 0; k < cols.size(); ++k) out += "---:|";
  out += "---:|\n";
  const auto cell = [](double v) { return std::isfinite(v) ? fmt::format("{:.1f}", v) : "–"; };
  for (const auto& r : rows) {
    out += fmt::format("| {} |", r.name);
    for (const auto c : cols) out += fmt::format(" {} |", cell(r.result.iou_percent[c]));
    out += fmt::format(" **{}** |\n", cell(r.result.miou_percent));
  }
  return out;
}

std::string iou_summary_text(const std::vector<IouRow>& rows) {
  std::string out;
  for (const auto& r : rows) {
    out += fmt::format("  {:<28} mIoU {:>6}   ({} samples)\n", r.name,
                       std::isfinite(r.result.miou_percent)
                           ? fmt::format("{:.1f}", r.result.miou_percent)
                           : std::string("n/a"),
                       r.result.evaluated);
  }
  return out;
}

cv::Mat render_timing_chart(const std::vector<StageTiming>& stages) {
  const int row_h = 34, label_w = 170, bar_w = 420, gap = 40, top = 50;
  const int W = label_w + 2 * bar_w + 3 * gap;
  const int H = top + row_h * static_cast<int>(std::max<std::size_t>(stages.size(), 1)) + 30;
  cv::Mat img(H, W, CV_8UC3, cv::Scalar(255, 255, 255));
  double max_ms = 1.0, max_cpu = 10.0;
  for (const auto& s : stages) {
    max_ms = std::max(max_ms, s.latency_ms_p95);
    max_cpu = std::max(max_cpu, s.cpu_percent);
  }
  const auto font = cv::FONT_HERSHEY_SIMPLEX;
  const int x_lat = label_w + gap, x_cpu = label_w + bar_w + 2 * gap;
  cv::putText(img, fmt::format("latency per input (ms), median / p95 (max {:.1f})", max_ms),
              {x_lat, 25}, font, 0.45, {0, 0, 0}, 1, cv::LINE_AA);
  cv::putText(img, fmt::format("CPU load (%, 100 = one core), output rate"), {x_cpu, 25}, font,
              0.45, {0, 0, 0}, 1, cv::LINE_AA);
  for (std::size_t k = 0; k < stages.size(); ++k) {
    const auto& s = stages[k];
    const int y = top + static_cast<int>(k) * row_h;
    cv::putText(img, s.name, {8, y + 20}, font, 0.5, {0, 0, 0}, 1, cv::LINE_AA);
    const int span = bar_w - 120;  // room for the value labels
    const int p95 = static_cast<int>(span * s.latency_ms_p95 / max_ms);
    const int med = static_cast<int>(span * s.latency_ms_median / max_ms);
    cv::rectangle(img, {x_lat, y + 4}, {x_lat + std::max(p95, 1), y + row_h - 8}, {230, 200, 160},
                  cv::FILLED);
    cv::rectangle(img, {x_lat, y + 4}, {x_lat + std::max(med, 1), y + row_h - 8}, {180, 110, 40},
                  cv::FILLED);
    cv::putText(img, fmt::format("{:.1f} / {:.1f}", s.latency_ms_median, s.latency_ms_p95),
                {x_lat + std::max(p95, 1) + 4, y + 20}, font, 0.4, {0, 0, 0}, 1, cv::LINE_AA);
    const int cpu = static_cast<int>(span * s.cpu_percent / max_cpu);
    cv::rectangle(img, {x_cpu, y + 4}, {x_cpu + std::max(cpu, 1), y + row_h - 8}, {60, 160, 60},
                  cv::FILLED);
    cv::putText(img, fmt::format("{:.1f}%  {:.1f} Hz", s.cpu_percent, s.rate_hz),
                {x_cpu + std::max(cpu, 1) + 4, y + 20}, font, 0.4, {0, 0, 0}, 1, cv::LINE_AA);
  }
  return img;
}

cv::Mat render_top_down(const SemanticCloud& cloud, const Taxonomy& taxonomy,
                        const TopDownConfig& config) {
  const auto& P = cloud.points;
  if (P.empty()) return cv::Mat(64, 64, CV_8UC3, cv::Scalar(255, 255, 255));
  float x0 = std::numeric_limits<float>::max(), y0 = x0, z0 = x0;
  float x1 = std::numeric_limits<float>::lowest(), y1 = x1, z1 = x1;
  for (std::size_t i = 0; i < P.size(); ++i) {
    if (!std::isfinite(P.x[i]) || !std::isfinite(P.y[i]) || !std::isfinite(P.z[i])) continue;
    x0 = std::min(x0, P.x[i]), x1 = std::max(x1, P.x[i]);
    y0 = std::min(y0, P.y[i]), y1 = std::max(y1, P.y[i]);
    z0 = std::min(z0, P.z[i]), z1 = std::max(z1, P.z[i]);
  }
  double px = std::max(config.pixel_size_m, 1e-3);
  const double extent = std::max(x1 - x0, y1 - y0);
  if (extent / px > config.max_size_px) px = extent / config.max_size_px;
  const int W = std::max(1, static_cast<int>((x1 - x0) / px) + 1);
  const int H = std::max(1, static_cast<int>((y1 - y0) / px) + 1);
  cv::Mat img(H, W, CV_8UC3, cv::Scalar(255, 255, 255));
  cv::Mat top(H, W, CV_32F, cv::Scalar(std::numeric_limits<float>::lowest()));
  const float zr = std::max(z1 - z0, 1e-3f);
  for (std::size_t i = 0; i < P.size(); ++i) {
    if (!std::isfinite(P.x[i]) || !std::isfinite(P.y[i]) || !std::isfinite(P.z[i])) continue;
    const int u = static_cast<int>((P.x[i] - x0) / px);
    const int v = H - 1 - static_cast<int>((P.y[i] - y0) / px);
    if (u < 0 || v < 0 || u >= W || v >= H) continue;
    float& t = top.at<float>(v, u);
    if (P.z[i] <= t) continue;
    t = P.z[i];
    const Label l = i < cloud.labels.size() ? cloud.labels[i] : Label(0);
    const Rgb c = l < taxonomy.size() ? taxonomy[l].color : Rgb{};
    const float shade = 0.55f + 0.45f * (P.z[i] - z0) / zr;
    img.at<cv::Vec3b>(v, u) = {static_cast<std::uint8_t>(c.b * shade),
                               static_cast<std::uint8_t>(c.g * shade),
                               static_cast<std::uint8_t>(c.r * shade)};
  }
  return img;
}

}  // namespace semfuse::eval
