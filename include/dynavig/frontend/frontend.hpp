#pragma once
// The vision front-end (issue 6; DESIGN §2, the paper's Fig. 2a-b), per image:
// 1. track: pyramidal Lucas-Kanade (Bouguet's pyramidal implementation, cv::calcOpticalFlowPyrLK) from the
//    previous image, then back again; a track whose round trip misses its start by more than fb_threshold
//    is dropped (forward-backward error, Kalal et al. 2010);
// 2. verify: ORB's rBRIEF (Rublee et al. 2011; DESIGN §8: BRIEF's OpenCV form here) at the tracked
//    position against the descriptor at the previous position, dropped above max_hamming. The image is
//    padded by reflection so that features near the border get descriptors too (ORB drops keypoints within
//    its 31 px patch of the border), and the keypoints carry angle 0: between consecutive frames the
//    in-plane rotation is small, and unsteered BRIEF discriminates better than a re-estimated orientation;
// 3. RANSAC: a fundamental matrix (cv::findFundamentalMat, FM_RANSAC) on the static set (features not on an
//    object, or on one classified static) drops the epipolar outliers (mistracks, undetected movers);
//    skipped when the static set's median flow is below 1 px (camera at rest: F is undetermined);
// 4. associate: detections -> objects (frontend/association.hpp: feature majority + box IoU), features
//    inside a detected box (shrunk by box_shrink) -> that object (the box with the lowest bottom edge, the
//    nearest on a flat road, where boxes overlap), unless the feature's flow departs from the box's median
//    flow (background seen around the object); a feature that leaves the box of its object while the
//    object is detected is dropped (it slid off its object); motion state from object/motion_state.hpp;
// 5. detect: Shi-Tomasi corners (cv::goodFeaturesToTrack) outside a min_distance mask around the tracked
//    ones, taken strongest first while their grid cell is under its share of max_features (one quality
//    threshold for the whole image, so an untextured cell gets nothing rather than noise); then up to
//    object_features in each detected box, object_min_distance apart, down to object_quality times that
//    threshold (vehicles are small and plain, and an object needs a few features of its own);
// 6. keyframe: the first usable image, then when the median parallax of the static features tracked since
//    the last keyframe, the share of its features still tracked, or the time since it says so.

#include <algorithm>
#include <chrono>
#include <ctime>
#include <cmath>
#include <deque>
#include <map>
#include <unordered_map>
#include <vector>

#include <opencv2/calib3d.hpp>
#include <opencv2/features2d.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/video/tracking.hpp>

#include "dynavig/frontend/association.hpp"
#include "dynavig/frontend/detections.hpp"
#include "dynavig/frontend/frame.hpp"
#include "dynavig/object/motion_state.hpp"
#include "dynavig/object/prior_height.hpp"

