// semfuse-ros-check: checks the semantic clouds a node published (recorded into a bag) against
// the clouds `semfuse run` wrote for the same data: the fields a user relies on, and the label of
// every point. Exit 0 when the checks pass, 1 otherwise (the reason on stderr).
//   semfuse-ros-check --bag REC.bag --topic T --data SEQ [--offline DIR/clouds]
//                     [--min-agreement 0.99] [--min-clouds N] [--after-s S]

#include <fmt/format.h>
#include <rosbag/bag.h>
#include <rosbag/view.h>

#include <CLI/CLI.hpp>
#include <cstdio>
#include <map>

#include "conversions.hpp"
#include "semfuse/core/error.hpp"
#include "semfuse/io/ply.hpp"
#include "semfuse/io/sources.hpp"
#include "semfuse/io/taxonomy_yaml.hpp"
#include "tool_main.hpp"

namespace {

using semfuse::Stamp;

struct Options {
  std::string bag, topic, data, offline;
  double min_agreement = 0.99, after_s = 0.0;
  int min_clouds = 1;
};

struct Counts {
  std::size_t clouds = 0, clouds_after = 0, compared_clouds = 0, points = 0, agree = 0;
};

/// Output name of each scan of the data, by stamp (the ids `semfuse run` gives its clouds).
std::map<Stamp, std::string> scan_ids(const std::string& data) {
  auto source = semfuse::io::open_source(data, "", semfuse::io::default_taxonomy());
  std::map<Stamp, std::string> ids;
  while (auto m = source->next()) {
    if (!m->scan) continue;
    ids[m->scan->cloud.stamp] =
        m->frame_id.empty() ? fmt::format("{:06d}", m->scan->index) : m->frame_id;
  }
  return ids;
}

void check_fields(const sensor_msgs::PointCloud2& msg) {
  for (const char* f : {"x", "y", "z", "label", "rgb", "confidence"}) {
    bool found = false;
    for (const auto& field : msg.fields) found = found || field.name == f;
    if (!found) throw semfuse::Error(fmt::format("semantic cloud without field '{}'", f));
  }
}

void compare(const sensor_msgs::PointCloud2& msg, const std::filesystem::path& ply, Counts& c) {
  semfuse::ros1::CloudReadOptions o;
  o.topic = "semantic cloud";
  o.require_time = false;
  const semfuse::data::LidarScan got = semfuse::ros1::scan_from_msg(msg, o);
  const semfuse::io::LabelledPoints want = semfuse::io::read_labelled_ply(ply);
  ++c.compared_clouds;
  c.points += want.labels.size();
  if (got.gt_labels.size() != want.labels.size()) return;  // all of it counts as disagreement
  for (std::size_t i = 0; i < want.labels.size(); ++i) {
    c.agree += got.gt_labels[i] == want.labels[i] ? 1 : 0;
  }
}

int run(const Options& o) {
  const auto ids = scan_ids(o.data);
  if (ids.empty()) throw semfuse::Error(o.data + " has no LiDAR scans");
  const Stamp after = ids.begin()->first + semfuse::from_seconds(o.after_s);
  rosbag::Bag bag(o.bag, rosbag::bagmode::Read);
  Counts c;
  for (const rosbag::MessageInstance& mi : rosbag::View(bag, rosbag::TopicQuery(o.topic))) {
    const auto msg = mi.instantiate<sensor_msgs::PointCloud2>();
    if (!msg) continue;
    check_fields(*msg);
    ++c.clouds;
    const Stamp t = semfuse::ros1::from_ros_time(msg->header.stamp);
    if (t >= after) ++c.clouds_after;
    const auto id = ids.find(t);
    if (id == ids.end())
      throw semfuse::Error(fmt::format("cloud at {} ns is no scan of the data", t));
    if (!o.offline.empty())
      compare(*msg, std::filesystem::path(o.offline) / (id->second + ".ply"), c);
  }
  const double agreement =
      c.points > 0 ? static_cast<double>(c.agree) / static_cast<double>(c.points) : 0.0;
  std::printf("%zu semantic clouds on %s (%zu from %.1f s on; %zu scans in the data)", c.clouds,
              o.topic.c_str(), c.clouds_after, o.after_s, ids.size());
  if (!o.offline.empty())
    std::printf(", labels agree with the offline run for %.3f %% of %zu points in %zu clouds",
                100.0 * agreement, c.points, c.compared_clouds);
  std::printf("\n");
  bool ok = c.clouds_after >= static_cast<std::size_t>(o.min_clouds);
  if (!o.offline.empty()) ok = ok && agreement >= o.min_agreement;
  return ok ? 0 : 1;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Check recorded semantic clouds against an offline run", "semfuse-ros-check"};
  Options o;
  app.add_option("--bag", o.bag, "Bag with the node's output")
      ->required()
      ->check(CLI::ExistingFile);
  app.add_option("--topic", o.topic, "Semantic cloud topic")->required();
  app.add_option("--data", o.data, "The data folder the input came from")->required();
  app.add_option("--offline", o.offline, "clouds/ of `semfuse run` on the same data and config");
  app.add_option("--min-agreement", o.min_agreement, "Least fraction of points with equal labels");
  app.add_option("--min-clouds", o.min_clouds, "Least number of clouds (from --after-s on)");
  app.add_option("--after-s", o.after_s, "Count clouds from this long after the first scan");
  return semfuse::ros1::tool_main(app, argc, argv, [&] { return run(o); });
}
