#pragma once
/// Progress display: a bar with rate and ETA redrawn in place on a terminal, plain lines
/// (every 10 %) otherwise, so logs stay readable.

#include <chrono>
#include <cstddef>
#include <cstdio>
#include <string>

namespace semfuse::pipeline {

/// Progress of a run over a known (or unknown: total 0) number of items.
class Progress {
 public:
  /// Writes to `stream` (stderr by default); `enabled` false prints nothing.
  Progress(std::string what, std::size_t total, bool enabled = true, std::FILE* stream = stderr);
  /// Sets the number of items done (redraws at most 10 times a second).
  void update(std::size_t done);
  /// Final line.
  void finish();

 private:
  void draw(bool final_line);
  std::string what_;
  std::size_t total_ = 0, done_ = 0;
  bool enabled_ = true, tty_ = false, finished_ = false;
  int last_decile_ = -1;
  std::FILE* stream_;
  std::chrono::steady_clock::time_point start_, last_draw_;
};

}  // namespace semfuse::pipeline
