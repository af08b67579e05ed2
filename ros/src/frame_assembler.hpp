#pragma once
/// Puts a camera frame together from the topics that carry its parts (colour or thermal image,
/// aligned depth, simulated ground-truth labels), matched by exact stamp as drivers publish
/// them. A frame goes on without a part (and says which) once that part's topic has delivered a
/// later stamp, or `part_timeout_s` of newer data has come without it (a dead topic): a loaded
/// machine delays each topic by its own amount, so "newer images came" alone is no proof.

#include <cstddef>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "semfuse/data/sensor_data.hpp"

namespace semfuse::ros1 {

/// The parts of a frame.
enum class FramePart { kImage, kDepth, kLabels };

/// A frame ready for the runtime, and what it lacks.
struct AssembledFrame {
  std::shared_ptr<data::CameraFrame> frame;
  std::vector<FramePart> missing;  ///< expected parts that did not come
};

class FrameAssembler {
 public:
  /// `camera`: its name; the parts besides the image that are expected.
  FrameAssembler(std::string camera, bool depth, bool labels, double part_timeout_s = 1.0);
  /// Adds a part; returns the frames that are complete or timed out, in stamp order.
  [[nodiscard]] std::vector<AssembledFrame> add(FramePart part, Stamp stamp, cv::Mat image);
  void clear() {
    pending_.clear();
    last_[0] = last_[1] = last_[2] = 0;
  }
  [[nodiscard]] const std::string& camera() const { return camera_; }

 private:
  struct Pending {
    cv::Mat image, depth, labels;
  };
  /// True when nothing more can come for the frame at `t`.
  [[nodiscard]] bool settled(Stamp t, const Pending& p) const;
  AssembledFrame make(Stamp stamp, Pending& p);

  std::string camera_;
  bool depth_, labels_;
  Stamp timeout_ns_;
  std::map<Stamp, Pending> pending_;
  Stamp last_[3] = {0, 0, 0};  ///< newest stamp of each part's topic (by FramePart)
  std::size_t next_index_ = 0;
};

/// "depth", "labels", "image".
[[nodiscard]] const char* part_name(FramePart part);

}  // namespace semfuse::ros1
