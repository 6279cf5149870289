#include "thread_limit.h"

#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <opencv2/core/utility.hpp>

#include "util/status.h"

namespace reefmesh {
namespace {

size_t TbbParallelism() {
  return tbb::global_control::active_value(tbb::global_control::max_allowed_parallelism);
}

TEST(ThreadLimitTest, CapsOneTbbAndOpenCvAndRestoresOpenCv) {
  const int opencv_before = cv::getNumThreads();
  const size_t tbb_before = TbbParallelism();
  {
    const ThreadLimit limit(1);
    EXPECT_EQ(cv::getNumThreads(), 1);
    EXPECT_EQ(TbbParallelism(), 1u);
  }
  EXPECT_EQ(cv::getNumThreads(), opencv_before);
  EXPECT_EQ(TbbParallelism(), tbb_before);
}

TEST(ThreadLimitTest, ZeroThreadsIsAnInputError) { EXPECT_THROW(ThreadLimit(0), InputError); }

}  // namespace
}  // namespace reefmesh
