#include "progress.h"

#include <unistd.h>

#include <cstdio>
#include <utility>

namespace reefmesh {

ProgressReporter::ProgressReporter(double total_s, double interval_s, std::string unit)
    : total_s_(total_s),
      interval_s_(interval_s),
      unit_(std::move(unit)),
      tty_(isatty(STDERR_FILENO) != 0),
      start_(std::chrono::steady_clock::now()),
      last_(start_) {}

void ProgressReporter::Update(double done_s, const std::string& text) {
  const auto now = std::chrono::steady_clock::now();
  const double since_last = std::chrono::duration<double>(now - last_).count();
  // A terminal can take a redraw a few times a second; a log file gets a line per interval.
  if (since_last < (tty_ ? 0.2 : interval_s_)) return;
  last_ = now;
  const double elapsed = std::chrono::duration<double>(now - start_).count();
  const double fraction = total_s_ > 0 ? std::min(1.0, done_s / total_s_) : 0.0;
  const double eta = fraction > 0 ? elapsed * (1 - fraction) / fraction : 0.0;
  if (tty_) {
    constexpr int kWidth = 30;
    const int filled = static_cast<int>(fraction * kWidth);
    std::fprintf(stderr, "\r[%-*s] %5.1f%%  %.0f/%.0f %s  ETA %4.0f s  %s   ", kWidth,
                 std::string(filled, '#').c_str(), 100 * fraction, done_s, total_s_, unit_.c_str(),
                 eta, text.c_str());
  } else {
    std::fprintf(stderr, "progress %.1f%% (%.0f/%.0f %s), elapsed %.0f s, ETA %.0f s, %s\n",
                 100 * fraction, done_s, total_s_, unit_.c_str(), elapsed, eta, text.c_str());
  }
  std::fflush(stderr);
}

void ProgressReporter::Finish(const std::string& text) {
  if (tty_) std::fprintf(stderr, "\r%-100s\n", text.c_str());
  std::fflush(stderr);
}

}  // namespace reefmesh
