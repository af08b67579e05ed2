#include "frame_assembler.hpp"

namespace semfuse::ros1 {

FrameAssembler::FrameAssembler(std::string camera, bool depth, bool labels, double part_timeout_s)
    : camera_(std::move(camera)),
      depth_(depth),
      labels_(labels),
      timeout_ns_(from_seconds(part_timeout_s)) {}

bool FrameAssembler::settled(Stamp t, const Pending& p) const {
  // A part is settled when it is here, not expected, or its topic has gone past t.
  const auto done = [&](bool expected, const cv::Mat& m, FramePart part) {
    return !expected || !m.empty() || last_[static_cast<int>(part)] > t;
  };
  return done(true, p.image, FramePart::kImage) && done(depth_, p.depth, FramePart::kDepth) &&
         done(labels_, p.labels, FramePart::kLabels);
}

AssembledFrame FrameAssembler::make(Stamp stamp, Pending& p) {
  AssembledFrame out;
  if (depth_ && p.depth.empty()) out.missing.push_back(FramePart::kDepth);
  if (labels_ && p.labels.empty()) out.missing.push_back(FramePart::kLabels);
  auto f = std::make_shared<data::CameraFrame>();
  f->index = next_index_++;
  f->camera = camera_;
  f->stamp = stamp;
  f->image = std::move(p.image);
  f->depth_mm = std::move(p.depth);
  f->gt_labels = std::move(p.labels);
  out.frame = std::move(f);
  return out;
}

std::vector<AssembledFrame> FrameAssembler::add(FramePart part, Stamp stamp, cv::Mat image) {
  Stamp& last = last_[static_cast<int>(part)];
  last = std::max(last, stamp);
  Pending& p = pending_[stamp];
  (part == FramePart::kImage   ? p.image
   : part == FramePart::kDepth ? p.depth
                               : p.labels) = std::move(image);
  std::vector<AssembledFrame> out;
  // Frames go out in stamp order: the oldest first, when complete or given up on.
  const Stamp newest = pending_.rbegin()->first;
  while (!pending_.empty()) {
    auto it = pending_.begin();
    const bool timed_out = newest - it->first > timeout_ns_;
    if (!settled(it->first, it->second) && !timed_out) break;
    if (!it->second.image.empty()) out.push_back(make(it->first, it->second));
    pending_.erase(it);  // parts without an image are of no use
  }
  return out;
}

const char* part_name(FramePart part) {
  switch (part) {
    case FramePart::kImage:
      return "image";
    case FramePart::kDepth:
      return "depth";
    default:
      return "labels";
  }
}

}  // namespace semfuse::ros1
