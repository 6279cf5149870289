#pragma once
// Scoring of a reconstruction of a synthetic dive against its ground truth (docs/eval.md).
//
// The reconstruction frame is the left camera of the first trajectory pose (frame 0 without a
// trajectory). With align none it is mapped to the world by that frame's true pose, without any
// fitting; with align icp that mapping is only the starting point of an ICP onto the surface.

#include <Eigen/Core>
#include <array>
#include <optional>
#include <span>
#include <vector>

#include "eval/accuracy.h"
#include "eval/completeness.h"
#include "eval/height_surface.h"
#include "eval/icp.h"
#include "eval/similarity.h"
#include "eval/trajectory_error.h"
#include "io/calibration.h"
#include "io/dive_gt.h"
#include "util/enum.h"
#include "util/status.h"

namespace reefmesh {

enum class EvalAlign { kNone, kIcp };
constexpr std::array<EnumName<EvalAlign>, 2> kEvalAlignNames{{
    {EvalAlign::kNone, "none"},
    {EvalAlign::kIcp, "icp"},
}};
constexpr std::span<const EnumName<EvalAlign>> EnumNames(EvalAlign) { return kEvalAlignNames; }

struct EvalOptions {
  // How the reconstruction frame is mapped to the world: none (its first pose's true pose) or
  // icp (that, refined by ICP of the vertices onto the true surface).
  EvalAlign align = EvalAlign::kNone;
  // The true surface's piecewise-planar approximation.
  SurfaceOptions surface;
  // Seen-and-covered cells.
  CompletenessOptions completeness;
  // ICP, used with align icp.
  IcpOptions icp;

  Status Check() const;
  template <typename V>
  void Visit(V& v) {
    v("align", align);
    v("surface", surface);
    v("completeness", completeness);
    v("icp", icp);
  }
};

struct EvalReport {
  int first_left_frame = 0;          // the reconstruction frame's left frame
  int last_left_frame = 0;           // completeness uses true poses of frames first..last
  bool first_frame_assumed = false;  // no trajectory: frame 0 and all true frames assumed
  Similarity3 world_from_recon;
  std::optional<IcpResult> icp;
  AccuracyStats accuracy;
  CompletenessStats completeness;
  std::optional<TrajectoryStats> trajectory;
  // Pose of the first trajectory line, which should be the identity.
  double first_pose_offset_mm = 0;
  double first_pose_rotation_deg = 0;
};

// `trajectory` may be null. Throws InputError for options that fail Check(), a trajectory whose
// frames have no true pose, or (without a trajectory) a ground truth without frame 0.
EvalReport Evaluate(const HeightGrid& grid, const std::vector<GtPose>& gt_poses,
                    const StereoCalibration& calibration,
                    const std::vector<Eigen::Vector3d>& vertices_recon,
                    const std::vector<TrajectoryPose>* trajectory, const EvalOptions& options);

}  // namespace reefmesh
