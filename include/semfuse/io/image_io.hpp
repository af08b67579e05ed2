#pragma once
/// PNG reading / atomic writing and label visualisation (label → colour happens only here, at the
/// edges of the system).

#include <filesystem>
#include <opencv2/core.hpp>
#include <vector>

#include "semfuse/core/detection.hpp"
#include "semfuse/core/taxonomy.hpp"

namespace semfuse::io {

/// Encodes `image` (8/16-bit, 1/3/4 channels, BGR order as OpenCV) as PNG and writes it atomically.
void write_png(const std::filesystem::path& path, const cv::Mat& image);
/// Reads an image with cv::IMREAD_UNCHANGED; InputError names the file when missing or corrupt.
[[nodiscard]] cv::Mat read_image(const std::filesystem::path& path, int flags = -1);

/// Colours a label image (CV_8UC1 of taxonomy indices) with the taxonomy colours, as BGR.
[[nodiscard]] cv::Mat colorize_labels(const cv::Mat& labels, const Taxonomy& taxonomy);
/// Row-major label vector of a width×height image → CV_8UC1.
[[nodiscard]] cv::Mat labels_to_mat(const std::vector<Label>& labels, int width, int height);
/// Blends label colours over a BGR (or gray) image: out = (1−alpha)·image + alpha·colour.
[[nodiscard]] cv::Mat overlay_labels(const cv::Mat& image, const cv::Mat& labels,
                                     const Taxonomy& taxonomy, float alpha = 0.5f);
/// Draws detection boxes with class name and score in the class colour.
void draw_detections(cv::Mat& image, const std::vector<Detection>& detections,
                     const Taxonomy& taxonomy);

}  // namespace semfuse::io
