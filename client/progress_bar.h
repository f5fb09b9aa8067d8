// ProgressBar: a one-line progress bar on stderr, drawn only when stderr is a terminal.
//
//   uploading  [##########..........]  50%  9968/19937 scans
//
// Redraws at most ten times a second; Finish() ends the line. Not thread-safe.
#pragma once

#include <chrono>
#include <cstddef>
#include <string>

namespace fabloc::cli {

class ProgressBar {
 public:
  // `label` precedes the bar, `unit` follows the counts. `enabled` false draws nothing;
  // by default the bar is drawn when stderr is a terminal.
  ProgressBar(std::string label, std::string unit);
  ProgressBar(std::string label, std::string unit, bool enabled);
  ~ProgressBar();

  void Update(size_t done, size_t total);
  // Draws the final state and moves to the next line (once; later calls do nothing).
  void Finish();

  bool enabled() const { return enabled_; }

 private:
  void Draw();

  const std::string label_;
  const std::string unit_;
  const bool enabled_;
  size_t done_ = 0;
  size_t total_ = 0;
  bool drawn_ = false;
  bool finished_ = false;
  std::chrono::steady_clock::time_point last_draw_;
};

}  // namespace fabloc::cli
