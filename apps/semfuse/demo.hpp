#pragma once
/// `semfuse demo` as a function, so that `semfuse view --live` flies the same simulated scene.

#include <cstdint>
#include <string>

#include "live_view.hpp"

namespace semfuse::app {

/// The demo's options (its command-line flags).
struct DemoOptions {
  std::string out = "semfuse-demo";
  // 15 s of flight: ≈ 150 scans and 600 camera frames, about a minute of CPU on 2 cores.
  double seconds = 15.0;
  std::uint64_t seed = 7;
  std::string perception = "models";
  std::string config;
  std::string models_root;
  std::string modules;
  int threads = 2;
  int render_threads = 1;
  bool realtime = false;
  bool no_progress = false;
  bool overwrite = false;
  ViewOptions view;
};

/// Simulates the default scene, runs the pipeline, evaluates and writes everything to o.out;
/// with o.view.view, serves the viewer during the run and after it.
void run_demo(const DemoOptions& o);

}  // namespace semfuse::app
