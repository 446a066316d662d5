#include "discriminative/detector_training.h"

#include <algorithm>
#include <chrono>
#include <limits>
#include <cmath>
#include <numeric>
#include <opencv2/imgproc.hpp>
#include <random>

#include "handtrack/error.h"
#include "handtrack/pose.h"
#include "model/kinematics.h"
#include "model/model_io.h"
#include "render/renderer.h"
#include "rig/rig.h"
#include "synth/motions.h"

namespace handtrack {
namespace {

constexpr std::array<MotionKind, 7> kMotions = {MotionKind::kAbdAdd,  MotionKind::kFingerCount,
                                                MotionKind::kFingerWave, MotionKind::kFlexEx1,
                                                MotionKind::kPinch,  MotionKind::kRandom,
                                                MotionKind::kTigerGrasp};

// Training patches: the window with one cell of context on every side, so that the window's
// gradients see their real neighbours, as in a pyramid level.
constexpr int kContext = 8;

// A training window: its centre (source pixels), pyramid scale and rotation (k x 90 degrees).
struct Sample {
  cv::Point2f centre;
  double scale;
  int rotation;
};

class FeatureExtractor {
 public:
  explicit FeatureExtractor(const DetectorModel& model) : model_(model), scorer_(MakeCpuHogScorer(model.hog)) {
    svm_.weights.assign(static_cast<size_t>(model.hog.DescriptorLength()), 0.f);
  }

  // Appends the descriptor of the window centred on s.centre at scale s.scale, rotated.
  void Append(const cv::Mat& preprocessed, const Sample& s, std::vector<float>* out) {
    const int n = model_.hog.window_size + 2 * kContext;
    const double c = 0.5 * n - 0.5;
    // patch (x, y) -> source: centre + ((x, y) - c) / scale, as cv::resize maps a level.
    const cv::Matx23d m(1 / s.scale, 0, s.centre.x - c / s.scale, 0, 1 / s.scale, s.centre.y - c / s.scale);
    cv::Mat patch;
    cv::warpAffine(preprocessed, patch, m, cv::Size(n, n), cv::INTER_LINEAR | cv::WARP_INVERSE_MAP,
                   cv::BORDER_CONSTANT, cv::Scalar(255));
    if (s.rotation == 1) cv::rotate(patch, patch, cv::ROTATE_90_CLOCKWISE);
    if (s.rotation == 2) cv::rotate(patch, patch, cv::ROTATE_180);
    if (s.rotation == 3) cv::rotate(patch, patch, cv::ROTATE_90_COUNTERCLOCKWISE);
    cv::Mat level;
    patch.convertTo(level, CV_32F);
    scorer_->Score({level}, svm_, &result_);
    const int w = kContext / model_.hog.block_stride;
    const std::vector<float> d = WindowDescriptor(result_[0], model_.hog, w, w);
    out->insert(out->end(), d.begin(), d.end());
  }

