#pragma once
/// Offline / replay driver: runs a data::Source through the Runtime (a loop over push) with the
/// standard sinks — the evaluator (when the data has ground truth), the output writer (clouds,
/// images, map files) — and returns the named run report. See docs/pipeline.md.

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "semfuse/config/pipeline_config.hpp"
#include "semfuse/core/taxonomy.hpp"
#include "semfuse/data/models.hpp"
#include "semfuse/data/source.hpp"
#include "semfuse/eval/run_report.hpp"
#include "semfuse/io/json_writer.hpp"
#include "semfuse/pipeline/sink.hpp"

namespace semfuse::pipeline {

/// What a run did and measured.
struct RunSummary {
  eval::RunReport report;
  /// FNV-1a hash of every fused scan's and image's labels in order (determinism checks).
  std::uint64_t label_digest = 0;
  io::Json metrics;  ///< the content of metrics.json (report.to_json)
};

/// Options of Pipeline::run.
struct RunOptions {
  bool progress = true;  ///< progress bar / lines on stderr
  /// Build the GT voxel map from the source's scans before the first message (a scan-only pass,
  /// ≈ 10 ms a scan for the simulator), so that every scan is also scored against it as the paper
  /// does; false: the map is built on the way and scores the map only.
  bool gt_map_before_run = true;
  std::vector<Sink*> extra_sinks;  ///< more sinks (not owned), e.g. a viewer
  /// Deliver MapUpdate::changed and FusedScan::points_W to the sinks (RuntimeOptions::map_updates
  /// and world_points), e.g. for a viewer.
  bool map_updates = false;
};

/// Owns the config and models of a run.
class Pipeline {
 public:
  /// Throws InputError for inconsistent configs.
  Pipeline(config::PipelineConfig config, Taxonomy taxonomy, data::PerceptionModels models);
  ~Pipeline();
  Pipeline(const Pipeline&) = delete;
  Pipeline& operator=(const Pipeline&) = delete;

  /// Runs over every message of `source`. With a non-empty `out_dir`, writes clouds/, images/
  /// and the map files (atomically); metrics.json and report.md are write_report's.
  RunSummary run(data::Source& source, const std::filesystem::path& out_dir,
                 const RunOptions& options = {});

 private:
  config::PipelineConfig config_;
  Taxonomy taxonomy_;
  data::PerceptionModels models_;
};

/// Writes metrics.json, report.md and timing.png into `dir` (report.md links map_topdown.png
/// when it exists there). `title` heads the report; `extra_md` is appended.
void write_report(const std::filesystem::path& dir, const RunSummary& summary,
                  const Taxonomy& taxonomy, const std::string& title,
                  const std::string& extra_md = {});

}  // namespace semfuse::pipeline
