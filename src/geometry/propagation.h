#pragma once
// Match propagation: more stereo points on a rectified pair than descriptors give.
//
// In haze SIFT descriptors of the two views differ too much for the ratio test, so a pair keeps a
// few hundred matches although most of the floor is textured. The kept matches are good seeds:
// they tell the disparity around them. Corners of the rectified left image (Shi-Tomasi) that lie
// between seeds get the disparity of a plane fitted to their nearest seeds (the floor is slanted
// to the cameras), and the same ZNCC search and Lucas-Kanade refinement as the matches
// (subpixel.h) locate them in the right image, stricter in correlation because no descriptor
// vouches for them. Where the seeds do not fit one plane (a depth edge, a wrong seed) the corner
// is left alone. Accepted corners seed the next round, so the matches grow into the gaps.
#include <array>
#include <opencv2/core.hpp>
#include <vector>

#include "geometry/subpixel.h"
#include "util/status.h"

namespace reefmesh {

struct PropagationOptions {
  // Add propagated corner matches to a calibrated pair's points.
  bool enabled = true;
  // Find the corners on the enhanced left image the features were found on (the pair pipeline
  // reads this) instead of the image the sub-pixel stage refines on: in haze it has many more.
  bool on_enhanced = true;
  // Match them (and run the semi-global prior) on the enhanced pair too, instead of the images
  // the sub-pixel stage refines on (the pair pipeline reads this). Off: CLAHE maps the two views
  // differently, as for the sub-pixel stage.
  bool match_on_enhanced = false;
  // Most corners taken from the rectified left image (strongest first).
  int max_corners = 6000;
  // Corner quality relative to the strongest corner (cv::goodFeaturesToTrack qualityLevel).
  double corner_quality = 0.01;
  // Least distance between corners, and from a corner to a seed, pixels.
  double min_distance_px = 4.0;
  // Nearest seeds that predict a corner's disparity.
  int seed_count = 6;
  // Farthest seed used, pixels: beyond it the floor may have changed depth.
  double max_seed_distance_px = 40.0;
  // Largest residual of a seed from the plane fitted to the seeds, pixels; more means a depth
  // edge or a wrong seed, and the corner is skipped.
  double max_seed_residual_px = 0.5;
  // Steepest disparity plane accepted, |d disparity / d pixel| along x and y: steeper is a depth
  // edge between the seeds, not a floor (filters.max_disparity_gradient's limit).
  double max_disparity_gradient = 0.3;
  // Whole-pixel search either side of the predicted disparity.
  int search_radius_px = 2;
  // Growing rounds: the corners accepted in one round seed the next.
  int rounds = 3;
  // Lowest ZNCC of a propagated match at its refined disparity, in [-1, 1].
  double min_zncc = 0.9;
  // Largest distance of the refined disparity from the prediction, pixels.
  double max_prediction_error_px = 0.5;
  // Left-right check: the right point, refined back against the left image, must land within
  // this of the left point, pixels (< 0: no check).
  double max_left_right_difference_px = 0.5;
  // Shear the right window by the predicted disparity's slope (of the seed plane or the
  // semi-global plane): on a floor seen obliquely the disparity changes by a few pixels over a
  // window, and an unsheared window no longer correlates.
  bool shear_windows = true;
  // Corners no seed plane predicts (too few seeds near, a depth edge between them) take the
  // disparity of semi-global matching (cv::StereoSGBM) of the rectified pair instead: seeds are
  // sparse where descriptors fail, which is where propagation is needed most.
  bool sgbm_prior = true;
  // The semi-global matching runs at most this wide, pixels (the pair is scaled down to it).
  int sgbm_max_width_px = 640;
  // The seeds' 2nd-98th percentile disparities widened by this fraction either way: the range
  // the semi-global matching searches and the uniqueness check scans.
  double disparity_range_margin = 0.3;
  // Largest distance of the refined disparity from the semi-global one, pixels: it is coarser
  // than a seed plane's (matched at a reduced resolution, in whole pixels there).
  double sgbm_max_prediction_error_px = 1.0;
  // The semi-global disparities over the refinement window must all be matched and lie within
  // this of the plane through them, pixels of the matching resolution (where its noise lives):
  // a depth edge or an occlusion fails.
  double sgbm_max_plane_residual_px = 0.5;
  // Semi-global matching's blocks carry a foreground's disparity a few pixels onto the
  // background beside it, where the window's plane still fits: its matched disparities this many
  // pixels (of the matching resolution) around the window must also lie within
  // sgbm_edge_max_residual_px of the plane (unmatched ones there are flat texture, allowed).
  int sgbm_edge_margin_px = 2;
  double sgbm_edge_max_residual_px = 2.0;
  // A match the semi-global prior predicted must correlate better than at every other whole
  // disparity of that range (farther than search_radius_px from it) by this much ZNCC: on a
  // repeated pattern (a chessboard, regular coral) semi-global matching can settle one period
  // off, and no seed is near to vouch for it (< 0: no check).
  double min_uniqueness_margin = 0.05;

