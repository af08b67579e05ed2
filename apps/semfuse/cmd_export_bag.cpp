// `semfuse export-bag`: writes a data folder as a rosbag. The work is done by semfuse-export-bag
// (built in ros/ when ROS 1 is installed), run from this program's own folder: the semfuse
// command itself links no ROS, so it builds and runs the same with and without ROS.

#include <fmt/format.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <string>
#include <vector>

#include "commands.hpp"

namespace semfuse::app {

namespace {

std::filesystem::path own_folder() {
  std::error_code ec;
  const auto exe = std::filesystem::read_symlink("/proc/self/exe", ec);
  ensure<Error>(!ec, "cannot find the semfuse executable (/proc/self/exe: {})", ec.message());
  return exe.parent_path();
}

[[noreturn]] void exec_export_bag(const std::vector<std::string>& args) {
  const std::filesystem::path tool = own_folder() / "semfuse-export-bag";
  ensure<Error>(::access(tool.c_str(), X_OK) == 0,
                "built without ROS: export-bag needs {} (built in ros/ when the ROS 1 packages are "
                "installed: scripts/install-deps.sh, then reconfigure with SEMFUSE_ROS=AUTO or "
                "ON; docs/ros.md)",
                tool.string());
  std::vector<char*> argv;
  std::string name = tool.string();
  argv.push_back(name.data());
  std::vector<std::string> copy = args;
  for (auto& a : copy) argv.push_back(a.data());
  argv.push_back(nullptr);
  ::execv(tool.c_str(), argv.data());
  throw Error(fmt::format("cannot run {}: {}", tool.string(), std::strerror(errno)));
}

}  // namespace

void add_export_bag_command(CLI::App& app) {
  CLI::App* cmd = app.add_subcommand(
      "export-bag",
      "Write a data folder (semfuse sim output, plain folder, KITTI / SemanticKITTI) as a rosbag "
      "with the topics of a real UAV: DATA OUT.bag [--format F] [--seconds S] (needs the ROS "
      "build; `semfuse export-bag --help` lists the options)");
  // Everything after the command goes to semfuse-export-bag, --help included.
  cmd->prefix_command();
  cmd->allow_extras();
  cmd->fallthrough(false);  // the top-level app falls through; this command must not
  cmd->set_help_flag();
  cmd->callback([cmd] { exec_export_bag(cmd->remaining()); });
}

}  // namespace semfuse::app
