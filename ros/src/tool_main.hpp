#pragma once
/// The main() of the ROS-side command-line tools: parse, run, errors as one line, exit 1.

#include <CLI/CLI.hpp>
#include <cstdio>
#include <exception>

namespace semfuse::ros1 {

/// Parses `argv` into `app`, then returns `run()`; a parse error exits as CLI11 says, any other
/// error prints "<app name>: error: <what>" and returns 1.
template <typename Run>
int tool_main(CLI::App& app, int argc, char** argv, Run&& run) {
  try {
    app.parse(argc, argv);
    return run();
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s: error: %s\n", app.get_name().c_str(), e.what());
    return 1;
  }
}

}  // namespace semfuse::ros1
