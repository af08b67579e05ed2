#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <thread>

#include "semfuse/pipeline/bounded_queue.hpp"
#include "semfuse/pipeline/progress.hpp"
#include "semfuse/pipeline/stage_stats.hpp"

namespace semfuse::pipeline {
namespace {

TEST(BoundedQueue, DropOldestKeepsTheNewestAndReportsTheDropped) {
  BoundedQueue<int> q(2);
  std::vector<int> dropped;
  const auto on_drop = [&](int v) { dropped.push_back(v); };
  EXPECT_EQ(q.push_drop_oldest(1, on_drop), 0u);
  EXPECT_EQ(q.push_drop_oldest(2, on_drop), 0u);
  EXPECT_EQ(q.push_drop_oldest(3, on_drop), 1u);
  EXPECT_EQ(dropped, std::vector<int>{1});
  EXPECT_EQ(*q.pop(), 2);
  EXPECT_EQ(*q.pop(), 3);
}

TEST(BoundedQueue, UrgentItemsGoFirstAndAFullQueueDropsTheOthersFirst) {
  // The real-time sink: odd numbers stand for clouds (urgent), even ones for images.
  BoundedQueue<int> q(3, [](const int& v) { return v % 2 != 0; });
  std::vector<int> dropped;
  const auto on_drop = [&](int v) { dropped.push_back(v); };
  q.push_drop_oldest(2, on_drop);
  q.push_drop_oldest(4, on_drop);
  q.push_drop_oldest(1, on_drop);
  q.push_drop_oldest(3, on_drop);  // full: the oldest image goes, not the older cloud
  EXPECT_EQ(dropped, std::vector<int>{2});
  EXPECT_EQ(*q.pop(), 1);  // clouds first, in order
  EXPECT_EQ(*q.pop(), 3);
  EXPECT_EQ(*q.pop(), 4);
  q.push_drop_oldest(5, on_drop);
  q.push_drop_oldest(7, on_drop);
  q.push_drop_oldest(9, on_drop);
  q.push_drop_oldest(11, on_drop);  // only clouds: the oldest of them goes
  EXPECT_EQ(dropped, (std::vector<int>{2, 5}));
  q.close();
  std::vector<int> rest;
  while (auto v = q.pop()) rest.push_back(*v);
  EXPECT_EQ(rest, (std::vector<int>{7, 9, 11}));
}

TEST(BoundedQueue, ThreeLanesPopHighestFirstAndDropLowestFirst) {
  // The real-time sink: priority 2 = scans (v % 3 == 2), 1 = map updates, 0 = frames.
  BoundedQueue<int> q(4, [](const int& v) { return v % 3; });
  std::vector<int> dropped;
  const auto on_drop = [&](int v) { dropped.push_back(v); };
  for (const int v : {1, 3, 2, 4}) q.push_drop_oldest(v, on_drop);  // map, frame, scan, map
  q.push_drop_oldest(5, on_drop);                                   // full: the frame goes
  EXPECT_EQ(dropped, std::vector<int>{3});
  q.push_drop_oldest(8, on_drop);  // full, no frame: the oldest map update goes
  EXPECT_EQ(dropped, (std::vector<int>{3, 1}));
  std::vector<int> order;
  for (int i = 0; i < 4; ++i) order.push_back(*q.pop());
  EXPECT_EQ(order, (std::vector<int>{2, 5, 8, 4}));  // scans in order, then the map update
  for (const int v : {2, 5, 8, 11, 14}) q.push_drop_oldest(v, on_drop);  // only scans
  EXPECT_EQ(dropped, (std::vector<int>{3, 1, 2}));
}

TEST(BoundedQueue, BlockingPushWaitsForTheConsumerAndCloseDrains) {
  BoundedQueue<int> q(1);
  std::vector<int> got;
  std::thread consumer([&] {
    while (auto v = q.pop()) got.push_back(*v);
  });
  for (int i = 0; i < 100; ++i) ASSERT_TRUE(q.push_blocking(i));
  q.close();
  consumer.join();
  ASSERT_EQ(got.size(), 100u);  // nothing lost, in order
  for (int i = 0; i < 100; ++i) EXPECT_EQ(got[static_cast<std::size_t>(i)], i);
  EXPECT_FALSE(q.push_blocking(5));
}

TEST(BoundedQueue, WaitUntilAtMostHoldsAProducerBackUntilTheConsumerCatchesUp) {
  // An unbounded queue (the offline sinks'): a producer upstream waits until at most 2 items
  // are left; close() releases it as well.
  BoundedQueue<int> q(1000);
  for (int i = 0; i < 10; ++i) q.push_blocking(i);
  std::atomic<bool> released{false};
  std::thread producer([&] {
    q.wait_until_at_most(2);
    released = true;
  });
  std::this_thread::sleep_for(std::chrono::milliseconds(50));
  EXPECT_FALSE(released) << "10 items queued: the producer must wait";
  for (int i = 0; i < 7; ++i) (void)q.pop();
  std::this_thread::sleep_for(std::chrono::milliseconds(50));
  EXPECT_FALSE(released) << "3 items left";
  (void)q.pop();
  producer.join();  // 2 left: released
  EXPECT_TRUE(released);
  EXPECT_EQ(q.size(), 2u);
  std::thread closed([&] { q.wait_until_at_most(0); });
  q.close();
  closed.join();  // returns although 2 items are left
}

TEST(StageStats, ThreadCpuTimeCountsWorkNotSleep) {
  StageStats st("x");
  {
    StageTimer t(st);
    std::this_thread::sleep_for(std::chrono::milliseconds(30));
    t.finish();
  }
  {
    StageTimer t(st);
    volatile double s = 0;
    for (int i = 0; i < 20'000'000; ++i) s = s + i * 1e-9;
    t.finish();
  }
  const auto sum = st.summary(1.0);
  EXPECT_EQ(sum.processed, 2u);
  EXPECT_GE(sum.latency_ms_p95, 25.0);
  // The sleep costs no CPU: the CPU time is about the busy loop's, well below the wall total.
  EXPECT_LT(sum.cpu_ms_per_item * 2, 30.0 + sum.latency_ms_median * 4);
  EXPECT_GT(sum.cpu_percent, 0.0);
}

TEST(StageStats, LongRunsKeepABoundedUniformSampleAndCountEveryInput) {
  StageStats st("x");
  const std::size_t n = 3 * StageStats::kLatencySample;
  for (std::size_t i = 0; i < n; ++i) st.record(static_cast<double>(i), 0.0);
  const auto sum = st.summary(1.0);
  EXPECT_EQ(sum.processed, n);
  EXPECT_DOUBLE_EQ(sum.rate_hz, static_cast<double>(n));
  // A uniform sample of 0..n-1: quantiles near the true ones (a sample of the first inputs only,
  // or of the last, would be off by n / 3).
  const double step = static_cast<double>(n);
  EXPECT_NEAR(sum.latency_ms_median, 0.5 * step, 0.02 * step);
  EXPECT_NEAR(sum.latency_ms_p95, 0.95 * step, 0.02 * step);
}

TEST(StageStats, ShortRunsKeepEveryLatency) {
  StageStats st("x");
  for (int i = 1; i <= 5; ++i) st.record(i, 0.0);
  EXPECT_DOUBLE_EQ(st.summary(1.0).latency_ms_median, 3.0);
}

TEST(Progress, PlainLinesWhenNotATerminal) {
  std::FILE* f = std::tmpfile();
  ASSERT_NE(f, nullptr);
  {
    Progress p("work", 10, true, f);
    for (std::size_t i = 1; i <= 10; ++i) p.update(i);
    p.finish();
  }
  std::rewind(f);
  char buf[4096] = {};
  const std::size_t n = std::fread(buf, 1, sizeof(buf) - 1, f);
  std::fclose(f);
  const std::string s(buf, n);
  EXPECT_EQ(s.find('\r'), std::string::npos);
  EXPECT_NE(s.find("work: 10 done"), std::string::npos);
  EXPECT_NE(s.find("ETA"), std::string::npos);
}

}  // namespace
}  // namespace semfuse::pipeline
