#pragma once
// The system's configuration (issue 8): estimator, front-end and object-tracker options read from a YAML
// file through cv::FileStorage. config/default.yaml documents every parameter (it is write_config() of the
// defaults; tests/system/test_config.cpp keeps the two equal).
//
// File shape: top-level sections `estimator:`, `frontend:`, `objects:`, whose keys are the members'
// names; nested structs are nested maps (estimator.imu_noise, objects.motion_state, objects.priors.<class>),
// vectors are sequences of their length, enums strings, booleans true/false. Keys absent from the file keep
// the given defaults. Camera intrinsics, image size and T_BC are not configured here: they come from the
// KITTI calibration file.
//
// Every member is named once, in visit_config(): reading, writing, the documentation in default.yaml and
// the tests walk the same list, so a member cannot be read but not written, or written undocumented.
//
// Errors: an io::Result failure "FILE: section.key: problem" (cv::FileStorage keeps no line numbers for
// values, so the key path locates the problem), "FILE:LINE: problem" for the YAML parser's own errors.
// Refused: unknown sections and keys (typos), duplicate keys, wrong types, sequences of the wrong length,
// non-finite numbers, values outside the range the member's meaning allows, integers beyond int (which
// OpenCV's parser would silently truncate), control characters, files above kMaxConfigBytes.

#include <opencv2/core.hpp>

#include <algorithm>
#include <array>
#include <cctype>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <fstream>
#include <iterator>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "dynavig/frontend/frame.hpp"
#include "dynavig/io/result.hpp"
#include "dynavig/system/estimator.hpp"
#include "dynavig/system/object_tracker.hpp"