namespace dynavig::frontend {

namespace detail {

constexpr int kOrbPad = 32;  // > ORB's 31 px patch and edge threshold

struct Feature {
  std::int64_t id = -1;
  cv::Point2f pt, previous_pt;
  int object = -1;  // internal label: kept for static objects too (the output shows -1 for those)
  int age = 0;
  cv::Mat descriptor;  // 1 x 32, CV_8U; empty when none could be computed
  bool in_keyframe = false;
  cv::Point2f keyframe_pt;
  // Its observations (frame index, xy) over the last motion_frames frames, while on an object: the motion
  // test triangulates them over the frames with a camera pose.
  std::deque<object::FeatureObservation<double>> observations;
};

struct Corner {
  float value;
  int x, y;
};

// Pixels of the score map that are 3x3 local maxima at or above `floor` where mask != 0, strongest first.
inline void corner_candidates(const cv::Mat& eig, const cv::Mat& mask, float floor, std::vector<Corner>* out) {
  for (int y = 1; y + 1 < eig.rows; ++y) {
    const float* above = eig.ptr<float>(y - 1);
    const float* row = eig.ptr<float>(y);
    const float* below = eig.ptr<float>(y + 1);
    const uchar* m = mask.ptr<uchar>(y);
    for (int x = 1; x + 1 < eig.cols; ++x) {
      const float v = row[x];
      if (v < floor || !m[x]) continue;
      if (v < row[x - 1] || v < row[x + 1] || v < above[x - 1] || v < above[x] || v < above[x + 1] || v < below[x - 1] ||
          v < below[x] || v < below[x + 1])
        continue;
      out->push_back({v, x, y});
    }
  }
  std::sort(out->begin(), out->end(), [](const Corner& a, const Corner& b) {
    return a.value != b.value ? a.value > b.value : (a.y != b.y ? a.y < b.y : a.x < b.x);
  });
}

// Accepted points in square buckets, for "no accepted point within r" queries.
class Spacing {
 public:
  Spacing(int width, int height, float cell) : cell_(cell), cols_(int(width / cell) + 1), rows_(int(height / cell) + 1) {
    buckets_.resize(std::size_t(cols_) * std::size_t(rows_));
  }
  bool free(const cv::Point2f& p, float r) const {
    const int reach = int(std::ceil(r / cell_));
    const int cx = int(p.x / cell_), cy = int(p.y / cell_);
    for (int y = std::max(0, cy - reach); y <= std::min(rows_ - 1, cy + reach); ++y)
      for (int x = std::max(0, cx - reach); x <= std::min(cols_ - 1, cx + reach); ++x)
        for (const cv::Point2f& q : buckets_[std::size_t(y) * std::size_t(cols_) + std::size_t(x)]) {
          const cv::Point2f d = p - q;
          if (d.dot(d) < r * r) return false;
        }
    return true;
  }
  void add(const cv::Point2f& p) {
    buckets_[std::size_t(int(p.y / cell_)) * std::size_t(cols_) + std::size_t(int(p.x / cell_))].push_back(p);
  }

 private:
  float cell_;
  int cols_, rows_;
  std::vector<std::vector<cv::Point2f>> buckets_;
};

// Milliseconds on the wall clock, or of this thread's CPU time (a benchmark on a shared machine).
class StageClock {
 public:
  explicit StageClock(bool cpu) : cpu_(cpu), start_(now()) {}
  double lap() {
    const double t = now(), ms = t - start_;
    start_ = t;
    return ms;
  }
  double since(double t0) const { return now() - t0; }
  double now() const {
    if (cpu_) {
      timespec ts;
      clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
      return double(ts.tv_sec) * 1e3 + double(ts.tv_nsec) * 1e-6;
    }
    return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now().time_since_epoch()).count();
  }

 private:
  bool cpu_;
  double start_;
};

inline double median_of(std::vector<double> v) {
  if (v.empty()) return 0.0;
  const std::size_t n = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + long(n), v.end());
  return v[n];
}

}  // namespace detail

struct Frontend::State {
  FrontendConfig config;
  int width = 0, height = 0;
  int frame = 0;
  double last_time = 0;
  std::int64_t next_feature_id = 0;
  std::vector<detail::Feature> features;
  std::vector<cv::Mat> previous_pyramid, pyramid;  // swapped every frame: buffers reused, no page faults
  cv::Mat padded, mask, eig;
  ObjectAssociator associator;
  cv::Ptr<cv::ORB> orb;
  bool need_keyframe = true;
  double keyframe_time = 0;
  int keyframe_features = 0;
  std::map<int, SE3d> poses;         // frame index -> T_NC
  std::map<int, std::map<int, object::BoxObservation<double>>> boxes;  // object id -> frame index -> its box

  explicit State(const FrontendConfig& c)
      : config(c),
        width(c.width),
        height(c.height),
        associator(AssociationConfig{c.match_iou, c.feature_majority, c.min_votes, c.max_missed_frames, 0.3}),
        orb(cv::ORB::create(100000, 1.2f, 1, 31, 0, 2, cv::ORB::HARRIS_SCORE, 31, 20)) {}

