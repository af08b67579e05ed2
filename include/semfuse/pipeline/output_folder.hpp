#pragma once
/// The `--out` folder of a run, made to tell the truth: checked before anything runs, cleared of
/// the temporary files of killed writes, never mixing an earlier run's outputs with new ones, and
/// marked INCOMPLETE until the run has written its last output. See docs/pipeline.md (Outputs).

#include <array>
#include <filesystem>
#include <string>
#include <string_view>

namespace semfuse::pipeline {

/// The marker file of a folder whose run has not finished (killed, failed or still running).
inline constexpr const char* kIncompleteMarker = "INCOMPLETE";

/// Names a run may write at the top of its folder: OutputSink's and write_report's files, the
/// nuScenes import of `run` (sequence/), the second run of `demo --perception both` (models/), and
/// the marker.
inline constexpr std::array<std::string_view, 11> kRunOutputNames = {
    "clouds",    "images",       "map.ply",  "map.semfuse-map", "map_topdown.png", "timing.png",
    "report.md", "metrics.json", "sequence", "models",          kIncompleteMarker};

/// Removes the hidden temporary files of interrupted atomic writes (`.NAME.tmp-*`, see
/// io/atomic_file.hpp) under `dir`; returns how many.
std::size_t remove_temporary_files(const std::filesystem::path& dir);

/// One run's output folder. The constructor, before the run: throws InputError naming the path
/// when `dir` is not a folder, when it holds files no run writes, or when it holds an earlier run's
/// outputs and `overwrite` is false; otherwise creates it, removes leftover temporary files and
/// (overwrite) the earlier outputs, and writes the INCOMPLETE marker.
class OutputFolder {
 public:
  OutputFolder(std::filesystem::path dir, bool overwrite, const std::string& command);
  /// Removes the marker: call after the last output (metrics.json) is written.
  void complete();
  [[nodiscard]] const std::filesystem::path& path() const { return dir_; }

 private:
  std::filesystem::path dir_;
};

}  // namespace semfuse::pipeline