namespace dynavig::system {

struct SystemConfig {
  EstimatorOptions estimator;
  frontend::FrontendConfig frontend;
  ObjectTrackerOptions objects;
};

constexpr std::size_t kMaxConfigBytes = 1 << 20;

namespace config_detail {

// The values a member's meaning allows: lo < x (or <=), x < hi (or <=); `text` for messages and docs.
struct Bound {
  double lo = -HUGE_VAL, hi = HUGE_VAL;
  bool lo_closed = true, hi_closed = true;
  std::string text;
  bool holds(double x) const {
    return (lo_closed ? x >= lo : x > lo) && (hi_closed ? x <= hi : x < hi);
  }
};

inline std::string number_text(double x) {
  // The shortest %g form that reads back to the same double (strtod rounds correctly).
  char buf[40];
  for (int precision = 6; precision <= 17; ++precision) {
    std::snprintf(buf, sizeof buf, "%.*g", precision, x);
    if (std::strtod(buf, nullptr) == x) break;
  }
  return buf;
}
inline Bound any_value() { return {}; }
inline Bound positive() { return {0, HUGE_VAL, false, true, "> 0"}; }
inline Bound non_negative() { return {0, HUGE_VAL, true, true, ">= 0"}; }
inline Bound at_least(double lo) { return {lo, HUGE_VAL, true, true, ">= " + number_text(lo)}; }
inline Bound closed(double lo, double hi) {
  return {lo, hi, true, true, "in [" + number_text(lo) + ", " + number_text(hi) + "]"};
}
inline Bound left_open(double lo, double hi) {
  return {lo, hi, false, true, "in (" + number_text(lo) + ", " + number_text(hi) + "]"};
}
inline Bound right_open(double lo, double hi) {
  return {lo, hi, true, false, "in [" + number_text(lo) + ", " + number_text(hi) + ")"};
}
inline Bound open(double lo, double hi) {
  return {lo, hi, false, false, "in (" + number_text(lo) + ", " + number_text(hi) + ")"};
}
inline Bound angle() { return {0, 3.14159265358979323846, true, false, "in [0, pi)"}; }

template <typename E, std::size_t K>
using Names = std::array<std::pair<const char*, E>, K>;

inline const Names<ObjectMotionModel, 3> kMotionModels = {{{"dynamics", ObjectMotionModel::kDynamics},
                                                           {"constant_velocity", ObjectMotionModel::kConstantVelocity},
                                                           {"ctrv", ObjectMotionModel::kCtrv}}};
inline const char* const kClassKeys[object::kNumObjectClasses] = {"car", "van", "truck", "pedestrian", "cyclist"};

}  // namespace config_detail

// The one list of configurable members. V provides
//   value(key, member, bound, doc)       int, double, bool, Eigen vectors (the bound applies per element)
//   choice(key, member, names, doc)      enums, by name
//   group(key, doc, body)                a nested map; body() visits its members
//   check(holds, key, problem)           a condition across members (after their values are set)
// Groups and values appear in the order default.yaml lists them.
template <typename V>
void visit_config(V& v, EstimatorOptions& o) {
  using namespace config_detail;
  v.value("window_size", o.window_size, at_least(2), "keyframes in the sliding window");
  v.value("use_gnss", o.use_gnss, any_value(), "GNSS positions in the window (false: VIO, GNSS only initialises)");
  v.value("use_vision", o.use_vision, any_value(), "static features in the window (false: INS/GNSS only)");
  v.value("use_imu", o.use_imu, any_value(),
          "IMU preintegration between keyframes (false: vision + GNSS with a constant-velocity model)");
  v.group("motion_noise", "constant-velocity model between keyframes without an IMU (use_imu: false)", [&] {
    v.value("accel", o.motion_noise.accel, positive(), "white-noise acceleration density q_a, m/s^2/sqrt(Hz)");
    v.value("gyro", o.motion_noise.gyro, positive(), "rotation random walk density q_w, rad/sqrt(s)");
    v.value("bias", o.motion_noise.bias, positive(),
            "sigma tying the (unmeasured) biases of consecutive keyframes, rad/s and m/s^2");
  });
  v.group("imu_noise", "continuous-time IMU noise densities", [&] {
    v.value("gyro_noise", o.imu_noise.gyro_noise, positive(), "gyroscope white noise sigma_g, rad/s/sqrt(Hz)");
    v.value("accel_noise", o.imu_noise.accel_noise, positive(), "accelerometer white noise sigma_a, m/s^2/sqrt(Hz)");
    v.value("gyro_bias_walk", o.imu_noise.gyro_bias_walk, positive(),
            "gyroscope bias random walk sigma_bgw, rad/s^2/sqrt(Hz)");
    v.value("accel_bias_walk", o.imu_noise.accel_bias_walk, positive(),
            "accelerometer bias random walk sigma_baw, m/s^3/sqrt(Hz)");
  });
  v.value("gravity", o.gravity, any_value(), "gravity vector in N (ENU), m/s^2; must not be zero");
  v.check(o.gravity.norm() > 0, "gravity", "must not be the zero vector (its direction gives roll and pitch)");
  v.value("pixel_sigma", o.pixel_sigma, positive(), "static feature measurement noise, px");
  v.value("huber_pixels", o.huber_pixels, positive(), "Huber threshold of the static features, px");
  v.value("outlier_pixels", o.outlier_pixels, positive(),
          "static feature observations with a larger reprojection error after a solve are removed, px");
  v.value("min_parallax_rad", o.min_parallax_rad, angle(),
          "minimum ray angle for triangulating a static point, rad");
  v.value("min_depth", o.min_depth, positive(), "nearest accepted triangulated depth, m");
  v.value("max_depth", o.max_depth, positive(), "farthest accepted triangulated depth, m (> min_depth)");
  v.check(o.max_depth > o.min_depth, "max_depth", "must be greater than min_depth");
  v.value("max_iterations", o.max_iterations, at_least(1), "LM iterations per window solve, at most");
  v.value("function_tolerance", o.function_tolerance, closed(0.0, 1.0),
          "a window solve stops when |cost change| / cost falls below this");
  v.value("initial_trust_region_radius", o.initial_trust_region_radius, positive(),
          "LM's initial trust region radius (large: starts near Gauss-Newton)");
  v.value("max_consecutive_invalid_steps", o.max_consecutive_invalid_steps, at_least(1),
          "failed steps in a row (non-finite cost or linear solve) after which a window solve gives up");
  v.value("num_threads", o.num_threads, closed(1, 256), "solver threads");
  v.value("init_fixes", o.init_fixes, at_least(3), "GNSS fixes the initial heading is fitted to");
  v.value("init_min_displacement", o.init_min_displacement, positive(),
          "distance between the first and last initialisation fix, m (a standing start's heading waits for it)");
  v.value("init_standing", o.init_standing, any_value(),
          "start a vehicle found standing at once, heading assumed until it drives off (needs IMU and GNSS)");
  v.value("init_standing_heading", o.init_standing_heading, closed(-M_PI, M_PI),
          "the heading assumed at a standing start, rad from east to the body's forward axis");
  v.value("init_sigma_roll_pitch", o.init_sigma_roll_pitch, positive(),
          "minimum prior standard deviation of the first state's roll and pitch, rad");
  v.value("init_sigma_yaw", o.init_sigma_yaw, positive(), "minimum prior standard deviation of the first yaw, rad");
  v.value("init_sigma_level", o.init_sigma_level, positive(),
          "without an IMU: prior standard deviation of the first roll and pitch (taken as zero), rad");
  v.value("init_sigma_velocity", o.init_sigma_velocity, positive(),
          "minimum prior standard deviation of the first velocity, m/s");
  v.value("init_sigma_gyro_bias", o.init_sigma_gyro_bias, positive(),
          "prior standard deviation of the first gyroscope bias, rad/s");
  v.value("init_sigma_accel_bias", o.init_sigma_accel_bias, positive(),
          "prior standard deviation of the first accelerometer bias, m/s^2");
  v.value("max_buffered_frames", o.max_buffered_frames, at_least(1),
          "frames kept while waiting to initialise (older ones are reported as skipped); after a standing start "
          "also the outputs held while the heading is unknown");
  v.value("marginalize_points_yaw_sigma", o.marginalize_points_yaw_sigma, non_negative(),
          "map points join the marginalisation prior once the newest yaw sigma is below this, rad (0: never)");
  v.value("joint_objects", o.joint_objects, any_value(),
          "objects in the ego's solve (true) or solved after it with the ego poses held (false)");
  v.value("gnss_gate_chi2", o.gnss_gate_chi2, non_negative(),
          "GNSS gate: a fix is taken when its innovation's chi-square (3 dof) against the fix noise plus the predicted "
          "position variance is at most this (16.27: p = 0.001; 0: every fix is taken)");
  v.value("gnss_gate_drift", o.gnss_gate_drift, non_negative(),
          "GNSS gate: growth of the predicted position sigma with the time since the last taken fix, m/s");
  v.value("zupt_sigma_velocity", o.zupt_sigma_velocity, non_negative(),
          "zero-velocity update at standstill: sigma of the zero-velocity factor, m/s (0: no ZUPT)");
  v.value("zupt_imu_threshold", o.zupt_imu_threshold, positive(),
          "ZUPT: largest SHOE statistic of the IMU samples between keyframes (~1 at rest under imu_noise)");
  v.value("zupt_max_flow_px", o.zupt_max_flow_px, non_negative(),
          "ZUPT: largest median displacement of the static features seen by both keyframes, px");
  v.value("zupt_min_features", o.zupt_min_features, at_least(1),
          "ZUPT: fewest static features seen by both keyframes for vision to vouch for the standstill");
  v.value("nhc_sigma_lateral", o.nhc_sigma_lateral, non_negative(),
          "non-holonomic constraint: sigma of the body's sideways velocity on every keyframe, m/s (0: off)");
  v.value("nhc_sigma_vertical", o.nhc_sigma_vertical, non_negative(),
          "non-holonomic constraint: sigma of the body's vertical velocity on every keyframe, m/s (0: off)");
  v.value("vio_gauge_sigma_position", o.vio_gauge_sigma_position, non_negative(),
          "VIO mode: the oldest keyframe's position held at its estimate to this, m (0 here or in the heading: the gauge left free)");
  v.value("vio_gauge_sigma_heading", o.vio_gauge_sigma_heading, non_negative(),
          "VIO mode: the oldest keyframe's heading held at its estimate to this, rad (0 here or in the position: the gauge left free)");
}

template <typename V>
void visit_config(V& v, frontend::FrontendConfig& c) {
  using namespace config_detail;
  v.value("max_features", c.max_features, at_least(1), "feature budget, spread over the grid (equal share per cell)");
  v.value("grid_cols", c.grid_cols, at_least(1), "columns of the feature grid");
  v.value("grid_rows", c.grid_rows, at_least(1), "rows of the feature grid");
  v.value("min_distance", c.min_distance, non_negative(), "distance between features, px");
  v.value("quality_level", c.quality_level, left_open(0, 1),
          "Shi-Tomasi: minimum eigenvalue relative to the image's best corner");
  v.value("corner_block", c.corner_block, closed(1, 31), "Shi-Tomasi window side, px");
  v.value("lk_window", c.lk_window, closed(3, 201), "LK patch side, px");
  v.value("lk_levels", c.lk_levels, closed(0, 10), "LK pyramid levels above the image");
  v.value("lk_iterations", c.lk_iterations, at_least(1), "LK iterations per level, at most");
  v.value("lk_epsilon", c.lk_epsilon, positive(), "a level's LK iterations stop when the update is below this, px");
  v.value("fb_threshold", c.fb_threshold, positive(),
          "forward-backward round trip error above which a track is dropped, px");
  v.value("verify_descriptors", c.verify_descriptors, any_value(), "check tracks with rBRIEF descriptors");
  v.value("max_hamming", c.max_hamming, closed(0, 256), "rBRIEF distance (of 256 bits) above which a track is dropped");
  v.value("ransac_threshold", c.ransac_threshold, positive(), "F-RANSAC distance to the epipolar line, px");
  v.value("ransac_confidence", c.ransac_confidence, open(0, 1), "F-RANSAC confidence");
  v.value("border", c.border, non_negative(), "features closer to the image edge are dropped, px");
  v.value("min_score", c.min_score, closed(0, 1), "detections with a lower score are ignored");
  v.value("match_iou", c.match_iou, closed(0, 1), "box overlap that associates a detection with an object's last box");
  v.value("feature_majority", c.feature_majority, closed(0, 1),
          "share of a detection's object-labelled features that decides its object");
  v.value("max_missed_frames", c.max_missed_frames, non_negative(), "frames an undetected object keeps its id");
  v.value("box_shrink", c.box_shrink, right_open(0, 0.5),
          "features within this fraction of the box size from its edge are not the object's");
  v.value("object_features", c.object_features, non_negative(), "corners kept inside each detected box, beyond the grid budget");
  v.value("object_min_distance", c.object_min_distance, non_negative(), "distance between features inside boxes, px");
  v.value("object_quality", c.object_quality, left_open(0, 1),
          "inside boxes, corners down to this share of the image's Shi-Tomasi threshold");
  v.value("min_votes", c.min_votes, at_least(1), "features a majority needs at least");
  v.value("object_flow_tolerance", c.object_flow_tolerance, non_negative(),
          "a feature in a box whose flow differs from the box's median flow by more than tolerance + relative * "
          "|median flow| is background, px");
  v.value("object_flow_relative", c.object_flow_relative, non_negative(), "see object_flow_tolerance");
  v.value("keyframe_parallax", c.keyframe_parallax, positive(),
          "new keyframe: median displacement of static features since the last keyframe, px");
  v.value("keyframe_tracked_ratio", c.keyframe_tracked_ratio, closed(0, 1),
          "new keyframe: features still tracked from the last keyframe / its features, below this");
  v.value("keyframe_max_interval", c.keyframe_max_interval, positive(), "new keyframe: time since the last one, s");
  v.value("motion_frames", c.motion_frames, at_least(4),
          "motion state: the last frames whose camera poses (the newest frame's comes after it) judge features "
          "(3 posed observations each) and boxes (5 over 1 s)");
  v.value("motion_threshold", c.motion_threshold, positive(),
          "motion state: relative std of the static-triangulated depth sequence above which an object moves");
  v.value("motion_min_parallax", c.motion_min_parallax, angle(), "motion state: minimum ray angle, rad");
  v.value("motion_min_features", c.motion_min_features, at_least(1), "motion state: features an object needs");
  v.value("motion_box_sigma_px", c.motion_box_sigma_px, positive(), "motion state from the boxes: box edge noise, px");
  v.value("motion_box_extent", c.motion_box_extent, positive(),
          "motion state from the boxes: how far the part of an object its box sees moves as the view changes, m");
  v.value("cpu_stage_times", c.cpu_stage_times, any_value(),
          "stage times in the front-end thread's CPU time instead of wall clock (benchmarks)");
}

template <typename V>
void visit_config(V& v, ObjectTrackerOptions& o) {
  using namespace config_detail;
  v.group("priors", "class size priors (KITTI tracking label means); height 0 disables a class", [&] {
    for (int k = 0; k < object::kNumObjectClasses; ++k) {
      object::ClassPrior<double>& p = o.priors.classes[k];
      v.group(kClassKeys[k], "", [&] {
        v.value("height", p.height, non_negative(), "mean height, m (0: objects of this class are not tracked)");
        v.value("width", p.width, positive(), "mean width, m");
        v.value("length", p.length, positive(), "mean length, m");
        v.value("sigma_scale", p.sigma_scale, positive(), "relative spread of the class's heights (scale prior sigma)");
        v.value("sigma_length", p.sigma_length, non_negative(),
                "relative spread of the class's lengths at a given height (box factor's shape spread; 0: none)");
        v.value("sigma_width", p.sigma_width, non_negative(),
                "relative spread of the class's widths at a given height (box factor's shape spread; 0: none)");
      });
    }
  });
  v.choice("model", o.model, kMotionModels,
           "motion model: dynamics (velocity in N, Sigma = sigma_velocity^2 exp(|v| k_O)), constant_velocity "
           "(fixed Sigma = sigma_velocity^2), ctrv (constant turn rate, velocity in O)");
  v.value("feature_sigma", o.feature_sigma, positive(),
          "object feature noise on the normalised plane (1 px at KITTI's 721.5377 px focal length)");
  v.value("huber", o.huber, positive(), "Huber threshold of the object features, whitened units");
  v.value("box_sigma", o.box_sigma, positive(), "box edge noise on the normalised plane (2 px at 721.5377 px)");
  v.value("sigma_position", o.sigma_position, positive(),
          "constant-velocity step over one keyframe interval: position deviation from the prediction, m");
  v.value("sigma_yaw", o.sigma_yaw, positive(), "the same step's yaw deviation, rad");
  v.value("sigma_velocity", o.sigma_velocity, positive(),
          "velocity change per keyframe at standstill [v_psi rad/s, v m/s x 3]");
  v.value("k_O", o.k_O, non_negative(), "dynamics model growth of sigma_velocity with speed, per m/s");
  v.value("sigma_lateral_velocity", o.sigma_lateral_velocity, positive(),
          "velocity across the object's heading (slip, heading against chord), m/s");
  v.value("scale_normalised_motion", o.scale_normalised_motion, any_value(),
          "moving objects' kinematic and dynamics factors divided by the scale on their translational rows (without "
          "it the motion factors shrink a monocular object's scale; false: the paper's factors)");
  v.value("static_sigma_position", o.static_sigma_position, positive(), "a static object's position step, m");
  v.value("static_sigma_yaw", o.static_sigma_yaw, positive(), "a static object's yaw step, rad");
  v.value("point_prior_sigma", o.point_prior_sigma, positive(), "shape prior on each object point in O, m");
  v.value("gauge_sigma_position", o.gauge_sigma_position, positive(),
          "gauge prior on the first state's position until the first marginalisation, m");
  v.value("gauge_sigma_yaw", o.gauge_sigma_yaw, positive(), "gauge prior on the first state's yaw, rad");
  v.value("init_views", o.init_views, at_least(2), "consecutive keyframes with a box before an object is initialised");
  v.value("still_speed", o.still_speed, non_negative(), "speed below which an object counts as still, m/s");
  v.value("max_missed", o.max_missed, non_negative(), "keyframes without an observation before an object is dropped");
  v.value("static_confirm", o.static_confirm, at_least(1), "still keyframes before an object becomes static");
  v.group("motion_state", "motion state classifier (object/motion_state.hpp)", [&] {
    object::MotionStateOptions<double>& m = o.motion_state;
    v.value("threshold", m.threshold, positive(), "static when the median relative depth spread is below this");
    v.value("min_parallax", m.min_parallax, angle(), "angle between the two rays of a pair, rad");
    v.value("min_depth", m.min_depth, positive(), "depth in both cameras of a pair, m");
    v.value("min_pairs", m.min_pairs, at_least(2), "valid pairs per feature (a spread needs two depths)");
    v.value("min_features", m.min_features, at_least(1), "features an object needs");
  });
  v.value("min_baseline", o.min_baseline, non_negative(),
          "camera travel over the window below which the scale is held (unobservable), m");
  v.value("align_speed", o.align_speed, non_negative(),
          "the heading is re-set once from the estimated velocity when it is this fast over align_states "
          "states, m/s");
  v.value("align_states", o.align_states, at_least(1), "states the speed must stay above align_speed for that");
  v.value("revive_gate", o.revive_gate, positive(),
          "a static object whose box is off by more than this many sigmas in revive_keyframes keyframes in a row "
          "moves again");
  v.value("revive_keyframes", o.revive_keyframes, at_least(1), "keyframes in a row for revive_gate");
  v.value("refine_static", o.refine_static, any_value(),
          "a static object's pose re-fitted after each solve to its boxes since its confirmation and the window's "
          "information then, at the confirmation's scale (false: held as confirmed)");
  v.value("static_max_views", o.static_max_views, at_least(1), "newest boxes of a static object kept for refine_static");
  v.value("ground_contact", o.ground_contact, any_value(),
          "moving objects' box bottoms on the road the ego has driven (object/ground_factor.hpp), and static "
          "objects' in refine_static");
  v.value("ground_sigma_pitch", o.ground_sigma_pitch, non_negative(),
          "the camera's pitch error against the road, rad: the ground contact's deviation grows by it times the range");
  v.group("road", "the road under objects, from the ego's keyframes (object/road_surface.hpp)", [&] {
    object::RoadSurfaceOptions<double>& r = o.road;
    v.value("body_height", r.body_height, non_negative(), "body (IMU) origin above the road, m (KITTI: 0.93)");
    v.value("sigma_height", r.sigma_height, positive(), "road roughness and ego height error, m");
    v.value("sigma_attitude", r.sigma_attitude, non_negative(),
            "the body's tilt against the road (suspension, crossfall), rad: grows the deviation with distance");
    v.value("curvature", r.curvature, non_negative(),
            "the road grade's change per metre, 1/m (0.0015: roads designed for 50 km/h)");
    v.value("max_distance", r.max_distance, positive(), "no road height farther than this from every ego sample, m");
    v.value("max_samples", r.max_samples, at_least(1), "ego keyframes kept as road samples");
  });
}

template <typename V>
void visit_config(V& v, SystemConfig& c) {
  v.group("estimator", "sliding-window estimator (system/estimator.hpp)", [&] { visit_config(v, c.estimator); });
  v.group("frontend", "vision front-end (frontend/frame.hpp)", [&] { visit_config(v, c.frontend); });
  v.group("objects", "object tracker (system/object_tracker.hpp)", [&] { visit_config(v, c.objects); });
}

namespace config_detail {

inline std::string key_path(const std::vector<std::string>& path, const std::string& key) {
  std::string out;
  for (const auto& p : path) out += p + ".";
  return out + key;
}

// Reads the keys present in a parsed file over the values already in the config.
class Reader {
 public:
  Reader(std::string file, cv::FileNode root) : file_(std::move(file)) { nodes_.push_back(root); }

