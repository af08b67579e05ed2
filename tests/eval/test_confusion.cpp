#include <gtest/gtest.h>

#include <cmath>

#include "semfuse/core/error.hpp"
#include "semfuse/eval/confusion.hpp"

namespace semfuse::eval {
namespace {

Taxonomy three_classes_and_unlabeled() {
  return Taxonomy({{"a", {}, 0.5f, false, false},
                   {"b", {}, 0.5f, false, false},
                   {"c", {}, 0.5f, false, false},
                   {"unlabeled", {}, 0.5f, true, false}});
}

// Hand-computed example:
//   gt a a a b b c c unl
//   pr a a b b c c a a
// a: TP 2, FN 1 (a→b), FP 1 (c→a)          IoU 2/4 = 50 %
// b: TP 1, FN 1 (b→c), FP 1 (a→b)          IoU 1/3 = 33.3 %
// c: TP 1, FN 1 (c→a), FP 1 (b→c)          IoU 1/3 = 33.3 %
// the unlabeled gt sample is ignored entirely (its prediction "a" is no FP of a).
TEST(ConfusionMatrix, IouMatchesHandComputedExample) {
  const Taxonomy tax = three_classes_and_unlabeled();
  ConfusionMatrix cm(tax.size());
  const std::vector<Label> gt = {0, 0, 0, 1, 1, 2, 2, 3};
  const std::vector<Label> pr = {0, 0, 1, 1, 2, 2, 0, 0};
  cm.add(gt, pr);
  const IouResult r = cm.iou(tax);
  EXPECT_NEAR(r.iou_percent[0], 50.0, 1e-9);
  EXPECT_NEAR(r.iou_percent[1], 100.0 / 3, 1e-9);
  EXPECT_NEAR(r.iou_percent[2], 100.0 / 3, 1e-9);
  EXPECT_TRUE(std::isnan(r.iou_percent[3]));
  EXPECT_NEAR(r.miou_percent, (50.0 + 200.0 / 3) / 3, 1e-9);
  EXPECT_EQ(r.evaluated, 7u);
  EXPECT_NEAR(r.accuracy_percent, 100.0 * 4 / 7, 1e-9);
}

TEST(ConfusionMatrix, PredictingTheIgnoredClassIsAFalseNegative) {
  const Taxonomy tax = three_classes_and_unlabeled();
  ConfusionMatrix cm(tax.size());
  cm.add(Label(0), Label(0), 3);
  cm.add(Label(0), Label(3), 1);
  const IouResult r = cm.iou(tax);
  EXPECT_NEAR(r.iou_percent[0], 75.0, 1e-9);
}

TEST(ConfusionMatrix, ClassesAbsentFromGroundTruthDoNotEnterTheMean) {
  const Taxonomy tax = three_classes_and_unlabeled();
  ConfusionMatrix cm(tax.size());
  cm.add(Label(1), Label(1), 9);
  cm.add(Label(1), Label(2), 1);  // a false "c" on a "b" point: c has no GT, so no IoU
  const IouResult r = cm.iou(tax);
  EXPECT_TRUE(std::isnan(r.iou_percent[0]));
  EXPECT_TRUE(std::isnan(r.iou_percent[2]));
  EXPECT_DOUBLE_EQ(r.iou_percent[1], 90.0);
  EXPECT_DOUBLE_EQ(r.miou_percent, 90.0);
}

TEST(ConfusionMatrix, MaskSelectsSamplesAndMergeAdds) {
  const Taxonomy tax = three_classes_and_unlabeled();
  ConfusionMatrix a(tax.size()), b(tax.size());
  const std::vector<Label> gt = {0, 1, 2};
  const std::vector<Label> pr = {0, 2, 2};
  const std::vector<std::uint8_t> mask = {1, 0, 1};
  a.add(gt, pr, mask);
  EXPECT_EQ(a.total(), 2u);
  EXPECT_EQ(a.at(1, 2), 0u);
  b.add(gt, pr);
  a.merge(b);
  EXPECT_EQ(a.total(), 5u);
  EXPECT_EQ(a.at(0, 0), 2u);
  EXPECT_EQ(a.at(1, 2), 1u);
}

TEST(ConfusionMatrix, MismatchedSizesAreAnInputError) {
  ConfusionMatrix cm(4);
  const std::vector<Label> gt = {0, 1};
  const std::vector<Label> pr = {0};
  EXPECT_THROW(cm.add(gt, pr), InputError);
}

}  // namespace
}  // namespace semfuse::eval
