#pragma once
/// Subcommands of the `semfuse` command. Each add_*_command registers one subcommand on `app`;
/// its callback runs the command and throws on failure (main maps exceptions to exit codes).

#include <CLI/CLI.hpp>

#include "semfuse/core/error.hpp"

namespace semfuse::app {

/// Thrown by a command for a usage problem detected after parsing (exit code 2).
class UsageError : public Error {
 public:
  explicit UsageError(const std::string& message) : Error(message) {}
};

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