  Status Check() const;
  template <typename V>
  void Visit(V& v) {
    v("enabled", enabled);
    v("on_enhanced", on_enhanced);
    v("match_on_enhanced", match_on_enhanced);
    v("max_corners", max_corners);
    v("corner_quality", corner_quality);
    v("min_distance_px", min_distance_px);
    v("seed_count", seed_count);
    v("max_seed_distance_px", max_seed_distance_px);
    v("max_seed_residual_px", max_seed_residual_px);
    v("max_disparity_gradient", max_disparity_gradient);
    v("search_radius_px", search_radius_px);
    v("rounds", rounds);
    v("min_zncc", min_zncc);
    v("max_prediction_error_px", max_prediction_error_px);
    v("max_left_right_difference_px", max_left_right_difference_px);
    v("shear_windows", shear_windows);
    v("sgbm_prior", sgbm_prior);
    v("sgbm_max_width_px", sgbm_max_width_px);
    v("disparity_range_margin", disparity_range_margin);
    v("sgbm_max_prediction_error_px", sgbm_max_prediction_error_px);
    v("sgbm_max_plane_residual_px", sgbm_max_plane_residual_px);
    v("sgbm_edge_margin_px", sgbm_edge_margin_px);
    v("sgbm_edge_max_residual_px", sgbm_edge_max_residual_px);
    v("min_uniqueness_margin", min_uniqueness_margin);
  }
};

// One propagated match in rectified pixels: the right point is (x - disparity_px,
// y + vertical_offset_px).
struct PropagatedMatch {
  cv::Point2d left_rect;
  double disparity_px = 0.0;
  double vertical_offset_px = 0.0;
  double zncc = 0.0;
};

struct PropagationResult {
  int corners = 0;         // corners found away from the seeds
  int predicted = 0;       // of those, with seeds near enough that fit a plane (in any round)
  int sgbm_predicted = 0;  // of the others, with a semi-global disparity (sgbm_prior)
  int sgbm_matches = 0;    // matches among those
  int not_unique = 0;      // SGBM-predicted corners refined and consistent, but as good elsewhere
  // Predicted corners the refinement rejected, by SubpixelStatus (kRefined: refined, but farther
  // than max_prediction_error_px from the prediction or failing the left-right check).
  std::array<int, kSubpixelStatusNames.size()> rejected{};
  std::vector<PropagatedMatch> matches;
};

// `seed_left_rect` / `seed_disparity_px`: the pair's kept (refined) matches in rectified
// pixels. `subpixel` gives the window, the refinement method and the depth-edge check; its
// search radius and min_zncc are replaced by the propagation's. `corner_image`: the rectified
// left image to find corners in (same geometry as pair.left), empty: pair.left. Deterministic.
// Throws InputError for options failing Check() or seed vectors of unequal length.
PropagationResult PropagateMatches(const RectifiedPair& pair,
                                   const std::vector<cv::Point2d>& seed_left_rect,
                                   const std::vector<double>& seed_disparity_px,
                                   const PropagationOptions& options,
                                   const SubpixelOptions& subpixel,
                                   const cv::Mat& corner_image = {});

}  // namespace reefmesh