  // Descriptors at pts of the padded image; rows empty where ORB gave none.
  std::vector<cv::Mat> describe(const cv::Mat& padded, const std::vector<cv::Point2f>& pts) const {
    std::vector<cv::KeyPoint> kps;
    kps.reserve(pts.size());
    for (std::size_t i = 0; i < pts.size(); ++i)
      kps.emplace_back(pts[i] + cv::Point2f(detail::kOrbPad, detail::kOrbPad), 31.f, 0.f, 0.f, 0, int(i));
    cv::Mat desc;
    orb->compute(padded, kps, desc);
    std::vector<cv::Mat> out(pts.size());
    for (int r = 0; r < int(kps.size()); ++r) out[std::size_t(kps[std::size_t(r)].class_id)] = desc.row(r).clone();
    return out;
  }

  bool inside(const cv::Point2f& p) const {
    const float b = float(config.border);
    return p.x >= b && p.y >= b && p.x <= width - 1 - b && p.y <= height - 1 - b && std::isfinite(p.x) && std::isfinite(p.y);
  }

  MotionState motion_of(int object) {
    if (object < 0) return MotionState::kUnknown;
    const ObjectTrackState* t = associator.find(object);
    return t ? t->motion : MotionState::kUnknown;
  }
};

// A detection's box as the box motion test takes it (object/motion_state.hpp, classify_box_motion), by the
// prior height model (object/prior_height.hpp): centre ray and depth h / (y2 - y1) on the normalised plane.
// Each edge has noise motion_box_sigma_px, so the height y2 - y1 has sqrt(2) times that and each centre
// coordinate 1 / sqrt(2) times. False for a box within 3 sigma of the image border: it may be clipped there,
// and a clipped box has neither its height nor its centre (a clipped label jittered by the detector's noise
// would otherwise pass for a whole one).
inline bool motion_box(const FrontendConfig& C, int width, int height, double x1, double y1, double x2, double y2,
                       double prior_height, double time, object::BoxObservation<double>* box) {
  const double margin = 3.0 * C.motion_box_sigma_px;
  if (!(x1 >= margin && y1 >= margin && x2 <= width - 1 - margin && y2 <= height - 1 - margin && y2 > y1)) return false;
  const Eigen::Vector3d a = C.camera.unproject(Eigen::Vector2d(x1, y1));
  const Eigen::Vector3d b = C.camera.unproject(Eigen::Vector2d(x2, y2));
  box->time = time;
  box->centre = 0.5 * (a + b).head<2>();
  box->depth = prior_height / (b.y() - a.y());
  box->relative_sigma = std::sqrt(2.0) * C.motion_box_sigma_px / (y2 - y1);
  return true;
}

// The box motion test's options for the front-end's configuration and a class's relative height spread.
inline object::BoxMotionOptions<double> motion_box_options(const FrontendConfig& C, double sigma_scale) {
  object::BoxMotionOptions<double> o;
  o.sigma_bearing = C.motion_box_sigma_px / (std::sqrt(2.0) * C.camera.fx);
  o.sigma_extent = C.motion_box_extent;
  o.sigma_scale = sigma_scale;
  return o;
}

inline Frontend::Frontend(const FrontendConfig& config) : state_(std::make_unique<State>(config)) {}
inline Frontend::~Frontend() = default;
inline Frontend::Frontend(Frontend&&) noexcept = default;
inline Frontend& Frontend::operator=(Frontend&&) noexcept = default;
inline const FrontendConfig& Frontend::config() const { return state_->config; }
inline void Frontend::set_camera_pose(int index, const SE3d& T_NC) { state_->poses[index] = T_NC; }

