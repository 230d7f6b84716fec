#include "app/progress.hpp"

#include <unistd.h>

#include <cstdio>

namespace hvs::app {

Progress::Progress(std::string label, long total, bool enabled)
    : label_(std::move(label)), total_(total), enabled_(enabled), tty_(isatty(2) != 0) {
  start_ = last_ = std::chrono::steady_clock::now();
}

Progress::~Progress() { finish(); }

void Progress::tick(long n) {
  done_ += n;
  if (!enabled_) return;
  const auto now = std::chrono::steady_clock::now();
  const double since = std::chrono::duration<double>(now - last_).count();
  if ((tty_ && (since > 0.1 || done_ == total_)) || (!tty_ && since > 5.0 && done_ < total_)) {
    last_ = now;
    draw(false);
  }
}

void Progress::finish() {
  if (finished_) return;
  finished_ = true;
  if (enabled_) draw(true);
}

void Progress::draw(bool final_line) {
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  const double rate = secs > 0 ? done_ / secs : 0;
  const double frac = total_ > 0 ? static_cast<double>(done_) / total_ : 1.0;
  if (tty_) {
    const int width = 24, filled = static_cast<int>(frac * width);
    std::string bar(filled, '#');
    bar.resize(width, ' ');
    const double eta = rate > 0 ? (total_ - done_) / rate : 0;
    std::fprintf(stderr, "\r%s %3d%%|%s| %ld/%ld [%.1fs<%.1fs, %.1f it/s]%s", label_.c_str(),
                 static_cast<int>(frac * 100), bar.c_str(), done_, total_, secs, eta, rate, final_line ? "\n" : "");
  } else {
    std::fprintf(stderr, "%s: %ld/%ld (%.0f%%) in %.1f s, %.1f it/s%s\n", label_.c_str(), done_, total_, frac * 100,
                 secs, rate, final_line ? " - done" : "");
  }
  std::fflush(stderr);
}

}  // namespace hvs::app