 private:
  const DetectorModel& model_;
  std::unique_ptr<HogScorer> scorer_;
  LinearSvm svm_;
  std::vector<HogLevelResult> result_;
};

// What sampling needs of a frame.
struct PreparedFrame {
  cv::Mat preprocessed;  // the whole image (PreprocessDepth)
  double base_scale = 0; // pyramid scale of factor 1
  std::array<cv::Point2f, 5> tip_pixels;
  cv::Rect box;          // the hand's bounding box
  std::vector<cv::Point> hand_pixels;
};

PreparedFrame Prepare(const LabelledDepthFrame& f, const DetectorModel& model, const Camera& camera) {
  PreparedFrame p;
  const double reference = HandReferenceDepth(f.depth_mm, f.hand_mask);
  if (!(reference > 0)) return p;
  p.preprocessed = PreprocessDepth(f.depth_mm, f.hand_mask, cv::Rect(0, 0, f.depth_mm.cols, f.depth_mm.rows),
                                   reference, model.depth_range_mm);
  DetectorModel unit = model;
  unit.scale_factors = {1.0};
  p.base_scale = PyramidScales(unit, camera, reference)[0];
  for (int t = 0; t < 5; ++t) {
    Eigen::Vector2d px(-1e6, -1e6);
    camera.Project(f.tips[t], &px);
    p.tip_pixels[t] = cv::Point2f(static_cast<float>(px.x()), static_cast<float>(px.y()));
  }
  const cv::Mat hand = (f.hand_mask != 0) & (f.depth_mm > 0);
  p.box = cv::boundingRect(hand);
  cv::findNonZero(hand, p.hand_pixels);
  return p;
}

double NearestTipPx(const PreparedFrame& p, const cv::Point2f& q) {
  double best = 1e9;
  for (const cv::Point2f& t : p.tip_pixels) best = std::min(best, std::hypot(double(t.x) - q.x, double(t.y) - q.y));
  return best;
}

double RandomScale(const DetectorModel& m, double base, std::mt19937_64& rng) {
  const auto [lo, hi] = std::minmax_element(m.scale_factors.begin(), m.scale_factors.end());
  std::uniform_real_distribution<double> u(std::log(*lo), std::log(*hi));
  return base * std::exp(u(rng));
}

// Jittered windows centred near each visible tip, in 4 rotations.
std::vector<Sample> PositiveSamples(const LabelledDepthFrame& f, const PreparedFrame& p, const DetectorModel& m,
                                    int rotations, int per_rotation, double jitter_px, std::mt19937_64& rng) {
  std::vector<Sample> out;
  std::uniform_real_distribution<double> u(-jitter_px, jitter_px);
  for (int t = 0; t < 5; ++t) {
    if (!f.visible[t]) continue;
    for (int r = 0; r < rotations; ++r) {
      for (int k = 0; k < per_rotation; ++k) {
        const double s = RandomScale(m, p.base_scale, rng);
        const cv::Point2f c(p.tip_pixels[t].x + static_cast<float>(u(rng) / s),
                            p.tip_pixels[t].y + static_cast<float>(u(rng) / s));
        out.push_back({c, s, r});
      }
    }
  }
  return out;
}

// Random windows: half centred on hand pixels, half anywhere in the hand's box plus half a window;
// none nearer than min_px (window pixels) to a fingertip; each in 4 rotations.
std::vector<Sample> RandomNegatives(const PreparedFrame& p, const DetectorModel& m, int rotations, int count,
                                    double min_px, std::mt19937_64& rng) {
  std::vector<Sample> out;
  if (p.hand_pixels.empty()) return out;
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (int tries = 0; static_cast<int>(out.size()) < rotations * count && tries < 50 * count; ++tries) {
    const double s = RandomScale(m, p.base_scale, rng);
    const double margin = 0.5 * m.hog.window_size / s;
    cv::Point2f c;
    if (tries % 2 == 0) {
      const cv::Point q = p.hand_pixels[static_cast<size_t>(u(rng) * p.hand_pixels.size()) % p.hand_pixels.size()];
      c = cv::Point2f(static_cast<float>(q.x), static_cast<float>(q.y));
    } else {
      c = cv::Point2f(static_cast<float>(p.box.x - margin + u(rng) * (p.box.width + 2 * margin)),
                      static_cast<float>(p.box.y - margin + u(rng) * (p.box.height + 2 * margin)));
    }
    if (NearestTipPx(p, c) * s < min_px) continue;
    for (int r = 0; r < rotations; ++r) out.push_back({c, s, r});
  }
  return out;
}

void AddSamples(FeatureExtractor& fx, const cv::Mat& pre, const std::vector<Sample>& samples, int label,
                std::vector<float>* x, std::vector<int>* y) {
  for (const Sample& s : samples) {
    fx.Append(pre, s, x);
    y->push_back(label);
  }
}

float Score(const LinearSvm& svm, const float* d) {
  float s = svm.bias;
  for (size_t i = 0; i < svm.weights.size(); ++i) s += svm.weights[i] * d[i];
  return s;
}

}  // namespace

HogParams FingertipHogParams() { return HogParams::WithCells(4, 12, /*signed_gradient=*/true); }

std::vector<LabelledDepthFrame> RenderLabelledFrames(const HandModel& model, const Camera& camera, uint64_t seed,
                                                     int frames, double z_offset_mm, int stride) {
  if (frames < 0 || stride < 1) throw Error("RenderLabelledFrames: frames must be >= 0 and stride >= 1");
  Rig rig;
  rig.cameras = {camera};
  rig.cameras[0].kind = CameraKind::kDepth;
  const Renderer renderer(model, rig, RenderOptions(), seed);
  HandKinematics kin(model);
  std::vector<LabelledDepthFrame> out;
  const int per_motion = (frames + static_cast<int>(kMotions.size()) - 1) / static_cast<int>(kMotions.size());
  for (size_t k = 0; k < kMotions.size() && static_cast<int>(out.size()) < frames; ++k) {
    MotionOptions mo;
    mo.frames = per_motion * stride;
    mo.seed = seed * 7919 + k;
    const std::vector<Pose> poses = GenerateMotion(kMotions[k], model, mo);
    for (int i = 0; i < per_motion && static_cast<int>(out.size()) < frames; ++i) {
      Pose pose = poses[static_cast<size_t>(i * stride)];
      pose[kTz] += z_offset_mm;
      const RenderedFrame r = renderer.Render(pose, static_cast<int>(out.size()));
      kin.Update(pose);
      const auto sites = kin.Sites();
      LabelledDepthFrame f;
      r.depth.convertTo(f.depth_mm, CV_32F, camera.depth_unit_mm);
      f.palm_centre = camera.ToCamera(sites[kPalmCentre]);
      const float lo = static_cast<float>(f.palm_centre.z() - 150), hi = static_cast<float>(f.palm_centre.z() + 100);
      f.hand_mask = (f.depth_mm > lo) & (f.depth_mm < hi);
      const cv::Mat& zbuf = r.zbuffer[0];
      for (int t = 0; t < 5; ++t) {
        f.tips[t] = camera.ToCamera(sites[t]);
        Eigen::Vector2d px;
        f.visible[t] = false;
        if (!camera.Project(sites[t], &px)) continue;
        const int u = static_cast<int>(std::lround(px.x())), v = static_cast<int>(std::lround(px.y()));
        if (u < 0 || v < 0 || u >= zbuf.cols || v >= zbuf.rows || r.hand_mask[0].at<uint8_t>(v, u) == 0) continue;
        const double dz = zbuf.at<float>(v, u) - f.tips[t].z();
        f.visible[t] = dz > -20.0 && dz < 5.0;
      }
      out.push_back(std::move(f));
    }
  }
  return out;
}

LinearSvm TrainLinearSvm(const std::vector<float>& x, const std::vector<int>& y, int d, double c, int epochs,
                         uint64_t seed) {
  const size_t n = y.size();
  if (x.size() != n * static_cast<size_t>(d)) throw Error("TrainLinearSvm: features and labels disagree");
  size_t npos = 0;
  for (int v : y) npos += v > 0 ? 1 : 0;
  if (npos == 0 || npos == n) throw Error("TrainLinearSvm: need positive and negative samples");
  // Class-balanced box constraints: both classes weigh the same in total.
  const double c_pos = c * n / (2.0 * npos), c_neg = c * n / (2.0 * (n - npos));
  std::vector<double> w(static_cast<size_t>(d) + 1, 0.0), alpha(n, 0.0), qii(n);
  for (size_t i = 0; i < n; ++i) {
    double q = 1.0;  // the bias feature
    for (int k = 0; k < d; ++k) q += double(x[i * d + k]) * x[i * d + k];
    qii[i] = q;
  }
  std::vector<size_t> order(n);
  std::iota(order.begin(), order.end(), 0);
  std::mt19937_64 rng(seed);
  for (int epoch = 0; epoch < epochs; ++epoch) {
    std::shuffle(order.begin(), order.end(), rng);
    double pg_max = -1e300, pg_min = 1e300;
    for (size_t i : order) {
      const float* xi = &x[i * d];
      double g = w[d];
      for (int k = 0; k < d; ++k) g += w[k] * xi[k];
      g = y[i] * g - 1.0;
      const double ci = y[i] > 0 ? c_pos : c_neg;
      double pg = g;
      if (alpha[i] == 0.0) pg = std::min(g, 0.0);
      else if (alpha[i] == ci) pg = std::max(g, 0.0);
      pg_max = std::max(pg_max, pg);
      pg_min = std::min(pg_min, pg);
      if (std::fabs(pg) < 1e-12) continue;
      const double old = alpha[i];
      alpha[i] = std::min(std::max(old - g / qii[i], 0.0), ci);
      const double step = (alpha[i] - old) * y[i];
      for (int k = 0; k < d; ++k) w[k] += step * xi[k];
      w[d] += step;
    }
    if (pg_max - pg_min < 1e-3) break;  // liblinear's stopping rule (eps = 0.001)
  }
  LinearSvm svm;
  svm.weights.assign(w.begin(), w.begin() + d);
  svm.bias = static_cast<float>(w[d]);
  return svm;
}

namespace {

// The second stage's samples: every candidate (Detect's, per frame) within the palm filter's range
// (ground-truth palm centre), with its features, in the order and with the rank feature that
// RankCandidates gives it.
struct StageSamples {
  std::vector<FingertipCandidate> candidates;
  std::vector<RankerFeatures> x;
  std::vector<const LabelledDepthFrame*> frame;
};

StageSamples CollectStageSamples(const std::vector<std::vector<FingertipCandidate>>& candidates,
                                 const std::vector<LabelledDepthFrame>& frames, const Camera& camera,
                                 double tip_depth_offset_mm) {
  const PalmDistanceOptions palm;
  StageSamples s;
  for (size_t i = 0; i < frames.size(); ++i) {
    const LabelledDepthFrame& f = frames[i];
    const std::vector<FingertipCandidate> ranked =
        RankCandidates(CandidateRanker(), TipDepthRegressor(), 0.0, candidates[i], f.depth_mm, f.hand_mask, camera,
                       f.palm_centre, palm, -std::numeric_limits<float>::infinity());
    for (size_t k = 0; k < ranked.size(); ++k) {
      s.candidates.push_back(ranked[k]);
      s.x.push_back(CandidateFeatures(f.depth_mm, f.hand_mask, camera, ranked[k], f.palm_centre, tip_depth_offset_mm,
                                      static_cast<int>(k)));
      s.frame.push_back(&f);
    }
  }
  return s;
}

// The tip depth regressor (TipDepthRegressor) learns, from the candidates whose ray passes within
// ray_mm of a visible fingertip, how far behind the surface under them that tip's site lies.
TipDepthRegressor TrainTipDepthStage(const StageSamples& s, const Camera& camera, double tip_depth_offset_mm,
                                     double ray_mm, const RankerTrainingOptions& options) {
  std::vector<RankerFeatures> x;
  std::vector<float> offset;
  for (size_t i = 0; i < s.candidates.size(); ++i) {
    const Eigen::Vector3d c = camera.ToCamera(s.candidates[i].position_mm);
    const Eigen::Vector3d ray = c.normalized();
    for (int t = 0; t < 5; ++t) {
      const Eigen::Vector3d tip = camera.ToCamera(s.frame[i]->tips[t]);
      if (!s.frame[i]->visible[t] || (tip - ray * ray.dot(tip)).norm() > ray_mm) continue;
      const double surface = c.z() - tip_depth_offset_mm;
      x.push_back(s.x[i]);
      offset.push_back(static_cast<float>(std::clamp(tip.z() - surface, -10.0, 40.0)));
      break;
    }
  }
  return TrainTipDepthRegressor(x, offset, options);
}

std::vector<std::vector<FingertipCandidate>> DetectAll(FingertipDetector& detector,
                                                       const std::vector<LabelledDepthFrame>& frames,
                                                       const Camera& camera) {
  std::vector<std::vector<FingertipCandidate>> out;
  for (const LabelledDepthFrame& f : frames) {
    out.push_back(detector.SecondStageInput(detector.Detect(f.depth_mm, f.hand_mask, camera), f.palm_centre));
  }
  return out;
}

// The second stage (candidate_ranker.h): the SVM's threshold drops to its negative margin, the
// trees learn from the local maxima of ranker_frames fresh frames, and their threshold is the one
// with the best recall on the validation frames within ranker_max_false_per_frame.
void TrainRankerStage(const DetectorTrainingOptions& o, const Camera& camera,
                      const std::vector<LabelledDepthFrame>& val, DetectorModel* m, DetectorTrainingReport* r,
                      const std::function<void(const std::string&)>& log) {
  m->threshold = o.ranker_svm_threshold;
  m->near_palm_threshold = std::min(o.ranker_svm_threshold, o.ranker_near_palm_svm_threshold);
  m->near_palm_mm = o.ranker_near_palm_mm;
  m->ranker = CandidateRanker();
  m->rank_local_maxima = true;
  const DetectorOptions options;
  FingertipDetector det(*m, options, Backend::kCpu, nullptr);
  const std::vector<LabelledDepthFrame> frames =
      RenderLabelledFrames(DefaultHandModel(), camera, o.seed + 6000, o.ranker_frames);
  const StageSamples samples = CollectStageSamples(DetectAll(det, frames, camera), frames, camera,
                                                   m->tip_depth_offset_mm);
  m->tip_depth = o.tip_depth.rounds > 0 ? TrainTipDepthStage(samples, camera, m->tip_depth_offset_mm,
                                                             o.tip_depth_ray_mm, o.tip_depth)
                                        : TipDepthRegressor();
  // The trees learn which candidates lie within 10 mm of a visible tip once placed at their
  // regressed depth, as Select places them.
  std::vector<uint8_t> y;
  for (size_t i = 0; i < samples.candidates.size(); ++i) {
    Eigen::Vector3d p = samples.candidates[i].position_mm;
    if (!m->tip_depth.empty()) {
      p = PlaceAtTipDepth(camera, samples.candidates[i], m->tip_depth_offset_mm, m->tip_depth.Offset(samples.x[i]));
    }
    const LabelledDepthFrame& f = *samples.frame[i];
    bool tip = false;
    for (int t = 0; t < 5; ++t) tip = tip || (f.visible[t] && (p - f.tips[t]).norm() <= 10.0);
    y.push_back(tip ? 1 : 0);
  }
  m->ranker = TrainCandidateRanker(samples.x, y, o.ranker);
  m->rank_local_maxima = !m->ranker.empty();  // as a saved model without trees reads back
  log("ranker: " + std::to_string(m->ranker.trees.size()) + " trees on " + std::to_string(samples.x.size()) +
      " candidates of " + std::to_string(frames.size()) + " frames; tip depth: " +
      std::to_string(m->tip_depth.trees.size()) + " trees");

  const PalmDistanceOptions palm;
  const std::vector<std::vector<FingertipCandidate>> detected = DetectAll(det, val, camera);
  std::vector<std::vector<FingertipCandidate>> ranked;
  std::vector<float> levels;
  for (size_t i = 0; i < val.size(); ++i) {
    // Suppression is greedy by score, so suppressing once and then dropping what is at or below
    // a threshold is the same as Select with that threshold.
    ranked.push_back(SuppressNonMaxima(RankCandidates(m->ranker, m->tip_depth, m->tip_depth_offset_mm, detected[i],
                                                      val[i].depth_mm, val[i].hand_mask, camera,
                                                      val[i].palm_centre, palm,
                                                      -std::numeric_limits<float>::infinity()),
                                       options.nms_radius_mm, std::numeric_limits<int>::max()));
    for (const FingertipCandidate& c : ranked.back()) levels.push_back(c.score);
  }
  // Every candidate's score is a threshold to try (keeping it means dropping what scores at or
  // below it); the highest of those with the best recall within the false-candidate budget wins.
  std::sort(levels.begin(), levels.end());
  levels.erase(std::unique(levels.begin(), levels.end()), levels.end());
  float best = levels.empty() ? 0.f : levels.back();
  double best_recall = -1;
  for (auto t = levels.rbegin(); t != levels.rend(); ++t) {
    const DetectionQuality q = EvaluateCandidates(ranked, val, palm, 10.0, *t).all;
    if (q.FalsePerFrame() > o.ranker_max_false_per_frame) break;  // lower thresholds only add candidates
    if (q.Recall() > best_recall) {
      best_recall = q.Recall();
      best = *t;
    }
  }
  m->ranker.threshold = best;
  r->validation_detection_recall = EvaluateCandidates(ranked, val, palm, 10.0, best).all.Recall();
  log("ranker threshold " + std::to_string(best) + ": validation detection recall " +
      std::to_string(r->validation_detection_recall));
}

}  // namespace

DetectorModel TrainDetector(const DetectorTrainingOptions& o, DetectorTrainingReport* report,
                            const std::function<void(const std::string&)>& log_fn) {
  const auto start = std::chrono::steady_clock::now();
  auto log = [&](const std::string& s) {
    if (log_fn) log_fn(s);
  };
  if (o.frames < 1 || o.validation_frames < 1) throw Error("train-detector: --frames must be >= 1");
  DetectorModel m;
  m.hog = o.hog;
  m.window_mm = o.window_mm;
  if (o.scale_factors.empty()) throw Error("train-detector: no pyramid scale factors");
  m.scale_factors = o.scale_factors;
  m.depth_range_mm = o.depth_range_mm;
  const HandModel hand = DefaultHandModel();
  const Rig rig = DefaultRig();
  const Camera& camera = rig.cameras[static_cast<size_t>(rig.DepthCameraIndex())];
  const std::vector<LabelledDepthFrame> train = RenderLabelledFrames(hand, camera, o.seed, o.frames);
  const std::vector<LabelledDepthFrame> val = RenderLabelledFrames(hand, camera, o.seed + 1000, o.validation_frames);
  log("rendered " + std::to_string(train.size()) + " training and " + std::to_string(val.size()) +
      " validation frames");

  std::mt19937_64 rng(o.seed);
  FeatureExtractor fx(m);
  std::vector<float> x;
  std::vector<int> y;
  std::vector<PreparedFrame> prepared;
  double offset_sum = 0;
  int offset_count = 0;
  DetectorTrainingReport r;
  for (const LabelledDepthFrame& f : train) {
    prepared.push_back(Prepare(f, m, camera));
    const PreparedFrame& p = prepared.back();
    if (p.preprocessed.empty()) continue;
    const std::vector<Sample> pos = PositiveSamples(f, p, m, o.rotations, o.positives_per_rotation, o.positive_jitter_px, rng);
    const std::vector<Sample> neg = RandomNegatives(p, m, o.rotations, o.random_negatives_per_frame, o.negative_min_distance_px, rng);
    AddSamples(fx, p.preprocessed, pos, +1, &x, &y);
    AddSamples(fx, p.preprocessed, neg, -1, &x, &y);
    r.positives += static_cast<int>(pos.size());
    r.random_negatives += static_cast<int>(neg.size());
    // The fingertip site lies behind the surface seen at its pixel: learn by how much.
    for (int t = 0; t < 5; ++t) {
      if (!f.visible[t]) continue;
      const double z = SurfaceDepth(f.depth_mm, f.hand_mask, p.tip_pixels[t],
                                    DetectorOptions().depth_radius_mm * camera.MeanFocal() / f.tips[t].z());
      if (z > 0) {
        offset_sum += f.tips[t].z() - z;
        ++offset_count;
      }
    }
  }
  m.tip_depth_offset_mm = offset_count > 0 ? offset_sum / offset_count : 0.0;
  const int d = m.hog.DescriptorLength();
  m.svm = TrainLinearSvm(x, y, d, o.svm_c, o.svm_epochs, o.seed);
  log("trained on " + std::to_string(r.positives) + " positives and " + std::to_string(r.random_negatives) +
      " random negatives");

  // Hard negatives (Dalal and Triggs' bootstrapping): the best-scoring windows away from every
  // fingertip, found by the detector itself on the training frames, in 4 rotations.
  for (int round = 0; round < o.hard_negative_rounds; ++round) {
    FingertipDetector det(m, DetectorOptions(), Backend::kCpu, nullptr);
    int added = 0;
    for (size_t i = 0; i < train.size(); ++i) {
      const PreparedFrame& p = prepared[i];
      if (p.preprocessed.empty()) continue;
      const std::vector<FingertipCandidate> windows =
          det.DetectWindows(train[i].depth_mm, train[i].hand_mask, camera, -1.0f);
      int taken = 0;
      for (const FingertipCandidate& c : windows) {
        if (taken >= o.hard_negatives_per_frame) break;
        if (NearestTipPx(p, c.pixel) * c.scale < o.negative_min_distance_px) continue;
        std::vector<Sample> s;
        for (int rot = 0; rot < o.rotations; ++rot) s.push_back({c.pixel, c.scale, rot});
        AddSamples(fx, p.preprocessed, s, -1, &x, &y);
        added += o.rotations;
        ++taken;
      }
    }
    r.hard_negatives += added;
    m.svm = TrainLinearSvm(x, y, d, o.svm_c, o.svm_epochs, o.seed + round + 1);
    log("hard-negative round " + std::to_string(round + 1) + ": " + std::to_string(added) + " windows added");
  }
  int correct = 0;
  for (size_t i = 0; i < y.size(); ++i) correct += (Score(m.svm, &x[i * d]) > 0) == (y[i] > 0) ? 1 : 0;
  r.training_accuracy = static_cast<double>(correct) / y.size();

  // Threshold for recall: on validation positives jittered by up to half a window stride (the
  // sliding window's worst misalignment), the score that target_recall of them exceed.
  std::vector<float> vx;
  std::vector<int> vy;
  for (const LabelledDepthFrame& f : val) {
    const PreparedFrame p = Prepare(f, m, camera);
    if (p.preprocessed.empty()) continue;
    AddSamples(fx, p.preprocessed, PositiveSamples(f, p, m, o.rotations, 1, 0.5 * m.hog.block_stride, rng), +1, &vx, &vy);
  }
  if (vy.empty()) throw Error("train-detector: no visible fingertip in the validation frames");
  std::vector<float> scores;
  for (size_t i = 0; i < vy.size(); ++i) scores.push_back(Score(m.svm, &vx[i * d]));
  std::sort(scores.begin(), scores.end());
  const size_t k = static_cast<size_t>(std::floor((1.0 - o.target_recall) * scores.size()));
  m.threshold = scores[std::min(k, scores.size() - 1)] - 1e-4f;
  int above = 0;
  for (float s : scores) above += s > m.threshold ? 1 : 0;
  r.validation_recall = static_cast<double>(above) / scores.size();
  // Then the highest threshold that keeps that recall of the whole detector (non-maximum
  // suppression, palm filter, at most five) on the validation frames, which drops the weak false
  // candidates that fill frames with fewer than five detectable tips.
  {
    FingertipDetector det(m, DetectorOptions(), Backend::kCpu, nullptr);
    std::vector<std::vector<FingertipCandidate>> candidates;
    std::vector<float> levels;
    for (const LabelledDepthFrame& f : val) {
      candidates.push_back(det.Detect(f.depth_mm, f.hand_mask, camera));
      for (const FingertipCandidate& c : candidates.back()) levels.push_back(c.score);
    }
    const PalmDistanceOptions palm;
    const double recall = EvaluateCandidates(candidates, val, palm, 10.0, m.threshold).all.Recall();
    std::sort(levels.begin(), levels.end());
    float best = m.threshold;
    for (float t : levels) {
      if (t <= m.threshold) continue;
      if (EvaluateCandidates(candidates, val, palm, 10.0, t).all.Recall() < recall - 0.005) break;
      best = t;
    }
    m.threshold = best;
    m.near_palm_threshold = best;
    r.validation_detection_recall = EvaluateCandidates(candidates, val, palm, 10.0, best).all.Recall();
  }
  if (o.ranker_frames > 0) TrainRankerStage(o, camera, val, &m, &r, log);
  r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  log("threshold " + std::to_string(m.threshold) + ": validation window recall " +
      std::to_string(r.validation_recall) + ", detection recall " + std::to_string(r.validation_detection_recall) +
      ", training accuracy " + std::to_string(r.training_accuracy));
  if (report != nullptr) *report = r;
  return m;
}

DetectionQualityBreakdown EvaluateCandidates(const std::vector<std::vector<FingertipCandidate>>& candidates,
                                             const std::vector<LabelledDepthFrame>& frames,
                                             const PalmDistanceOptions& palm, double radius_mm, float min_score) {
  DetectionQualityBreakdown b;
  DetectionQuality& q = b.all;
  double error_sum = 0;
  for (size_t i = 0; i < frames.size() && i < candidates.size(); ++i) {
    const LabelledDepthFrame& f = frames[i];
    ++q.frames;
    std::vector<FingertipCandidate> above;
    for (const FingertipCandidate& c : candidates[i]) {
      if (c.score > min_score) above.push_back(c);
    }
    const std::vector<FingertipCandidate> tips = SelectFingertips(above, f.palm_centre, palm);
    std::array<bool, 5> taken{};
    std::array<bool, 5> extended{};
    for (int t = 0; t < 5; ++t) {
      extended[t] = (f.tips[t] - f.palm_centre).norm() >= kExtendedTipDistanceMm;
      q.visible_tips += f.visible[t] ? 1 : 0;
      b.visible_extended_tips += f.visible[t] && extended[t] ? 1 : 0;
    }
    for (const FingertipCandidate& c : tips) {
      int best = -1;
      double best_d = radius_mm;
      for (int t = 0; t < 5; ++t) {
        const double dist = (c.position_mm - f.tips[t]).norm();
        if (f.visible[t] && !taken[t] && dist <= best_d) {
          best = t;
          best_d = dist;
        }
      }
      if (best < 0) {
        bool near_tip = false;
        for (int t = 0; t < 5; ++t) near_tip = near_tip || (c.position_mm - f.tips[t]).norm() <= radius_mm;
        ++(near_tip ? q.occluded_tip_candidates : q.false_candidates);
        continue;
      }
      taken[best] = true;
      ++q.found_tips;
      b.found_extended_tips += extended[best] ? 1 : 0;
      error_sum += best_d;
    }
  }
  q.mean_error_mm = q.found_tips > 0 ? error_sum / q.found_tips : 0.0;
  return b;
}

DetectionQuality EvaluateDetector(FingertipDetector& detector, const std::vector<LabelledDepthFrame>& frames,
                                  const Camera& camera, const PalmDistanceOptions& palm, double radius_mm) {
  std::vector<std::vector<FingertipCandidate>> candidates;
  for (const LabelledDepthFrame& f : frames) {
    candidates.push_back(detector.Select(detector.Detect(f.depth_mm, f.hand_mask, camera), f.depth_mm, f.hand_mask,
                                         camera, f.palm_centre, palm));
  }
  return EvaluateCandidates(candidates, frames, palm, radius_mm, -std::numeric_limits<float>::infinity()).all;
}

}  // namespace handtrack