  const std::string& error() const { return error_; }

  template <typename T>
  void value(const char* key, T& x, const Bound& bound, const char*) {
    if (listing_) return known_.push_back(key);
    cv::FileNode n;
    if (!find(key, &n)) return;
    read(key, n, x, bound);
  }

  template <int N>
  void value(const char* key, Eigen::Matrix<double, N, 1>& x, const Bound& bound, const char*) {
    if (listing_) return known_.push_back(key);
    cv::FileNode n;
    if (!find(key, &n)) return;
    if (!n.isSeq() || int(n.size()) != N) {
      return fail(key, "expected a sequence of " + std::to_string(N) + " numbers, got " +
                           (n.isSeq() ? std::to_string(n.size()) + " elements" : describe(n)));
    }
    Eigen::Matrix<double, N, 1> read_value;
    for (int i = 0; i < N; ++i) {
      if (!read(std::string(key) + "[" + std::to_string(i) + "]", n[i], read_value(i), bound)) return;
    }
    x = read_value;
  }

  template <typename E, std::size_t K>
  void choice(const char* key, E& x, const Names<E, K>& names, const char*) {
    if (listing_) return known_.push_back(key);
    cv::FileNode n;
    if (!find(key, &n)) return;
    std::string expected;
    for (const auto& [name, e] : names) expected += std::string(expected.empty() ? "" : ", ") + name;
    if (!n.isString()) return fail(key, "expected one of " + expected + ", got " + describe(n));
    const std::string s = plain(n);
    for (const auto& [name, e] : names) {
      if (s == name) {
        x = e;
        return;
      }
    }
    fail(key, "expected one of " + expected + ", got '" + s + "'");
  }

