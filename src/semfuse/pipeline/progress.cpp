#include "semfuse/pipeline/progress.hpp"

#include <fmt/format.h>
#include <unistd.h>

#include <algorithm>

namespace semfuse::pipeline {

Progress::Progress(std::string what, std::size_t total, bool enabled, std::FILE* stream)
    : what_(std::move(what)),
      total_(total),
      enabled_(enabled),
      tty_(isatty(fileno(stream)) != 0),
      stream_(stream),
      start_(std::chrono::steady_clock::now()),
      last_draw_(start_) {}

void Progress::update(std::size_t done) {
  done_ = done;
  if (!enabled_ || finished_) return;
  const auto now = std::chrono::steady_clock::now();
  if (tty_) {
    if (now - last_draw_ < std::chrono::milliseconds(100)) return;
    last_draw_ = now;
    draw(false);
  } else if (total_ > 0) {
    const int decile = static_cast<int>(10 * std::min(done_, total_) / total_);
    if (decile != last_decile_ && decile < 10) {
      last_decile_ = decile;
      draw(false);
    }
  }
}

void Progress::finish() {
  if (!enabled_ || finished_) return;
  finished_ = true;
  draw(true);
}

void Progress::draw(bool final_line) {
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  const double rate = s > 0 ? static_cast<double>(done_) / s : 0.0;
  std::string line;
  if (total_ > 0) {
    const double f = std::min(1.0, static_cast<double>(done_) / static_cast<double>(total_));
    const double eta = rate > 0 ? static_cast<double>(total_ - std::min(done_, total_)) / rate : 0;
    if (tty_) {
      const int width = 30, filled = static_cast<int>(f * width);
      line = fmt::format("{} [{}{}] {:3.0f}% {}/{}  {:.1f}/s  ETA {:.0f} s", what_,
                         std::string(static_cast<std::size_t>(filled), '#'),
                         std::string(static_cast<std::size_t>(width - filled), '.'), 100 * f, done_,
                         total_, rate, eta);
    } else {
      line = fmt::format("{}: {:3.0f}% ({}/{}, {:.1f}/s, ETA {:.0f} s)", what_, 100 * f, done_,
                         total_, rate, eta);
    }
  } else {
    line = fmt::format("{}: {} done ({:.1f}/s)", what_, done_, rate);
  }
  if (final_line) line = fmt::format("{}: {} done in {:.1f} s ({:.1f}/s)", what_, done_, s, rate);
  if (tty_) {
    std::fprintf(stream_, "\r\033[K%s%s", line.c_str(), final_line ? "\n" : "");
  } else {
    std::fprintf(stream_, "%s\n", line.c_str());
  }
  std::fflush(stream_);
}

}  // namespace semfuse::pipeline
