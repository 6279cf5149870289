#include "calib/view_selection.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "util/check.h"

namespace reefmesh {

Status ViewSelectionOptions::Check() const {
  return FirstError({CheckAtLeast("max_views", max_views, 1),
                     CheckPositive("max_edge_width_px", max_edge_width_px),
                     CheckAtLeast("position_weight", position_weight, 0.0),
                     CheckAtLeast("size_weight", size_weight, 0.0),
                     CheckAtLeast("tilt_weight", tilt_weight, 0.0)});
}

std::vector<size_t> SelectViews(const std::vector<ViewCandidate>& candidates,
                                const ViewSelectionOptions& options) {
  options.Check().WithPrefix("selection.").ThrowIfInvalid();
  const std::array<double, 5> weights = {options.position_weight, options.position_weight,
                                         options.size_weight, options.tilt_weight,
                                         options.tilt_weight};
  const auto distance = [&](const BoardPoseSignature& a, const BoardPoseSignature& b) {
    double d2 = 0;
    for (size_t k = 0; k < a.size(); ++k) d2 += weights[k] * (a[k] - b[k]) * (a[k] - b[k]);
    return std::sqrt(d2);
  };

  std::vector<size_t> sharp;
  for (size_t i = 0; i < candidates.size(); ++i) {
    if (candidates[i].edge_width_px <= options.max_edge_width_px) sharp.push_back(i);
  }
  std::vector<size_t> chosen;
  if (sharp.empty()) return chosen;
  // Nearest chosen view per sharp candidate; the next pick is the one farthest from all chosen,
  // the sharper one on ties.
  std::vector<double> nearest(sharp.size(), std::numeric_limits<double>::infinity());
  size_t pick = *std::min_element(sharp.begin(), sharp.end(), [&](size_t a, size_t b) {
    return candidates[a].edge_width_px < candidates[b].edge_width_px;
  });
  while (true) {
    chosen.push_back(pick);
    if (static_cast<int>(chosen.size()) >= options.max_views) break;
    double best = 0;
    size_t best_index = candidates.size();
    for (size_t k = 0; k < sharp.size(); ++k) {
      const size_t i = sharp[k];
      nearest[k] =
          std::min(nearest[k], distance(candidates[i].signature, candidates[pick].signature));
      const bool better =
          nearest[k] > best || (nearest[k] == best && best_index < candidates.size() &&
                                candidates[i].edge_width_px < candidates[best_index].edge_width_px);
      if (nearest[k] > 0 && better) {
        best = nearest[k];
        best_index = i;
      }
    }
    if (best_index == candidates.size()) break;  // only duplicates of chosen views remain
    pick = best_index;
  }
  return chosen;
}

}  // namespace reefmesh
