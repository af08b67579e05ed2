#pragma once
/// YAML front-end of the simulator: configs/sim/default.yaml (scene, flight, sensors) and
/// configs/sim/perception.yaml (simulated perception error models) → plain sim config structs.
/// Every field is optional (defaults are the structs' in-class values); unknown keys are errors.

#include <filesystem>
#include <string>

#include "semfuse/sim/config.hpp"
#include "semfuse/sim/perception.hpp"

namespace semfuse::sim {

/// Parses a simulator config from YAML text; `source` names it in errors.
[[nodiscard]] sim::SimConfig parse_sim_config(const std::string& yaml_text,
                                              const std::string& source);
/// Loads a simulator config file (InputError naming file, line and field).
[[nodiscard]] sim::SimConfig load_sim_config(const std::filesystem::path& path);

/// Parses the simulated-perception config. `classes` entries override the defaults of the named
/// classes only; other classes keep their default error model.
[[nodiscard]] sim::SimPerceptionConfig parse_sim_perception_config(const std::string& yaml_text,
                                                                   const std::string& source);
/// Loads a simulated-perception config file.
[[nodiscard]] sim::SimPerceptionConfig load_sim_perception_config(
    const std::filesystem::path& path);

}  // namespace semfuse::sim
