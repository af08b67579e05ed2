#pragma once
/// The standard sinks: the output writer (files) and the evaluation (scores against ground truth).

#include <cstdint>
#include <filesystem>
#include <opencv2/core.hpp>
#include <vector>

#include "semfuse/config/pipeline_config.hpp"
#include "semfuse/core/taxonomy.hpp"
#include "semfuse/eval/evaluator.hpp"
#include "semfuse/pipeline/sink.hpp"

namespace semfuse::pipeline {

/// A fused frame as pictures: its labels (CV_8UC1, segmentation resolution) and the labels'
/// colours blended over the camera image with the RGB detections drawn (BGR, camera resolution).
struct FrameImages {
  cv::Mat labels;
  cv::Mat overlay;
};
/// The pictures of `frame`; both empty when the frame has no segmentation.
[[nodiscard]] FrameImages render_frame(const FusedFrame& frame, const Taxonomy& taxonomy);
/// The fused overlay of a frame as OutputSink writes it (BGR): the labels (width × height, scaled
/// to the image) blended over the image, with the detection boxes when given.
[[nodiscard]] cv::Mat render_overlay(const cv::Mat& image, const std::vector<Label>& labels,
                                     int width, int height,
                                     const std::vector<Detection>* detections,
                                     const Taxonomy& taxonomy);

/// Writes clouds/<frame>.ply, images/<camera>/<frame>_{overlay,labels}.png and, at the end,
/// map.ply, map.semfuse-map and map_topdown.png into a folder, every file atomically.
class OutputSink final : public Sink {
 public:
  OutputSink(std::filesystem::path dir, config::OutputConfig config, const Taxonomy& taxonomy);
  void on_scan(const FusedScan& scan) override;
  void on_frame(const FusedFrame& frame) override;
  void on_finish(const RunEnd& end) override;
  [[nodiscard]] std::size_t clouds_written() const { return clouds_written_; }
  [[nodiscard]] std::size_t images_written() const { return images_written_; }

 private:
  std::filesystem::path dir_;
  config::OutputConfig config_;
  const Taxonomy& tax_;
  std::size_t scans_ = 0, frames_ = 0, clouds_written_ = 0, images_written_ = 0;
};

/// Feeds fused results to an eval::Evaluator and scores the final map.
class EvaluationSink final : public Sink {
 public:
  /// `enabled` false: only the map is scored at the end (config eval.enabled).
  EvaluationSink(eval::Evaluator& evaluator, bool enabled)
      : evaluator_(evaluator), enabled_(enabled) {}
  void on_scan(const FusedScan& scan) override;
  void on_frame(const FusedFrame& frame) override;
  void on_finish(const RunEnd& end) override;
  /// The scores (valid after on_finish).
  [[nodiscard]] const eval::RunReport& scores() const { return scores_; }

 private:
  eval::Evaluator& evaluator_;
  bool enabled_;
  eval::RunReport scores_;
};

}  // namespace semfuse::pipeline
