// ProgressBar: carriage-return redraws on stderr.
#include "client/progress_bar.h"

#include <unistd.h>

#include <cstdio>

namespace fabloc::cli {

namespace {
constexpr int kWidth = 30;
}  // namespace

ProgressBar::ProgressBar(std::string label, std::string unit)
    : ProgressBar(std::move(label), std::move(unit), isatty(STDERR_FILENO) == 1) {}

ProgressBar::ProgressBar(std::string label, std::string unit, bool enabled)
    : label_(std::move(label)), unit_(std::move(unit)), enabled_(enabled) {}

ProgressBar::~ProgressBar() { Finish(); }

void ProgressBar::Update(size_t done, size_t total) {
  done_ = done;
  total_ = total;
  if (!enabled_ || finished_) return;
  const auto now = std::chrono::steady_clock::now();
  if (drawn_ && done < total && now - last_draw_ < std::chrono::milliseconds(100)) return;
  last_draw_ = now;
  Draw();
}

void ProgressBar::Finish() {
  if (!enabled_ || finished_) return;
  finished_ = true;
  if (drawn_) {
    Draw();
    std::fputc('\n', stderr);
  }
}

void ProgressBar::Draw() {
  const double fraction = total_ == 0 ? 1.0 : static_cast<double>(done_) / total_;
  const int filled = static_cast<int>(fraction * kWidth + 0.5);
  char bar[kWidth + 1];
  for (int i = 0; i < kWidth; ++i) bar[i] = i < filled ? '#' : '.';
  bar[kWidth] = '\0';
  std::fprintf(stderr, "\r%s [%s] %3d%%  %zu/%zu %s", label_.c_str(), bar,
               static_cast<int>(fraction * 100 + 0.5), done_, total_, unit_.c_str());
  std::fflush(stderr);
  drawn_ = true;
}

}  // namespace fabloc::cli
