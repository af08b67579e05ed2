// The node's reorder buffer: stamp order across streams, waiting for poses, stale streams,
// time jumps.

#include <gtest/gtest.h>

#include <thread>

#include "message_buffer.hpp"

namespace semfuse::ros1 {
namespace {

constexpr Stamp kT0 = 1'600'000'000'000'000'000;

Stamp ms(double v) { return kT0 + from_seconds(v / 1000.0); }

data::SourceMessage message(Stamp t) {
  data::SourceMessage m;
  m.stamp = t;
  return m;
}

std::vector<Stamp> stamps(const Released& r) {
  std::vector<Stamp> out;
  for (const auto& m : r.messages) out.push_back(m.stamp);
  return out;
}

MessageBuffer two_streams() {
  MessageBufferConfig c;
  c.stale_after_s = 1.0;
  c.startup_s = 0.2;
  c.max_wait_s = 0.5;
  c.jump_back_s = 1.0;
  MessageBuffer b(c);
  b.add_stream("lidar");
  b.add_stream("rgb0");
  return b;
}

TEST(MessageBuffer, ReleasesInStampOrderOnceEveryStreamPassedTheStamp) {
  MessageBuffer b = two_streams();
  const Stamp poses = ms(10'000);
  EXPECT_EQ(b.add("lidar", message(ms(0)), ms(0)), AddResult::kQueued);
  EXPECT_EQ(b.add("lidar", message(ms(100)), ms(100)), AddResult::kQueued);
  // rgb0 has delivered nothing yet: nothing may go, it may still send older frames.
  EXPECT_TRUE(b.release(poses).messages.empty());
  EXPECT_EQ(b.add("rgb0", message(ms(30)), ms(30)), AddResult::kQueued);
  EXPECT_EQ(stamps(b.release(poses)), (std::vector<Stamp>{ms(0), ms(30)}));
  EXPECT_EQ(b.add("rgb0", message(ms(130)), ms(130)), AddResult::kQueued);
  EXPECT_EQ(stamps(b.release(poses)), (std::vector<Stamp>{ms(100)}));
  EXPECT_EQ(b.size(), 1u);
}

TEST(MessageBuffer, WaitsForPosesAndDropsWhatTheyNeverCover) {
  MessageBuffer b = two_streams();
  ASSERT_EQ(b.add("lidar", message(ms(0)), ms(200)), AddResult::kQueued);
  ASSERT_EQ(b.add("rgb0", message(ms(10)), ms(110)), AddResult::kQueued);
  ASSERT_EQ(b.add("lidar", message(ms(100)), ms(300)), AddResult::kQueued);
  ASSERT_EQ(b.add("rgb0", message(ms(110)), ms(310)), AddResult::kQueued);
  EXPECT_TRUE(b.release(ms(150)).messages.empty());  // the head needs poses until 200 ms
  EXPECT_EQ(stamps(b.release(ms(250))), (std::vector<Stamp>{ms(0), ms(10)}));
  ASSERT_EQ(b.add("lidar", message(ms(200)), ms(400)), AddResult::kQueued);
  ASSERT_EQ(b.add("rgb0", message(ms(210)), ms(310)), AddResult::kQueued);
  EXPECT_TRUE(b.release(ms(250)).messages.empty());  // waiting, not dropped yet
  // No poses for longer than max_wait_s (wall time): the held messages are dropped, reported.
  std::this_thread::sleep_for(std::chrono::milliseconds(600));
  const Released r = b.release(ms(250));
  EXPECT_TRUE(r.messages.empty());
  EXPECT_EQ(r.dropped_without_pose, 3u);  // 100, 110 and 200 ms; 210 waits for the LiDAR
  EXPECT_EQ(r.first_uncovered, ms(300));
}

TEST(MessageBuffer, AStaleStreamNoLongerHoldsTheOthersBack) {
  MessageBuffer b = two_streams();
  const Stamp poses = ms(100'000);
  ASSERT_EQ(b.add("rgb0", message(ms(5)), ms(5)), AddResult::kQueued);
  for (int i = 0; i <= 5; ++i)
    ASSERT_EQ(b.add("lidar", message(ms(100 * i)), 0), AddResult::kQueued);
  EXPECT_EQ(b.release(poses).messages.size(), 2u);  // 0 and 5 ms; rgb0 holds the 100 ms scan
  EXPECT_TRUE(b.stale_streams().empty());
  for (int i = 6; i <= 12; ++i)
    ASSERT_EQ(b.add("lidar", message(ms(100 * i)), 0), AddResult::kQueued);
  // rgb0 is 1.195 s behind the newest scan now: stale, LiDAR-only.
  EXPECT_EQ(b.stale_streams(), (std::vector<std::string>{"rgb0"}));
  EXPECT_EQ(b.release(poses).messages.size(), 12u);
  // A frame from before what was released cannot go in order any more.
  EXPECT_EQ(b.add("rgb0", message(ms(1150)), 0), AddResult::kLate);
}

TEST(MessageBuffer, AStampFarBehindIsATimeJumpAndClearStartsOver) {
  MessageBuffer b = two_streams();
  ASSERT_EQ(b.add("lidar", message(ms(3000)), 0), AddResult::kQueued);
  ASSERT_EQ(b.add("rgb0", message(ms(3010)), 0), AddResult::kQueued);
  ASSERT_EQ(b.release(ms(10'000)).messages.size(), 1u);
  EXPECT_EQ(b.add("lidar", message(ms(100)), 0), AddResult::kTimeJump);  // the bag looped
  b.clear();
  EXPECT_EQ(b.size(), 0u);
  EXPECT_EQ(b.add("lidar", message(ms(100)), 0), AddResult::kQueued);
  EXPECT_EQ(b.add("rgb0", message(ms(110)), 0), AddResult::kQueued);
  EXPECT_EQ(stamps(b.release(ms(10'000))), (std::vector<Stamp>{ms(100)}));
}

TEST(MessageBuffer, FlushIgnoresTheStreamsButNotThePoses) {
  MessageBuffer b = two_streams();
  ASSERT_EQ(b.add("lidar", message(ms(0)), ms(100)), AddResult::kQueued);
  ASSERT_EQ(b.add("lidar", message(ms(100)), ms(300)), AddResult::kQueued);
  const Released r = b.flush(ms(200));
  EXPECT_EQ(stamps(r), (std::vector<Stamp>{ms(0)}));
  EXPECT_EQ(r.dropped_without_pose, 1u);
}

}  // namespace
}  // namespace semfuse::ros1
