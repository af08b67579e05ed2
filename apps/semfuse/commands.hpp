#pragma once
/// Subcommands of the `semfuse` command. Each add_*_command registers one subcommand on `app`;
/// its callback runs the command and throws on failure (main maps exceptions to exit codes).

#include <CLI/CLI.hpp>
#include <string>

#include "semfuse/config/pipeline_config.hpp"
#include "semfuse/core/error.hpp"
#include "semfuse/io/taxonomy_yaml.hpp"
#include "semfuse/pipeline/output_folder.hpp"

namespace semfuse::app {

/// Thrown by a command for a usage problem detected after parsing (exit code 2).
class UsageError : public Error {
 public:
  explicit UsageError(const std::string& message) : Error(message) {}
};

/// The `--out` folder of a run, checked before anything runs (pipeline::OutputFolder); its
/// refusals are usage errors (exit 2).
inline pipeline::OutputFolder open_output_folder(const std::string& out, bool overwrite,
                                                 const std::string& command) {
  try {
    return pipeline::OutputFolder(out, overwrite, command);
  } catch (const InputError& e) {
    throw UsageError(e.what());
  }
}

/// A pipeline config given with --config; what is wrong in it (file, line, key) is a usage error
/// (exit 2), like a bad flag.
inline config::PipelineConfig load_config_option(const std::string& file) {
  try {
    return config::load_pipeline_config(file);
  } catch (const InputError& e) {
    throw UsageError(e.what());
  }
}

/// A config shipped in configs/ (e.g. "default.yaml"): the front-ends' defaults.
inline config::PipelineConfig shipped_config(const std::string& name) {
  return config::load_pipeline_config((io::config_dir() / name).string());
}

void add_taxonomy_command(CLI::App& app);
void add_detect_command(CLI::App& app);
void add_segment_command(CLI::App& app);
void add_segment_scan_command(CLI::App& app);
void add_run_command(CLI::App& app);
void add_eval_command(CLI::App& app);
void add_sim_command(CLI::App& app);
void add_demo_command(CLI::App& app);
void add_bench_command(CLI::App& app);
void add_import_command(CLI::App& app);
void add_map_command(CLI::App& app);
void add_export_bag_command(CLI::App& app);
void add_view_command(CLI::App& app);

}  // namespace semfuse::app
