// semfuse bench's comparison with the reference network (ENet), measured in the same run.

#include <gtest/gtest.h>

#include "semfuse/pipeline/bench.hpp"

namespace semfuse::pipeline {
namespace {

TEST(Bench, SpeedupsAreAgainstTheReferenceOfTheSameRun) {
  const auto rows = compare_with_reference(
      {{"enet-cityscapes", 300.0}, {"a", 10.0}, {"untimed", 0.0}, {"b", 7.5}}, "enet-cityscapes",
      {"b", "not-timed-here"});
  ASSERT_EQ(rows.size(), 3u);  // a model without a positive time is left out
  EXPECT_EQ(rows[0].name, "enet-cityscapes");
  EXPECT_DOUBLE_EQ(rows[0].speedup, 1.0);
  EXPECT_EQ(rows[1].name, "a");
  EXPECT_DOUBLE_EQ(rows[1].speedup, 30.0);
  EXPECT_FALSE(rows[1].in_default);
  EXPECT_EQ(rows[2].name, "b");
  EXPECT_DOUBLE_EQ(rows[2].ms_median, 7.5);
  EXPECT_DOUBLE_EQ(rows[2].speedup, 40.0);
  EXPECT_TRUE(rows[2].in_default);
}

TEST(Bench, NoComparisonWithoutTheReference) {
  EXPECT_TRUE(compare_with_reference({{"a", 1.0}}, "enet-cityscapes", {"a"}).empty());
  EXPECT_TRUE(compare_with_reference({{"enet-cityscapes", 0.0}, {"a", 1.0}}, "enet-cityscapes", {})
                  .empty());
}

}  // namespace
}  // namespace semfuse::pipeline
