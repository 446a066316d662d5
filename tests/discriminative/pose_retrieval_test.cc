// Hypothesise-and-test retrieval (paper Section 5.4): exact cases with the true palm frame, and
// the labelling accuracy and tip error on rendered sequences with the estimated palm frame.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>

#include <opencv2/imgproc.hpp>

#include "discriminative/hand_segmentation.h"
#include "discriminative/palm_frame.h"
#include "discriminative/pose_retrieval.h"
#include "handtrack/error.h"
#include "model/model_io.h"
#include "synthetic_depth.h"

namespace handtrack {
namespace {

// A pose on the databases' grid, seen with the true palm frame: every labelling is found exactly,
// with the candidates given in any order, and a far-away false candidate stays unlabelled.
TEST(PoseRetrievalTest, GridPoseWithTruePalmFrameIsExact) {
  const HandModel model = DefaultHandModel();
  const FingerDatabases dbs = FingerDatabases::Build(model);
  const PoseRetrieval retrieval(model, dbs);
  Pose pose = PalmTowardDepthCamera(model);
  pose[kRz] = 0.3;
  const int entry[kNumFingers] = {100, 700, 1500, 2100, 3000};
  for (int f = 0; f < kNumFingers; ++f) {
    pose.segment<4>(FingerParam(static_cast<Finger>(f))) = dbs.finger(f).poses()[entry[f]];
  }
  HandKinematics kin(model);
  kin.Update(pose);
  const auto sites = kin.Sites();
  const PalmFrame palm = PalmFrameOfPose(model, pose);
  // Candidates: ring, thumb, little, index (middle not seen) and one false one 80 mm in front.
  const std::vector<int> order = {3, 0, 4, 1};
  std::vector<Eigen::Vector3d> candidates;
  for (int f : order) candidates.push_back(sites[f]);
  candidates.push_back(sites[kPalmCentre] - 150 * palm.finger_axis());
  const RetrievalResult r = retrieval.Retrieve(candidates, palm);
  ASSERT_TRUE(r.valid);
  for (size_t c = 0; c < order.size(); ++c) EXPECT_EQ(r.labels[c], order[c]);
  EXPECT_EQ(r.labels[4], -1);
  EXPECT_FALSE(r.fixed[2]);
  EXPECT_NEAR(r.distance, 20.0 / 5, 1e-3);  // four exact tips + one unlabelled (μ) over r = 5
  const auto tips = retrieval.RetrievedTips(r);
  for (int f : order) EXPECT_LT((tips[f] - sites[f]).norm(), 1e-3);
  EXPECT_LT((r.pose.head<6>() - pose.head<6>()).norm(), 1e-9);
  for (int f : order) {
    const int p = FingerParam(static_cast<Finger>(f));
    EXPECT_LT((r.pose.segment<4>(p) - pose.segment<4>(p)).norm(), 1e-9);
  }
}

TEST(PoseRetrievalTest, NoCandidatesOrAllTooFarGiveNoPose) {
  const HandModel model = DefaultHandModel();
  const FingerDatabases dbs = FingerDatabases::Build(model);
  const PoseRetrieval retrieval(model, dbs);
  const PalmFrame palm = PalmFrameOfPose(model, PalmTowardDepthCamera(model));
  EXPECT_FALSE(retrieval.Retrieve({}, palm).valid);
  const RetrievalResult far = retrieval.Retrieve({palm.origin + Eigen::Vector3d(0, 0, -300)}, palm);
  EXPECT_FALSE(far.valid);
  EXPECT_EQ(far.labels, std::vector<int>{-1});
}

// Rendered sequences of all seven motion families (30 frames each, every 2nd pose, seed 5).
// Input: the true 3D tips of the visible fingers plus 3 mm (sigma per axis) of noise, and the palm
// frame, either the one estimated from the rendered depth or the true one. In frames with at
// least three visible fingertips, a frame is labelled right when every candidate gets its own
// finger; a retrieved tip is close when within 10 mm of the truth.
struct RetrievalScore {
  int frames = 0, right = 0, tips = 0, close = 0;
  double error_sum = 0;
  double LabelledRight() const { return frames ? static_cast<double>(right) / frames : 0; }
  double TipsClose() const { return tips ? static_cast<double>(close) / tips : 0; }
};

void Score(const PoseRetrieval& retrieval, const std::vector<Eigen::Vector3d>& candidates,
           const std::vector<int>& truth, const PalmFrame& palm,
           const std::array<Eigen::Vector3d, kNumSites>& sites, const DepthEvidence& depth,
           RetrievalScore* s) {
  const RetrievalResult r = retrieval.Retrieve(candidates, palm, depth);
  ++s->frames;
  s->right += r.valid && r.labels == truth;
  const auto retrieved = retrieval.RetrievedTips(r);
  for (size_t c = 0; c < truth.size(); ++c) {
    if (r.labels[c] < 0) continue;
    const double e = (retrieved[r.labels[c]] - sites[r.labels[c]]).norm();
    ++s->tips;
    s->close += e <= 10.0;
    s->error_sum += e;
  }
}

// What the retrieval is given besides the candidates: nothing (the paper's measure), the depth
// image (the free-space test), or the depth image and the hand's points (and the coverage test).
enum class Evidence { kTipsOnly, kFreeSpace, kCoverage };

// Both palm frames over the same frames.
std::pair<RetrievalScore, RetrievalScore> ScoreRenderedSequences(Evidence evidence, uint64_t seed = 5) {
  const HandModel model = DefaultHandModel();
  const FingerDatabases dbs = FingerDatabases::Build(model);
  const PoseRetrieval retrieval(model, dbs);
  const Camera camera = testing::DepthOnlyRig().cameras[0];
  std::mt19937 rng(11);
  std::normal_distribution<double> noise(0.0, 3.0);
  RetrievalScore estimated, exact;
  for (int m = 0; m < 7; ++m) {
    const MotionKind motion = static_cast<MotionKind>(m);
    PalmFrameEstimator estimator(PalmFrameOptionsForModel(model));
    const int frames_before = estimated.frames, right_before = estimated.right;
    for (const auto& f : testing::RenderMotion(model, motion, 30, seed, /*stride=*/2)) {
      const auto seg = SegmentHand(f.depth_mm, camera);
      const auto palm = seg ? estimator.Estimate(*seg, f.depth_mm, camera) : std::nullopt;
      std::vector<Eigen::Vector3d> candidates;
      std::vector<int> truth;
      for (int k = 0; k < kNumFingers; ++k) {
        if (!f.tip_visible[k]) continue;
        candidates.push_back(f.sites[k] + Eigen::Vector3d(noise(rng), noise(rng), noise(rng)));
        truth.push_back(k);
      }
      if (candidates.size() < 3) continue;
      DepthEvidence depth;
      if (evidence != Evidence::kTipsOnly) depth = {&f.depth_mm, &camera};
      if (evidence == Evidence::kCoverage && seg) depth.hand_points = &seg->points;
      if (palm) Score(retrieval, candidates, truth, *palm, f.sites, depth, &estimated);
      else ++estimated.frames;  // no palm frame: labelled wrong
      Score(retrieval, candidates, truth, PalmFrameOfPose(model, f.pose), f.sites, depth, &exact);
    }
    std::printf("  %-12s estimated palm frame: %d of %d frames labelled right\n",
                MotionName(motion).c_str(), estimated.right - right_before,
                estimated.frames - frames_before);
  }
  const char* const names[] = {"tips only", "free-space test", "free-space and coverage tests"};
  for (const auto* s : {&estimated, &exact}) {
    std::printf("seed %d, %s, %s palm frame: %d frames, labelling right %.1f %%, retrieved tips within "
                "10 mm %.1f %% (mean %.1f mm)\n", static_cast<int>(seed), names[static_cast<int>(evidence)],
                s == &exact ? "true" : "estimated", s->frames, 100 * s->LabelledRight(), 100 * s->TipsClose(),
                s->error_sum / std::max(1, s->tips));
  }
  return {estimated, exact};
}

// The targets, with the estimated palm frame: the labelling right in 95 % of the frames
// with at least three visible tips, the retrieved tips within 10 mm. Measured: 95.6 % labelled
// right, 95.8 % of the retrieved tips within 10 mm (true palm frame: 96.6 % and 97.4 %; with the
// free-space test alone 94.7 % and 95.6 %). What is left, over seeds 3-9 (29 of 816 frames):
// thumb/index swaps with the two tips 13-21 mm apart (11), labels shifted by one finger next to
// a hidden or curled one (counting, fingerwave, flexex1), and middle/ring swaps.
TEST(PoseRetrievalTest, RenderedSequencesMeetTheTargets) {
  const auto [estimated, exact] = ScoreRenderedSequences(Evidence::kCoverage);
  ASSERT_GT(estimated.frames, 150);
  EXPECT_GE(estimated.LabelledRight(), 0.95);
  EXPECT_GE(estimated.TipsClose(), 0.95);
  EXPECT_GE(exact.LabelledRight(), 0.95);
  EXPECT_GE(exact.TipsClose(), 0.96);
}

// The free-space test on the same frames: without the depth image (the paper's measure) the
// labelling is right less often. Measured, estimated / true palm frame: 89.3 % / 93.2 % without,
// 94.7 % / 95.6 % with.
TEST(PoseRetrievalTest, FreeSpaceTestLabelsMoreFramesRight) {
  const auto [estimated_tips, exact_tips] = ScoreRenderedSequences(Evidence::kTipsOnly);
  const auto [estimated, exact] = ScoreRenderedSequences(Evidence::kFreeSpace);
  ASSERT_EQ(estimated.frames, estimated_tips.frames);
  EXPECT_GE(estimated.right, estimated_tips.right + 5);
  EXPECT_GE(exact.right, exact_tips.right + 3);
}

// The coverage test on seeds not used to choose its weight and radius (11-19, estimated palm
// frame). Measured: 969 -> 978 of 1015 frames labelled right (95.5 -> 96.4 %).
TEST(PoseRetrievalTest, CoverageTestLabelsMoreFramesRight) {
  int free_right = 0, coverage_right = 0, frames = 0;
  for (uint64_t seed : {11, 13, 15, 17, 19}) {
    const RetrievalScore free = ScoreRenderedSequences(Evidence::kFreeSpace, seed).first;
    const RetrievalScore coverage = ScoreRenderedSequences(Evidence::kCoverage, seed).first;
    ASSERT_EQ(free.frames, coverage.frames);
    free_right += free.right;
    coverage_right += coverage.right;
    frames += coverage.frames;
  }
  std::printf("seeds 11-19: %d of %d frames right with the free-space test, %d with both tests\n",
              free_right, frames, coverage_right);
  EXPECT_GE(coverage_right, free_right + 5);
  EXPECT_GE(coverage_right, 0.95 * frames);
}

// The palm search spares the look-ups of pairs that cannot pass the early rejection in a shifted
// frame (UnshiftedDistances). Its result must be the one of testing each shifted frame on its own
// (palm_search_mm = 0) and keeping the best by Retrieve's rule: same labels, distance and pose,
// and the same hypotheses counted. Candidates: the visible true tips (3 mm noise) and a false one
// 30 mm beside the first, on rendered fingerwave frames with the estimated palm frame and the
// free-space test (the coverage test's samples are drawn in the unshifted frame only).
TEST(PoseRetrievalTest, PalmSearchEqualsEachShiftOnItsOwn) {
  const HandModel model = DefaultHandModel();
  const FingerDatabases dbs = FingerDatabases::Build(model);
  const PoseRetrieval search(model, dbs);
  RetrievalOptions single_options;
  single_options.palm_search_mm = 0;
  const PoseRetrieval single(model, dbs, single_options);
  const Camera camera = testing::DepthOnlyRig().cameras[0];
  const double step = search.options().palm_search_step_mm;
  std::mt19937 rng(5);
  std::normal_distribution<double> noise(0.0, 3.0);
  PalmFrameEstimator estimator(PalmFrameOptionsForModel(model));
  int compared = 0, labelled = 0;
  for (const auto& f : testing::RenderMotion(model, MotionKind::kFingerWave, 20, /*seed=*/7)) {
    const auto seg = SegmentHand(f.depth_mm, camera);
    const auto palm = seg ? estimator.Estimate(*seg, f.depth_mm, camera) : std::nullopt;
    if (!palm) continue;
    std::vector<Eigen::Vector3d> candidates;
    for (int k = 0; k < kNumFingers; ++k) {
      if (!f.tip_visible[k]) continue;
      candidates.push_back(f.sites[k] + Eigen::Vector3d(noise(rng), noise(rng), noise(rng)));
    }
    if (candidates.empty()) continue;
    candidates.push_back(candidates[0] + 30.0 * palm->x_axis());
    const DepthEvidence depth{&f.depth_mm, &camera};
    const RetrievalResult r = search.Retrieve(candidates, *palm, depth);

    RetrievalResult best;
    double best_shift = 0;
    long hypotheses = 0;
    const auto count = [](const RetrievalResult& x) {
      return std::count_if(x.labels.begin(), x.labels.end(), [](int l) { return l >= 0; });
    };
    for (int i = -1; i <= 1; ++i) {
      for (int j = -1; j <= 1; ++j) {
        PalmFrame shifted = *palm;
        shifted.origin += i * step * palm->x_axis() + j * step * palm->finger_axis();
        const RetrievalResult s = single.Retrieve(candidates, shifted, depth);
        hypotheses += s.hypotheses;
        if (!s.valid) continue;
        const double shift = std::hypot(i, j);
        if (!best.valid || s.distance < best.distance - 1e-9 ||
            (s.distance < best.distance + 1e-9 &&
             (count(s) > count(best) || (count(s) == count(best) && shift < best_shift)))) {
          best = s;
          best_shift = shift;
        }
      }
    }
    ASSERT_EQ(r.valid, best.valid);
    EXPECT_EQ(r.hypotheses, hypotheses);
    if (!r.valid) continue;
    EXPECT_EQ(r.labels, best.labels);
    EXPECT_DOUBLE_EQ(r.distance, best.distance);
    EXPECT_LT((r.pose - best.pose).cwiseAbs().maxCoeff(), 1e-9);
    ++compared;
    labelled += static_cast<int>(count(r));
  }
  std::printf("%d frames compared, %d candidates labelled\n", compared, labelled);
  EXPECT_GE(compared, 15);
  EXPECT_GE(labelled, 3 * compared);
}

// The default hand, its databases and retrieval, and one rendered frame of an open hand (abdadd,
// seed 3) seen by the depth camera. Not copyable: the retrieval points at the model and tables.
struct OpenHand {
  HandModel model = DefaultHandModel();
  FingerDatabases dbs = FingerDatabases::Build(model);
  PoseRetrieval retrieval{model, dbs};
  Camera camera = testing::DepthOnlyRig().cameras[0];
  testing::DepthFrame frame = testing::RenderMotion(model, MotionKind::kAbdAdd, 1, /*seed=*/3)[0];
  OpenHand() = default;
  OpenHand(const OpenHand&) = delete;
  OpenHand& operator=(const OpenHand&) = delete;
};

// The coverage share on a rendered open hand with the true palm frame: with all five true tips
// labelled, most finger points lie near a retrieved finger (measured: 20 % do not, mostly palm
// points just below the knuckles, between the fingers' bases, which no finger's bones reach);
// without the index finger's tip its points are left over too (32 %); without the hand's points
// there is no test.
TEST(PoseRetrievalTest, CoverageIsTheShareOfFingerPointsLeftOver) {
  const OpenHand hand;
  const HandModel& model = hand.model;
  const PoseRetrieval& retrieval = hand.retrieval;
  const Camera& camera = hand.camera;
  const testing::DepthFrame& f = hand.frame;
  const auto seg = SegmentHand(f.depth_mm, camera);
  ASSERT_TRUE(seg.has_value());
  const PalmFrame palm = PalmFrameOfPose(model, f.pose);
  const DepthEvidence evidence{&f.depth_mm, &camera, &seg->points};
  const std::vector<Eigen::Vector3d> all(f.sites.begin(), f.sites.begin() + kNumFingers);
  std::vector<Eigen::Vector3d> no_index = all;
  no_index.erase(no_index.begin() + 1);
  const RetrievalResult five = retrieval.Retrieve(all, palm, evidence);
  const RetrievalResult four = retrieval.Retrieve(no_index, palm, evidence);
  std::printf("uncovered: %.3f with five tips, %.3f without the index tip\n", five.uncovered, four.uncovered);
  EXPECT_EQ(five.labels, (std::vector<int>{0, 1, 2, 3, 4}));
  EXPECT_EQ(four.labels, (std::vector<int>{0, 2, 3, 4}));
  EXPECT_LT(five.uncovered, 0.25);
  EXPECT_GT(four.uncovered, five.uncovered + 0.1);
  EXPECT_EQ(retrieval.Retrieve(all, palm, DepthEvidence{&f.depth_mm, &camera}).uncovered, -1.0);
}

// The free-space cost of a finger is what its bones cross in front of the measured surface. On
// a rendered open hand every finger's own database entry costs (almost) nothing; with the depth
// around the index finger replaced by a far wall (the camera sees past where the finger would
// be) the same entry costs more than the tolerance, and with holes there instead (no
// measurement) nothing again.
TEST(PoseRetrievalTest, FreeSpaceCostIsWhatTheFingerCrosses) {
  const OpenHand hand;
  const HandModel& model = hand.model;
  const FingerDatabases& dbs = hand.dbs;
  const PoseRetrieval& retrieval = hand.retrieval;
  const Camera& camera = hand.camera;
  const testing::DepthFrame& f = hand.frame;
  const PalmFrame palm = PalmFrameOfPose(model, f.pose);
  const Eigen::Affine3d world_to_palm =
      ModelPalmToWorld(model, GlobalPoseFromPalmFrame(model, palm)).inverse();
  std::array<int, kNumFingers> entry{};
  for (int k = 0; k < kNumFingers; ++k) {
    entry[k] = dbs.finger(k).Nearest(world_to_palm * f.sites[k]).index;
    EXPECT_LT(retrieval.FreeSpaceCost(k, entry[k], palm, {&f.depth_mm, &camera}), 1.0) << "finger " << k;
  }
  // The index finger's pixels: a band around its bones in the image.
  HandKinematics kin(model);
  kin.Update(f.pose);
  cv::Mat band(f.depth_mm.size(), CV_8UC1, cv::Scalar(0));
  for (int b = model.tip_bone[1]; b > 0; b = model.bones[b].parent) {
    Eigen::Vector2d a, c;
    camera.Project(kin.JointPosition(b), &a);
    camera.Project(kin.PointOnBone(b, Eigen::Vector3d(0, model.bones[b].length, 0)), &c);
    cv::line(band, cv::Point(cvRound(a.x()), cvRound(a.y())), cv::Point(cvRound(c.x()), cvRound(c.y())),
             cv::Scalar(255), 12);
  }
  cv::Mat wall = f.depth_mm.clone(), holes = f.depth_mm.clone();
  wall.setTo(1500.0f, band);
  holes.setTo(0.0f, band);
  const double seen_past = retrieval.FreeSpaceCost(1, entry[1], palm, {&wall, &camera});
  std::printf("index finger over a far wall: free-space cost %.1f mm\n", seen_past);
  EXPECT_GT(seen_past, retrieval.options().free_space_tolerance_mm);
  EXPECT_EQ(retrieval.FreeSpaceCost(1, entry[1], palm, {&holes, &camera}), 0.0);
  EXPECT_LT(retrieval.FreeSpaceCost(2, entry[2], palm, {&wall, &camera}), 1.0);  // the middle finger
  // A CV_16U image is not millimetres: an error, not a silently wrong test.
  const cv::Mat raw(f.depth_mm.size(), CV_16UC1, cv::Scalar(0));
  EXPECT_THROW(retrieval.Retrieve({f.sites[1]}, palm, DepthEvidence{&raw, &camera}), Error);
  EXPECT_THROW(retrieval.FreeSpaceCost(1, entry[1], palm, {}), Error);
}

}  // namespace
}  // namespace handtrack
