#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "semfuse/core/error.hpp"
#include "semfuse/core/probabilities.hpp"
#include "semfuse/core/taxonomy.hpp"

namespace semfuse {
namespace {

TEST(Probabilities, ArgmaxEntropyNormalize) {
  float p[4] = {0.1f, 0.6f, 0.2f, 0.1f};
  EXPECT_EQ(argmax(p, 4), 1);
  float u[4] = {0.25f, 0.25f, 0.25f, 0.25f};
  EXPECT_NEAR(entropy(u, 4), std::log(4.f), 1e-6);
  float one[3] = {0.f, 1.f, 0.f};
  EXPECT_FLOAT_EQ(entropy(one, 3), 0.f);
  float raw[3] = {2.f, 1.f, 1.f};
  EXPECT_TRUE(normalize(raw, 3));
  EXPECT_FLOAT_EQ(raw[0], 0.5f);
  float bad[3] = {std::numeric_limits<float>::quiet_NaN(), 1.f, 0.f};
  EXPECT_FALSE(normalize(bad, 3));
  EXPECT_FLOAT_EQ(bad[0], 1.f / 3.f);
}

TEST(Probabilities, CheckFindsEachKindOfBadRow) {
  ClassProbabilities p(4, 3, 1.f / 3.f);
  p(1, 0) = std::numeric_limits<float>::infinity();
  p(2, 1) = -0.1f;
  p(3, 2) = 0.9f;  // sum ≠ 1
  const ProbabilityCheck c = check_probabilities(p.data(), p.rows(), p.classes());
  EXPECT_FALSE(c.ok());
  EXPECT_EQ(c.first_bad_row, 1u);
  EXPECT_EQ(c.non_finite_rows, 1u);
  EXPECT_EQ(c.negative_rows, 1u);
  EXPECT_EQ(c.bad_sum_rows, 1u);
  try {
    require_valid(p, "lidar scores");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("lidar scores: 3 invalid"), std::string::npos) << e.what();
  }
}

TEST(Probabilities, SoftmaxIsStableForLargeLogits) {
  float l[3] = {1000.f, 999.f, -1000.f};
  softmax(l, 3);
  EXPECT_NEAR(l[0] + l[1] + l[2], 1.f, 1e-6);
  EXPECT_NEAR(l[0] / l[1], std::exp(1.f), 1e-3);
}

TEST(Probabilities, ImageLayoutIsInterleaved) {
  ProbabilityImage img(4, 3, 5);
  img.at(2, 1)[3] = 1.f;
  EXPECT_EQ(img.data()[(1 * 4 + 2) * 5 + 3], 1.f);
  EXPECT_EQ(img.argmax()[1 * 4 + 2], 3);
}

TEST(LabelMapping, MergedClassesAddUp) {
  // native: road, car, truck, bus, sky → taxonomy: road, vehicle, (sky dropped)
  const LabelMapping m({"road", "car", "truck", "bus", "sky"}, {0, 1, 1, 1, std::nullopt}, 2);
  const float native[5] = {0.2f, 0.1f, 0.2f, 0.1f, 0.4f};
  float out[2];
  m.apply(native, out);
  EXPECT_NEAR(out[0], 0.2f / 0.6f, 1e-6);
  EXPECT_NEAR(out[1], 0.4f / 0.6f, 1e-6);
  EXPECT_THROW(LabelMapping({"a"}, {5}, 2), InputError);
}

TEST(Taxonomy, RejectsDuplicatesAndFindsNames) {
  using Classes = std::vector<ClassInfo>;
  EXPECT_THROW(Taxonomy(Classes{{"a", {}}, {"a", {}}}), InputError);
  const Taxonomy t(Classes{{"road", {}}, {"car", {}}});
  EXPECT_EQ(t.index_of("car"), 1);
  EXPECT_THROW((void)t.index_of("truck"), InputError);
  EXPECT_NE(t.fingerprint(), Taxonomy(Classes{{"car", {}}, {"road", {}}}).fingerprint());
}

}  // namespace
}  // namespace semfuse
