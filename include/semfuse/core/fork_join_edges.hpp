#pragma once
/// Happens-before edges of a fork-join region for ThreadSanitizer. Debian's TBB is not built with
/// -fsanitize=thread, so TSan cannot see that tbb::parallel_for hands its range to worker threads
/// (fork) and waits for them (join): it would report the caller's writes before the loop and its
/// reads of the tasks' results after it as races, and its reports (symbolised one by one) made a
/// three-frame image fusion test run for more than ten minutes. With these edges TSan sees the
/// region as it is and checks the loop bodies fully (a race between two tasks is still one).
/// In a build without TSan every member is an empty inline function.
///
///   ForkJoinEdges edges;
///   edges.fork();
///   tbb::parallel_for(range, [&](auto r) { edges.enter(); ...; edges.leave(); });
///   edges.join();

#if defined(__SANITIZE_THREAD__)
#define SEMFUSE_TSAN 1
#elif defined(__has_feature)
#if __has_feature(thread_sanitizer)
#define SEMFUSE_TSAN 1
#endif
#endif

#if defined(SEMFUSE_TSAN)
#include <sanitizer/tsan_interface.h>
#endif

namespace semfuse {

class ForkJoinEdges {
 public:
  /// The caller, before the tasks start: what it wrote is visible to every task.
  void fork() { release(&fork_); }
  /// A task, first thing: sees what the caller wrote before fork().
  void enter() { acquire(&fork_); }
  /// A task, last thing: what it wrote is visible to the caller after join().
  void leave() { release(&join_); }
  /// The caller, after the loop returned: sees what every task wrote.
  void join() { acquire(&join_); }

 private:
#if defined(SEMFUSE_TSAN)
  static void release(char* p) { __tsan_release(p); }
  static void acquire(char* p) { __tsan_acquire(p); }
#else
  static void release(char*) {}
  static void acquire(char*) {}
#endif
  // Two sync objects: tasks release only `join_` and acquire only `fork_`, so no task gets an
  // edge from another task (which would hide a race between them).
  char fork_ = 0;
  char join_ = 0;
};

}  // namespace semfuse
