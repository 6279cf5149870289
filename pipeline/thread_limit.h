#pragma once
// One cap on every thread pool a command uses. oneTBB arenas of our own bound only the flow
// graph's workers; OpenCV (built on oneTBB in Debian) runs its parallel loops in an arena of its
// own sized to every core, so `--threads 1` still used all of them and 1 -> 2 threads
// oversubscribed the machine (docs/run.md).

#include <tbb/global_control.h>

#include <memory>

namespace reefmesh {

class ThreadLimit {
 public:
  // Caps oneTBB's workers process-wide and OpenCV's thread count at `threads` (>= 1) for the
  // lifetime of the object; OpenCV's previous setting is restored afterwards.
  explicit ThreadLimit(int threads);
  ~ThreadLimit();
  ThreadLimit(const ThreadLimit&) = delete;
  ThreadLimit& operator=(const ThreadLimit&) = delete;

 private:
  std::unique_ptr<tbb::global_control> control_;
  int previous_opencv_threads_ = 0;
};

}  // namespace reefmesh
