// semfuse: real-time multi-modal semantic fusion — command-line front-end.
// Exit codes: 0 success, 1 runtime failure, 2 bad usage. Errors print one line on stderr.

#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include <fmt/format.h>

#include <CLI/CLI.hpp>
#include <cstdio>
#include <exception>
#include <opencv2/core/utils/logger.hpp>
#include <string>

#include "commands.hpp"
#include "semfuse/core/allocator.hpp"

namespace {

void one_line_error(const std::string& message) {
  std::string line = message;
  for (char& c : line) {
    if (c == '\n') c = ' ';
  }
  std::fprintf(stderr, "semfuse: error: %s\n", line.c_str());
}

}  // namespace

int main(int argc, char** argv) {
  // Every frame allocates outputs of several MB: reuse freed pages instead of faulting in new ones.
  (void)semfuse::reuse_freed_memory();
  CLI::App app{
      "semfuse — real-time multi-modal semantic fusion (LiDAR, RGB-D, thermal) for robots "
      "and UAVs",
      "semfuse"};
  app.set_version_flag("--version", std::string("semfuse ") + SEMFUSE_VERSION);
  bool verbose = false, quiet = false;
  app.add_flag("-v,--verbose", verbose, "Print debug messages");
  app.add_flag("-q,--quiet", quiet, "Print warnings and errors only");
  app.require_subcommand(1);
  app.fallthrough();

  // Subcommands (one cmd_<name>.cpp each). Keep one line per command.
  semfuse::app::add_taxonomy_command(app);
  semfuse::app::add_detect_command(app);
  semfuse::app::add_segment_command(app);
  semfuse::app::add_segment_scan_command(app);
  semfuse::app::add_run_command(app);
  semfuse::app::add_eval_command(app);
  semfuse::app::add_sim_command(app);
  semfuse::app::add_demo_command(app);
  semfuse::app::add_bench_command(app);
  semfuse::app::add_import_command(app);
  semfuse::app::add_map_command(app);
  semfuse::app::add_export_bag_command(app);
  semfuse::app::add_view_command(app);

  auto logger = spdlog::stderr_color_mt("semfuse");
  spdlog::set_default_logger(logger);
  spdlog::set_pattern("[%H:%M:%S.%e] [%^%l%$] %v");
  app.parse_complete_callback([&] {
    spdlog::set_level(verbose ? spdlog::level::debug
                      : quiet ? spdlog::level::warn
                              : spdlog::level::info);
    // OpenCV's own log lines (e.g. six lines of DNN shape internals before an exception) are not
    // messages for the user: semfuse reports the failure itself, in one line. -v shows them.
    cv::utils::logging::setLogLevel(verbose ? cv::utils::logging::LOG_LEVEL_WARNING
                                            : cv::utils::logging::LOG_LEVEL_SILENT);
  });

  // CLI11 reports an unknown first word as "a subcommand is required"; say what was wrong instead.
  if (argc > 1 && argv[1][0] != '-') {
    bool known = false;
    for (const CLI::App* sub : app.get_subcommands({})) known = known || sub->check_name(argv[1]);
    if (!known) {
      one_line_error(
          fmt::format("unknown command '{}' (run 'semfuse --help' for the list)", argv[1]));
      return 2;
    }
  }

  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    one_line_error(std::string(e.what()) + " (run 'semfuse --help')");
    return 2;
  } catch (const semfuse::app::UsageError& e) {
    one_line_error(e.what());
    return 2;
  } catch (const std::exception& e) {
    one_line_error(e.what());
    return 1;
  }
  return 0;
}