  template <typename Body>
  void group(const char* key, const char*, Body&& body) {
    if (listing_) return known_.push_back(key);
    cv::FileNode n;
    if (!find(key, &n)) return;
    if (!n.isMap()) return fail(key, "expected a map of keys, got " + describe(n));
    path_.push_back(key);
    nodes_.push_back(n);
    body_of_map(body);
    nodes_.pop_back();
    path_.pop_back();
  }

  void check(bool holds, const char* key, const std::string& problem) {
    if (!listing_ && error_.empty() && !holds) fail(key, problem);
  }

  // The top level: a map of sections (or nothing, for a file of comments only).
  template <typename Body>
  void root(Body&& body) {
    const cv::FileNode& n = nodes_.back();
    if (n.isNone()) return;
    if (!n.isMap()) {
      error_ = file_ + ": expected a map of sections (estimator, frontend, objects) at the top level, got " + describe(n);
      return;
    }
    body_of_map(body);
  }

 private:
  // Unknown and duplicate keys first (in file order), then the values.
  template <typename Body>
  void body_of_map(Body& body) {
    std::vector<const char*> outer;
    outer.swap(known_);
    listing_ = true;
    body();
    listing_ = false;
    std::vector<std::string> seen;
    for (auto it = nodes_.back().begin(); it != nodes_.back().end() && error_.empty(); ++it) {
      const std::string name = (*it).name();
      if (std::find(seen.begin(), seen.end(), name) != seen.end()) return fail(name, "duplicate key");
      seen.push_back(name);
      if (std::none_of(known_.begin(), known_.end(), [&](const char* k) { return name == k; })) {
        std::string keys;
        for (const char* k : known_) keys += std::string(keys.empty() ? "" : ", ") + k;
        if (path_.empty()) {
          error_ = file_ + ": unknown section '" + name + "' (sections: " + keys + ")";
        } else {
          fail(name, "unknown key (keys of " + join_path() + ": " + keys + ")");
        }
        return;
      }
    }
    known_.swap(outer);
    if (error_.empty()) body();
  }

