#pragma once
// Progress on stderr: a tqdm-style bar when stderr is a terminal, else one log line every 5 s and a summary.
#include <chrono>
#include <string>

namespace hvs::app {

class Progress {
 public:
  Progress(std::string label, long total, bool enabled = true);
  ~Progress();
  void tick(long n = 1);
  void finish();

 private:
  void draw(bool final_line);
  std::string label_;
  long total_ = 0, done_ = 0;
  bool enabled_ = true, tty_ = false, finished_ = false;
  std::chrono::steady_clock::time_point start_, last_;
};

}  // namespace hvs::app
