// The acceptance test of the evaluation: from the Dexter 1 ground truth and the htrack tracker's
// output on it (../shared/data/dexter1), reproduce the per-frame fingertip errors htrack's authors
// published (htrack_errors_all.txt). A second implementation's numbers, on real data.
#include <gtest/gtest.h>

#include <fstream>
#include <sstream>

#include "eval/evaluation.h"
#include "io/pos3d.h"
#include "io/poses_csv.h"
#include "test_data.h"

namespace handtrack {
namespace {

// The order of htrack_errors_all.txt.
const char* const kSequences[] = {"adbadd", "flexex1", "pinch", "fingercount", "tigergrasp", "fingerwave", "random"};

struct Concatenated {
  std::vector<SiteFrame> gt, htrack;
};

// Each sequence cut to the htrack length (htrack stops a few frames early on some), then joined.
Concatenated LoadAll(const std::string& data) {
  Concatenated all;
  for (const char* seq : kSequences) {
    const std::vector<SiteFrame> gt = ReadPos3D(data + "/dexter1/" + seq + ".Pos3D.txt");
    const std::vector<SiteFrame> h = ReadPoseSites(data + "/dexter1/" + seq + ".htrack.txt");
    EXPECT_LE(h.size(), gt.size()) << seq;
    all.gt.insert(all.gt.end(), gt.begin(), gt.begin() + std::min(gt.size(), h.size()));
    all.htrack.insert(all.htrack.end(), h.begin(), h.end());
  }
  return all;
}

std::vector<std::array<double, kNumFingers>> LoadPublished(const std::string& path) {
  std::ifstream in(path);
  std::vector<std::array<double, kNumFingers>> rows;
  std::string line;
  while (std::getline(in, line)) {
    std::istringstream s(line);
    std::array<double, kNumFingers> row;
    for (double& v : row) s >> v;
    if (s) rows.push_back(row);
  }
  return rows;
}

EvalOptions PeerOptions(bool flip_x) {
  EvalOptions options;
  options.flip_x = flip_x;
  options.scored = FingertipsOnly();
  return options;
}

TEST(PeerCheck, FirstLineNeedsTheFlippedXAxis) {
  HANDTRACK_SKIP_WITHOUT_DATA(data);
  const Concatenated all = LoadAll(data);
  const double published[kNumFingers] = {8.9440, 6.3774, 8.0143, 6.6162, 7.8277};
  const FrameError flipped = FrameErrors(all.gt[0], all.htrack[0], PeerOptions(true));
  const FrameError straight = FrameErrors(all.gt[0], all.htrack[0], PeerOptions(false));
  for (int f = 0; f < kNumFingers; ++f) {
    EXPECT_NEAR(flipped.error_mm[f], published[f], 1e-3) << kSiteNames[f];
    EXPECT_GT(std::abs(straight.error_mm[f] - published[f]), 10.0) << kSiteNames[f];
  }
}

TEST(PeerCheck, ReproducesHtrackErrorsAllOverEveryValidPoint) {
  HANDTRACK_SKIP_WITHOUT_DATA(data);
  const Concatenated all = LoadAll(data);
  const auto published = LoadPublished(data + "/dexter1/htrack_errors_all.txt");
  ASSERT_EQ(published.size(), 3155u);
  ASSERT_EQ(all.gt.size(), 3155u);
  ASSERT_EQ(all.htrack.size(), 3155u);

  double max_diff = 0;
  int compared = 0, masked = 0;
  for (size_t i = 0; i < all.gt.size(); ++i) {
    const FrameError e = FrameErrors(all.gt[i], all.htrack[i], PeerOptions(true));
    for (int f = 0; f < kNumFingers; ++f) {
      if (!all.gt[i].valid[f]) {
        // The published file keeps the 3.2001e+007 marker's distance there: mask it.
        EXPECT_GT(published[i][f], 1e6) << "frame " << i << " " << kSiteNames[f];
        ++masked;
        continue;
      }
      ASSERT_TRUE(e.valid[f]);
      max_diff = std::max(max_diff, std::abs(e.error_mm[f] - published[i][f]));
      ++compared;
    }
  }
  EXPECT_LE(max_diff, 1e-3);
  EXPECT_EQ(compared + masked, 3155 * 5);
  const EvalReport report = Evaluate(all.gt, all.htrack, PeerOptions(true));
  EXPECT_EQ(report.points, compared);
  EXPECT_NEAR(report.mean_point_error_mm, 9.50, 0.005);
  EXPECT_TRUE(report.warning.empty());
  std::cout << "[ peer     ] " << compared << " points compared, " << masked << " masked, max |diff| "
            << max_diff << " mm, mean point error " << report.mean_point_error_mm << " mm, mean error "
            << report.mean_error_mm << " mm over " << report.frames_with_points << " frames\n";
}

}  // namespace
}  // namespace handtrack