  std::string join_path() const {
    std::string out;
    for (const auto& p : path_) out += (out.empty() ? "" : ".") + p;
    return out;
  }

  bool find(const char* key, cv::FileNode* n) {
    if (!error_.empty()) return false;
    // By name among the children (a key given with no value is a node of type NONE, still an error).
    for (auto it = nodes_.back().begin(); it != nodes_.back().end(); ++it) {
      if ((*it).name() == key) {
        *n = *it;
        return true;
      }
    }
    return false;
  }

  void fail(const std::string& key, const std::string& problem) {
    if (error_.empty()) error_ = file_ + ": " + key_path(path_, key) + ": " + problem;
  }

  // A plain scalar's text without a trailing " # comment" (OpenCV keeps it in unquoted strings).
  static std::string plain(const cv::FileNode& n) {
    std::string s = n.string();
    for (std::size_t i = 0; i < s.size(); ++i) {
      if (s[i] == '#' && i > 0 && (s[i - 1] == ' ' || s[i - 1] == '\t')) {
        s.erase(i);
        break;
      }
    }
    while (!s.empty() && (s.back() == ' ' || s.back() == '\t')) s.pop_back();
    return s;
  }

  static std::string describe(const cv::FileNode& n) {
    if (n.isInt()) return "the integer " + std::to_string(int(n));
    if (n.isReal()) return "the number " + number_text(double(n));
    if (n.isString()) return "the string '" + plain(n) + "'";
    if (n.isSeq()) return "a sequence";
    if (n.isMap()) return "a map";
    return "an empty value";
  }

