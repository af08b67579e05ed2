#pragma once
/// A finished run's output folder (what `semfuse run` / `semfuse demo` write) as a viewer state:
/// the map from map.semfuse-map, the newest fused overlay of each camera from
/// images/<camera>/*_overlay.png, the stage table from metrics.json.

#include <filesystem>
#include <memory>

#include "semfuse/core/taxonomy.hpp"
#include "semfuse/viewer/viewer_state.hpp"

namespace semfuse::viewer {

/// Reads the folder. Throws InputError naming the file when a file is damaged (a map of another
/// taxonomy included), or naming the folder when it holds none of the three.
[[nodiscard]] std::unique_ptr<ViewerState> open_run_folder(const std::filesystem::path& dir,
                                                           const Taxonomy& taxonomy);

}  // namespace semfuse::viewer
