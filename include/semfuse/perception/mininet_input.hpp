#pragma once
/// The input of 3D-MiniNet (Alonso et al., RA-L 2020) as its lidar-bonnetal parser builds it from
/// a spherical range image: 11 channels per pixel, computed over non-overlapping 4×4 windows.
///
///   ch 0–4   range, x, y, z, remission, each (v − mean) / std (the training set's statistics);
///   ch 5–9   raw range, x, y, z, remission minus their mean over the valid pixels of the window;
///   ch 10    |(x, y, z) relative to the window mean|;
///   every channel is 0 on an empty pixel (an empty window is all 0).
///
/// Two tensors carry the same numbers: `points` [1, 11, 16, (H/4)·(W/4)] with the 16 pixels of a
/// window row-major on axis 2 and the windows row-major on axis 3 (F.unfold's order), and `proj`
/// [1, 11, H, W], the same values folded back into image layout.

#include <array>
#include <opencv2/core.hpp>

#include "semfuse/perception/range_projection.hpp"

namespace semfuse::perception {

inline constexpr int kMiniNetWindow = 4;     ///< window side (pixels)
inline constexpr int kMiniNetChannels = 11;  ///< channels of both tensors

/// Normalisation of the five raw channels (range, x, y, z, intensity · intensity_scale).
struct MiniNetNormalisation {
  std::array<float, 5> mean{12.12f, 10.88f, 0.23f, -1.04f, 0.21f};  ///< SemanticKITTI
  std::array<float, 5> std{12.32f, 11.47f, 6.91f, 0.86f, 0.16f};
  float intensity_scale = 1.f;
};

/// Builds `proj` [1, 11, H, W] and `points` [1, 11, 16, H·W/16] (CV_32F) from a range image.
/// InputError when H or W is not a multiple of 4. Buffers are reused when the shapes match.
void make_mininet_blobs(const RangeImage& image, const MiniNetNormalisation& norm, cv::Mat* proj,
                        cv::Mat* points);

}  // namespace semfuse::perception
