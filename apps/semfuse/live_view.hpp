#pragma once
/// The browser viewer as the commands use it: `--view` on `semfuse run` / `semfuse demo` serves
/// the page while the pipeline runs and keeps serving after it ends (until Ctrl-C or
/// --view-seconds); `semfuse view` serves a finished run's folder or a live simulated flight.

#include <CLI/CLI.hpp>
#include <filesystem>
#include <memory>
#include <string>

#include "semfuse/core/taxonomy.hpp"
#include "semfuse/pipeline/pipeline.hpp"
#include "semfuse/viewer/viewer_state.hpp"

namespace semfuse::app {

/// The viewer's command-line options.
struct ViewOptions {
  bool view = false;  ///< --view (run, demo)
  std::string bind = "127.0.0.1:8080";
  std::string token;
  double view_seconds = -1.0;  ///< serving time after the run (< 0: until Ctrl-C)
};

/// Adds --bind, --token, --view-seconds (and --view when `with_flag`).
void add_view_options(CLI::App& cmd, ViewOptions& options, bool with_flag);

/// A viewer serving one state over HTTP, and the sink feeding it during a run.
class LiveView {
 public:
  /// Starts the server; `data_dir` is the folder its /files/ route may read (empty: none).
  /// Throws UsageError when this build has no viewer or the options are wrong.
  LiveView(const ViewOptions& options, std::unique_ptr<viewer::ViewerState> state,
           const std::filesystem::path& data_dir);
  ~LiveView();
  LiveView(const LiveView&) = delete;
  LiveView& operator=(const LiveView&) = delete;

  /// Adds the viewer sink to a run's options (and asks the run for map updates).
  void attach(pipeline::RunOptions& run);
  /// Serves until Ctrl-C or --view-seconds after this call, then stops.
  void serve_until_done();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// A LiveView for a run when --view is given (else null).
[[nodiscard]] std::unique_ptr<LiveView> maybe_live_view(const ViewOptions& options,
                                                        const Taxonomy& taxonomy,
                                                        double voxel_size_m,
                                                        const std::filesystem::path& out_dir,
                                                        const std::string& source);

}  // namespace semfuse::app
