// semfuse_node: the fusion pipeline on live ROS 1 topics or a played bag (docs/ros.md).
// SIGINT and SIGTERM end it the same way: the runtime finishes, the last semantic clouds and the
// final map are published, then the node leaves the graph. Exit 1 on a configuration error.

#include <ros/ros.h>

#include <atomic>
#include <chrono>
#include <csignal>
#include <exception>
#include <thread>

#include "node.hpp"
#include "semfuse/core/allocator.hpp"

namespace {

std::atomic<bool> g_stop{false};  // the one thing a signal handler may touch

void on_signal(int /*signal*/) { g_stop = true; }

}  // namespace

int main(int argc, char** argv) {
  // Every frame allocates outputs of several MB: reuse freed pages instead of faulting in new ones.
  (void)semfuse::reuse_freed_memory();
  // roscpp's own SIGINT handler would shut the node down before it can publish its last results.
  ros::init(argc, argv, "semfuse_node", ros::init_options::NoSigintHandler);
  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);
  try {
    ros::NodeHandle nh, pnh("~");
    semfuse::ros1::SemfuseNode node(nh, pnh);
    // Several threads, so that tf and small topics are not queued behind image conversions
    // (the callbacks of one topic still run one at a time, in order).
    ros::AsyncSpinner spinner(4);
    spinner.start();
    while (!g_stop && ros::ok()) std::this_thread::sleep_for(std::chrono::milliseconds(50));
    spinner.stop();
    node.finish();
    // Give the transport a moment to deliver what finish() published.
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
  } catch (const std::exception& e) {
    ROS_FATAL("semfuse: %s", e.what());
    ros::shutdown();
    return 1;
  }
  ros::shutdown();
  return 0;
}
