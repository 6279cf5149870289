#include "select/pair_selector.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <string>

#include "sliding_sequence.h"
#include "util/options_io.h"

namespace reefmesh {
namespace {

using testing::RunResult;
using testing::RunSelector;
using testing::SequenceSpec;
using testing::SlidingSequence;

SequenceSpec Spec(int frames) {
  SequenceSpec spec;
  spec.frames = frames;
  return spec;
}
SequenceSpec SpecWithoutNoise(int frames) {
  SequenceSpec spec = Spec(frames);
  spec.noise_sigma = 0;
  return spec;
}

std::string CheckMessage(const SelectOptions& o) { return o.Check().message(); }

TEST(SelectOptions, DefaultsPassAndBadValuesAreNamed) {
  EXPECT_TRUE(SelectOptions().Check().ok());
  SelectOptions o;
  o.target_overlap = 1.5;
  EXPECT_NE(CheckMessage(o).find("target_overlap = 1.5"), std::string::npos) << CheckMessage(o);
  o = SelectOptions();
  o.window_overlap_margin = 0.4;  // 0.7 + 0.4 > 1
  EXPECT_NE(CheckMessage(o).find("window_overlap_margin = 0.4"), std::string::npos);
  o = SelectOptions();
  o.flow_window_px = 20;
  EXPECT_NE(CheckMessage(o).find("flow_window_px = 20"), std::string::npos);
  o = SelectOptions();
  o.laplacian_ksize = 2;
  EXPECT_NE(CheckMessage(o).find("laplacian_ksize = 2"), std::string::npos);
  o = SelectOptions();
  o.motion_settle_frames = 40;  // more than motion_reference_frames (30)
  EXPECT_NE(CheckMessage(o).find("motion_settle_frames = 40"), std::string::npos);
  o = SelectOptions();
  o.motion_settle_max_frames = -1;
  EXPECT_NE(CheckMessage(o).find("motion_settle_max_frames = -1"), std::string::npos);
  o = SelectOptions();
  o.motion_change_frames = 31;  // more than motion_reference_frames (30)
  EXPECT_NE(CheckMessage(o).find("motion_change_frames = 31"), std::string::npos);
  o = SelectOptions();
  o.running_level_s = 0;
  EXPECT_NE(CheckMessage(o).find("running_level_s = 0"), std::string::npos);
  EXPECT_THROW(PairSelector{o}, InputError);
}

TEST(SelectOptions, VisitListsEveryKeyAndEnumByName) {
  const auto keys = OptionKeys(SelectOptions());
  EXPECT_EQ(keys.size(), 27u);
  const nlohmann::json j = OptionsToJson(SelectOptions());
  EXPECT_EQ(j["motion_model"], "similarity");
  EXPECT_EQ(EnumToString(FrameFlag::kFrozen), "frozen");
  EXPECT_EQ(EnumFromString<FrameFlag>("blurred"), FrameFlag::kBlurred);
}

TEST(WarpedRectangleOverlap, KnownTransforms) {
  const cv::Size size(320, 240);
  EXPECT_NEAR(WarpedRectangleOverlap(cv::Matx33d::eye(), size), 1.0, 1e-6);
  const cv::Matx33d shift(1, 0, 96, 0, 1, -24, 0, 0, 1);
  EXPECT_NEAR(WarpedRectangleOverlap(shift, size), (1 - 96.0 / 320) * (1 - 24.0 / 240), 1e-4);
  const cv::Matx33d far(1, 0, 400, 0, 1, 0, 0, 0, 1);
  EXPECT_NEAR(WarpedRectangleOverlap(far, size), 0.0, 1e-6);
  // Half scale about the origin: the warped rectangle is a quarter of the image.
  const cv::Matx33d half(0.5, 0, 0, 0, 0.5, 0, 0, 0, 1);
  EXPECT_NEAR(WarpedRectangleOverlap(half, size), 0.25, 1e-4);
  // 180 degree rotation about the centre maps the rectangle onto itself.
  const cv::Matx33d turn(-1, 0, 320, 0, -1, 240, 0, 0, 1);
  EXPECT_NEAR(WarpedRectangleOverlap(turn, size), 1.0, 1e-4);
  // A transform that flips corners behind the camera is no overlap.
  const cv::Matx33d behind(1, 0, 0, 0, 1, 0, 0, 0, -1);
  EXPECT_EQ(WarpedRectangleOverlap(behind, size), 0.0);
}

TEST(PrepareAnalysisImage, GreyAtAnalysisWidth) {
  SelectOptions o;
  o.analysis_width_px = 160;
  cv::Mat bgr(480, 640, CV_8UC3, cv::Scalar(10, 100, 200));
  const cv::Mat small = PrepareAnalysisImage(bgr, o);
  EXPECT_EQ(small.type(), CV_8UC1);
  EXPECT_EQ(small.size(), cv::Size(160, 120));
  EXPECT_NEAR(cv::mean(small)[0], 0.114 * 10 + 0.587 * 100 + 0.299 * 200, 1.0);
  EXPECT_THROW(PrepareAnalysisImage(cv::Mat(), o), InputError);
  EXPECT_THROW(PrepareAnalysisImage(cv::Mat(10, 10, CV_16UC1), o), InputError);
}

TEST(LaplacianVariance, BlurLowersIt) {
  SlidingSequence seq(SpecWithoutNoise(1));
  const cv::Mat sharp = seq.Frame(0).left_small;
  cv::Mat blurred;
  cv::GaussianBlur(sharp, blurred, cv::Size(), 2.5);
  EXPECT_LT(LaplacianVariance(blurred, 1), 0.2 * LaplacianVariance(sharp, 1));
  EXPECT_EQ(LaplacianVariance(cv::Mat(20, 20, CV_8U, cv::Scalar(90)), 1), 0.0);
}

// Consecutive selections overlap (truly and as estimated) near the target.
void ExpectOverlapsNearTarget(const SlidingSequence& seq, const RunResult& r,
                              const SelectOptions& o, double estimate_tolerance) {
  ASSERT_GE(r.selections.size(), 2u);
  EXPECT_EQ(r.selections[0].overlap_prev, 1.0);
  for (size_t i = 1; i < r.selections.size(); ++i) {
    const Selection& a = r.selections[i - 1];
    const Selection& b = r.selections[i];
    if (b.after_tracking_loss) continue;
    const double truth =
        seq.TrueOverlap(static_cast<int>(a.left_frame), static_cast<int>(b.left_frame));
    EXPECT_NEAR(truth, o.target_overlap, o.window_overlap_margin + 1e-9)
        << "selections " << a.left_frame << " -> " << b.left_frame;
    EXPECT_NEAR(b.overlap_prev, truth, estimate_tolerance) << "selection " << b.left_frame;
  }
}

void ExpectSelectionsRecent(const RunResult& r, const SelectOptions& o) {
  for (size_t i = 0; i < r.selections.size(); ++i) {
    if (r.decided_at[i] < 0) continue;
    EXPECT_LT(r.decided_at[i] - r.selections[i].left_frame, o.max_window_frames);
    EXPECT_GE(r.decided_at[i], r.selections[i].left_frame);
  }
}

TEST(PairSelector, SlidingSequenceOverlapsNearTarget) {
  SlidingSequence seq(Spec(120));
  const SelectOptions o;
  const RunResult r = RunSelector(seq, o);
  // 120 frames at 6 px/frame with ~96 px (16 frames) between selections: about 8 selections.
  EXPECT_GE(r.selections.size(), 6u);
  EXPECT_LE(r.selections.size(), 10u);
  // The first frame: its motion agrees with the next ones' from the start.
  EXPECT_EQ(r.selections[0].left_frame, 0);
  ExpectOverlapsNearTarget(seq, r, o, 0.03);
  ExpectSelectionsRecent(r, o);
  EXPECT_EQ(r.stats.frames, 120);
  EXPECT_EQ(r.stats.blurred + r.stats.black + r.stats.frozen, 0);
  EXPECT_EQ(r.stats.tracking_losses, 0);
  EXPECT_EQ(r.stats.selected, static_cast<int64_t>(r.selections.size()));
  for (size_t i = 1; i < r.selections.size(); ++i)
    EXPECT_FALSE(r.selections[i].after_tracking_loss);
}

TEST(PairSelector, HomographyModelAlsoKeepsTheTarget) {
  SlidingSequence seq(Spec(120));
  SelectOptions o;
  o.motion_model = MotionModel::kHomography;
  ExpectOverlapsNearTarget(seq, RunSelector(seq, o), o, 0.03);
}

TEST(PairSelector, OtherTargetOverlap) {
  SlidingSequence seq(Spec(120));
  SelectOptions o;
  o.target_overlap = 0.5;
  const RunResult r = RunSelector(seq, o);
  ExpectOverlapsNearTarget(seq, r, o, 0.03);
  ExpectSelectionsRecent(r, o);
}

TEST(PairSelector, PicksTheSharpestFrameOfTheWindow) {
  SequenceSpec spec = Spec(100);
  // Every frame is slightly soft except every seventh (not soft enough to count as blurred).
  for (int f = 0; f < spec.frames; ++f) {
    if (f % 7 != 3) spec.blur_left_sigma[f] = spec.blur_right_sigma[f] = 0.7;
  }
  SlidingSequence seq(spec);
  const SelectOptions o;
  const RunResult r = RunSelector(seq, o);
  EXPECT_EQ(r.stats.blurred, 0);
  ASSERT_GE(r.selections.size(), 4u);
  for (size_t i = 1; i < r.selections.size(); ++i) {
    EXPECT_EQ(r.selections[i].left_frame % 7, 3) << "selection " << r.selections[i].left_frame;
  }
}

TEST(PairSelector, NeverSelectsBlurredFramesAndReportsStretches) {
  SequenceSpec spec = Spec(110);
  // A left blur stretch over the whole first window, and a right-camera one later.
  for (int f = 8; f <= 29; ++f) spec.blur_left_sigma[f] = 3.0;
  for (int f = 70; f <= 84; ++f) spec.blur_right_sigma[f] = 3.0;
  SlidingSequence seq(spec);
  const SelectOptions o;
  const RunResult r = RunSelector(seq, o);
  for (int f = 0; f < spec.frames; ++f) {
    const bool blurred = (f >= 8 && f <= 29) || (f >= 70 && f <= 84);
    EXPECT_EQ(r.flags[f] == FrameFlag::kBlurred, blurred) << "frame " << f;
  }
  for (const Selection& s : r.selections) {
    EXPECT_FALSE((s.left_frame >= 8 && s.left_frame <= 29) ||
                 (s.left_frame >= 70 && s.left_frame <= 84))
        << s.left_frame;
    EXPECT_GE(s.relative_sharpness, o.blur_ratio);
  }
  EXPECT_EQ(r.stats.blurred, 22 + 15);
  ASSERT_EQ(r.stats.stretches.size(), 2u);
  EXPECT_EQ(r.stats.stretches[0].first_frame, 8);
  EXPECT_EQ(r.stats.stretches[0].last_frame, 29);
  EXPECT_EQ(r.stats.stretches[1].first_frame, 70);
  EXPECT_EQ(r.stats.stretches[1].last_frame, 84);
  EXPECT_EQ(r.stats.stretches[1].flag, FrameFlag::kBlurred);
  // The stretch covers the whole first window: the next good frame past the guard (30 + 3) is
  // taken, its overlap measured through the blurred frames.
  ASSERT_GE(r.selections.size(), 2u);
  const int next_good = 30 + o.blur_guard_frames;
  EXPECT_EQ(r.selections[1].left_frame, next_good);
  EXPECT_EQ(r.stats.jerky, 0);
  EXPECT_FALSE(r.selections[1].after_tracking_loss);
  EXPECT_NEAR(r.selections[1].overlap_prev, seq.TrueOverlap(0, next_good), 0.03);
  EXPECT_LT(r.selections[1].overlap_prev, o.target_overlap - o.window_overlap_margin);
  ExpectSelectionsRecent(r, o);
}

// A shake without visible blur (as in noisy, snowy water, where sharpness does not drop): a
// sin^2 bump of the camera position whose image speed peaks at 4 px per frame on top of the
// steady 6. The motion cue flags its fast frames, the guard keeps the slow ones at its ends and
// turning point out of the selection, and nothing else is flagged.
TEST(PairSelector, ShakeIsFlaggedByMotionAndNoFrameNearItIsSelected) {
  SequenceSpec spec = Spec(140);
  const int first = 50, count = 12;
  const double peak_px_per_frame = 4;
  const double amplitude = peak_px_per_frame * count / M_PI;
  for (int f = first; f < first + count; ++f) {
    const double s = std::sin(M_PI * (f - first + 0.5) / count);
    spec.shake_px[f] = {0.6 * amplitude * s * s, 0.8 * amplitude * s * s};
  }
  SlidingSequence seq(spec);
  const SelectOptions o;
  const RunResult r = RunSelector(seq, o);
  EXPECT_GE(r.stats.jerky, 6);
  EXPECT_EQ(r.stats.jerky, r.stats.blurred);
  for (int f = 0; f < spec.frames; ++f) {
    if (f < first || f >= first + count) {
      EXPECT_NE(r.flags[f], FrameFlag::kBlurred) << "frame " << f;
    }
  }
  ASSERT_GE(r.selections.size(), 6u);
  for (const Selection& s : r.selections) {
    EXPECT_FALSE(s.left_frame >= first && s.left_frame < first + count) << s.left_frame;
  }
  ExpectSelectionsRecent(r, o);

  // Without the cue the shake goes unnoticed and a pair is selected in it.
  SelectOptions off = o;
  off.max_motion_jerk_px_per_s = 0;
  const RunResult r_off = RunSelector(seq, off);
  EXPECT_EQ(r_off.stats.blurred, 0);
  EXPECT_TRUE(std::any_of(
      r_off.selections.begin(), r_off.selections.end(),
      [&](const Selection& s) { return s.left_frame >= first && s.left_frame < first + count; }));
}

// The diver slows down for good half way (turbid seeds 80-84: the motion drifts away from the
// reference over a second or two), with every 5th motion nearer the old speed, so that no run of
// jerky motions lasts half a reference. The old rule flags most frames from then on and leaves
// no pair for the rest of the dive; the new steady motion becomes the reference instead.
TEST(PairSelector, ANewSteadyMotionBecomesTheReference) {
  SequenceSpec spec = Spec(170);
  const int change = 60;
  double slowed = 0;
  for (int f = change; f < spec.frames; ++f) {
    slowed -= (f - change) % 5 == 4 ? 0.6 : 1.6;  // px per frame slower than 6
    spec.shake_px[f] = {slowed, 0};
  }
  SlidingSequence seq(spec);
  SelectOptions old_rule;
  old_rule.motion_change_frames = 0;
  const RunResult r_old = RunSelector(seq, old_rule);
  SelectOptions o;
  o.motion_change_frames = 8;
  const RunResult r = RunSelector(seq, o);
  for (int f = 0; f < change; ++f) {
    EXPECT_NE(r.flags[f], FrameFlag::kBlurred) << "frame " << f;
    EXPECT_NE(r_old.flags[f], FrameFlag::kBlurred) << "frame " << f;
  }
  const auto longest_gap = [](const RunResult& run) {
    int64_t gap = 0;
    for (size_t i = 1; i < run.selections.size(); ++i)
      gap = std::max(gap, run.selections[i].left_frame - run.selections[i - 1].left_frame);
    return gap;
  };
  // Old rule: flagged on and off from the change on, and a gap of over 2 s without a pair (too
  // far for registration in turbid water).
  EXPECT_GE(r_old.stats.jerky, 60);
  EXPECT_GT(longest_gap(r_old), 60);
  // New rule: the motions of the change's first frames, then the new speed is the reference.
  EXPECT_LE(r.stats.jerky, o.motion_change_frames);
  EXPECT_LE(longest_gap(r), o.max_window_frames);
  ASSERT_FALSE(r.selections.empty());
  EXPECT_GT(r.selections.back().left_frame, spec.frames - 30);
  ExpectSelectionsRecent(r, o);
}

// A sway at the very start, before the cue has a reference (turbid seed 78's first 15 frames).
SequenceSpec StartsInASway(int frames, int sway_frames) {
  SequenceSpec spec = Spec(frames);
  const double amplitude = 4.0 * sway_frames / M_PI;  // peak 4 px/frame
  for (int f = 0; f < sway_frames; ++f) {
    const double s = std::sin(M_PI * (f + 0.5) / sway_frames);
    spec.shake_px[f] = {0.6 * amplitude * s * s, 0.8 * amplitude * s * s};
  }
  return spec;
}

// The first frame from which every frame-to-frame motion stays within the jerk threshold of the
// dive's own motion: where the shake is over.
int CalmFrom(const SequenceSpec& spec, const SelectOptions& o) {
  const double max_jerk_px = o.max_motion_jerk_px_per_s / spec.fps;
  const auto shake = [&](int f) {
    const auto it = spec.shake_px.find(f);
    return it == spec.shake_px.end() ? cv::Point2d() : it->second;
  };
  int calm = 0;
  for (int f = 0; f + 1 < spec.frames; ++f) {
    if (cv::norm(shake(f + 1) - shake(f)) > max_jerk_px) calm = f + 1;
  }
  return calm;
}

TEST(PairSelector, FirstPairWaitsUntilTheMotionCueHasSettled) {
  const int sway = 14;
  const SequenceSpec spec = StartsInASway(120, sway);
  SlidingSequence seq(spec);
  const SelectOptions o;
  const int calm = CalmFrom(spec, o);
  ASSERT_GT(calm, sway / 2);
  ASSERT_LE(calm, sway);
  const RunResult r = RunSelector(seq, o);
  ASSERT_GE(r.selections.size(), 4u);
  // Not on the sway's last jerky frame either, nor within the blur guard after it.
  EXPECT_GT(r.selections[0].left_frame, calm + o.blur_guard_frames) << "first pair in the sway";
  EXPECT_LE(r.selections[0].left_frame, sway + o.motion_settle_frames + o.blur_guard_frames);
  for (const Selection& s : r.selections) EXPECT_GE(s.left_frame, calm) << s.left_frame;
  ExpectSelectionsRecent(r, o);

  // Judging as soon as 5 motions are in, the sway's own motions become the reference and the
  // first pair lies in it.
  SelectOptions no_wait = o;
  no_wait.motion_settle_max_frames = 0;
  const RunResult r_no_wait = RunSelector(seq, no_wait);
  ASSERT_FALSE(r_no_wait.selections.empty());
  EXPECT_LT(r_no_wait.selections[0].left_frame, calm);
}

TEST(PairSelector, FirstPairIsTakenWhenTheCueCannotSettle) {
  // 30 agreeing motions cannot come within 10 frames: after motion_settle_max_frames trackable
  // frames the cue judges anyway and the first pair is taken.
  SlidingSequence seq(Spec(100));
  SelectOptions o;
  o.motion_settle_frames = 30;
  o.motion_settle_max_frames = 10;
  const RunResult r = RunSelector(seq, o);
  ASSERT_FALSE(r.selections.empty());
  EXPECT_EQ(r.selections[0].left_frame, 9);
  ExpectOverlapsNearTarget(seq, r, o, 0.03);

  // A stream that ends before the cue settles still gets its pair: its sharpest buffered frame.
  SlidingSequence short_seq(Spec(6));
  const RunResult r_short = RunSelector(short_seq, SelectOptions());
  ASSERT_EQ(r_short.selections.size(), 1u);
  EXPECT_EQ(r_short.selections[0].overlap_prev, 1.0);
}

TEST(PairSelector, BlackAndFrozenFramesAreNeverSelected) {
  SequenceSpec spec = Spec(100);
  spec.black = {{20, 24}};
  spec.frozen = {{60, 65}};
  SlidingSequence seq(spec);
  const SelectOptions o;
  const RunResult r = RunSelector(seq, o);
  for (const Selection& s : r.selections) {
    EXPECT_FALSE(s.left_frame >= 20 && s.left_frame <= 24) << s.left_frame;
    EXPECT_FALSE(s.left_frame >= 60 && s.left_frame <= 65) << s.left_frame;
  }
  EXPECT_EQ(r.stats.black, 5);
  EXPECT_EQ(r.stats.frozen, 6);
  EXPECT_EQ(r.stats.blurred, 0);
  ASSERT_EQ(r.stats.stretches.size(), 2u);
  EXPECT_EQ(r.stats.stretches[0].flag, FrameFlag::kBlack);
  EXPECT_EQ(r.stats.stretches[0].first_frame, 20);
  EXPECT_EQ(r.stats.stretches[0].last_frame, 24);
  EXPECT_EQ(r.stats.stretches[1].flag, FrameFlag::kFrozen);
  EXPECT_EQ(r.stats.stretches[1].first_frame, 60);
  EXPECT_EQ(r.stats.stretches[1].last_frame, 65);
  // Short gaps are tracked across.
  EXPECT_EQ(r.stats.tracking_losses, 0);
  ExpectOverlapsNearTarget(seq, r, o, 0.03);

  const nlohmann::json j = r.stats.ToJson();
  EXPECT_EQ(j["black"], 5);
  EXPECT_EQ(j["stretches"][1]["flag"], "frozen");
  EXPECT_EQ(j["stretches"][1]["first_frame"], 60);
}

TEST(PairSelector, LongBlackStretchLosesTrackingAndRestarts) {
  SequenceSpec spec = Spec(130);
  spec.black = {{40, 99}};  // 360 px of motion in the dark: no overlap left
  SlidingSequence seq(spec);
  const SelectOptions o;
  const RunResult r = RunSelector(seq, o);
  auto it = std::find_if(r.selections.begin(), r.selections.end(),
                         [](const Selection& s) { return s.left_frame >= 40; });
  ASSERT_NE(it, r.selections.end());
  EXPECT_EQ(it->left_frame, 100);
  EXPECT_TRUE(it->after_tracking_loss);
  EXPECT_EQ(it->overlap_prev, 0.0);
  EXPECT_GE(r.stats.tracking_losses, 1);
  EXPECT_EQ(r.stats.black, 60);
  // After the restart the target is held again.
  ExpectOverlapsNearTarget(seq, r, o, 0.03);
}

TEST(PairSelector, UniformHazeStaysSelectable) {
  SequenceSpec spec = Spec(100);
  for (int f = 0; f < spec.frames; ++f) spec.contrast[f] = 0.25;
  SlidingSequence hazy(spec);
  SlidingSequence clear(Spec(100));
  const SelectOptions o;
  const RunResult r = RunSelector(hazy, o);
  const RunResult c = RunSelector(clear, o);
  EXPECT_EQ(r.stats.blurred, 0);
  EXPECT_NEAR(static_cast<double>(r.selections.size()), static_cast<double>(c.selections.size()),
              1);
  ExpectOverlapsNearTarget(hazy, r, o, 0.05);
}

TEST(PairSelector, RunningLevelFollowsIncreasingTurbidity) {
  // Contrast falls from 1 to 0.5 over 5 s: the Laplacian variance drops about four-fold, far
  // below blur_ratio of the first frames, yet no frame reads as blurred. (A 1.5 s level keeps
  // the test short; the default 3 s follows the same drop over 10 s.)
  SequenceSpec spec = Spec(150);
  for (int f = 0; f < spec.frames; ++f) spec.contrast[f] = 1.0 - 0.5 * f / (spec.frames - 1);
  SlidingSequence seq(spec);
  SelectOptions o;
  o.running_level_s = 1.5;
  const RunResult r = RunSelector(seq, o);
  EXPECT_EQ(r.stats.blurred, 0);
  EXPECT_LT(r.selections.back().sharpness_left, o.blur_ratio * r.selections[0].sharpness_left);
  ExpectOverlapsNearTarget(seq, r, o, 0.05);
  // Control: with a level that barely moves, the late hazy frames do read as blurred.
  SelectOptions frozen_level = o;
  frozen_level.running_level_s = 1000;
  SlidingSequence again(spec);
  EXPECT_GT(RunSelector(again, frozen_level).stats.blurred, 30);
}

TEST(PairSelector, RejectsBadObservations) {
  PairSelector selector{SelectOptions()};
  SlidingSequence seq(Spec(3));
  FrameObservation a = seq.Frame(1);
  selector.Push(a);
  FrameObservation older = seq.Frame(0);
  EXPECT_THROW(selector.Push(older), InputError);
  FrameObservation colour = seq.Frame(2);
  cv::cvtColor(colour.left_small, colour.left_small, cv::COLOR_GRAY2BGR);
  EXPECT_THROW(selector.Push(colour), InputError);
  FrameObservation small = seq.Frame(2);
  cv::resize(small.left_small, small.left_small, cv::Size(160, 120));
  cv::resize(small.right_small, small.right_small, cv::Size(160, 120));
  EXPECT_THROW(selector.Push(small), InputError);
}

TEST(PairSelector, WaitForTheCueDoesNotMoveTheNextPairs) {
  // Tracking lost every few frames, as in turbid water (noise, and a tracker that needs 90 % of
  // its corners): most pairs are "next good" frames after a loss. A first pair that waits longer
  // for the cue (12 agreeing motions instead of 8) is decided later, with the losses after it
  // among the buffered frames; they restart where they would have live, so every pair is the same.
  SequenceSpec spec = StartsInASway(120, 14);
  spec.noise_sigma = 15;
  SlidingSequence seq(spec);
  SelectOptions o;
  o.min_tracked_points = o.max_track_points * 9 / 10;
  SelectOptions longer = o;
  longer.motion_settle_frames = 12;
  const RunResult r = RunSelector(seq, o);
  const RunResult r_longer = RunSelector(seq, longer);
  ASSERT_GE(r.stats.tracking_losses, 10);
  ASSERT_GE(r.selections.size(), 10u);
  ASSERT_EQ(r_longer.selections.size(), r.selections.size());
  EXPECT_GT(r_longer.decided_at[0], r.decided_at[0]);
  // The second pair was buffered when the first was decided, and is selected at once.
  EXPECT_EQ(r_longer.decided_at[1], r_longer.decided_at[0]);
  for (size_t i = 0; i < r.selections.size(); ++i) {
    EXPECT_EQ(r_longer.selections[i].left_frame, r.selections[i].left_frame) << i;
  }
}

}  // namespace
}  // namespace reefmesh
