#pragma once
// Point-to-plane ICP of reconstruction vertices onto the true surface, for reconstructions that
// are not in the frame of their first pose.
//
// Each iteration pairs every (sampled) vertex with its nearest surface point, keeps the pairs
// within max_correspondence_m and of those the closest inlier_fraction, and solves the
// linearised point-to-plane least squares for a rotation, translation and (model similarity)
// scale about the centroid. Minimum-norm solutions keep directions the surface does not
// constrain (sliding along a flat seafloor) where they are.

#include <Eigen/Core>
#include <array>
#include <span>
#include <vector>

#include "eval/height_surface.h"
#include "eval/similarity.h"
#include "util/enum.h"
#include "util/status.h"

namespace reefmesh {

enum class IcpModel { kRigid, kSimilarity };
constexpr std::array<EnumName<IcpModel>, 2> kIcpModelNames{{
    {IcpModel::kRigid, "rigid"},
    {IcpModel::kSimilarity, "similarity"},
}};
constexpr std::span<const EnumName<IcpModel>> EnumNames(IcpModel) { return kIcpModelNames; }

struct IcpOptions {
  // Transform fitted: rigid, or similarity (rigid plus a global scale).
  IcpModel model = IcpModel::kRigid;
  // Iteration limit, >= 1.
  int max_iterations = 100;
  // Pairs farther apart than this are ignored, metres, > 0.
  double max_correspondence_m = 0.2;
  // Share of the remaining pairs kept, the closest first, in (0, 1] (trims outliers).
  double inlier_fraction = 0.9;
  // Stop when an iteration moves no vertex by more than this, metres, > 0.
  double convergence_m = 1e-7;
  // Vertices used for fitting, evenly strided from the file order, >= 10.
  int max_points = 20000;

  Status Check() const;
  template <typename V>
  void Visit(V& v) {
    v("model", model);
    v("max_iterations", max_iterations);
    v("max_correspondence_m", max_correspondence_m);
    v("inlier_fraction", inlier_fraction);
    v("convergence_m", convergence_m);
    v("max_points", max_points);
  }
};

struct IcpResult {
  Similarity3 world_from_recon;
  int iterations = 0;
  bool converged = false;
  int pairs_used = 0;      // in the last iteration
  double pair_rms_mm = 0;  // point-to-surface RMS of those pairs after the fit
};

// Starts from `initial` (world_from_recon). Throws InputError when fewer pairs than unknowns
// lie within max_correspondence_m.
IcpResult AlignToSurface(const std::vector<Eigen::Vector3d>& vertices_recon,
                         const HeightSurface& surface, const Similarity3& initial,
                         const IcpOptions& options);

}  // namespace reefmesh