  bool read(const std::string& key, const cv::FileNode& n, double& x, const Bound& bound) {
    if (!n.isInt() && !n.isReal()) return fail(key, "expected a number, got " + describe(n)), false;
    const double v = n.isInt() ? double(int(n)) : double(n);
    if (!std::isfinite(v)) return fail(key, "non-finite value " + number_text(v)), false;
    if (!bound.holds(v)) return fail(key, "must be " + bound.text + ", got " + number_text(v)), false;
    x = v;
    return true;
  }
  bool read(const std::string& key, const cv::FileNode& n, int& x, const Bound& bound) {
    if (!n.isInt()) return fail(key, "expected an integer, got " + describe(n)), false;
    const int v = int(n);
    if (!bound.holds(v)) return fail(key, "must be " + bound.text + ", got " + std::to_string(v)), false;
    x = v;
    return true;
  }
  bool read(const std::string& key, const cv::FileNode& n, bool& x, const Bound&) {
    const std::string s = n.isString() ? plain(n) : "";
    if (s != "true" && s != "false") return fail(key, "expected true or false, got " + describe(n)), false;
    x = s == "true";
    return true;
  }

  std::string file_;
  std::string error_;
  std::vector<cv::FileNode> nodes_;
  std::vector<std::string> path_;
  std::vector<const char*> known_;
  bool listing_ = false;
};

// Writes every member with its documentation as a comment above it.
class Writer {
 public:
  std::string text;

