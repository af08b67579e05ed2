// reuse_freed_memory(): a freed multi-MB buffer's pages are reused, not faulted in again.

#include <gtest/gtest.h>
#include <sys/resource.h>

#include <cstring>
#include <memory>

#include "semfuse/core/allocator.hpp"

namespace semfuse {
namespace {

long minor_faults() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return u.ru_minflt;
}

/// Page faults while a fresh buffer of `bytes` is allocated, filled and freed.
long faults_of_one_buffer(std::size_t bytes) {
  const long f0 = minor_faults();
  auto p = std::make_unique<char[]>(bytes);  // value-initialised: every page written
  const long f = minor_faults() - f0;
  volatile char sink = p[bytes / 2];
  (void)sink;
  return f;
}

TEST(Allocator, AFreedLargeBufferIsReusedWithoutPageFaults) {
#if !defined(__GLIBC__)
  GTEST_SKIP() << "reuse_freed_memory() changes glibc's malloc only";
#else
  constexpr std::size_t kBytes = 6u << 20;  // a segmented image's probabilities: 1536 pages
  ASSERT_TRUE(reuse_freed_memory());
  (void)faults_of_one_buffer(kBytes);  // first use: its pages are new
  long worst = 0;
  for (int i = 0; i < 5; ++i) worst = std::max(worst, faults_of_one_buffer(kBytes));
  // Without the setting every round faults its 1536 pages in again (glibc returns the block to
  // the system on free); with it a round reuses the touched pages.
  EXPECT_LT(worst, 100) << "a freed 6 MiB buffer was faulted in again: " << worst << " faults";
#endif
}

}  // namespace
}  // namespace semfuse
