#include "semfuse/io/image_io.hpp"

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "semfuse/core/error.hpp"
#include "semfuse/io/atomic_file.hpp"

namespace semfuse::io {

void write_png(const std::filesystem::path& path, const cv::Mat& image) {
  ensure(!image.empty(), "write_png({}): empty image", path.string());
  std::vector<uchar> buf;
  ensure(cv::imencode(".png", image, buf), "write_png({}): PNG encoding failed (type {})",
         path.string(), image.type());
  write_file_atomic(path, std::string_view(reinterpret_cast<const char*>(buf.data()), buf.size()));
}

cv::Mat read_image(const std::filesystem::path& path, int flags) {
  std::error_code ec;
  ensure<InputError>(std::filesystem::is_regular_file(path, ec), "{}: image file not found",
                     path.string());
  cv::Mat m = cv::imread(path.string(), flags);
  ensure<InputError>(!m.empty(), "{}: cannot decode image (corrupt or unsupported format)",
                     path.string());
  return m;
}

cv::Mat colorize_labels(const cv::Mat& labels, const Taxonomy& taxonomy) {
  ensure(labels.type() == CV_8UC1, "colorize_labels: expected CV_8UC1 labels");
  cv::Mat lut(1, 256, CV_8UC3, cv::Scalar(0, 0, 0));
  for (std::size_t i = 0; i < taxonomy.size(); ++i) {
    const Rgb c = taxonomy[i].color;
    lut.at<cv::Vec3b>(0, static_cast<int>(i)) = cv::Vec3b(c.b, c.g, c.r);
  }
  cv::Mat labels3, out;
  cv::cvtColor(labels, labels3, cv::COLOR_GRAY2BGR);
  cv::LUT(labels3, lut, out);
  return out;
}

cv::Mat labels_to_mat(const std::vector<Label>& labels, int width, int height) {
  ensure(labels.size() == static_cast<std::size_t>(width) * static_cast<std::size_t>(height),
         "labels_to_mat: {} labels for a {}x{} image", labels.size(), width, height);
  cv::Mat m(height, width, CV_8UC1);
  std::memcpy(m.data, labels.data(), labels.size());
  return m;
}

cv::Mat overlay_labels(const cv::Mat& image, const cv::Mat& labels, const Taxonomy& taxonomy,
                       float alpha) {
  cv::Mat bgr;
  if (image.channels() == 1) {
    cv::Mat img8;
    image.convertTo(img8, CV_8U, image.depth() == CV_16U ? 1.0 / 256 : 1.0);
    cv::cvtColor(img8, bgr, cv::COLOR_GRAY2BGR);
  } else {
    bgr = image;
  }
  cv::Mat colours = colorize_labels(labels, taxonomy);
  if (colours.size() != bgr.size())
    cv::resize(colours, colours, bgr.size(), 0, 0, cv::INTER_NEAREST);
  cv::Mat out;
  cv::addWeighted(bgr, 1.0 - alpha, colours, alpha, 0.0, out);
  return out;
}

void draw_detections(cv::Mat& image, const std::vector<Detection>& detections,
                     const Taxonomy& taxonomy) {
  for (const Detection& d : detections) {
    const Rgb c = d.label < taxonomy.size() ? taxonomy[d.label].color : Rgb{255, 255, 255};
    const cv::Scalar colour(c.b, c.g, c.r);
    const cv::Rect r(cv::Point(static_cast<int>(d.box.x0), static_cast<int>(d.box.y0)),
                     cv::Point(static_cast<int>(d.box.x1), static_cast<int>(d.box.y1)));
    cv::rectangle(image, r, colour, 2);
    const std::string text =
        fmt::format("{} {:.2f}", d.label < taxonomy.size() ? taxonomy[d.label].name : "?", d.score);
    cv::putText(image, text, {r.x, std::max(10, r.y - 3)}, cv::FONT_HERSHEY_SIMPLEX, 0.45, colour,
                1, cv::LINE_AA);
  }
}

}  // namespace semfuse::io
