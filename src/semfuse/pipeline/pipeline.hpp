#pragma once
/// The multi-rate pipelined runtime (paper Fig. 3): sources → perception stages (one per model,
/// each on its own thread) → cloud fusion per LiDAR scan with the best image outputs of each
/// camera → semantic map; image fusion per RGB frame. Offline mode processes every message and
/// is deterministic; real-time mode paces by the data's stamps and drops the oldest input of a
/// stage that falls behind. Every stage is measured (latency, rate, CPU time and load, drops).
/// See docs/pipeline.md.

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "semfuse/core/taxonomy.hpp"
#include "semfuse/eval/report.hpp"
#include "semfuse/eval/timing.hpp"
#include "semfuse/io/json_writer.hpp"
#include "semfuse/io/pipeline_config.hpp"
#include "semfuse/pipeline/models.hpp"
#include "semfuse/pipeline/source.hpp"

namespace semfuse::pipeline {

/// What a run did and measured.
struct RunSummary {
  std::vector<eval::StageTiming> stages;  ///< enabled stages in pipeline order
  double wall_seconds = 0.0;
  double data_seconds = 0.0;          ///< time span of the data processed
  double process_cpu_percent = 0.0;   ///< whole process CPU / wall × 100
  std::size_t scans = 0, images = 0;  ///< messages read
  std::size_t skipped_inputs = 0;     ///< damaged files skipped by the source
  std::size_t failed_messages = 0;    ///< messages whose processing threw (skipped)
  std::size_t clouds_written = 0, images_written = 0;
  std::vector<std::string> warnings;  ///< degradations (dropouts, skipped files, ...)
  std::string perception;             ///< which perception ran
  std::string modules;                ///< enabled modules
  std::string data;                   ///< source description
  bool has_ground_truth = false;
  std::vector<eval::IouRow> cloud_rows, cloud_voxel_rows, map_rows, image_rows;
  double flip_rate_raw = 0.0, flip_rate_fused = 0.0;
  /// FNV-1a hash of every fused scan's and image's labels in order (determinism checks).
  std::uint64_t label_digest = 0;
  io::Json metrics;  ///< the content of metrics.json
};

/// Owns the stages of one run.
class Pipeline {
 public:
  /// Builds the stages; throws InputError for inconsistent configs.
  Pipeline(io::PipelineConfig config, Taxonomy taxonomy, PerceptionModels models);
  ~Pipeline();
  Pipeline(const Pipeline&) = delete;
  Pipeline& operator=(const Pipeline&) = delete;

  /// Runs over every message of `source`. With a non-empty `out_dir`, writes clouds/, images/,
  /// map files, metrics.json, report.md and the PNGs it embeds (all atomically).
  RunSummary run(Source& source, const std::filesystem::path& out_dir);

  /// Show a progress bar / progress lines on stderr.
  void set_progress(bool on) { progress_ = on; }

 private:
  struct Impl;
  io::PipelineConfig config_;
  Taxonomy taxonomy_;
  PerceptionModels models_;
  bool progress_ = true;
};

/// Writes metrics.json, report.md, timing.png (and map_topdown.png when given) into `dir`.
/// `title` heads the report; `extra_md` is appended (e.g. a comparison table).
void write_report(const std::filesystem::path& dir, const RunSummary& summary,
                  const Taxonomy& taxonomy, const std::string& title,
                  const std::string& extra_md = {});

/// Summary table for the terminal (IoU rows and timing).
[[nodiscard]] std::string summary_text(const RunSummary& summary);

}  // namespace semfuse::pipeline
