#pragma once
/// The simulator as a data::Source: renders frames in stamp order, scans delivered at the end of
/// their sweep as a real LiDAR sends them.

#include <memory>

#include "semfuse/data/source.hpp"

namespace semfuse::sim {

class Simulator;

/// Options of the in-process simulator source.
struct SimulatorSourceOptions {
  /// Frames rendered ahead in parallel (1 = on the caller's thread).
  int render_threads = 1;
  double seconds = 0.0;  ///< stop after this much data time (0 = the whole simulation)
};

/// Renders the simulator's frames; the simulator must outlive the source. scan_pass() replays the
/// scans alone (for a GT voxel map built before the run).
[[nodiscard]] std::unique_ptr<data::Source> make_simulator_source(
    const Simulator& simulator, SimulatorSourceOptions options = {});

}  // namespace semfuse::sim
