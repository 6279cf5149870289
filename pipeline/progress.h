#pragma once
// Progress reporting for long runs: a bar with ETA on a terminal, a plain line every few seconds
// otherwise (logs, cron, Slurm).

#include <chrono>
#include <string>

namespace reefmesh {

class ProgressReporter {
 public:
  // total_s: the dive's duration (progress is measured in video seconds decoded); `unit` names
  // what is counted when it is not seconds of video (the study counts grid cells).
  ProgressReporter(double total_s, double interval_s, std::string unit = "s of video");
  // Reports `done_s` of `total_s` with a short status text; cheap to call often.
  void Update(double done_s, const std::string& text);
  // Ends the bar's line on a terminal.
  void Finish(const std::string& text);

 private:
  double total_s_, interval_s_;
  std::string unit_;
  bool tty_;
  std::chrono::steady_clock::time_point start_, last_;
};

}  // namespace reefmesh
