#include "semfuse/perception/image_segmenter.hpp"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>

#include "semfuse/core/error.hpp"
#include "semfuse/perception/planar_softmax.hpp"

namespace semfuse::perception {

ColorStatistics color_statistics(const cv::Mat& bgr) {
  cv::Scalar mean, stddev;
  cv::meanStdDev(bgr, mean, stddev);
  ColorStatistics s;
  for (int c = 0; c < 3; ++c) {
    s.mean_rgb[c] = static_cast<float>(mean[2 - c]);
    s.std_rgb[c] = static_cast<float>(stddev[2 - c]);
  }
  return s;
}

cv::Mat match_color_statistics(const cv::Mat& bgr, const ColorStatistics& target) {
  const ColorStatistics src = color_statistics(bgr);
  cv::Mat out(bgr.size(), CV_8UC3);
  std::array<std::array<std::uint8_t, 256>, 3> lut{};
  for (int c = 0; c < 3; ++c) {  // BGR channel c ↔ RGB index 2 − c
    const int k = 2 - c;
    const float gain = target.std_rgb[k] / std::max(src.std_rgb[k], 1e-3f);
    for (int v = 0; v < 256; ++v) {
      const float t = (static_cast<float>(v) - src.mean_rgb[k]) * gain + target.mean_rgb[k];
      lut[c][v] = static_cast<std::uint8_t>(std::clamp(std::lround(t), 0L, 255L));
    }
  }
  for (int r = 0; r < bgr.rows; ++r) {
    const std::uint8_t* in = bgr.ptr<std::uint8_t>(r);
    std::uint8_t* o = out.ptr<std::uint8_t>(r);
    for (int u = 0; u < bgr.cols * 3; u += 3) {
      o[u] = lut[0][in[u]];
      o[u + 1] = lut[1][in[u + 1]];
      o[u + 2] = lut[2][in[u + 2]];
    }
  }
  return out;
}

ImageSegmenter::ImageSegmenter(ImageSegmenterConfig config) : config_(std::move(config)) {
  const std::string& m = config_.files.manifest;
  ensure<InputError>(
      config_.mapping.native_size() == config_.native_names.size() && !config_.native_names.empty(),
      "{}: label mapping has {} native classes but the model declares {}", m,
      config_.mapping.native_size(), config_.native_names.size());
  backend_ = std::make_unique<InferenceBackend>(config_.files);
  if (config_.check_on_load) {
    cv::Mat probe(config_.input.height, config_.input.width, CV_8UC3, cv::Scalar::all(0));
    (void)make_image_blob(probe, config_.input, &blob_);
    const std::vector<cv::Mat>& out = backend_->forward(blob_);
    const cv::Mat& o = out.front();
    ensure<InputError>(o.dims == 4 && o.size[1] == static_cast<int>(config_.native_names.size()),
                       "{}: expected a 1x{}xHxW class output, the network gives {} (check "
                       "'classes' and 'input')",
                       backend_->describe(), config_.native_names.size(), shape_string(o));
  }
}

cv::Size ImageSegmenter::output_size(int image_width, int image_height) const {
  if (config_.output_width_px <= 0 || config_.output_width_px >= image_width) {
    return {image_width, image_height};
  }
  const int w = config_.output_width_px;
  const int h = std::max(
      1, static_cast<int>(std::lround(static_cast<double>(image_height) * w / image_width)));
  return {w, h};
}

ProbabilityImage ImageSegmenter::segment(const cv::Mat& bgr) {
  ProbabilityImage out;
  segment(bgr, &out);
  return out;
}

void ImageSegmenter::segment(const cv::Mat& image, ProbabilityImage* out) {
  const cv::Mat bgr = to_bgr8(image, "segmenter input image");
  // Colour-statistics matching towards the training set (optional)
  const cv::Mat& src = config_.match_color_statistics
                           ? (matched_ = match_color_statistics(bgr, config_.target_statistics))
                           : bgr;
  // Resize / normalise, network
  const BlobGeometry g = make_image_blob(src, config_.input, &blob_);
  const cv::Mat& logits = backend_->forward(blob_).front();
  const int C = logits.size[1], h = logits.size[2], w = logits.size[3];
  ensure<InputError>(C == static_cast<int>(config_.native_names.size()),
                     "{}: network gives {} classes, the manifest declares {}", backend_->describe(),
                     C, config_.native_names.size());
  // Softmax per pixel and mapping into the taxonomy, at network resolution (interleaved)
  const std::size_t T = config_.mapping.taxonomy_size();
  mapped_.create(h, w, CV_32FC(static_cast<int>(T)));
  planar_softmax_to_taxonomy(logits.ptr<float>(), static_cast<std::size_t>(h) * w, config_.mapping,
                             !config_.outputs_are_probabilities, &softmax_scratch_,
                             mapped_.ptr<float>());
  // The part of the network output that shows the image (letterbox padding is cut off)
  const double out_per_in_x = static_cast<double>(w) / config_.input.width;
  const double out_per_in_y = static_cast<double>(h) / config_.input.height;
  const cv::Rect valid(
      0, 0,
      std::clamp(static_cast<int>(std::lround(g.image_width / g.scale_x * out_per_in_x)), 1, w),
      std::clamp(static_cast<int>(std::lround(g.image_height / g.scale_y * out_per_in_y)), 1, h));
  // Bilinear resize to the output resolution (probabilities stay normalised; cv::resize's
  // weights, with vector code for any class count), straight into the output's storage
  const cv::Size os = output_size(bgr.cols, bgr.rows);
  out->resize(os.width, os.height, T);
  cv::Mat dst(os.height, os.width, CV_32FC(static_cast<int>(T)), out->data());
  resize_bilinear(mapped_(valid), dst, &resize_scratch_);
}

}  // namespace semfuse::perception
