#include "semfuse/perception/mininet_input.hpp"

#include <cmath>

#include "semfuse/core/error.hpp"

namespace semfuse::perception {

void make_mininet_blobs(const RangeImage& image, const MiniNetNormalisation& norm, cv::Mat* proj,
                        cv::Mat* points) {
  constexpr int K = kMiniNetWindow, KK = K * K, C = kMiniNetChannels;
  const int H = image.height, W = image.width;
  ensure<InputError>(H > 0 && W > 0 && H % K == 0 && W % K == 0,
                     "3D-MiniNet input: the range image is {}x{}, both sides must be multiples "
                     "of {}",
                     H, W, K);
  const int wh = H / K, ww = W / K;
  const std::size_t L = static_cast<std::size_t>(wh) * static_cast<std::size_t>(ww);
  const std::size_t P = image.pixels();
  const int proj_sizes[4] = {1, C, H, W};
  const int points_sizes[4] = {1, C, KK, static_cast<int>(L)};
  proj->create(4, proj_sizes, CV_32F);
  points->create(4, points_sizes, CV_32F);
  float* pr = proj->ptr<float>();
  float* pt = points->ptr<float>();
  const std::vector<float>* raw[5] = {&image.range, &image.x, &image.y, &image.z, &image.intensity};
  std::array<float, 5> inv_std{};
  for (int c = 0; c < 5; ++c) inv_std[c] = 1.f / norm.std[c];

  std::array<std::array<float, KK>, 5> v{};  // raw values of the window's pixels
  std::array<bool, KK> valid{};
  for (int wr = 0; wr < wh; ++wr) {
    for (int wc = 0; wc < ww; ++wc) {
      const std::size_t l = static_cast<std::size_t>(wr) * ww + wc;
      // Gather the window and its mean over the valid pixels (the parser's sum / count).
      std::array<float, 5> sum{};
      int count = 0;
      for (int k = 0; k < KK; ++k) {
        const std::size_t p =
            static_cast<std::size_t>(wr * K + k / K) * W + static_cast<std::size_t>(wc * K + k % K);
        valid[k] = image.point_index[p] >= 0;
        for (int c = 0; c < 5; ++c) {
          const float s = c == 4 ? norm.intensity_scale : 1.f;
          v[c][k] = valid[k] ? (*raw[c])[p] * s : 0.f;
          sum[c] += v[c][k];
        }
        count += valid[k] ? 1 : 0;
      }
      std::array<float, 5> mean{};
      if (count > 0) {
        for (int c = 0; c < 5; ++c) mean[c] = sum[c] / static_cast<float>(count);
      }
      for (int k = 0; k < KK; ++k) {
        float out[C] = {};
        if (valid[k]) {
          for (int c = 0; c < 5; ++c) {
            out[c] = (v[c][k] - norm.mean[c]) * inv_std[c];
            out[5 + c] = v[c][k] - mean[c];
          }
          out[10] = std::sqrt(out[6] * out[6] + out[7] * out[7] + out[8] * out[8]);
        }
        const std::size_t pix =
            static_cast<std::size_t>(wr * K + k / K) * W + static_cast<std::size_t>(wc * K + k % K);
        for (int c = 0; c < C; ++c) {
          pt[(static_cast<std::size_t>(c) * KK + k) * L + l] = out[c];
          pr[static_cast<std::size_t>(c) * P + pix] = out[c];
        }
      }
    }
  }
}

}  // namespace semfuse::perception
