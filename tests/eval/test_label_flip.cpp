#include <gtest/gtest.h>

#include <cmath>

#include "semfuse/eval/label_flip.hpp"

namespace semfuse::eval {
namespace {

Taxonomy tax() {
  return Taxonomy({{"wall", {}, 0.3f, false, false},
                   {"road", {}, 0.3f, false, false},
                   {"person", {}, 0.8f, false, true},
                   {"unlabeled", {}, 0.5f, true, false}});
}

TEST(LabelFlipRate, CountsFlipsOnStaticStructureOnly) {
  const int W = 4, H = 1;
  LabelFlipRate f(tax(), {1, 0.05});
  const std::vector<Label> gt = {0, 0, 1, 2};
  const std::vector<Label> p0 = {0, 0, 1, 2};
  const std::vector<Label> p1 = {0, 1, 1, 0};  // one flip on wall, one on the (dynamic) person
  const PinholeCamera cam = PinholeCamera::from_fov(W, H, 1.0);
  f.add({&p0, &gt, nullptr, W, H, cam, Pose()});
  EXPECT_TRUE(std::isnan(f.rate()));
  f.add({&p1, &gt, nullptr, W, H, cam, Pose()});
  EXPECT_EQ(f.compared(), 3u);
  EXPECT_EQ(f.flips(), 1u);
  EXPECT_NEAR(f.rate(), 1.0 / 3, 1e-12);
}

// A fronto-parallel wall at 10 m, camera moves 1 m right: with depth the warp compares the same
// wall points, so a label pattern fixed on the wall gives no flips, while comparing the same pixel
// would see every stripe boundary shift.
TEST(LabelFlipRate, DepthWarpFollowsCameraMotion) {
  const int W = 64, H = 8;
  const PinholeCamera cam(W, H, 32, 32, 31.5, 3.5);
  const double z = 10.0;
  auto labels_for = [&](double cam_x) {
    std::vector<Label> l(W * H);
    for (int v = 0; v < H; ++v) {
      for (int u = 0; u < W; ++u) {
        const double x_world = cam_x + (u - 31.5) / 32.0 * z;
        l[v * W + u] = static_cast<Label>(static_cast<int>(std::floor(x_world / 4.0)) & 1);
      }
    }
    return l;
  };
  const std::vector<float> depth(W * H, static_cast<float>(z));
  const std::vector<Label> gt(W * H, 0);  // all wall
  const auto l0 = labels_for(0.0), l1 = labels_for(1.0);
  LabelFlipRate warped(tax(), {1, 0.05});
  warped.add({&l0, &gt, &depth, W, H, cam, Pose()});
  warped.add({&l1, &gt, &depth, W, H, cam, Pose::translation_only({1.0, 0, 0})});
  ASSERT_GT(warped.compared(), 100u);
  EXPECT_LT(warped.rate(), 0.03);  // only sub-pixel rounding at stripe edges

  LabelFlipRate same_pixel(tax(), {1, 0.05});
  same_pixel.add({&l0, &gt, nullptr, W, H, cam, Pose()});
  same_pixel.add({&l1, &gt, nullptr, W, H, cam, Pose::translation_only({1.0, 0, 0})});
  EXPECT_GT(same_pixel.rate(), 0.15);
}

// The same wall seen by a camera whose intrinsics change between frames (a zoom): each frame's
// pixels are unprojected with its own camera, so the warped comparison still finds no flips.
TEST(LabelFlipRate, EachFrameIsUnprojectedWithItsOwnCamera) {
  const int W = 64, H = 8;
  const double z = 10.0;
  auto labels_for = [&](double cam_x, double f) {
    std::vector<Label> l(W * H);
    for (int v = 0; v < H; ++v) {
      for (int u = 0; u < W; ++u) {
        const double x_world = cam_x + (u - 31.5) / f * z;
        l[v * W + u] = static_cast<Label>(static_cast<int>(std::floor(x_world / 4.0)) & 1);
      }
    }
    return l;
  };
  const PinholeCamera narrow(W, H, 32, 32, 31.5, 3.5), wide(W, H, 16, 16, 31.5, 3.5);
  const std::vector<float> depth(W * H, static_cast<float>(z));
  const std::vector<Label> gt(W * H, 0);
  const auto a = labels_for(0.0, 32), b = labels_for(1.0, 32), c = labels_for(2.0, 16),
             d = labels_for(3.0, 32);
  LabelFlipRate flips(tax(), {1, 0.05});
  flips.add({&a, &gt, &depth, W, H, narrow, Pose()});
  flips.add({&b, &gt, &depth, W, H, narrow, Pose::translation_only({1.0, 0, 0})});
  const std::uint64_t after_narrow = flips.compared();
  flips.add({&c, &gt, &depth, W, H, wide, Pose::translation_only({2.0, 0, 0})});
  flips.add({&d, &gt, &depth, W, H, narrow, Pose::translation_only({3.0, 0, 0})});
  ASSERT_GT(flips.compared(), after_narrow + 100);
  EXPECT_LT(flips.rate(), 0.06);  // sub-pixel rounding at stripe edges (the narrow camera's rays
                                  // for the wide frame: 0.17)
}

}  // namespace
}  // namespace semfuse::eval
