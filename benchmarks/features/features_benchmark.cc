// Feature detection and matching speed on the 1280x720 FLSea pair (CLAHE-enhanced grey), wall
// time. The per-pair pipeline budget is 0.5 s for the whole pair on 2 cores.
//   SIFT detection per image: args = downscale x 10, max_features, OpenCV threads.
//   SIFT pair (detect both, match with ratio 0.8 + cross check, mean rule): same args.
//   ORB, AKAZE, BRISK detection per image at their defaults: arg = OpenCV threads.
// Run: features_benchmark --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
#include <benchmark/benchmark.h>

#include <algorithm>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <string>
#include <vector>

#include "enhance/enhance.h"
#include "features/detect.h"
#include "features/match.h"
#include "features/opencv_sift.h"
#include "features/outlier_rule.h"

namespace {

const cv::Mat& Image(bool left) {
  static const auto load = [](const char* name) {
    const cv::Mat grey =
        cv::imread(std::string(REEFMESH_TEST_DATA_DIR) + "/flsea/" + name, cv::IMREAD_GRAYSCALE);
    return reefmesh::Enhance(grey, reefmesh::EnhanceOptions{});
  };
  static const cv::Mat l = load("flsea_01_000006_left.png");
  static const cv::Mat r = load("flsea_01_000006_right.png");
  return left ? l : r;
}

reefmesh::FeatureOptions SiftFromArgs(const benchmark::State& state) {
  reefmesh::FeatureOptions o;
  o.sift.downscale = state.range(0) / 10.0;
  o.sift.max_features = static_cast<int>(state.range(1));
  cv::setNumThreads(static_cast<int>(state.range(2)));
  return o;
}

void SiftArgs(benchmark::internal::Benchmark* b) {
  for (int threads : {2, 1}) {
    for (int downscale10 : {10, 15, 20}) {
      for (int max_features : {0, 4000, 2000, 1000}) b->Args({downscale10, max_features, threads});
    }
  }
  b->ArgNames({"downscale10", "max_features", "threads"});
  // The cores are shared with other work: the minimum over repetitions is the least disturbed.
  b->Unit(benchmark::kMillisecond)
      ->UseRealTime()
      ->MeasureProcessCPUTime()
      ->ComputeStatistics("min", [](const std::vector<double>& v) {
        return *std::min_element(v.begin(), v.end());
      });
}

void BM_SiftDetect(benchmark::State& state) {
  const reefmesh::FeatureOptions o = SiftFromArgs(state);
  const cv::Mat& image = Image(true);
  size_t keypoints = 0;
  for (auto _ : state) {
    const reefmesh::Features f = reefmesh::DetectFeatures(image, o);
    keypoints = f.keypoints.size();
    benchmark::DoNotOptimize(f.descriptors.data);
  }
  state.counters["keypoints"] = static_cast<double>(keypoints);
}
BENCHMARK(BM_SiftDetect)->Apply(SiftArgs);

// The vendored SIFT's two halves on one image: building the scale space (into a reused object,
// as the pipeline does) and detection with descriptors. Args: upsample (0/1), OpenCV threads.
void BM_SiftScaleSpaceBuild(benchmark::State& state) {
  cv::setNumThreads(static_cast<int>(state.range(1)));
  reefmesh::SiftScaleSpace space;
  for (auto _ : state) space.Build(Image(true), 3, 1.6, state.range(0) != 0);
  state.counters["MB"] = static_cast<double>(space.bytes()) / 1e6;
}
void BM_SiftScaleSpaceDetect(benchmark::State& state) {
  cv::setNumThreads(static_cast<int>(state.range(1)));
  reefmesh::SiftScaleSpace space;
  space.Build(Image(true), 3, 1.6, state.range(0) != 0);
  std::vector<cv::KeyPoint> keypoints;
  cv::Mat descriptors;
  for (auto _ : state) space.DetectAndCompute(0, 0.04, 10.0, &keypoints, &descriptors);
  state.counters["keypoints"] = static_cast<double>(keypoints.size());
}
void ScaleSpaceArgs(benchmark::internal::Benchmark* b) {
  for (int threads : {2, 1})
    for (int upsample : {1, 0}) b->Args({upsample, threads});
  b->ArgNames({"upsample", "threads"});
  b->Unit(benchmark::kMillisecond)->UseRealTime()->MeasureProcessCPUTime();
}
BENCHMARK(BM_SiftScaleSpaceBuild)->Apply(ScaleSpaceArgs);
BENCHMARK(BM_SiftScaleSpaceDetect)->Apply(ScaleSpaceArgs);

void BM_SiftPair(benchmark::State& state) {
  const reefmesh::FeatureOptions o = SiftFromArgs(state);
  size_t matches = 0, kept = 0;
  for (auto _ : state) {
    const reefmesh::Features l = reefmesh::DetectFeatures(Image(true), o);
    const reefmesh::Features r = reefmesh::DetectFeatures(Image(false), o);
    const reefmesh::MatchResult m = reefmesh::MatchFeatures(l, r, reefmesh::MatchOptions{});
    const reefmesh::OutlierRuleResult k =
        reefmesh::ApplyOutlierRule(m.matches, l.keypoints, r.keypoints, {});
    matches = m.matches.size();
    kept = k.kept.size();
    benchmark::DoNotOptimize(k.kept.data());
  }
  state.counters["matches"] = static_cast<double>(matches);
  state.counters["kept"] = static_cast<double>(kept);
}
BENCHMARK(BM_SiftPair)->Apply(SiftArgs);

void BM_OtherDetect(benchmark::State& state) {
  reefmesh::FeatureOptions o;
  o.type = static_cast<reefmesh::FeatureType>(state.range(0));
  cv::setNumThreads(static_cast<int>(state.range(1)));
  size_t keypoints = 0;
  for (auto _ : state) {
    const reefmesh::Features f = reefmesh::DetectFeatures(Image(true), o);
    keypoints = f.keypoints.size();
    benchmark::DoNotOptimize(f.descriptors.data);
  }
  state.counters["keypoints"] = static_cast<double>(keypoints);
  state.SetLabel(reefmesh::EnumToString(o.type));
}
// Matching alone on SIFT features of the pair: args = downscale x 10, matcher (0 brute force,
// 1 FLANN), OpenCV threads.
void BM_SiftMatch(benchmark::State& state) {
  reefmesh::FeatureOptions o;
  o.sift.downscale = state.range(0) / 10.0;
  cv::setNumThreads(static_cast<int>(state.range(2)));
  const reefmesh::Features l = reefmesh::DetectFeatures(Image(true), o);
  const reefmesh::Features r = reefmesh::DetectFeatures(Image(false), o);
  reefmesh::MatchOptions m;
  m.matcher = static_cast<reefmesh::MatcherType>(state.range(1));
  size_t matches = 0;
  for (auto _ : state) {
    const reefmesh::MatchResult result = reefmesh::MatchFeatures(l, r, m);
    matches = result.matches.size();
    benchmark::DoNotOptimize(result.matches.data());
  }
  state.counters["matches"] = static_cast<double>(matches);
}
BENCHMARK(BM_SiftMatch)
    ->ArgsProduct({{10, 15, 20}, {0, 1}, {2, 1}})
    ->ArgNames({"downscale10", "matcher", "threads"})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->MeasureProcessCPUTime();

BENCHMARK(BM_OtherDetect)
    ->ArgsProduct({{static_cast<int>(reefmesh::FeatureType::kOrb),
                    static_cast<int>(reefmesh::FeatureType::kAkaze),
                    static_cast<int>(reefmesh::FeatureType::kBrisk)},
                   {2, 1}})
    ->ArgNames({"type", "threads"})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->MeasureProcessCPUTime();

}  // namespace

BENCHMARK_MAIN();
