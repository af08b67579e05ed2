#pragma once
/// The node's reorder buffer (no ROS in here): messages of several topics arrive on their own
/// schedule, the runtime wants them in stamp order with the poses they need already pushed —
/// which is what makes the node give the offline pipeline's results. A message is released when
/// every live stream has delivered up to its stamp and the poses cover what it needs; a stream
/// silent for `stale_after_s` of data time stops holding the others back (LiDAR-only fusion,
/// no thermal), and a stamp far behind what was released is a time jump (bag loop, /clock
/// reset) that the caller answers by resetting its temporal state.

#include <chrono>
#include <cstddef>
#include <map>
#include <string>
#include <vector>

#include "semfuse/core/stamp.hpp"
#include "semfuse/data/source.hpp"

namespace semfuse::ros1 {

/// Timing of the buffer, in seconds of data time (message stamps) but for max_wait_s.
struct MessageBufferConfig {
  double stale_after_s = 1.0;  ///< a stream this far behind the newest message is not waited for
  /// How long the first messages wait for every stream to deliver once (a topic that starts
  /// a little late must not be out of order).
  double startup_s = 0.5;
  /// A message held this long (wall time: a loaded machine delays topics by different amounts,
  /// a missing transform stays missing) without its poses is dropped.
  double max_wait_s = 2.0;
  double jump_back_s = 1.0;  ///< a stamp this far before the last released one is a time jump
};

/// What add() made of a message.
enum class AddResult {
  kQueued,
  kLate,      ///< older than what was released already (dropped)
  kTimeJump,  ///< far behind what was released: reset, then add it again
};

/// Messages released or dropped by release().
struct Released {
  std::vector<data::SourceMessage> messages;  ///< in stamp order
  /// Messages dropped because the poses never covered them: the oldest one's needs.
  std::size_t dropped_without_pose = 0;
  Stamp first_uncovered = 0;  ///< stamp the poses had to reach for it
};

class MessageBuffer {
 public:
  explicit MessageBuffer(MessageBufferConfig config) : config_(config) {}

  /// Declares a stream that is expected (e.g. "lidar", "rgb0"); release() waits for it during the
  /// start-up period and whenever it is live.
  void add_stream(const std::string& name);
  /// Queues a message of `stream` that needs poses up to `needs_poses_until`. Messages of one
  /// stream must come in stamp order (a ROS topic does).
  [[nodiscard]] AddResult add(const std::string& stream, data::SourceMessage message,
                              Stamp needs_poses_until);
  /// The messages that may go to the runtime now, given poses up to `poses_until`.
  [[nodiscard]] Released release(Stamp poses_until);
  /// All of them, ignoring the streams (end of the input); poses must still cover them.
  [[nodiscard]] Released flush(Stamp poses_until);
  /// Forgets everything (after a time jump); the streams stay declared.
  void clear();

  /// Streams that are declared but stale now (for the degradation warning).
  [[nodiscard]] std::vector<std::string> stale_streams() const;
  [[nodiscard]] std::size_t size() const { return queue_.size(); }
  [[nodiscard]] Stamp newest() const { return newest_; }

 private:
  struct Stream {
    bool seen = false;
    Stamp last = 0;
  };
  struct Entry {
    data::SourceMessage message;
    Stamp needs_poses_until = 0;
    std::chrono::steady_clock::time_point arrived;
  };
  [[nodiscard]] bool streams_reached(Stamp t) const;
  [[nodiscard]] bool live(const Stream& s) const;
  Released take(Stamp poses_until, bool wait_for_streams);

  MessageBufferConfig config_;
  std::map<std::string, Stream> streams_;
  std::multimap<Stamp, Entry> queue_;  ///< by stamp; equal stamps keep arrival order
  bool any_ = false;
  Stamp first_ = 0, newest_ = 0;
  bool released_any_ = false;
  Stamp last_released_ = 0;
};

}  // namespace semfuse::ros1
