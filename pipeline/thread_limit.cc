#include "thread_limit.h"

#include <opencv2/core/utility.hpp>
#include <string>

#include "util/status.h"

namespace reefmesh {

ThreadLimit::ThreadLimit(int threads) {
  if (threads < 1) {
    throw InputError("threads = " + std::to_string(threads) + ": must be >= 1");
  }
  control_ = std::make_unique<tbb::global_control>(tbb::global_control::max_allowed_parallelism,
                                                   static_cast<size_t>(threads));
  previous_opencv_threads_ = cv::getNumThreads();
  cv::setNumThreads(threads);
}

ThreadLimit::~ThreadLimit() { cv::setNumThreads(previous_opencv_threads_); }

}  // namespace reefmesh
