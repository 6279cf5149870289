#include "calib/view_selection.h"

#include <gtest/gtest.h>

#include <set>

namespace reefmesh {
namespace {

ViewCandidate Candidate(int id, double x, double y, double edge) {
  ViewCandidate c;
  c.view.name = "frame " + std::to_string(id);
  c.edge_width_px = edge;
  c.signature = {x, y, 0.3, 0.0, 0.0};
  return c;
}

TEST(ViewSelectionTest, SpreadsOverTheImageAndSkipsBlurredViews) {
  // Four clusters of near-identical views (a diver holding the board still), one blurred view
  // far from all of them.
  std::vector<ViewCandidate> c;
  int id = 0;
  for (auto [x, y] : {std::pair{0.2, 0.2}, {0.8, 0.2}, {0.2, 0.8}, {0.8, 0.8}}) {
    for (int k = 0; k < 10; ++k) c.push_back(Candidate(id++, x + 0.001 * k, y, 2.0 + 0.01 * k));
  }
  c.push_back(Candidate(id++, 0.5, 0.5, 9.0));
  ViewSelectionOptions options;
  options.max_views = 4;
  const std::vector<size_t> chosen = SelectViews(c, options);
  ASSERT_EQ(chosen.size(), 4u);
  std::set<size_t> clusters;
  for (size_t i : chosen) {
    ASSERT_LT(i, 40u);  // never the blurred one
    clusters.insert(i / 10);
  }
  EXPECT_EQ(clusters.size(), 4u);
  EXPECT_EQ(chosen[0], 0u);  // starts with the sharpest
}

TEST(ViewSelectionTest, DuplicatesAreNotPickedTwice) {
  std::vector<ViewCandidate> c(5, Candidate(0, 0.5, 0.5, 2.0));
  EXPECT_EQ(SelectViews(c, ViewSelectionOptions{}).size(), 1u);
  EXPECT_TRUE(SelectViews({}, ViewSelectionOptions{}).empty());
}

TEST(ViewSelectionTest, BadOptionsAreAnInputError) {
  ViewSelectionOptions options;
  options.max_views = 0;
  EXPECT_THROW(SelectViews({}, options), InputError);
}

}  // namespace
}  // namespace reefmesh
