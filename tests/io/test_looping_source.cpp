// The looping source (soak tests): passes back to back, stamps strictly increasing, the
// trajectory covering every message, the inner data untouched.

#include <gtest/gtest.h>

#include "semfuse/core/error.hpp"
#include "semfuse/io/sources.hpp"

namespace semfuse::io {
namespace {

constexpr Stamp kMs = 1'000'000;

/// 1 s of data: poses every 10 ms over [0, 1] s, a scan at 100 ms steps from 200 ms, a camera
/// frame between them.
struct Recording {
  std::shared_ptr<std::vector<data::SourceMessage>> messages =
      std::make_shared<std::vector<data::SourceMessage>>();
  std::shared_ptr<data::RigCalibration> calib = std::make_shared<data::RigCalibration>();
  Trajectory trajectory;

  Recording() {
    for (Stamp t = 0; t <= 1000 * kMs; t += 10 * kMs) {
      trajectory.push_back(t, Pose(Eigen::Quaterniond::Identity(),
                                   Eigen::Vector3d(static_cast<double>(t) * 1e-9, 0, 0)));
    }
    for (std::size_t i = 0; i < 7; ++i) {
      const Stamp t = static_cast<Stamp>(200 + 100 * i) * kMs;
      data::SourceMessage s;
      s.stamp = t;
      s.scan = std::make_shared<data::LidarScan>();
      s.scan->index = i;
      s.scan->cloud.stamp = t;
      messages->push_back(s);
      data::SourceMessage f;
      f.stamp = t + 50 * kMs;
      f.frame_id = fmt::format("f{}", i);
      f.image = std::make_shared<data::CameraFrame>();
      f.image->stamp = f.stamp;
      messages->push_back(f);
    }
  }
  [[nodiscard]] std::unique_ptr<data::Source> open() const {
    return make_memory_source(messages, calib, trajectory, "recording", false);
  }
};

TEST(LoopingSource, PassesFollowEachOtherWithStampsMovingForward) {
  const Recording rec;
  auto src = make_looping_source([&] { return rec.open(); }, {3, 0.0});
  std::vector<data::SourceMessage> got;
  while (auto m = src->next()) got.push_back(*m);
  ASSERT_EQ(got.size(), 3 * rec.messages->size());
  EXPECT_EQ(src->size_hint(), got.size());
  const Stamp period = 1000 * kMs + 100 * kMs;  // trajectory span + the gap between passes
  for (std::size_t i = 0; i < got.size(); ++i) {
    const auto& inner = (*rec.messages)[i % rec.messages->size()];
    const Stamp shift = static_cast<Stamp>(i / rec.messages->size()) * period;
    EXPECT_EQ(got[i].stamp, inner.stamp + shift);
    if (i > 0) {
      EXPECT_GT(got[i].stamp, got[i - 1].stamp);
    }
    EXPECT_TRUE(src->trajectory().covers(got[i].stamp)) << i;
    if (got[i].scan) {
      EXPECT_EQ(got[i].scan->cloud.stamp, got[i].stamp);
    }
    if (got[i].image) {
      EXPECT_EQ(got[i].image->stamp, got[i].stamp);
    }
  }
  EXPECT_EQ(got[1].frame_id, "f0");
  EXPECT_EQ(got[rec.messages->size()].frame_id, "1-000000");  // pass 1's first scan
  EXPECT_EQ(got[2 * rec.messages->size() + 1].frame_id, "2-f0");
  // The pose at a pass's time is the recorded pose at the same time within the recording.
  const Pose p = src->trajectory().at(2 * period + 400 * kMs);
  EXPECT_NEAR(p.translation().x(), 0.4, 1e-9);
  // The recording itself is untouched (its payloads are shared with the first pass only).
  EXPECT_EQ((*rec.messages)[0].scan->cloud.stamp, 200 * kMs);
}

TEST(LoopingSource, DurationStopsWithinAPassAndLoopsAsOftenAsNeeded) {
  const Recording rec;
  // 2.5 s of data from the first message (0.2 s): passes 0, 1 and part of 2.
  auto src = make_looping_source([&] { return rec.open(); }, {0, 2.5});
  std::size_t n = 0;
  Stamp last = 0;
  while (auto m = src->next()) {
    ++n;
    last = m->stamp;
  }
  EXPECT_LE(last - 200 * kMs, 2500 * kMs);
  EXPECT_GT(last - 200 * kMs, 2500 * kMs - 1100 * kMs / 2);
  EXPECT_GT(n, 2 * rec.messages->size());
  EXPECT_LT(n, 3 * rec.messages->size());
  EXPECT_EQ(src->size_hint(), 0u);  // unknown in advance
}

TEST(LoopingSource, RefusesDataWithoutATrajectory) {
  const Recording rec;
  const auto open = [&] {
    return make_memory_source(rec.messages, rec.calib, Trajectory(), "no poses", false);
  };
  EXPECT_THROW((void)make_looping_source(open, {2, 0.0}), InputError);
}

TEST(LoopingSource, RefusesMessagesReachingPastTheTrajectory) {
  Recording rec;
  data::SourceMessage late;
  late.stamp = 1300 * kMs;  // past the trajectory's end + the gap: pass 1 would overlap pass 0
  late.scan = std::make_shared<data::LidarScan>();
  rec.messages->push_back(late);
  auto src = make_looping_source([&] { return rec.open(); }, {2, 0.0});
  EXPECT_THROW(
      {
        while (src->next()) {
        }
      },
      InputError);
}

}  // namespace
}  // namespace semfuse::io
