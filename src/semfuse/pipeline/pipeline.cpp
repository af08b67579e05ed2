#include "semfuse/pipeline/pipeline.hpp"

#include <fmt/format.h>

#include <chrono>
#include <limits>
#include <optional>
#include <thread>

#include "semfuse/core/error.hpp"
#include "semfuse/eval/evaluator.hpp"
#include "semfuse/eval/gt_voxel_map.hpp"
#include "semfuse/pipeline/progress.hpp"
#include "semfuse/pipeline/runtime.hpp"
#include "semfuse/pipeline/sinks.hpp"

namespace semfuse::pipeline {
namespace fs = std::filesystem;

namespace {

constexpr Stamp kNoStamp = std::numeric_limits<Stamp>::min();

/// Time span of the messages pushed.
struct DataSpan {
  Stamp first = kNoStamp, last = kNoStamp;
  void add(Stamp t) {
    if (first == kNoStamp) first = t;
    last = std::max(last, t);
  }
  [[nodiscard]] double seconds() const {
    return first == kNoStamp ? 0.0 : to_seconds(last - first);
  }
};

/// Replays `source` into `runtime`: paced by the data's stamps in real-time mode, stopping after
/// max_scans scans. Returns the span of the data pushed.
DataSpan replay(data::Source& source, Runtime& runtime, const config::RuntimeConfig& rc,
                bool progress_on) {
  Progress progress("processing", source.size_hint(), progress_on);
  std::size_t messages = 0, scans = 0;
  DataSpan span;
  const auto wall_start = std::chrono::steady_clock::now();
  while (auto m = source.next()) {
    if (rc.max_scans > 0 && m->scan && scans >= static_cast<std::size_t>(rc.max_scans)) break;
    if (m->scan) ++scans;
    const bool first = span.first == kNoStamp;
    span.add(m->stamp);
    if (rc.realtime && !first) {
      const auto due =
          wall_start + std::chrono::nanoseconds(static_cast<Stamp>(
                           static_cast<double>(m->stamp - span.first) / rc.realtime_speed));
      std::this_thread::sleep_until(due);
    }
    runtime.push(*m);
    progress.update(++messages);
  }
  progress.finish();
  return span;
}

}  // namespace

Pipeline::Pipeline(config::PipelineConfig config, Taxonomy taxonomy, data::PerceptionModels models)
    : config_(std::move(config)), taxonomy_(std::move(taxonomy)), models_(std::move(models)) {
  ensure<InputError>(taxonomy_.ignore_label().has_value(),
                     "the taxonomy needs an ignore_in_eval class (e.g. 'unlabeled')");
}

Pipeline::~Pipeline() = default;

RunSummary Pipeline::run(data::Source& source, const fs::path& out_dir, const RunOptions& opt) {
  const bool evaluate = config_.eval.enabled && source.has_ground_truth();
  const data::GtVoxelMap* gt = source.gt_map();
  std::optional<data::GtVoxelMap> built;
  if (gt == nullptr && evaluate && opt.gt_map_before_run) {
    if (auto pass = source.scan_pass()) {
      built = eval::accumulate_gt_voxel_map(*pass, config_.eval.gt_voxel_size_m, taxonomy_.size());
      gt = &*built;
    }
  }
  RuntimeOptions ro;
  ro.image_overlay = evaluate;
  // A viewer (map_updates) also draws each scan in W, with or without the map.
  ro.world_points = (evaluate && gt != nullptr) || opt.map_updates;
  ro.map_updates = opt.map_updates;
  const auto calibration = source.calibration();
  ensure<InputError>(calibration != nullptr, "the data source has no calibration");

  const bool lidar_on = config_.modules.lidar_segmentation && models_.lidar != nullptr;
  eval::EvaluatorConfig ec;
  ec.flip_pixel_stride = config_.eval.flip_pixel_stride;
  ec.image_every = config_.eval.image_every;
  eval::Evaluator evaluator(taxonomy_, ec, calibration->cameras.size(),
                            lidar_on ? models_.lidar_reference.get() : nullptr, gt,
                            config_.eval.gt_voxel_size_m);
  EvaluationSink evaluation(evaluator, config_.eval.enabled);
  std::optional<OutputSink> writer;
  if (!out_dir.empty()) writer.emplace(out_dir, config_.output, taxonomy_);

  Runtime runtime(config_, taxonomy_, models_, ro);
  runtime.add_sink(evaluation);
  if (writer) runtime.add_sink(*writer);
  for (Sink* s : opt.extra_sinks) runtime.add_sink(*s);
  runtime.push_trajectory(source.trajectory());
  runtime.start(calibration);
  const DataSpan span = replay(source, runtime, config_.runtime, opt.progress);
  if (source.skipped() > 0) {
    runtime.warn(fmt::format("{} damaged input frame(s) were skipped (see the warnings above)",
                             source.skipped()));
  }
  const RuntimeTotals totals = runtime.finish();

  RunSummary r;
  eval::RunReport& rep = r.report;
  rep = evaluation.scores();
  rep.perception = models_.description;
  rep.modules = config_.modules.names();
  rep.data = source.description();
  rep.mode = config_.runtime.realtime ? "realtime" : "offline";
  rep.threads = config_.runtime.threads;
  rep.has_ground_truth = source.has_ground_truth();
  rep.timing.stages = totals.stages;
  rep.timing.wall_s = totals.wall_s;
  rep.timing.data_s = span.seconds();
  rep.timing.process_cpu_percent = totals.process_cpu_percent;
  rep.timing.scan_to_cloud = totals.scan_to_cloud;
  rep.timing.scan_to_map = totals.scan_to_map;
  rep.counts.coverage_counted = totals.coverage_counted;
  rep.counts.fov_points = totals.camera_coverage.in_fov;
  rep.counts.fov_points_covered = totals.camera_coverage.covered;
  rep.counts.scans = totals.scans;
  rep.counts.images = totals.images;
  rep.counts.skipped_inputs = source.skipped();
  rep.counts.failed_messages = totals.failed_messages;
  rep.counts.points_skipped = totals.map_points_skipped;
  rep.counts.clouds_written = writer ? writer->clouds_written() : 0;
  rep.counts.images_written = writer ? writer->images_written() : 0;
  rep.warnings = totals.warnings;
  r.label_digest = totals.label_digest;
  r.metrics = rep.to_json(taxonomy_);
  return r;
}

}  // namespace semfuse::pipeline
