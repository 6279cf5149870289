// CLAHE speed on a 1280x720 grey frame, one thread (goal <= 5 ms), against OpenCV's CLAHE.
#include <benchmark/benchmark.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "enhance/clahe.h"

namespace {

cv::Mat Frame() {
  static const cv::Mat frame =
      cv::imread(std::string(REEFMESH_TEST_DATA_DIR) + "/clahe/inputs/uw_reef_1280x720.png", cv::IMREAD_GRAYSCALE);
  return frame;
}

void BM_ReefmeshClahe(benchmark::State& state) {
  cv::setNumThreads(1);
  const cv::Mat in = Frame();
  reefmesh::ClaheOptions o;
  o.distribution = static_cast<reefmesh::ClaheDistribution>(state.range(0));
  for (auto _ : state) benchmark::DoNotOptimize(reefmesh::Clahe(in, o).data);
  state.SetLabel(reefmesh::EnumToString(o.distribution));
}
BENCHMARK(BM_ReefmeshClahe)->Arg(0)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond);

void BM_OpenCvClahe(benchmark::State& state) {
  cv::setNumThreads(1);
  const cv::Mat in = Frame();
  auto clahe = cv::createCLAHE(3.55, cv::Size(8, 8));
  cv::Mat out;
  for (auto _ : state) {
    clahe->apply(in, out);
    benchmark::DoNotOptimize(out.data);
  }
}
BENCHMARK(BM_OpenCvClahe)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