inline FrontendFrame Frontend::process(const cv::Mat& image, double time, const std::vector<Detection>& detections) {
  State& S = *state_;
  const FrontendConfig& C = S.config;
  detail::StageClock clock(C.cpu_stage_times);
  const double t_start = clock.now();
  FrontendFrame out;
  out.index = S.frame++;
  out.time = time;

  // ---- input ----
  cv::Mat gray;
  if (image.empty()) {
    out.problem = "empty image";
  } else if (image.depth() != CV_8U) {
    out.problem = "image of depth " + std::to_string(image.depth()) + ", expected 8-bit (CV_8U)";
  } else if (image.channels() == 1) {
    gray = image;
  } else if (image.channels() == 3 || image.channels() == 4) {
    cv::cvtColor(image, gray, image.channels() == 3 ? cv::COLOR_BGR2GRAY : cv::COLOR_BGRA2GRAY);
  } else {
    out.problem = "image with " + std::to_string(image.channels()) + " channels, expected 1, 3 or 4";
  }
  if (out.problem.empty() && S.width == 0) S.width = gray.cols, S.height = gray.rows;
  if (out.problem.empty() && (gray.cols != S.width || gray.rows != S.height))
    out.problem = "image " + std::to_string(gray.cols) + "x" + std::to_string(gray.rows) + ", expected " +
                  std::to_string(S.width) + "x" + std::to_string(S.height);
  if (!std::isfinite(time)) out.problem = "non-finite time";
  else if (S.frame > 1 && time < S.last_time)
    out.problem = "time " + std::to_string(time) + " s before the previous image's " + std::to_string(S.last_time) + " s";
  else S.last_time = time;
  if (!out.problem.empty()) {  // tracking restarts on the next good image; objects keep their ids
    S.features.clear();
    S.previous_pyramid.clear();
    S.need_keyframe = true;
    out.times.total = clock.since(t_start);
    return out;
  }

  // ---- 1. track ----
  clock.lap();
  std::vector<cv::Mat>& pyramid = S.pyramid;
  const cv::Size window(C.lk_window, C.lk_window);
  cv::buildOpticalFlowPyramid(gray, pyramid, window, C.lk_levels, true);
  if (!S.features.empty() && !S.previous_pyramid.empty()) {
    std::vector<cv::Point2f> p0, p1, p0_back;
    for (const auto& f : S.features) p0.push_back(f.pt);
    std::vector<uchar> st1, st2;
    std::vector<float> err;
    const cv::TermCriteria criteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, C.lk_iterations, C.lk_epsilon);
    cv::calcOpticalFlowPyrLK(S.previous_pyramid, pyramid, p0, p1, st1, err, window, C.lk_levels, criteria);
    cv::calcOpticalFlowPyrLK(pyramid, S.previous_pyramid, p1, p0_back, st2, err, window, C.lk_levels, criteria);
    std::vector<detail::Feature> kept;
    for (std::size_t i = 0; i < p0.size(); ++i) {
      if (!st1[i] || !st2[i] || !S.inside(p1[i])) continue;
      const cv::Point2f d = p0_back[i] - p0[i];
      if (!(std::sqrt(d.dot(d)) <= C.fb_threshold)) continue;
      detail::Feature f = std::move(S.features[i]);
      f.previous_pt = p0[i];
      f.pt = p1[i];
      ++f.age;
      kept.push_back(std::move(f));
    }
    S.features = std::move(kept);
  } else {
    S.features.clear();
  }
  out.times.track = clock.lap();

  // ---- 2. verify ----
  cv::Mat& padded = S.padded;
  if (C.verify_descriptors) {
    cv::copyMakeBorder(gray, padded, detail::kOrbPad, detail::kOrbPad, detail::kOrbPad, detail::kOrbPad, cv::BORDER_REFLECT_101);
    if (!S.features.empty()) {
      std::vector<cv::Point2f> pts;
      for (const auto& f : S.features) pts.push_back(f.pt);
      std::vector<cv::Mat> desc = S.describe(padded, pts);
      std::size_t w = 0;
      for (std::size_t i = 0; i < S.features.size(); ++i) {
        detail::Feature& f = S.features[i];
        if (!f.descriptor.empty() && !desc[i].empty() && cv::norm(f.descriptor, desc[i], cv::NORM_HAMMING) > C.max_hamming) continue;
        f.descriptor = desc[i];
        if (w != i) S.features[w] = std::move(f);  // a self-move would empty the vectors
        ++w;
      }
      S.features.resize(w);
    }
  }
  out.times.verify = clock.lap();

  // ---- 3. RANSAC on the static set ----
  {
    std::vector<std::size_t> idx;
    std::vector<cv::Point2f> a, b;
    std::vector<double> flow;
    for (std::size_t i = 0; i < S.features.size(); ++i) {
      const int o = S.features[i].object;
      if (o >= 0 && S.motion_of(o) != MotionState::kStatic) continue;
      idx.push_back(i), a.push_back(S.features[i].previous_pt), b.push_back(S.features[i].pt);
      const cv::Point2f d = b.back() - a.back();
      flow.push_back(std::sqrt(d.dot(d)));
    }
    if (idx.size() >= 15 && detail::median_of(flow) >= 1.0) {
      std::vector<uchar> inlier;
      cv::Mat F;
      try {  // degenerate point sets: no RANSAC this frame rather than an exception out of process()
        F = cv::findFundamentalMat(a, b, cv::FM_RANSAC, C.ransac_threshold, C.ransac_confidence, inlier);
      } catch (const cv::Exception&) {
        F.release();
      }
      if (!F.empty() && inlier.size() == idx.size()) {
        std::vector<char> drop(S.features.size(), 0);
        for (std::size_t k = 0; k < idx.size(); ++k) drop[idx[k]] = !inlier[k];
        std::size_t w = 0;
        for (std::size_t i = 0; i < S.features.size(); ++i) {
          if (drop[i]) continue;
          if (w != i) S.features[w] = std::move(S.features[i]);
          ++w;
        }
        S.features.resize(w);
      }
    }
  }
  out.times.ransac = clock.lap();

  // ---- 4. associate ----
  std::vector<Detection> dets;
  for (const Detection& d : detections) {
    Detection c;
    if (d.score >= C.min_score && clip_detection(d, S.width, S.height, &c)) dets.push_back(c);
  }
  auto in_box = [&](const Detection& d, const cv::Point2f& p) {
    const double mx = C.box_shrink * (d.x2 - d.x1), my = C.box_shrink * (d.y2 - d.y1);
    return p.x >= d.x1 + mx && p.x <= d.x2 - mx && p.y >= d.y1 + my && p.y <= d.y2 - my;
  };
  // the nearest box (lowest bottom edge) containing p, -1 if none
  auto box_of = [&](const cv::Point2f& p) {
    int best = -1;
    for (int d = 0; d < int(dets.size()); ++d)
      if (in_box(dets[std::size_t(d)], p) && (best < 0 || dets[std::size_t(d)].y2 > dets[std::size_t(best)].y2)) best = d;
    return best;
  };
  // Votes count every box a feature is in: where boxes overlap, the object's own box holds all its votes.
  FeatureVotes votes(dets.size());
  for (const auto& f : S.features) {
    if (f.object < 0) continue;
    for (std::size_t d = 0; d < dets.size(); ++d) {
      if (!in_box(dets[d], f.pt)) continue;
      auto& v = votes[d];
      auto it = std::find_if(v.begin(), v.end(), [&](const auto& e) { return e.first == f.object; });
      if (it == v.end()) v.emplace_back(f.object, 1);
      else ++it->second;
    }
  }
  const std::vector<int> ids = S.associator.associate(out.index, dets, votes);
  // Each box's median flow: tracked features inside a box that move otherwise are the background seen
  // through or around the object, not the object.
  std::vector<cv::Point2f> box_flow(dets.size());
  std::vector<char> has_flow(dets.size(), 0);
  {
    std::vector<std::vector<double>> fx(dets.size()), fy(dets.size());
    for (const auto& f : S.features) {
      const int d = f.age > 0 ? box_of(f.pt) : -1;
      if (d < 0) continue;
      fx[std::size_t(d)].push_back(f.pt.x - f.previous_pt.x), fy[std::size_t(d)].push_back(f.pt.y - f.previous_pt.y);
    }
    for (std::size_t d = 0; d < dets.size(); ++d) {
      if (int(fx[d].size()) < C.min_votes) continue;
      box_flow[d] = cv::Point2f(float(detail::median_of(fx[d])), float(detail::median_of(fy[d])));
      has_flow[d] = 1;
    }
  }
  auto moves_with_box = [&](const detail::Feature& f, int d) {
    if (f.age == 0 || !has_flow[std::size_t(d)]) return true;
    const cv::Point2f e = (f.pt - f.previous_pt) - box_flow[std::size_t(d)];
    const cv::Point2f m = box_flow[std::size_t(d)];
    return std::sqrt(e.dot(e)) <= C.object_flow_tolerance + C.object_flow_relative * std::sqrt(m.dot(m));
  };
  {
    std::size_t w = 0;
    for (std::size_t i = 0; i < S.features.size(); ++i) {
      detail::Feature& f = S.features[i];
      const int d = box_of(f.pt);
      int label = d >= 0 && moves_with_box(f, d) ? ids[std::size_t(d)] : -1;
      if (d < 0 && f.object >= 0) {
        const ObjectTrackState* t = S.associator.find(f.object);
        if (t && t->last_frame == out.index) continue;  // its object is detected elsewhere: it slid off
        if (t) label = f.object;                        // undetected object: the feature stays on it
      }
      if (label != f.object) f.observations.clear();
      f.object = label;
      if (w != i) S.features[w] = std::move(f);
      ++w;
    }
    S.features.resize(w);
  }
  out.times.associate = clock.lap();

  // ---- 5. detect ----
  {
    const int cols = std::max(1, C.grid_cols), rows = std::max(1, C.grid_rows);
    const int cells = cols * rows;
    const int quota = std::max(1, C.max_features / cells);
    auto cell_of = [&](const cv::Point2f& p) {
      const int cx = std::clamp(int(p.x * cols / S.width), 0, cols - 1), cy = std::clamp(int(p.y * rows / S.height), 0, rows - 1);
      return cy * cols + cx;
    };
    std::vector<int> in_cell(std::size_t(cells), 0), in_object(dets.size(), 0);
    cv::Mat& mask = S.mask;
    mask.create(S.height, S.width, CV_8U);
    mask.setTo(0);
    const int b = std::max(C.border, 0);
    mask(cv::Rect(b, b, std::max(1, S.width - 2 * b), std::max(1, S.height - 2 * b))).setTo(255);
    for (const auto& f : S.features) {
      ++in_cell[std::size_t(cell_of(f.pt))];
      const int d = box_of(f.pt);
      if (d >= 0) ++in_object[std::size_t(d)];
      cv::circle(mask, f.pt, int(d >= 0 ? C.object_min_distance : C.min_distance), cv::Scalar(0), -1);
    }
    // Shi-Tomasi score (the smaller eigenvalue of the gradient matrix, Shi & Tomasi 1994), its 3x3 local
    // maxima strongest first; one pass serves the grid and the boxes (cv::goodFeaturesToTrack does the
    // same per call, at several times the cost of the score on this image size).
    std::vector<cv::Point2f> fresh;
    const int budget = std::max(0, C.max_features - int(S.features.size()));
    if (budget > 0 || (C.object_features > 0 && !dets.empty())) {
      cv::Mat& eig = S.eig;
      cv::cornerMinEigenVal(gray, eig, C.corner_block, 3);
      double best = 0;
      cv::minMaxLoc(eig, nullptr, &best);
      const float threshold = float(C.quality_level * best);
      const float floor = dets.empty() ? threshold : float(std::min(1.0, C.object_quality)) * threshold;
      std::vector<detail::Corner> candidates;
      if (best > 0) detail::corner_candidates(eig, mask, floor, &candidates);
      detail::Spacing spacing(S.width, S.height, float(std::max(1.0, C.object_min_distance)));
      int taken = 0;
      for (const detail::Corner& c : candidates) {
        const cv::Point2f p(float(c.x), float(c.y));
        if (!S.inside(p)) continue;
        const int d = box_of(p);
        float r;
        if (d >= 0) {
          if (in_object[std::size_t(d)] >= C.object_features) continue;
          r = float(C.object_min_distance);
        } else {
          const int cell = cell_of(p);
          if (c.value < threshold || taken >= budget || in_cell[std::size_t(cell)] >= quota) continue;
          r = float(C.min_distance);
        }
        if (!spacing.free(p, r)) continue;
        spacing.add(p);
        fresh.push_back(p);
        if (d >= 0) {
          ++in_object[std::size_t(d)];
        } else {
          ++in_cell[std::size_t(cell_of(p))];
          ++taken;
        }
      }
    }
    std::vector<cv::Mat> desc;
    if (C.verify_descriptors && !fresh.empty()) desc = S.describe(padded, fresh);
    for (std::size_t k = 0; k < fresh.size(); ++k) {
      detail::Feature f;
      f.id = S.next_feature_id++;
      f.pt = f.previous_pt = fresh[k];
      const int d = box_of(f.pt);
      f.object = d >= 0 ? ids[std::size_t(d)] : -1;
      if (!desc.empty()) f.descriptor = desc[k];
      S.features.push_back(std::move(f));
    }
  }
  out.times.detect = clock.lap();

  // ---- 6. keyframe ----
  {
    std::vector<double> parallax;
    int still = 0;
    for (const auto& f : S.features) {
      if (!f.in_keyframe) continue;
      ++still;
      if (f.object >= 0 && S.motion_of(f.object) != MotionState::kStatic) continue;
      const cv::Point2f d = f.pt - f.keyframe_pt;
      parallax.push_back(std::sqrt(d.dot(d)));
    }
    const double ratio = S.keyframe_features > 0 ? double(still) / S.keyframe_features : 0.0;
    out.keyframe = S.need_keyframe || detail::median_of(parallax) >= C.keyframe_parallax ||
                   ratio < C.keyframe_tracked_ratio || time - S.keyframe_time >= C.keyframe_max_interval;
    if (out.keyframe) {
      S.need_keyframe = false;
      S.keyframe_time = time;
      S.keyframe_features = int(S.features.size());
      for (auto& f : S.features) f.in_keyframe = true, f.keyframe_pt = f.pt;
    }
  }

  // ---- motion state of the detected objects: their features and their boxes over the last motion_frames frames ----
  {
    const int first = out.index - std::max(1, C.motion_frames) + 1;
    for (auto& f : S.features) {
      if (f.object < 0) continue;
      f.observations.push_back({out.index, C.camera.unproject(Eigen::Vector2d(f.pt.x, f.pt.y)).head<2>()});
      while (f.observations.front().frame < first) f.observations.pop_front();
    }
    S.poses.erase(S.poses.begin(), S.poses.lower_bound(first));
    const object::PriorHeights<double> heights;
    std::vector<const object::ClassPrior<double>*> priors(dets.size());  // per detection; null: no prior height
    for (std::size_t d = 0; d < dets.size(); ++d) {
      const Detection& det = dets[d];
      priors[d] = heights.find(object::ObjectClass(int(det.cls)));
      object::BoxObservation<double> box;
      if (priors[d] && motion_box(C, S.width, S.height, det.x1, det.y1, det.x2, det.y2, priors[d]->height, time, &box))
        S.boxes[ids[d]][out.index] = box;
    }
    for (auto it = S.boxes.begin(); it != S.boxes.end();) {
      it->second.erase(it->second.begin(), it->second.lower_bound(first));
      it = it->second.empty() ? S.boxes.erase(it) : std::next(it);
    }
    std::vector<SE3d> T_NC;
    std::map<int, int> slot;  // frame index -> index into T_NC
    for (const auto& [index, pose] : S.poses) slot[index] = int(T_NC.size()), T_NC.push_back(pose);
    object::MotionStateOptions<double> options;
    options.threshold = C.motion_threshold;
    options.min_parallax = C.motion_min_parallax;
    options.min_features = C.motion_min_features;
    for (std::size_t d = 0; d < dets.size(); ++d) {
      const int id = ids[d];
      object::MotionState feature_state = MotionState::kUnknown, box_state = MotionState::kUnknown;
      std::vector<object::FeatureTrack<double>> tracks;
      double feature_statistic = 0;
      if (T_NC.size() >= 3) {
        for (const auto& f : S.features) {
          if (f.object != id) continue;
          object::FeatureTrack<double> track;
          for (const auto& obs : f.observations)
            if (const auto at = slot.find(obs.frame); at != slot.end()) track.push_back({at->second, obs.xy});
          if (track.size() >= 3) tracks.push_back(std::move(track));
        }
        const auto features = object::classify_motion_state(T_NC, tracks, options);
        feature_state = features.state, feature_statistic = features.statistic;
      }
      if (const auto it = S.boxes.find(id); priors[d] && it != S.boxes.end()) {
        std::vector<object::BoxObservation<double>> seen;
        for (auto [index, box] : it->second)
          if (const auto at = slot.find(index); at != slot.end()) box.frame = at->second, seen.push_back(box);
        box_state = object::classify_box_motion(T_NC, seen, motion_box_options(C, priors[d]->sigma_scale)).state;
        // The features' static verdict is blind to motion along the camera's path: dropped where the object's
        // size at the depth it implies does not fit the class (check_static_scale; kept without a usable box).
        if (feature_state == MotionState::kStatic &&
            !object::check_static_scale(T_NC, tracks, feature_statistic, T_NC, seen, priors[d]->sigma_scale, priors[d]->length, options).plausible())
          feature_state = MotionState::kUnknown;
      }
      const MotionState state = feature_state == MotionState::kMoving || box_state == MotionState::kMoving ? MotionState::kMoving
                                : feature_state == MotionState::kStatic || box_state == MotionState::kStatic ? MotionState::kStatic
                                                                                                               : MotionState::kUnknown;
      ObjectTrackState* t = S.associator.find(id);
      if (t && state != MotionState::kUnknown) t->motion = state;
    }
  }
  out.times.associate += clock.lap();

  // ---- output ----
  for (std::size_t d = 0; d < dets.size(); ++d) {
    FrameObject o;
    o.id = ids[d];
    o.cls = dets[d].cls;
    o.x1 = dets[d].x1, o.y1 = dets[d].y1, o.x2 = dets[d].x2, o.y2 = dets[d].y2;
    o.score = dets[d].score;
    o.source_id = dets[d].source_id;
    o.motion = S.motion_of(o.id);
    out.objects.push_back(o);
  }
  for (const auto& f : S.features) {
    FrameFeature g;
    g.id = f.id;
    g.pixel = Eigen::Vector2d(f.pt.x, f.pt.y);
    g.xy = C.camera.unproject(g.pixel).head<2>();
    g.object_id = f.object >= 0 && S.motion_of(f.object) != MotionState::kStatic ? f.object : -1;
    g.age = f.age;
    for (auto& o : out.objects)
      if (o.id == f.object) ++o.features;
    out.features.push_back(g);
  }
  if (out.features.empty()) out.problem = "no features (image without trackable texture)";
  std::swap(S.previous_pyramid, S.pyramid);
  out.times.total = clock.since(t_start);
  return out;
}

}  // namespace dynavig::frontend