  template <typename T>
  void value(const char* key, const T& x, const Bound& bound, const char* doc) {
    comment(doc, bound.text);
    line(std::string(key) + ": " + scalar(x));
  }
  template <int N>
  void value(const char* key, const Eigen::Matrix<double, N, 1>& x, const Bound& bound, const char* doc) {
    comment(doc, bound.text.empty() ? "" : "each " + bound.text);
    std::string s = "[";
    for (int i = 0; i < N; ++i) s += (i ? ", " : "") + scalar(x(i));
    line(std::string(key) + ": " + s + "]");
  }
  template <typename E, std::size_t K>
  void choice(const char* key, const E& x, const Names<E, K>& names, const char* doc) {
    comment(doc, "");
    for (const auto& [name, e] : names) {
      if (e == x) line(std::string(key) + ": " + name);
    }
  }
  template <typename Body>
  void group(const char* key, const char* doc, Body&& body) {
    if (indent_ == 0) text += "\n";  // a blank line before each section
    comment(doc, "");
    line(std::string(key) + ":");
    indent_ += 2;
    body();
    indent_ -= 2;
  }
  void check(bool, const char*, const std::string&) {}

 private:
  static std::string scalar(bool x) { return x ? "true" : "false"; }
  static std::string scalar(int x) { return std::to_string(x); }
  static std::string scalar(double x) {
    std::string s = number_text(x);
    // A real must not read back as an integer key's type: keep a '.' or an exponent.
    if (s.find_first_of(".e") == std::string::npos) s += ".0";
    return s;
  }
  // "# doc; range", wrapped at 110 columns.
  void comment(const char* doc, const std::string& range) {
    std::string c = doc;
    if (!range.empty()) c += (c.empty() ? "" : "; ") + range;
    std::istringstream words(c);
    std::string word, current;
    while (words >> word) {
      if (!current.empty() && std::size_t(indent_) + current.size() + 1 + word.size() > 110) {
        line(current);
        current.clear();
      }
      current += (current.empty() ? "# " : " ") + word;
    }
    if (!current.empty()) line(current);
  }
  void line(const std::string& s) { text += std::string(std::size_t(indent_), ' ') + s + "\n"; }
  int indent_ = 0;
};

// Checks OpenCV's parser does not see: control characters (a binary file); integers beyond int, which it
// truncates silently (99999999999 reads as 1215752191); an indented first key, after which OpenCV 4.6
// drops the unindented keys that follow without a word (" a: 1\nb: 2" reads as {a: 1}), or loops forever
// (" s: 5\nont-\n2", found by tests/fuzz/fuzz_config.cpp); a top-level sequence, on which it can loop too
// ("----)\n----\n2", the same); tags. Returns the problem with its line, or "".
inline std::string prescan(const std::string& file, const std::string& text) {
  {
    std::size_t line = 1, begin = 0;
    while (begin < text.size()) {
      std::size_t end = text.find('\n', begin);
      if (end == std::string::npos) end = text.size();
      const std::size_t first = text.find_first_not_of(" \t\r", begin);
      const bool marker = first < end && text.compare(first, 3, "---") == 0 &&
                          (first + 3 >= end || std::string(" \t\r#").find(text[first + 3]) != std::string::npos);
      if (first < end && text[first] != '#' && text[first] != '%' && !marker) {
        if (first > begin) return io::where(file, line) + "the first key is indented (the top level starts in column 1)";
        if (text[first] == '-' || text[first] == '[') {
          return io::where(file, line) + "the top level is a sequence, not a map of sections (estimator, frontend, objects)";
        }
        break;
      }
      begin = end + 1;
      ++line;
    }
  }
  std::size_t line = 1;
  bool quoted = false, comment = false;
  char quote = 0;
  for (std::size_t i = 0; i < text.size(); ++i) {
    const unsigned char c = static_cast<unsigned char>(text[i]);
    if (c == '\n') {
      ++line;
      quoted = comment = false;
      continue;
    }
    if ((c < 0x20 && c != '\t' && c != '\r') || c == 0x7f) {
      char hex[8];
      std::snprintf(hex, sizeof hex, "0x%02x", c);
      return io::where(file, line) + "control character " + hex + " (not a YAML text file)";
    }
    if (comment) continue;
    if (quoted) {
      if (char(c) == quote) quoted = false;
      continue;
    }
    if (c == '"' || c == '\'') {
      quoted = true;
      quote = char(c);
      continue;
    }
    if (c == '#' && (i == 0 || text[i - 1] == ' ' || text[i - 1] == '\t')) {
      comment = true;
      continue;
    }
    // Tags (!!binary, !!opencv-matrix) have no place in a configuration; OpenCV 4.6's base64 decoder
    // loops forever on some (fuzz_config finding: "t: !!binary \xce\xce0x1p3)7pi\xff }").
    if (c == '!') return io::where(file, line) + "a YAML tag ('!'), not used in a configuration file";
    // A run of digits that starts a token and is not part of a real or a word.
    if (c >= '0' && c <= '9' && (i == 0 || std::string(" \t:[{,+-").find(text[i - 1]) != std::string::npos)) {
      std::size_t j = i;
      if (c == '0' && i + 1 < text.size() && (text[i + 1] == 'x' || text[i + 1] == 'X')) {  // hex, as strtol reads it
        j = i + 2;
        while (j < text.size() && std::isxdigit(static_cast<unsigned char>(text[j])) && j - i < 12) ++j;
        if (j - i > 10 || (j - i == 10 && text[i + 2] > '7')) {
          return io::where(file, line) + "integer " + text.substr(i, j - i) + " out of range (int)";
        }
        i = j - 1;
        continue;
      }
      while (j < text.size() && text[j] >= '0' && text[j] <= '9') ++j;
      const bool real = j < text.size() && std::string(".eE").find(text[j]) != std::string::npos;
      const bool word = j < text.size() && (std::isalpha(static_cast<unsigned char>(text[j])) || text[j] == '_');
      if (!real && !word) {
        std::size_t k = i;
        while (k + 1 < j && text[k] == '0') ++k;
        const std::string digits = text.substr(k, j - k);
        const bool negative = i > 0 && text[i - 1] == '-';
        if (digits.size() > 10 || (digits.size() == 10 && digits > (negative ? "2147483648" : "2147483647"))) {
          return io::where(file, line) + "integer " + std::string(negative ? "-" : "") + digits +
                 " out of range (int)";
        }
      }
      i = j - 1;
    }
  }
  return "";
}

// "(LINE): problem" in a parse error's function field (OpenCV 4's persistence parsers put it there).
inline bool parser_message(const cv::Exception& e, std::size_t* line, std::string* problem) {
  const std::string& f = e.func;
  if (f.size() < 4 || f[0] != '(') return false;
  std::size_t i = 1;
  *line = 0;
  while (i < f.size() && i < 12 && f[i] >= '0' && f[i] <= '9') *line = *line * 10 + std::size_t(f[i++] - '0');
  if (i == 1 || f.compare(i, 3, "): ") != 0) return false;
  *problem = f.substr(i + 3);
  return true;
}

}  // namespace config_detail

// `text` is the file's content; `path` names it in messages.
inline io::Result<SystemConfig> parse_config(const std::string& path, const std::string& text, SystemConfig defaults) {
  using R = io::Result<SystemConfig>;
  if (text.size() > kMaxConfigBytes) {
    return R::failure(path + ": " + std::to_string(text.size()) + " bytes, more than a configuration file's " +
                      std::to_string(kMaxConfigBytes));
  }
  if (std::string problem = config_detail::prescan(path, text); !problem.empty()) return R::failure(problem);
  // OpenCV picks the format from the first bytes; a file without the "%YAML" directive gets one (its
  // parse errors then count one line too many).
  const bool has_directive = text.compare(0, 5, "%YAML") == 0;
  const std::string yaml = has_directive ? text : "%YAML:1.0\n" + text;
  std::size_t num_lines = std::size_t(std::count(text.begin(), text.end(), '\n'));
  if (!text.empty() && text.back() != '\n') ++num_lines;
  try {
    cv::FileStorage fs(yaml, cv::FileStorage::READ | cv::FileStorage::MEMORY | cv::FileStorage::FORMAT_YAML);
    if (!fs.isOpened()) return R::failure(path + ": not a YAML file OpenCV can read");
    config_detail::Reader reader(path, fs.root());
    reader.root([&] { visit_config(reader, defaults); });
    if (!reader.error().empty()) return R::failure(reader.error());
    return R::success(std::move(defaults));
  } catch (const cv::Exception& e) {
    std::size_t line = 0;
    std::string problem;
    if (config_detail::parser_message(e, &line, &problem)) {
      if (!has_directive && line > 0) --line;
      line = std::min(std::max<std::size_t>(line, 1), std::max<std::size_t>(num_lines, 1));
      return R::failure(io::where(path, line) + problem + " (YAML)");
    }
    return R::failure(path + ": OpenCV could not read it as YAML: " + e.err);
  } catch (const std::exception& e) {
    return R::failure(path + ": " + e.what());
  }
}

inline io::Result<SystemConfig> read_config(const std::string& path, SystemConfig defaults) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return io::Result<SystemConfig>::failure(path + ": cannot open file");
  std::string text;
  char buf[4096];
  while (in.read(buf, sizeof buf) || in.gcount() > 0) {
    text.append(buf, std::size_t(in.gcount()));
    if (text.size() > kMaxConfigBytes) break;  // parse_config names the problem
  }
  return parse_config(path, text, std::move(defaults));
}

// The whole configuration as YAML that parse_config reads back to the same values, each member documented.
inline std::string config_text(SystemConfig config) {
  config_detail::Writer writer;
  writer.text =
      "%YAML:1.0\n"
      "# DynaVIG configuration (dynavig::system::read_config). Every key is optional: a key left out keeps its\n"
      "# default, the value written here. Unknown keys are errors. Camera intrinsics and T_BC come from the\n"
      "# KITTI calibration file, not from here.\n";
  visit_config(writer, config);
  return writer.text;
}

// Writes config_text(config) to `path`; false with *error "FILE: problem" when it cannot.
inline bool write_config(const std::string& path, const SystemConfig& config, std::string* error = nullptr) {
  std::ofstream out(path, std::ios::binary);
  out << config_text(config);
  out.flush();
  if (!out) {
    if (error) *error = path + ": cannot write file";
    return false;
  }
  return true;
}

}  // namespace dynavig::system
