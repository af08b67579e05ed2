#include "semfuse/perception/inference_backend.hpp"

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <opencv2/imgproc.hpp>

#include "semfuse/core/error.hpp"

namespace semfuse::perception {

namespace {

const char* format_name(ModelFormat f) {
  switch (f) {
    case ModelFormat::kOnnx:
      return "onnx";
    case ModelFormat::kDarknet:
      return "darknet";
    case ModelFormat::kTorch7:
      return "torch7";
  }
  return "?";
}

void require_file(const ModelFiles& files, const std::filesystem::path& p, const char* field) {
  std::error_code ec;
  ensure<InputError>(std::filesystem::is_regular_file(p, ec),
                     "{}: model file '{}' (field '{}') not found: tried '{}'", files.manifest,
                     p.filename().string(), field, p.string());
}

/// Darknet .weights: a header (major, minor, revision: int32; images seen: int64 from version
/// 0.2 on, else int32), then every parameter as float32. OpenCV reads a short file without a word
/// (the missing weights are left as they were: a truncated file detects nothing), so the size is
/// checked against the parameters of the network the cfg builds.
void check_darknet_weights(cv::dnn::Net& net, const ModelFiles& files) {
  std::ifstream in(files.model, std::ios::binary);
  std::int32_t version[3] = {0, 0, 0};
  in.read(reinterpret_cast<char*>(version), sizeof version);
  const std::uint64_t header = 12 + (version[0] * 10 + version[1] >= 2 ? 8 : 4);
  std::uint64_t params = 0;
  for (const std::string& name : net.getLayerNames()) {
    const cv::Ptr<cv::dnn::Layer> layer = net.getLayer(net.getLayerId(name));
    if (layer->type == "Region") continue;  // its blob holds the cfg's anchors, not weights
    for (const cv::Mat& blob : layer->blobs) params += blob.total();
  }
  std::error_code ec;
  const std::uint64_t size = std::filesystem::file_size(files.model, ec);
  const std::uint64_t expected = header + 4 * params;
  ensure<InputError>(!ec && size == expected,
                     "{}: weights file '{}' has {} bytes, but the network of '{}' needs {} ({} "
                     "parameters): {}",
                     files.manifest, files.model.string(), size, files.config.string(), expected,
                     params, size < expected ? "the file is truncated" : "weights of another cfg");
}

}  // namespace

std::string shape_string(const cv::Mat& m) {
  if (m.empty()) return "empty";
  std::vector<int> dims(m.size.p, m.size.p + m.dims);
  if (m.dims <= 2 && m.channels() > 1) dims.push_back(m.channels());
  return fmt::format("{}", fmt::join(dims, "x"));
}

InferenceBackend::InferenceBackend(const ModelFiles& files) : files_(files) {
  require_file(files_, files_.model, "files.model");
  if (files_.format == ModelFormat::kDarknet) require_file(files_, files_.config, "files.config");
  try {
    switch (files_.format) {
      case ModelFormat::kOnnx:
        net_ = cv::dnn::readNetFromONNX(files_.model.string());
        break;
      case ModelFormat::kDarknet:
        net_ = cv::dnn::readNetFromDarknet(files_.config.string(), files_.model.string());
        break;
      case ModelFormat::kTorch7:
        net_ = cv::dnn::readNetFromTorch(files_.model.string(), /*isBinary=*/true,
                                         /*evaluate=*/false);
        break;
    }
  } catch (const cv::Exception& e) {
    fail<InputError>("{}: cannot load {} model '{}': OpenCV DNN says: {}", files_.manifest,
                     format_name(files_.format), files_.model.string(), e.err);
  }
  ensure<InputError>(!net_.empty(), "{}: {} model '{}' loaded as an empty network", files_.manifest,
                     format_name(files_.format), files_.model.string());
  net_.setPreferableBackend(cv::dnn::DNN_BACKEND_OPENCV);
  net_.setPreferableTarget(cv::dnn::DNN_TARGET_CPU);
  output_names_ = net_.getUnconnectedOutLayersNames();
  if (files_.format == ModelFormat::kDarknet) check_darknet_weights(net_, files_);
}

std::string InferenceBackend::describe() const {
  return fmt::format("model '{}' ({})",
                     files_.name.empty() ? files_.model.filename().string() : files_.name,
                     files_.manifest);
}

const std::vector<cv::Mat>& InferenceBackend::forward(const cv::Mat& blob) {
  try {
    net_.setInput(blob);
    net_.forward(outputs_, output_names_);
  } catch (const cv::Exception& e) {
    fail<InputError>(
        "{}: forward pass on a {} input failed: OpenCV DNN says: {} (the size is the manifest's "
        "input.width x input.height; a network accepts only some sizes)",
        describe(), shape_string(blob), e.err);
  }
  return outputs_;
}

const std::vector<cv::Mat>& InferenceBackend::forward(
    const std::vector<std::pair<std::string, const cv::Mat*>>& inputs) {
  std::string shapes;
  for (const auto& [name, blob] : inputs) {
    shapes += (shapes.empty() ? "" : ", ") + name + " " + shape_string(*blob);
  }
  try {
    for (const auto& [name, blob] : inputs) net_.setInput(*blob, name);
    net_.forward(outputs_, output_names_);
  } catch (const cv::Exception& e) {
    fail<InputError>("{}: forward pass on inputs {} failed: OpenCV DNN says: {}", describe(),
                     shapes, e.err);
  }
  return outputs_;
}

cv::Mat to_bgr8(const cv::Mat& image, const std::string& what) {
  ensure<InputError>(!image.empty(), "{}: empty image", what);
  cv::Mat img = image;
  if (img.depth() == CV_16U) {
    // 16-bit (e.g. raw thermal): stretch the used range to 8 bits, as automatic gain control does.
    double lo = 0, hi = 0;
    cv::minMaxLoc(img.reshape(1), &lo, &hi);
    img.convertTo(img, CV_8U, hi > lo ? 255.0 / (hi - lo) : 1.0,
                  hi > lo ? -lo * 255.0 / (hi - lo) : 0);
  }
  ensure<InputError>(img.depth() == CV_8U,
                     "{}: expected an 8-bit (or 16-bit) image, got OpenCV depth {}", what,
                     img.depth());
  cv::Mat bgr;
  switch (img.channels()) {
    case 1:
      cv::cvtColor(img, bgr, cv::COLOR_GRAY2BGR);
      break;
    case 3:
      bgr = img;
      break;
    case 4:
      cv::cvtColor(img, bgr, cv::COLOR_BGRA2BGR);
      break;
    default:
      fail<InputError>("{}: expected 1, 3 or 4 channels, got {}", what, img.channels());
  }
  return bgr;
}

BlobGeometry make_image_blob(const cv::Mat& image, const ImageInputSpec& spec, cv::Mat* blob) {
  const cv::Mat bgr = to_bgr8(image, "input image");
  BlobGeometry g;
  g.image_width = bgr.cols;
  g.image_height = bgr.rows;
  cv::Mat resized;
  if (spec.resize == ResizeMode::kStretch) {
    cv::resize(bgr, resized, cv::Size(spec.width, spec.height), 0, 0, cv::INTER_LINEAR);
    g.scale_x = static_cast<double>(bgr.cols) / spec.width;
    g.scale_y = static_cast<double>(bgr.rows) / spec.height;
  } else {
    const double s = std::min(static_cast<double>(spec.width) / bgr.cols,
                              static_cast<double>(spec.height) / bgr.rows);
    const int w = std::max(1, static_cast<int>(std::lround(bgr.cols * s)));
    const int h = std::max(1, static_cast<int>(std::lround(bgr.rows * s)));
    cv::Mat inner;
    cv::resize(bgr, inner, cv::Size(w, h), 0, 0, cv::INTER_LINEAR);
    resized = cv::Mat(spec.height, spec.width, CV_8UC3, cv::Scalar::all(spec.pad_value));
    inner.copyTo(resized(cv::Rect(0, 0, std::min(w, spec.width), std::min(h, spec.height))));
    g.scale_x = g.scale_y = 1.0 / s;
  }
  // NCHW float: value = (pixel · scale − mean) / std, channels in the network's order.
  const int sizes[4] = {1, 3, spec.height, spec.width};
  blob->create(4, sizes, CV_32F);
  const bool rgb = spec.channel_order == ChannelOrder::kRgb;
  const std::size_t plane = static_cast<std::size_t>(spec.width) * spec.height;
  float* out = blob->ptr<float>();
  for (int c = 0; c < 3; ++c) {
    const int src_c = rgb ? 2 - c : c;  // the image is BGR
    const float a = static_cast<float>(spec.scale) / spec.std[c];
    const float b = -spec.mean[c] / spec.std[c];
    float* dst = out + c * plane;
    for (int v = 0; v < spec.height; ++v) {
      const std::uint8_t* row = resized.ptr<std::uint8_t>(v);
      float* drow = dst + static_cast<std::size_t>(v) * spec.width;
      for (int u = 0; u < spec.width; ++u) drow[u] = a * row[3 * u + src_c] + b;
    }
  }
  return g;
}

}  // namespace semfuse::perception
