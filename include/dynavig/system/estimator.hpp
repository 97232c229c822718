#pragma once
// The sliding-window estimator (DESIGN §1, §5; issue 8): IMU, GNSS and static features in one window of
// keyframes, minimised by the solver after every keyframe, the oldest keyframe marginalised into a prior.
//
// States: per keyframe a navigation state split into pose [p, q] and speed-bias [v, bg, ba]
// (imu::SplitNavState); map points in N, eliminated by the Schur complement.
// Factors: IMU preintegration between consecutive keyframes (re-integrated when the bias moves, DESIGN §4),
// GNSS positions on the keyframe of their frame (gated: EstimatorOptions::gnss_gate_chi2), static features
// (pixels, Huber), zero velocity on keyframes found standing (EstimatorOptions::zupt_*), optionally no side slip
// on every keyframe (EstimatorOptions::nhc_*), a prior on the first keyframe until the first marginalisation, then
// the marginalisation prior; in VIO mode the oldest keyframe's position and heading held (vio_gauge_*).
//
// Initialisation (GNSS + IMU): frames are buffered until `init_fixes` GNSS fixes span at least
// `init_min_displacement` metres; position, attitude and speed at the first of them come from fitting the
// IMU's dead-reckoned track (velocity along the body x axis, so yaw = atan2(v_n, v_e) as DESIGN §3 has it)
// to the fixes, started from the accelerometer's gravity direction and the first fixes' heading. Without GNSS in
// the window (VIO mode) the fixes serve only this initialisation, so both modes start alike.
//
// Standing start (`init_standing`, with IMU and GNSS in the window): when no fixes span the displacement but the
// latest `init_fixes` are one point (each within chi-square 16.27 of their mean) and the IMU is still over them
// (SHOE statistic <= zupt_imu_threshold), the window starts there: position the fixes' mean, zero velocity, roll
// and pitch from the mean specific force, the gyro bias from the mean rate, and the heading, unobservable standing,
// assumed (`init_standing_heading`). The estimator then works in a frame L that is N turned about the vertical
// through the standing point by the unknown heading error psi. Until the IMU first finds a stretch not still, or
// the second fix in a row lies off the pivot (a lone one is dropped as an outlier), the vehicle is standing: its
// keyframes get the zero-velocity factor (from a standstill the IMU alone tells: nothing moves off without an
// acceleration; so also without vision) and its fixes are used as they are (L and N agree at the pivot). Later
// fixes wait, only their height used (the same in L and N).
// Once the waiting fixes reach `init_min_displacement` from the standing point, psi is fitted in closed form to
// them and the window's positions at their frames (a rotation about the pivot; find_heading has the weights and the
// outlier tests); the fixes in the window, and every later one, then
// enter the window turned into L, and the outputs (frames and objects) are turned into N by T_NL. Nothing inside
// the window is rotated: L stays the working frame, so a psi of any size costs no re-linearisation. Outputs wait
// until psi is known; a vehicle that never drives off has its outputs released with the heading assumed
// (FrameEstimate::heading_assumed) at finish() or beyond max_buffered_frames. Otherwise, a vehicle standing at
// the start waits for motion (its frames stay buffered, the oldest beyond `max_buffered_frames` are reported as
// skipped).
//
// Marginalisation: the oldest keyframe's states go into the prior with the factors on them (IMU, GNSS, the
// previous prior) and, once the heading is known (EstimatorOptions::marginalize_points_yaw_sigma), with the map
// points it sees, each with all its observations in the window (the points a keyframe "hosts", as Basalt and DSO
// marginalise them): the prior then holds what vision said about the keyframes' relative poses, which ties the
// heading to the path's shape beyond one window. Those observations leave the window with the point; a feature
// still tracked later starts a new point from its later views, so no observation counts twice (VINS-Mono keeps the
// later ones in the window as well). Before that the oldest keyframe's views are dropped, which is consistent
// (information lost, none invented): a dense prior linearised while the heading is still degrees off resists its
// correction (its rigid-rotation null space is exact to first order only), which cost test_estimator's scene up to
// 0.4 m of ATE (bench/RESULTS.md, "Estimator accuracy").

// Objects (optional, system/object_tracker.hpp): with ObjectTrackerOptions given, every keyframe's object
// observations go to an ObjectTracker, solved after the ego with the ego poses held (or, with
// joint_objects, in the ego's problem: object features then constrain the ego poses too, the paper's joint
// estimation); static objects' points become map points with their observations, and an object that
// starts moving again takes its features back.
//
// No IMU (use_imu = false, issue 8's ablation): a constant-velocity motion factor
// (motion/constant_velocity_factor.hpp) between consecutive keyframes takes the IMU factor's place (also in
// the marginalisation), IMU samples are ignored, a new keyframe's pose is fitted to the map before the window's
// solve (align_newest()), frames between keyframes take the model's smoothed mean between the two
// (between_keyframes()), and the first state comes from the GNSS fixes alone: position from the fix, velocity from the
// first difference of fixes, yaw = atan2(v_n, v_e), roll = pitch = 0 (a ground vehicle taken as level).
// The biases stay in the states (one layout for both modes) at their prior's zero, tied by the motion factor.

// Outputs are fixed-lag: a frame's estimate is final when its keyframe leaves the window (or at finish()),
// non-keyframes are predicted with the IMU from their keyframe's final state. latest() gives the
// current filter-like estimate for online use.

#include <Eigen/Geometry>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <deque>
#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <unordered_map>
#include <unordered_set>
#include <utility>
#include <vector>

#include "dynavig/camera/reprojection_factor.hpp"
#include "dynavig/camera/triangulation.hpp"
#include "dynavig/gnss/gnss_factor.hpp"
#include "dynavig/imu/heading_position_prior.hpp"
#include "dynavig/imu/imu_factor.hpp"
#include "dynavig/imu/nav_state_prior.hpp"
#include "dynavig/imu/non_holonomic.hpp"
#include "dynavig/imu/preintegration.hpp"
#include "dynavig/imu/split_nav_state.hpp"
#include "dynavig/imu/zero_velocity.hpp"
#include "dynavig/motion/constant_velocity_factor.hpp"
#include "dynavig/solver/marginalization.hpp"
#include "dynavig/solver/solver.hpp"
#include "dynavig/system/object_tracker.hpp"

namespace dynavig::system {

struct EstimatorOptions {
  int window_size = 10;   // keyframes
  bool use_gnss = true;   // false: VIO (GNSS only initialises)
  bool use_vision = true;
  // false: no IMU (vision + GNSS): a constant-velocity model between keyframes, initialisation from GNSS alone.
  bool use_imu = true;
  // The constant-velocity model without an IMU (q_a, q_w, the biases' tie); the defaults allow a car's
  // ~1 m/s velocity change and ~0.2 rad heading change per second at one sigma.
  motion::ConstantVelocityNoise<double> motion_noise{1.0, 0.2, 1e-3};
  // Without an IMU the first roll and pitch are taken as zero: their prior sigma, rad (slopes, body roll).
  double init_sigma_level = 0.03;
  camera::Pinhole<double> camera;  // rectified image intrinsics (pixels)
  SE3d T_BC;                       // camera in body
  imu::ImuNoise<double> imu_noise;
  Eigen::Vector3d gravity = imu::default_gravity<double>();

  double pixel_sigma = 1.0;   // px, static feature measurement noise
  double huber_pixels = 2.0;  // px, Huber threshold of the static features
  double outlier_pixels = 5.0;  // px, observations beyond this after a solve are removed
  double min_parallax_rad = 0.02;
  double min_depth = 1.0, max_depth = 120.0;  // m, accepted triangulations
  // 20, not 8: at 8 most window solves stopped at the limit (43 of 49 on the KITTI 0000 replica, 18 of 28 on
  // dynavig-sim urban at 0.5 m GNSS), so no outliers were removed and a heading 20 deg off after the
  // initialisation took ~40 keyframes to correct (0000: camera ATE 0.890 -> 0.251 m; docs/replay.md).
  int max_iterations = 20;
  // A window solve stops when |cost change| / cost falls below it. 1e-6 (Ceres' default), not 1e-9: on five
  // KITTI replicas x four GNSS seeds the camera ATE was level (paired differences -0.022 to +0.001 m) at 12-26 %
  // less back-end time a keyframe; the steps past 1e-6 changed the cost by far less than one whitened unit
  // (docs/replay.md).
  double function_tolerance = 1e-6;
  double initial_trust_region_radius = 1e12;  // LM starts near Gauss-Newton (see optimize())
  // Trial steps in a row with a non-finite cost (a point pushed behind a camera) or a failed linear solve after
  // which a window solve gives up. 10, not the solver's 5: from the radius above, rejection k divides the radius
  // by 2^k, and a point weakly fixed along its ray needed radius ~4e3 (the 8th trial) before its step stayed in
  // front of the cameras. At 5 those solves failed and the window kept its prediction: 1 of 33 solves on the
  // KITTI 0006 replica at GNSS 0.1-0.5 m, 1 of 113 on 0011 at 0.5 m, 1 of 116 on 0004 at 0.1 m; at 10 none of
  // them failed (docs/replay.md).
  int max_consecutive_invalid_steps = 10;
  int num_threads = 1;

  int init_fixes = 4;                  // GNSS fixes the initial heading is fitted to (>= 3)
  double init_min_displacement = 10.0;  // m between the first and last fix used
  // Prior standard deviations of the first state [p, R, v, bg, ba] (m, rad, m/s, rad/s, m/s^2); the
  // position takes the fix's own sigma.
  double init_sigma_roll_pitch = 0.005, init_sigma_yaw = 0.005, init_sigma_velocity = 0.05;  // minima
  double init_sigma_gyro_bias = 0.005, init_sigma_accel_bias = 0.1;
  // Frames buffered before the initialisation; after a standing start also the outputs held and the fixes kept
  // while the heading is unknown.
  int max_buffered_frames = 600;
  // Standing start (see the top of this file): on with IMU and GNSS in the window; the heading assumed standing,
  // rad from N's x axis (east) to the body's x axis (forward): an AGV's parked heading if known, else any value.
  bool init_standing = true;
  double init_standing_heading = 0.0;
  // The map points go into the marginalisation prior (see "Marginalisation" above) from the first marginalisation
  // at which the newest keyframe's yaw sigma in the window is below this, rad (1 deg; at 0.5 deg test_estimator's
  // scene did worse). 0: never (the oldest keyframe's views are always dropped).
  double marginalize_points_yaw_sigma = 0.0175;
  // Objects in the ego's solve (the paper's joint estimation) or solved after it with the ego poses held.
  // Held by default: objects initialised from the prior height carry metre-level depth errors that, joint,
  // pull the ego (on dynavig-sim urban, with a keyframe every frame, the joint camera ATE was 0.099 m
  // against 0.061 m without objects).
  bool joint_objects = false;

  // GNSS gate (issue 9): a fix is taken when its innovation nu = fix - predicted position passes
  //   sum_i nu_i^2 / (sigma_fix_i^2 + e_i^2 + (gnss_gate_drift dt)^2) <= gnss_gate_chi2,
  // with e the disagreement of the last taken fix with its keyframe after that keyframe's solve (how far
  // the estimate still is from the fixes: large right after an outage, ~cm in fused operation) and dt the
  // time since that fix. The predicted variance grows with the time since the last taken fix, so a gate
  // that rejects cannot lock out: after a 30 s outage the drift term alone is 6 m (0.2 m/s, the VIO drift
  // measured on dynavig-sim urban: 5.9 m in 30 s), while 1 s after a taken fix it is 0.2 m and a 20 m jump
  // is 100 sigma away. A fix this rejects gets a second test against the predicted position covariance
  // (fits_predicted_covariance), which grows as fast as the prediction really drifts (quadratically for an
  // INS). 16.27: chi-square with 3 degrees of freedom at p = 0.001 (one good fix in 1000 rejected when the
  // variances are right). 0: every fix is taken.
  double gnss_gate_chi2 = 16.27;
  double gnss_gate_drift = 0.2;  // m/s, growth of the predicted position sigma since the last taken fix
  // Zero-velocity update (imu/zero_velocity.hpp): a keyframe whose interval since the previous keyframe is
  // still to both the IMU (SHOE statistic <= zupt_imu_threshold, ~1 at rest under imu_noise) and vision (the
  // median displacement of the static features both keyframes see <= zupt_max_flow_px, over at least
  // zupt_min_features of them) gets a zero-velocity factor with sigma zupt_sigma_velocity. Both are needed:
  // a constant velocity on a straight road looks like rest to the IMU, and an empty view (lens covered) says
  // nothing. Without vision or IMU there is no ZUPT, but for a standing start's standstill (see the top of this
  // file), which the IMU alone tells. zupt_sigma_velocity 0: off.
  double zupt_sigma_velocity = 0.01;  // m/s: a standing car's rocking
  double zupt_imu_threshold = 3.0;
  // 0.5 px: ~0.05 m of travel for a point 20 m ahead and 5 m aside (f = 720 px: 720 * 5 / 20^2 px per m),
  // ten times the front-end's tracking noise (~0.03 px on dynavig-sim).
  double zupt_max_flow_px = 0.5;
  int zupt_min_features = 20;
  // Non-holonomic constraint (imu/non_holonomic.hpp) on every keyframe's velocity: no side slip (lateral) and
  // no lift (vertical) in B, m/s; 0 turns a direction off. Off by default: on the real IMU of KITTI drive 0042
  // (INS/GNSS) 0.1 m/s laterally cut the yaw error 3-9x and the horizontal error 15-25 %, but the KITTI replicas'
  // spline trajectories break the constraint (0000's 100 Hz truth: 0.21 m/s RMS, 0.84 m/s max sideways, the real
  // oxts 0.09 / 0.2), and it made their camera ATE worse (0000 0.89 -> 1.70 m). 0.1 fits the real tracking
  // drives' 0.02-0.12 m/s RMS; vertical is best left off (a mounting misalignment; docs/imu_gnss.md).
  double nhc_sigma_lateral = 0.0;
  double nhc_sigma_vertical = 0.0;
  // VIO gauge (use_gnss false): the oldest keyframe's position and heading held at their estimate when the solve
  // starts (imu/heading_position_prior.hpp), m and rad; 0 in either: the gauge left free. Without absolute
  // measurements the window's position and heading are known only to the initial fixes' ~0.5 m and degrees, so
  // every solve could shift the whole window within that at no cost to the vision and IMU factors, and
  // consecutive released keyframes jumped by up to 3 m (dynavig-sim urban, GNSS 0.5 m for the initialisation:
  // RPE_t 0.35-0.68 m/f; held: 0.007-0.025). The heading being held, map points join the marginalisation prior
  // from the first marginalisation (marginalize_points_yaw_sigma's test passes).
  double vio_gauge_sigma_position = 1e-3;
  double vio_gauge_sigma_heading = 1e-4;
};

struct FeatureMeasurement {
  std::int64_t id = -1;
  Eigen::Vector2d pixel = Eigen::Vector2d::Zero();
};

struct GnssMeasurement {
  double t = 0;
  Eigen::Vector3d p_N = Eigen::Vector3d::Zero();   // antenna position in N
  Eigen::Vector3d sigma = Eigen::Vector3d::Ones();  // east, north, up
};

struct FrameMeasurement {
  int frame = 0;
  double t = 0;
  bool keyframe = true;                       // frames with GNSS are always keyframes
  std::vector<FeatureMeasurement> features;   // static features only
  std::optional<GnssMeasurement> gnss;
  std::vector<ObjectObservation> objects;     // used on keyframes, when objects are tracked
};

struct FrameEstimate {
  int frame = 0;
  double t = 0;
  SE3d T_NB;
  Eigen::Vector3d v_N = Eigen::Vector3d::Zero();
  bool estimated = false;  // false: skipped, T_NB repeats the last prediction (or identity before any)
  std::string reason;      // why it was skipped
  // A standing start that never drove off: the yaw is EstimatorOptions::init_standing_heading's, not observed.
  bool heading_assumed = false;
};

struct EstimatorStats {
  int keyframes = 0;
  int solves = 0;
  int failed_solves = 0;
  int points = 0;            // in the window after the last solve
  int observations = 0;      // static feature observations in the window
  int removed_outliers = 0;  // in total
  int gnss_rejected = 0;     // fixes the GNSS gate held back, in total
  int zupt_keyframes = 0;    // keyframes given a zero-velocity factor, in total
  double last_solve_ms = 0;
  double last_marginalize_ms = 0;
  double last_cost = 0;
  int last_iterations = 0;
};

class Estimator {
 public:
  explicit Estimator(const EstimatorOptions& options, const std::optional<ObjectTrackerOptions>& objects = std::nullopt)
      : options_(options) {
    if (objects && options.use_vision) tracker_.emplace(*objects, options.T_BC);
  }

  // IMU samples in time order (repaired upstream; a sample not later than the previous is ignored).
  void add_imu(const imu::ImuSample<double>& sample) {
    if (!options_.use_imu) return;
    if (!imu_.empty() && !(sample.t > imu_.back().t)) return;
    if (!sample.gyro.allFinite() || !sample.acc.allFinite()) return;
    imu_.push_back(sample);
  }

  // One camera frame (in time order, after the IMU samples up to its time).
  void add_frame(const FrameMeasurement& frame) {
    if (!initialized_) {
      buffer_.push_back(frame);
      if (frame.gnss) fixes_.push_back({frame.frame, *frame.gnss});
      if (!try_initialize()) {
        while (int(buffer_.size()) > options_.max_buffered_frames) {
          skip(buffer_.front(), "not initialised: waiting for the vehicle to move (GNSS heading unobservable)");
          buffer_.pop_front();
        }
        // Samples before the oldest buffered frame can no longer serve the initialisation.
        while (imu_.size() > 2 && imu_[1].t < buffer_.front().t - 0.1) imu_.pop_front();
      }
      return;
    }
    process(frame);
  }

  // Estimates whose keyframe left the window since the last call, in frame order, in N. After a standing start
  // they wait until the heading is found (at most max_buffered_frames of them; see the top of this file).
  std::vector<FrameEstimate> take_finished() {
    std::vector<FrameEstimate> out;
    if (heading_known_ || input_finished_) {
      out.swap(finished_);
    } else if (int(finished_.size()) > options_.max_buffered_frames) {
      const auto end = finished_.end() - options_.max_buffered_frames;
      out.assign(finished_.begin(), end);
      finished_.erase(finished_.begin(), end);
      released_assumed_through_ = out.back().frame;
    }
    const auto standstill = standstill_state();
    for (FrameEstimate& e : out) {
      // A frame of the standing start's standstill: the standstill's newest pose (all its fixes), not its own.
      if (e.estimated && standstill && e.frame <= standing_through_frame_) {
        e.T_NB = SE3d(standstill->R, standstill->p);
        e.v_N.setZero();
      }
      e.T_NB = T_NL_ * e.T_NB;
      e.v_N = T_NL_.so3() * e.v_N;
      e.heading_assumed = e.estimated && !heading_known_;
    }
    return out;
  }

  // Finalises everything (end of input): the window's frames and any still-buffered ones.
  void finish() {
    while (!buffer_.empty()) {
      skip(buffer_.front(), "not initialised at the end of the input (too few GNSS fixes or no motion)");
      buffer_.pop_front();
    }
    while (!window_.empty()) release_oldest();
    input_finished_ = true;
  }

  // Object states that left the window (empty without object tracking), in order of leaving, in N; held like
  // take_finished's frames.
  std::vector<ObjectEstimate> take_object_estimates() {
    if (!tracker_) return {};
    for (ObjectEstimate& e : tracker_->take_finished()) held_objects_.push_back(std::move(e));
    std::vector<ObjectEstimate> out;
    if (heading_known_ || input_finished_) {
      out.swap(held_objects_);
    } else {
      // Those of the frames take_finished released with the heading assumed go with them.
      const auto end = std::stable_partition(held_objects_.begin(), held_objects_.end(),
                                             [&](const ObjectEstimate& e) { return e.frame <= released_assumed_through_; });
      out.assign(held_objects_.begin(), end);
      held_objects_.erase(held_objects_.begin(), end);
    }
    const double psi = T_NL_.so3().log().z();
    const bool velocity_in_N = tracker_->options().model != ObjectMotionModel::kCtrv;
    for (ObjectEstimate& e : out) {
      e.T_NO = Pose4d(T_NL_.translation(), psi) * e.T_NO;
      if (velocity_in_N) e.velocity.tail<3>() = T_NL_.so3() * Eigen::Vector3d(e.velocity.tail<3>());
    }
    return out;
  }
  // The tracker, when objects are tracked (for the current estimates and motion states).
  const ObjectTracker* objects() const { return tracker_ ? &*tracker_ : nullptr; }

  bool initialized() const { return initialized_; }
  // False from a standing start until the vehicle has driven off far enough for its heading.
  bool heading_known() const { return heading_known_; }
  // The working frame L in N (identity unless a standing start found its heading; see the top of this file). The
  // accessors below are in L: latest(), keyframe_camera_poses(), latest_camera_pose() and objects().
  const SE3d& T_NL() const { return T_NL_; }
  // The newest state (keyframe or propagated frame); identity before initialisation.
  const NavState<double>& latest() const { return latest_; }
  const EstimatorStats& stats() const { return stats_; }
  const EstimatorOptions& options() const { return options_; }
  // Camera poses T_NC of the window's keyframes (frame, pose), for the front-end's motion states.
  std::vector<std::pair<int, SE3d>> keyframe_camera_poses() const {
    std::vector<std::pair<int, SE3d>> out;
    for (const auto& kf : window_) out.emplace_back(kf->frame, pose_of(*kf) * options_.T_BC);
    return out;
  }
  // Camera pose T_NC of the newest state (frame, pose); none before initialisation.
  std::optional<std::pair<int, SE3d>> latest_camera_pose() const {
    if (latest_frame_ < 0) return std::nullopt;
    return std::pair<int, SE3d>(latest_frame_, SE3d(latest_.R, latest_.p) * options_.T_BC);
  }

 private:
  using ImuResidual = imu::SplitNavState<imu::ImuFactor<double>>;
  using GnssResidual = imu::SplitNavState<gnss::GnssFactor<double>>;
  using PriorResidual = imu::SplitNavState<imu::NavStatePrior<double>>;
  using MotionResidual = imu::SplitNavState<motion::ConstantVelocityFactor<double>>;
  using ZeroVelocityResidual = imu::SplitNavState<imu::ZeroVelocityFactor<double>>;
  using NonHolonomicResidual = imu::SplitNavState<imu::NonHolonomicFactor<double>>;
  using GaugeResidual = imu::SplitNavState<imu::HeadingPositionPrior<double>>;

  // A frame after a keyframe that is not one itself: the IMU preintegrated from the keyframe, propagated
  // from the keyframe's final state when it is released (or the keyframe's state repeated when the frame was
  // skipped, with the reason). Not a fixed relative pose: the displacement v dt + g dt^2 / 2 depends on the
  // keyframe's velocity and attitude, which the later solves still change (in INS/GNSS mode the yaw moves by
  // degrees, and at 24 m/s a relative pose frozen at the first estimate put frames 0.9 s on 2-4 m off).
  struct Follower {
    int frame = 0;
    double t = 0;
    std::optional<imu::Preintegration<double>> from_keyframe;
    std::string skipped;
  };
  struct Keyframe {
    int frame = 0;
    double t = 0;
    std::array<double, 7> pose{};
    std::array<double, 9> speed_bias{};
    std::optional<imu::Preintegration<double>> from_previous;  // previous keyframe -> this one
    std::optional<GnssMeasurement> gnss;
    std::optional<GnssMeasurement> waiting_fix;  // standing start: a fix (in N) that waits for the heading
    bool standstill = false;  // zero-velocity factor (EstimatorOptions::zupt_*)
    std::vector<FeatureMeasurement> features;
    std::vector<Follower> followers;
  };
  struct Landmark {
    std::array<double, 3> P{};
    bool triangulated = false;
  };
  struct Fix {
    int frame;
    GnssMeasurement m;
  };

  static SE3d pose_of(const Keyframe& kf) {
    return SE3d(SO3d(Eigen::Quaterniond(kf.pose[6], kf.pose[3], kf.pose[4], kf.pose[5])),
                Eigen::Vector3d(kf.pose[0], kf.pose[1], kf.pose[2]));
  }
  static NavState<double> state_of(const Keyframe& kf) {
    std::array<double, 16> x;
    std::copy(kf.pose.begin(), kf.pose.end(), x.begin());
    std::copy(kf.speed_bias.begin(), kf.speed_bias.end(), x.begin() + 7);
    return NavState<double>::from_ambient(x.data());
  }
  static void set_state(Keyframe& kf, const NavState<double>& s) {
    std::array<double, 16> x;
    s.to_ambient(x.data());
    std::copy(x.begin(), x.begin() + 7, kf.pose.begin());
    std::copy(x.begin() + 7, x.end(), kf.speed_bias.begin());
  }

  // Reports frame f as skipped: after the window's last keyframe (so outputs stay in frame order), else at once.
  void skip(const FrameMeasurement& f, const std::string& reason) {
    if (!window_.empty()) {
      Follower follower;
      follower.frame = f.frame;
      follower.t = f.t;
      follower.skipped = reason;
      window_.back()->followers.push_back(follower);
      return;
    }
    finished_.push_back(estimate(f.frame, f.t, latest_, reason));
  }

  static FrameEstimate estimate(int frame, double t, const NavState<double>& x, const std::string& skipped) {
    FrameEstimate e;
    e.frame = frame;
    e.t = t;
    e.T_NB = SE3d(x.R, x.p);
    e.v_N = x.v;
    e.estimated = skipped.empty();
    e.reason = skipped;
    return e;
  }

  // Mean IMU sample (acc or gyro) over [t0, t1] (the first sample at or after t0 if none inside).
  std::optional<Eigen::Vector3d> mean_imu(double t0, double t1, Eigen::Vector3d imu::ImuSample<double>::*field) const {
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    int n = 0;
    for (const auto& s : imu_) {
      if (s.t >= t0 && s.t <= t1) sum += s.*field, ++n;
      if (s.t > t1) {
        if (n == 0) return s.*field;
        break;
      }
    }
    if (n == 0) return std::nullopt;
    return Eigen::Vector3d(sum / n);
  }
  std::optional<Eigen::Vector3d> mean_specific_force(double t0, double t1) const {
    return mean_imu(t0, t1, &imu::ImuSample<double>::acc);
  }

  bool try_initialize() {
    const int n = options_.init_fixes;
    if (int(fixes_.size()) < n) return false;
    // The earliest window of n consecutive fixes that spans the displacement (a standing start waits).
    std::size_t first = fixes_.size();
    for (std::size_t a = 0; a + n <= fixes_.size(); ++a) {
      if ((fixes_[a + n - 1].m.p_N - fixes_[a].m.p_N).norm() >= options_.init_min_displacement) {
        first = a;
        break;
      }
    }
    if (first == fixes_.size()) {
      if (standing_at(fixes_.size() - n)) return initialize_standing(fixes_.size() - n);
      // Keep only the fixes that can still start a window.
      if (int(fixes_.size()) > n) fixes_.erase(fixes_.begin(), fixes_.end() - (n - 1));
      return false;
    }
    const Fix& fa = fixes_[first];
    const Fix& fb = fixes_[first + 1];
    const Fix& fc = fixes_[first + n - 1];
    if (!(fb.m.t > fa.m.t) || !(fc.m.t > fb.m.t)) return false;
    if (!options_.use_imu) return initialize_without_imu(first);
    // Starting guess: roll and pitch from the accelerometer's gravity direction, yaw from the first two
    // fixes, speed from their distance.
    const Eigen::Vector3d v_ab = (fb.m.p_N - fa.m.p_N) / (fb.m.t - fa.m.t);
    const auto f_B = mean_specific_force(fa.m.t - 0.05, fa.m.t + 0.05);
    if (!f_B || imu_.empty() || imu_.back().t < fc.m.t) return false;
    const double yaw_guess = std::atan2(v_ab.y(), v_ab.x());
    const Eigen::Matrix3d Rz_guess = Eigen::AngleAxisd(yaw_guess, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    const Eigen::Matrix3d R_rp =
        Eigen::Quaterniond::FromTwoVectors(f_B->normalized(), -options_.gravity.normalized()).toRotationMatrix();
    // Then fit the IMU's dead-reckoned track to the fixes: from attitude R0 and velocity s R0 e_x (no side
    // slip, speed s) at the first fix, p(t_i) = p0 + track_i(R0, s); unknowns p0, R0 (right perturbation)
    // and s, by Gauss-Newton (numeric in R0 and s: the track is a re-integration). The whole track's shape
    // fixes heading, roll and pitch (a tilt error leaks gravity into a lateral drift) far better than
    // differenced fixes; the acceleration at the start is then no longer needed.
    auto dead_reckon = [&](const SO3d& R0, double speed, std::vector<Eigen::Vector3d>* out) {
      out->clear();
      SO3d R = R0;
      Eigen::Vector3d v = R0 * Eigen::Vector3d(speed, 0, 0), w = Eigen::Vector3d::Zero();
      std::size_t next = first;
      const imu::ImuSample<double>* prev = nullptr;
      for (const auto& sample : imu_) {
        if (sample.t < fa.m.t) continue;
        if (prev) {
          const double dt = sample.t - prev->t;
          const SO3d R_next = R * SO3d::exp(0.5 * (prev->gyro + sample.gyro) * dt);
          const Eigen::Vector3d acc = 0.5 * (R * prev->acc + R_next * sample.acc) + options_.gravity;
          w += v * dt + 0.5 * acc * dt * dt;
          v += acc * dt;
          R = R_next;
        }
        prev = &sample;
        while (next < first + n && fixes_[next].m.t <= sample.t + 1e-9) out->push_back(w), ++next;
        if (next == first + n) break;
      }
      return int(out->size()) == n;
    };
    auto residuals = [&](const Eigen::Vector3d& p0, const SO3d& R0, double speed, Eigen::VectorXd* r) {
      std::vector<Eigen::Vector3d> track;
      if (!dead_reckon(R0, speed, &track)) return false;
      r->resize(3 * n);
      for (int i = 0; i < n; ++i) {
        r->segment<3>(3 * i) = (p0 + track[i] - fixes_[first + i].m.p_N).cwiseQuotient(fixes_[first + i].m.sigma);
      }
      return true;
    };
    Eigen::Vector3d p0 = fa.m.p_N;
    SO3d R0{Eigen::Quaterniond(Rz_guess * R_rp)};
    double speed = v_ab.norm();
    Eigen::Matrix<double, 7, 7> H = Eigen::Matrix<double, 7, 7>::Identity();
    for (int it = 0; it < 10; ++it) {
      Eigen::VectorXd r;
      if (!residuals(p0, R0, speed, &r)) return false;
      Eigen::MatrixXd J(3 * n, 7);
      for (int i = 0; i < n; ++i) J.block<3, 3>(3 * i, 0) = fixes_[first + i].m.sigma.cwiseInverse().asDiagonal();
      const double h = 1e-6;
      for (int c = 0; c < 4; ++c) {
        Eigen::VectorXd r_plus, r_minus;
        const Eigen::Vector3d dphi = c < 3 ? Eigen::Vector3d(h * Eigen::Vector3d::Unit(c)) : Eigen::Vector3d::Zero();
        const double ds = c == 3 ? h : 0.0;
        if (!residuals(p0, R0 * SO3d::exp(dphi), speed + ds, &r_plus) || !residuals(p0, R0 * SO3d::exp(-dphi), speed - ds, &r_minus)) return false;
        J.col(3 + c) = (r_plus - r_minus) / (2 * h);
      }
      H = J.transpose() * J;
      const Eigen::Matrix<double, 7, 1> dx = -H.ldlt().solve(J.transpose() * r);
      if (!dx.allFinite()) return reject_fixes_through(first);
      p0 += dx.head<3>();
      R0 = R0 * SO3d::exp(dx.segment<3>(3));
      speed += dx(6);
      if (dx.norm() < 1e-9) break;
    }
    if (!(speed > 0.5)) return reject_fixes_through(first);  // too slow at the first fix for a heading
    if (!fit_is_consistent(first, p0, R0, speed, residuals)) return reject_fixes_through(first);
    const Eigen::Matrix<double, 7, 7> cov = H.inverse();
    NavState<double> x0;
    x0.p = p0;
    x0.R = R0;
    x0.v = R0 * Eigen::Vector3d(speed, 0, 0);
    x0.bg.setZero();
    x0.ba.setZero();
    // Prior sigmas: the fit's own (doubled for what the model leaves out: biases, side slip), floored by
    // the configured minima. The rotation's are about the body axes, as the prior's residual Log(R0^T R).
    const double sigma_yaw = std::max(options_.init_sigma_yaw, 2.0 * std::sqrt(cov(5, 5)));
    const double sigma_rp = std::max(options_.init_sigma_roll_pitch, 2.0 * std::sqrt(std::max(cov(3, 3), cov(4, 4))));
    const double sigma_v = std::max(options_.init_sigma_velocity, 2.0 * std::sqrt(cov(6, 6)) + speed * sigma_yaw);
    Eigen::Matrix<double, 15, 1> sigma;
    sigma << 2.0 * cov.diagonal().head<3>().cwiseSqrt(), sigma_rp, sigma_rp, sigma_yaw, Eigen::Vector3d::Constant(sigma_v),
        Eigen::Vector3d::Constant(options_.init_sigma_gyro_bias), Eigen::Vector3d::Constant(options_.init_sigma_accel_bias);
    return start_from(fa.frame, x0, sigma);
  }

  // An outlier among the initialisation's fixes (a 20 m jump) passes the displacement test and bends the fit (a
  // standing vehicle started 177 deg off so): the fit's residuals, each fix's sigma widened by what the dead-reckoned
  // track leaves out (the accelerometer bias, init_sigma_accel_bias dt^2 / 2 after dt), must pass chi-square with
  // 3 n - 7 degrees of freedom at p = 0.001 (Wilson-Hilferty's quantile, z = 3.09).
  template <typename Residuals>
  bool fit_is_consistent(std::size_t first, const Eigen::Vector3d& p0, const SO3d& R0, double speed, const Residuals& residuals) const {
    Eigen::VectorXd r;
    if (!residuals(p0, R0, speed, &r)) return false;
    const int n = options_.init_fixes;
    double chi2 = 0;
    for (int i = 0; i < n; ++i) {
      const Fix& f = fixes_[first + std::size_t(i)];
      const double dt = f.m.t - fixes_[first].m.t;
      const double model = 0.5 * options_.init_sigma_accel_bias * dt * dt;
      const Eigen::Vector3d e = r.segment<3>(3 * i).cwiseProduct(f.m.sigma);  // back to metres
      chi2 += e.cwiseAbs2().cwiseQuotient((f.m.sigma.cwiseAbs2().array() + model * model).matrix()).sum();
    }
    const double k = 3.0 * n - 7, h = 2.0 / (9.0 * k);
    return chi2 <= k * std::pow(1 - h + 3.09 * std::sqrt(h), 3);
  }

  // Without an IMU: the first state from the fixes alone. Position: the first fix (its sigma). Velocity: the
  // first difference v_ab = (p_b - p_a) / (t_b - t_a), the mean over [t_a, t_b]; it differs from v(t_a) by
  // about half the change to the next difference v_bc, so its sigma per axis is the fixes' noise
  // sqrt(s_a^2 + s_b^2) / (t_b - t_a) plus |v_bc - v_ab| / 2 (floored by init_sigma_velocity). Yaw =
  // atan2(v_n, v_e) with sigma |sigma_v horizontal| / horizontal speed (floored by init_sigma_yaw); roll =
  // pitch = 0 with init_sigma_level.
  bool initialize_without_imu(std::size_t first) {
    const Fix& fa = fixes_[first];
    const Fix& fb = fixes_[first + 1];
    const Fix& fc = fixes_[first + 2];
    const double dt_ab = fb.m.t - fa.m.t, dt_bc = fc.m.t - fb.m.t;
    const Eigen::Vector3d v_ab = (fb.m.p_N - fa.m.p_N) / dt_ab, v_bc = (fc.m.p_N - fb.m.p_N) / dt_bc;
    const double speed = v_ab.head<2>().norm();
    if (!v_ab.allFinite() || !v_bc.allFinite() || !(speed > 0.5)) return reject_fixes_through(first);
    const Eigen::Vector3d noise = (fa.m.sigma.cwiseAbs2() + fb.m.sigma.cwiseAbs2()).cwiseSqrt() / dt_ab;
    const Eigen::Vector3d sigma_v =
        (noise + 0.5 * (v_bc - v_ab).cwiseAbs()).cwiseMax(Eigen::Vector3d::Constant(options_.init_sigma_velocity));
    const double sigma_yaw = std::max(options_.init_sigma_yaw, sigma_v.head<2>().norm() / speed);
    NavState<double> x0;
    x0.p = fa.m.p_N;
    x0.R = SO3d(Eigen::Quaterniond(Eigen::AngleAxisd(std::atan2(v_ab.y(), v_ab.x()), Eigen::Vector3d::UnitZ())));
    x0.v = v_ab;
    x0.bg.setZero();
    x0.ba.setZero();
    Eigen::Matrix<double, 15, 1> sigma;
    sigma << fa.m.sigma, options_.init_sigma_level, options_.init_sigma_level, sigma_yaw, sigma_v,
        Eigen::Vector3d::Constant(options_.init_sigma_gyro_bias), Eigen::Vector3d::Constant(options_.init_sigma_accel_bias);
    return start_from(fa.frame, x0, sigma);
  }

  // Chi-square bound (3 degrees of freedom, p = 0.001) of the standing start's tests: a fix "at" a point.
  static constexpr double kStandingChi2 = 16.27;
  // Horizontal sigma of a fix that waits for psi (m): only its height counts.
  static constexpr double kNoHorizontal = 1e4;

  static double whitened_sq(const Eigen::Vector3d& nu, const Eigen::Vector3d& sigma) {
    return nu.cwiseAbs2().cwiseQuotient(sigma.cwiseAbs2()).sum();
  }

  // Is the IMU still over (t0, t1] (the SHOE statistic of the ZUPT; a keyframe interval at 10 Hz holds ~10 samples)?
  // None with fewer than 5 samples.
  std::optional<bool> imu_still(double t0, double t1) const {
    const auto T = imu::standstill_statistic(imu_, t0, t1, options_.imu_noise, options_.gravity.norm(), 5);
    if (!T) return std::nullopt;
    return *T <= options_.zupt_imu_threshold;
  }

  // Standing start (see the top of this file): are the fixes [first, first + init_fixes) one point and the IMU
  // still over their span?
  bool standing_at(std::size_t first) const {
    if (!options_.init_standing || !options_.use_imu || !options_.use_gnss) return false;
    const std::size_t end = first + std::size_t(options_.init_fixes);
    const Eigen::Vector3d mean = mean_position(first, end);
    for (std::size_t i = first; i < end; ++i) {
      if (!(whitened_sq(fixes_[i].m.p_N - mean, fixes_[i].m.sigma) <= kStandingChi2)) return false;
    }
    const double t0 = fixes_[first].m.t, t1 = fixes_[end - 1].m.t;
    return t1 > t0 && !imu_.empty() && imu_.back().t >= t1 && imu_still(t0, t1).value_or(false);
  }

  // Inverse-variance weighted mean of fixes [first, end), per axis.
  Eigen::Vector3d mean_position(std::size_t first, std::size_t end) const {
    Eigen::Vector3d sum = Eigen::Vector3d::Zero(), weight = Eigen::Vector3d::Zero();
    for (std::size_t i = first; i < end; ++i) {
      const Eigen::Vector3d w = fixes_[i].m.sigma.cwiseAbs2().cwiseInverse();
      sum += w.cwiseProduct(fixes_[i].m.p_N);
      weight += w;
    }
    return sum.cwiseQuotient(weight);
  }

  // The standing start's first state, at the first of the standing fixes: their mean (sigma: the first fix's, as a
  // moving start has it), zero velocity, roll and pitch from the mean specific force (sigma: the accelerometer bias
  // prior over g, the tilt a bias fakes), the gyro bias from the mean rate, the assumed heading. Its sigma: what the
  // heading will be known to after psi's fit, at most the first fix's horizontal sigma over init_min_displacement
  // (one fix that far; more only narrow it). The window's yaw in L must then follow the fixes turned into L by the
  // fitted psi, off by the fit's error: with init_sigma_yaw (0.3 deg) instead, a fit 2 deg off held the window
  // against its fixes (test_estimator's standing start: ATE from 18 s 0.87 m, against 0.60-0.63 m).
  bool initialize_standing(std::size_t first) {
    const Fix& fa = fixes_[first];
    const double t1 = fixes_[first + std::size_t(options_.init_fixes) - 1].m.t;
    const auto f_B = mean_specific_force(fa.m.t, t1);
    const auto w_B = mean_imu(fa.m.t, t1, &imu::ImuSample<double>::gyro);
    if (!f_B || !w_B || !(f_B->norm() > 0)) return false;
    const Eigen::Matrix3d R_rp =
        Eigen::Quaterniond::FromTwoVectors(f_B->normalized(), -options_.gravity.normalized()).toRotationMatrix();
    const double yaw_rp = std::atan2(R_rp(1, 0), R_rp(0, 0));
    NavState<double> x0;
    x0.p = mean_position(first, first + std::size_t(options_.init_fixes));
    x0.R = SO3d(Eigen::Quaterniond(Eigen::AngleAxisd(options_.init_standing_heading - yaw_rp, Eigen::Vector3d::UnitZ()) * R_rp));
    x0.v.setZero();
    x0.bg = *w_B;
    x0.ba.setZero();
    const double sigma_rp = std::max(options_.init_sigma_roll_pitch, options_.init_sigma_accel_bias / options_.gravity.norm());
    Eigen::Matrix<double, 15, 1> sigma;
    const double sigma_yaw = std::max(options_.init_sigma_yaw, fa.m.sigma.head<2>().maxCoeff() / options_.init_min_displacement);
    sigma << fa.m.sigma, sigma_rp, sigma_rp, sigma_yaw, Eigen::Vector3d::Constant(options_.init_sigma_velocity),
        Eigen::Vector3d::Constant(options_.init_sigma_gyro_bias), Eigen::Vector3d::Constant(options_.init_sigma_accel_bias);
    heading_known_ = false;
    standing_ = true;
    standing_checked_t_ = t1;
    standing_through_frame_ = fa.frame;
    standing_p_ = x0.p;
    return start_from(fa.frame, x0, sigma);
  }

  // From a standing start the IMU alone tells standing (nothing moves off without an acceleration). The standstill
  // ends at the first stretch since the last one found still that the IMU does not find still (tested once the
  // stretch holds enough samples: with a 10 Hz IMU, over several keyframes), or at the second fix in a row off the
  // pivot (a lone one is taken for an outlier).
  void update_standing(const FrameMeasurement& f, double t_last) {
    const std::optional<bool> still = imu_still(standing_checked_t_, f.t);
    if (still.value_or(false)) standing_checked_t_ = f.t;
    if (f.gnss) off_pivot_fixes_ = at_pivot(*f.gnss) ? 0 : off_pivot_fixes_ + 1;
    if (!still.value_or(true) || off_pivot_fixes_ >= 2) {
      standing_ = false;
      standstill_end_t_ = std::min(t_last, standing_checked_t_);  // the last time known still
    }
  }

  // The standstill's newest state: its newest keyframe, in the window or as released.
  std::optional<NavState<double>> standstill_state() const {
    for (const auto& kf : window_) {
      if (kf->frame == standing_through_frame_) return state_of(*kf);
    }
    return standing_state_;
  }

  // Standing start: is fix g (in N) at the pivot (within the gate, the pivot's own sigma added)?
  bool at_pivot(const GnssMeasurement& g) const {
    const double n = options_.init_fixes;
    return whitened_sq(g.p_N - standing_p_, g.sigma * std::sqrt(1 + 1 / n)) <= kStandingChi2;
  }

  // Standing start: fits psi once the waiting fixes reach init_min_displacement from the pivot (see the top of this
  // file). Pivot: the standstill's estimate (the mean of its fixes, used as they are, so at the same coordinates in L
  // and N). A pair is the window's position a_i (in L, moved to the fix's time) and the fix b_i (in N), both as
  // horizontal offsets from the pivot, with sigma s_i^2 = sigma_h^2 + (gnss_gate_drift dt)^2 (dt since the standstill
  // ended: the positions ran without horizontal fixes since). Pairs whose distances from the pivot disagree
  // (| |b| - |a| |, psi-free) beyond the gate are dropped, and the rest must reach the displacement. Then
  // min sum_i |b_i - Rz(psi) a_i|^2 / s_i^2 gives psi = atan2(sum a x b / s^2, sum a . b / s^2), refitted once without
  // the pairs whose residual is beyond the gate (at least two must stay, reaching the displacement). The window's
  // waiting fixes that passed enter it turned into L; the others keep only their height. True when psi was found.
  bool find_heading() {
    struct Pair {
      Eigen::Vector2d a, b;
      double s2;
      Keyframe* kf;  // null: released
    };
    const auto standstill = standstill_state();
    const Eigen::Vector3d pivot = standstill ? standstill->p : standing_p_;
    auto make = [&](const Eigen::Vector3d& a_L, const GnssMeasurement& g, Keyframe* kf) {
      const double drift = options_.gnss_gate_drift * std::max(0.0, g.t - standstill_end_t_);
      return Pair{(a_L - pivot).head<2>(), (g.p_N - pivot).head<2>(), g.sigma.head<2>().squaredNorm() / 2 + drift * drift, kf};
    };
    std::vector<Pair> pairs;
    for (const auto& [a, g] : departed_fixes_) pairs.push_back(make(a, g, nullptr));
    for (auto& kf : window_) {
      if (!kf->waiting_fix) continue;
      const NavState<double> x = state_of(*kf);
      pairs.push_back(make(x.p + x.v * (kf->waiting_fix->t - kf->t), *kf->waiting_fix, kf.get()));
    }
    std::vector<bool> use(pairs.size());
    double reach = 0;
    for (std::size_t i = 0; i < pairs.size(); ++i) {
      const double d = pairs[i].b.norm() - pairs[i].a.norm();
      use[i] = d * d / pairs[i].s2 <= kStandingChi2;
      if (use[i]) reach = std::max(reach, pairs[i].b.norm());
    }
    if (!(reach >= options_.init_min_displacement)) return false;
    auto fit = [&]() {
      double c = 0, d = 0;
      for (std::size_t i = 0; i < pairs.size(); ++i) {
        if (!use[i]) continue;
        c += (pairs[i].a.x() * pairs[i].b.y() - pairs[i].a.y() * pairs[i].b.x()) / pairs[i].s2;
        d += pairs[i].a.dot(pairs[i].b) / pairs[i].s2;
      }
      return std::atan2(c, d);
    };
    double psi = fit();
    int kept = 0;
    for (std::size_t i = 0; i < pairs.size(); ++i) {
      use[i] = use[i] && (pairs[i].b - Eigen::Rotation2Dd(psi) * pairs[i].a).squaredNorm() / pairs[i].s2 <= kStandingChi2;
      kept += use[i];
    }
    // What the outlier test kept must reach the displacement itself (a slow departure widens s_i with time).
    reach = 0;
    for (std::size_t i = 0; i < pairs.size(); ++i) {
      if (use[i]) reach = std::max(reach, pairs[i].b.norm());
    }
    if (kept < 2 || !(reach >= options_.init_min_displacement)) return false;
    psi = fit();
    if (!std::isfinite(psi)) return false;
    const SO3d Rz(Eigen::Quaterniond(Eigen::AngleAxisd(psi, Eigen::Vector3d::UnitZ())));
    T_NL_ = SE3d(Rz, pivot - Rz * pivot);
    heading_known_ = true;
    departed_fixes_.clear();
    for (std::size_t i = 0; i < pairs.size(); ++i) {
      stats_.gnss_rejected += !use[i];
      Keyframe* kf = pairs[i].kf;
      if (!kf) continue;
      if (use[i]) kf->gnss = to_working(*kf->waiting_fix, state_of(*kf).v, kf->t);
      kf->waiting_fix.reset();
    }
    return true;
  }

  // Fix g (in N) in the working frame L, moved to time t along velocity v (in L; zero when the fix is at t).
  GnssMeasurement to_working(GnssMeasurement g, const Eigen::Vector3d& v, double t) const {
    g.p_N = T_NL_.inverse() * g.p_N + v * (t - g.t);
    // sigma is per axis in N; turned, the horizontal axes mix: both take the larger (exact when they are equal).
    const double h = std::max(g.sigma.x(), g.sigma.y());
    if (T_NL_.so3().log().z() != 0) g.sigma.head<2>().setConstant(h);
    return g;
  }

  // Starts the window at the frame of the first fix used, with state x0 and its prior sigmas; the buffered
  // frames before it are skipped, the later ones processed.
  bool start_from(int first_frame, const NavState<double>& x0, const Eigen::Matrix<double, 15, 1>& sigma) {
    first_prior_.emplace(imu::NavStatePrior<double>(x0, sigma));
    latest_ = x0, latest_frame_ = first_frame;
    initialized_ = true;
    // Frames before the first fix used cannot be estimated; the rest go through the window.
    while (!buffer_.empty() && buffer_.front().frame < first_frame) {
      skip(buffer_.front(), "before initialisation (earlier than the first GNSS fix used)");
      buffer_.pop_front();
    }
    std::deque<FrameMeasurement> pending;
    pending.swap(buffer_);
    fixes_.clear();
    for (auto& f : pending) {
      if (f.frame == first_frame) {
        start_window(f, x0);
      } else {
        process(f);
      }
    }
    return true;
  }

  // The fixes up to `first` cannot start the window (e.g. the vehicle was still standing at the first):
  // later windows are tried from the next fix on.
  bool reject_fixes_through(std::size_t first) {
    fixes_.erase(fixes_.begin(), fixes_.begin() + first + 1);
    return false;
  }

  void start_window(const FrameMeasurement& f, const NavState<double>& x0) {
    auto kf = std::make_unique<Keyframe>();
    kf->frame = f.frame;
    kf->t = f.t;
    set_state(*kf, x0);
    // A standing start's first fix is one of the standing fixes: at the pivot, so in L as well.
    kf->gnss = options_.use_gnss ? f.gnss : std::nullopt;
    if (options_.use_vision) kf->features = f.features;
    window_.push_back(std::move(kf));
    ++stats_.keyframes;
    if (tracker_) tracker_->add_keyframe(f.frame, f.t, window_.back()->pose.data(), f.objects);
    optimize();
    if (window_.back()->gnss) took_fix(*window_.back());
  }

  void process(const FrameMeasurement& f) {
    if (window_.empty()) {
      skip(f, "no keyframe to propagate from");
      return;
    }
    Keyframe& last = *window_.back();
    if (!(f.t > last.t)) {
      skip(f, "frame time not after the last keyframe's");
      return;
    }
    const NavState<double> x_last = state_of(last);
    std::optional<imu::Preintegration<double>> pim;
    if (options_.use_imu) {
      pim.emplace(x_last.bg, x_last.ba, options_.imu_noise);
      if (imu_.empty() || imu_.front().t > last.t || imu_.back().t < f.t || !pim->integrate_interval(imu_, last.t, f.t)) {
        skip(f, "no IMU samples up to the frame time");
        return;
      }
    }
    const NavState<double> predicted =
        pim ? pim->predict(x_last, options_.gravity) : motion::ConstantVelocityFactor<double>::predict(x_last, f.t - last.t);
    latest_ = predicted, latest_frame_ = f.frame;
    const bool keyframe = f.keyframe || (f.gnss && options_.use_gnss);
    if (!keyframe) {
      Follower follower;
      follower.frame = f.frame;
      follower.t = f.t;
      follower.from_keyframe = std::move(pim);
      last.followers.push_back(std::move(follower));
      return;
    }
    auto kf = std::make_unique<Keyframe>();
    kf->frame = f.frame;
    kf->t = f.t;
    set_state(*kf, predicted);
    kf->from_previous = std::move(pim);
    if (standing_) update_standing(f, last.t);
    if (options_.use_gnss && f.gnss && standing_ && !at_pivot(*f.gnss)) {
      ++stats_.gnss_rejected;  // a lone fix off the pivot, the vehicle standing
    } else if (options_.use_gnss && f.gnss) {
      GnssMeasurement g = to_working(*f.gnss, predicted.v, f.t);
      const bool waiting = !heading_known_ && !standing_;
      if (waiting) {
        // Waiting for psi: the fix's height (the same in L and N) is used, its horizontal part held back.
        g.p_N.head<2>() = predicted.p.head<2>();
        g.sigma.head<2>().setConstant(kNoHorizontal);
      }
      if (gate_passes(g, predicted.p, f.t) ||
          fits_predicted_covariance(g, predicted.p, kf->from_previous ? &*kf->from_previous : nullptr, f.t - last.t)) {
        kf->gnss = g;
        if (waiting) kf->waiting_fix = *f.gnss;  // a height the gate refused does not come back with psi
      } else {
        ++stats_.gnss_rejected;
      }
    }
    if (options_.use_vision) {
      for (const auto& feature : f.features) {
        if (feature.pixel.allFinite()) kf->features.push_back(feature);
      }
    }
    kf->standstill = (standing_ && options_.zupt_sigma_velocity > 0) || standing_since(last, *kf);
    if (standing_) standing_through_frame_ = f.frame;
    stats_.zupt_keyframes += kf->standstill;
    window_.push_back(std::move(kf));
    ++stats_.keyframes;
    if (tracker_) tracker_->add_keyframe(f.frame, f.t, window_.back()->pose.data(), f.objects);
    if (!options_.use_imu) align_newest();
    triangulate_new();
    // New views of known points behind the camera or beyond the depth range stay out. Not a pixel test: the
    // prediction is off by its velocity error times the keyframe interval (0.3 m after 0.5 s at 0.6 m/s, 40 px
    // on a point 5 m away), and removing the near views that disagree with it removed exactly those that
    // correct it (seed 2 of test_estimator's scene with a keyframe every 0.5 s diverged to RMS 28 m so).
    remove_outliers(int(window_.size()) - 1, std::numeric_limits<double>::infinity());
    optimize();
    if (window_.back()->waiting_fix && find_heading()) optimize();
    if (window_.back()->gnss) took_fix(*window_.back());
    if (int(window_.size()) > options_.window_size) marginalize_oldest();
  }

  // The GNSS gate (EstimatorOptions::gnss_gate_chi2): does fix g (at time t) fit the predicted position?
  bool gate_passes(const GnssMeasurement& g, const Eigen::Vector3d& p_predicted, double t) const {
    const Eigen::Vector3d nu = g.p_N - p_predicted;
    if (!nu.allFinite() || !g.sigma.allFinite()) return false;
    if (!(options_.gnss_gate_chi2 > 0) || !gate_) return true;
    const double drift = options_.gnss_gate_drift * std::max(0.0, t - gate_->t);
    const Eigen::Vector3d var = g.sigma.cwiseAbs2() + gate_->e2 + Eigen::Vector3d::Constant(drift * drift);
    return nu.cwiseAbs2().cwiseQuotient(var).sum() <= options_.gnss_gate_chi2;
  }
  // The gate's second test, for a fix the linear-drift allowance rejected: the innovation against the
  // covariance of the predicted position, Sigma_p = J Sigma_k J^T + R_k P_pp R_k^T, with Sigma_k the newest
  // keyframe's marginal covariance in the window (the inverse of the reduced information at its estimate: what
  // the IMU, vision, fixes and the marginalisation prior leave uncertain), J the prediction's Jacobian
  // p = p_k + v_k T + g T^2 / 2 + R_k dp(bg, ba) on [dp, dphi, v, bg, ba] and P_pp the preintegration's position
  // noise (without an IMU: p = p_k + v_k T). An INS whose attitude and biases are loosely known gets a wide gate
  // and a well-held VIO window a narrow one; it costs a linearisation of the window, paid only here.
  bool fits_predicted_covariance(const GnssMeasurement& g, const Eigen::Vector3d& p_predicted,
                                 const imu::Preintegration<double>* pim, double T) {
    const Eigen::Vector3d nu = g.p_N - p_predicted;
    if (!nu.allFinite() || !g.sigma.allFinite()) return false;
    const auto covariance = newest_covariance();
    if (!covariance) return false;
    const Eigen::Matrix<double, 15, 15>& Sigma_k = *covariance;
    const NavState<double> x = state_of(*window_.back());
    Eigen::Matrix<double, 3, 15> J = Eigen::Matrix<double, 3, 15>::Zero();
    Eigen::Matrix3d Sigma_p = Eigen::Matrix3d::Zero();
    if (pim) {
      J = pim->predicted_position_jacobian(x);
      Sigma_p = x.R.matrix() * pim->covariance().block<3, 3>(6, 6) * x.R.matrix().transpose();
    } else {
      J.block<3, 3>(0, NavState<double>::kP).setIdentity();
      J.block<3, 3>(0, NavState<double>::kV) = T * Eigen::Matrix3d::Identity();
    }
    Sigma_p += J * Sigma_k * J.transpose();
    Sigma_p += g.sigma.cwiseAbs2().asDiagonal();
    const Eigen::LDLT<Eigen::Matrix3d> innovation(Sigma_p);
    if (innovation.info() != Eigen::Success || !(innovation.vectorD().minCoeff() > 0)) return false;
    return nu.dot(innovation.solve(nu)) <= options_.gnss_gate_chi2;
  }

  // After the solve of a keyframe with a taken fix: what the gate predicts from next.
  void took_fix(const Keyframe& kf) {
    const Eigen::Vector3d e = pose_of(kf).translation() - kf.gnss->p_N;
    gate_ = GateState{kf.t, e.allFinite() ? Eigen::Vector3d(e.cwiseAbs2()) : Eigen::Vector3d::Constant(1e6)};
  }

  // ZUPT test (EstimatorOptions::zupt_*) for the interval between keyframes `prev` and `kf`.
  bool standing_since(const Keyframe& prev, const Keyframe& kf) const {
    if (!(options_.zupt_sigma_velocity > 0) || !options_.use_imu || !options_.use_vision) return false;
    std::unordered_map<std::int64_t, Eigen::Vector2d> before;
    for (const auto& f : prev.features) before.emplace(f.id, f.pixel);
    std::vector<double> flow;
    for (const auto& f : kf.features) {
      const auto it = before.find(f.id);
      if (it != before.end()) flow.push_back((f.pixel - it->second).norm());
    }
    if (int(flow.size()) < std::max(1, options_.zupt_min_features)) return false;
    std::nth_element(flow.begin(), flow.begin() + flow.size() / 2, flow.end());
    if (!(flow[flow.size() / 2] <= options_.zupt_max_flow_px)) return false;
    const auto T = imu::standstill_statistic(imu_, prev.t, kf.t, options_.imu_noise, options_.gravity.norm());
    return T && *T <= options_.zupt_imu_threshold;
  }

  // Without an IMU the constant-velocity prediction keeps the previous keyframe's attitude, off by the turn
  // since (0.1 rad at 0.3 rad/s over 0.35 s: ~70 px), so the outlier check before the window's solve would
  // drop the new keyframe's every view. Its pose and velocity are first fitted alone to the points already
  // triangulated (Huber), the previous keyframe held, the motion factor and its fix as priors.
  void align_newest() {
    const int K = int(window_.size());
    if (K < 2) return;
    Keyframe& kf = *window_.back();
    Keyframe& prev = *window_[K - 2];
    solver::Problem<double> problem;
    const int prev_pose = problem.add_parameter_block<solver::PoseManifold>(prev.pose.data());
    const int prev_sb = problem.add_parameter_block<solver::Euclidean<9>>(prev.speed_bias.data());
    problem.set_constant(prev_pose);
    problem.set_constant(prev_sb);
    const int pose = problem.add_parameter_block<solver::PoseManifold>(kf.pose.data());
    const int sb = problem.add_parameter_block<solver::Euclidean<9>>(kf.speed_bias.data());
    problem.add_residual(MotionResidual(motion::ConstantVelocityFactor<double>(kf.t - prev.t, options_.motion_noise)),
                         {prev_pose, prev_sb, pose, sb});
    if (kf.gnss) problem.add_residual(GnssResidual(gnss::GnssFactor<double>::from_sigmas(kf.gnss->p_N, kf.gnss->sigma)), {pose, sb});
    const auto loss = solver::Loss<double>::huber(options_.huber_pixels / options_.pixel_sigma);
    int views = 0;
    for (const auto& f : kf.features) {
      auto it = landmarks_.find(f.id);
      if (it == landmarks_.end() || !it->second.triangulated) continue;
      if (problem.block_id(it->second.P.data()) >= 0) continue;  // a repeated id
      const int pid = problem.add_parameter_block<solver::Euclidean<3>>(it->second.P.data());
      problem.set_constant(pid);
      problem.add_residual(camera::ReprojectionFactor<double>(options_.camera, options_.T_BC, f.pixel, options_.pixel_sigma), {pose, pid}, loss);
      ++views;
    }
    if (views < 6) return;  // too few for an attitude: the window's solve starts from the prediction
    solver::SolverOptions sopt;
    sopt.max_iterations = options_.max_iterations;
    sopt.function_tolerance = options_.function_tolerance;
    solver::Solver<double> solver;
    solver.solve(problem, sopt);
  }

  // Observations of each feature id in the window: (keyframe index, pixel).
  std::unordered_map<std::int64_t, std::vector<std::pair<int, Eigen::Vector2d>>> tracks() const {
    std::unordered_map<std::int64_t, std::vector<std::pair<int, Eigen::Vector2d>>> out;
    for (int k = 0; k < int(window_.size()); ++k) {
      for (const auto& f : window_[k]->features) out[f.id].emplace_back(k, f.pixel);
    }
    return out;
  }

  // Is P_N in keyframe kf's depth range and within max_pixels of its observation there?
  bool reprojects(const Eigen::Vector3d& P_N, const Keyframe& kf, const Eigen::Vector2d& pixel, double max_pixels) const {
    const Eigen::Vector3d P_C = (pose_of(kf) * options_.T_BC).inverse() * P_N;
    if (!(P_C.z() > options_.min_depth) || !(P_C.z() < options_.max_depth)) return false;
    return (options_.camera.project(P_C) - pixel).norm() <= max_pixels;
  }

  void triangulate_new() {
    camera::TriangulationOptions<double> topt;
    topt.min_parallax_rad = options_.min_parallax_rad;
    topt.min_depth = options_.min_depth;
    for (const auto& [id, obs] : tracks()) {
      if (obs.size() < 2) continue;
      auto it = landmarks_.find(id);
      if (it != landmarks_.end() && it->second.triangulated) continue;
      std::vector<SE3d> T_NC;
      std::vector<Eigen::Vector2d> xy;
      for (const auto& [k, pixel] : obs) {
        T_NC.push_back(pose_of(*window_[k]) * options_.T_BC);
        xy.push_back(options_.camera.unproject(pixel).head<2>());
      }
      Eigen::Vector3d P;
      if (camera::triangulate<double>(T_NC, xy, &P, topt) != camera::TriangulationStatus::kOk) continue;
      bool consistent = true;
      for (const auto& [k, pixel] : obs) consistent = consistent && reprojects(P, *window_[k], pixel, options_.outlier_pixels);
      if (!consistent) continue;
      Landmark& l = landmarks_[id];
      l.P = {P.x(), P.y(), P.z()};
      l.triangulated = true;
    }
  }

  // Adds the window's states and factors to `problem`. With `only_oldest`, only the factors the oldest
  // keyframe's marginalisation takes: those on its states and, once marginalize_points_, the points it sees with
  // all their observations.
  void build(solver::Problem<double>& problem, bool only_oldest) {
    const int K = int(window_.size());
    for (auto& kf : window_) {
      problem.add_parameter_block<solver::PoseManifold>(kf->pose.data());
      problem.add_parameter_block<solver::Euclidean<9>>(kf->speed_bias.data());
    }
    auto pose_id = [&](int k) { return problem.block_id(window_[k]->pose.data()); };
    auto sb_id = [&](int k) { return problem.block_id(window_[k]->speed_bias.data()); };
    if (prior_) {
      solver::add_linear_prior(problem, *prior_);
    } else if (first_prior_) {
      problem.add_residual(PriorResidual(*first_prior_), {pose_id(0), sb_id(0)});
    }
    for (int k = 1; k < K && (!only_oldest || k == 1); ++k) {
      Keyframe& kf = *window_[k];
      if (!options_.use_imu) {
        problem.add_residual(MotionResidual(motion::ConstantVelocityFactor<double>(kf.t - window_[k - 1]->t, options_.motion_noise)),
                             {pose_id(k - 1), sb_id(k - 1), pose_id(k), sb_id(k)});
        continue;
      }
      const auto& sb = window_[k - 1]->speed_bias;
      kf.from_previous->relinearise_if_needed(Eigen::Vector3d(sb[3], sb[4], sb[5]), Eigen::Vector3d(sb[6], sb[7], sb[8]));
      problem.add_residual(ImuResidual(imu::ImuFactor<double>(*kf.from_previous, options_.gravity)),
                           {pose_id(k - 1), sb_id(k - 1), pose_id(k), sb_id(k)});
    }
    if (!options_.use_gnss && !only_oldest && K > 0) {
      const imu::HeadingPositionPrior<double> gauge(state_of(*window_[0]), options_.vio_gauge_sigma_position,
                                                    options_.vio_gauge_sigma_heading);
      if (gauge.valid()) problem.add_residual(GaugeResidual(gauge), {pose_id(0), sb_id(0)});
    }
    const imu::NonHolonomicFactor<double> nhc(options_.nhc_sigma_lateral, options_.nhc_sigma_vertical);
    for (int k = 0; k < (only_oldest ? 1 : K); ++k) {
      if (nhc.valid()) problem.add_residual(NonHolonomicResidual(nhc), {pose_id(k), sb_id(k)});
      if (window_[k]->standstill) {
        problem.add_residual(ZeroVelocityResidual(imu::ZeroVelocityFactor<double>(options_.zupt_sigma_velocity)), {pose_id(k), sb_id(k)});
      }
      if (!window_[k]->gnss) continue;
      const auto& g = *window_[k]->gnss;
      problem.add_residual(GnssResidual(gnss::GnssFactor<double>::from_sigmas(g.p_N, g.sigma)), {pose_id(k), sb_id(k)});
    }
    if (only_oldest && !marginalize_points_) return;
    // Points seen at least twice in the window (a single view leaves the depth free).
    std::unordered_map<std::int64_t, int> views;
    for (const auto& kf : window_) {
      for (const auto& f : kf->features) ++views[f.id];
    }
    std::unordered_set<std::int64_t> oldest_sees;
    if (only_oldest) {
      for (const auto& f : window_[0]->features) oldest_sees.insert(f.id);
    }
    const auto loss = solver::Loss<double>::huber(options_.huber_pixels / options_.pixel_sigma);
    for (int k = 0; k < K; ++k) {
      for (const auto& f : window_[k]->features) {
        if (only_oldest && !oldest_sees.count(f.id)) continue;
        auto it = landmarks_.find(f.id);
        if (it == landmarks_.end() || !it->second.triangulated || views[f.id] < 2) continue;
        double* P = it->second.P.data();
        int pid = problem.block_id(P);
        if (pid < 0) {
          pid = problem.add_parameter_block<solver::Euclidean<3>>(P);
          problem.set_eliminated(pid);
        }
        problem.add_residual(camera::ReprojectionFactor<double>(options_.camera, options_.T_BC, f.pixel, options_.pixel_sigma),
                             {pose_id(k), pid}, loss);
      }
    }
  }

  void optimize() {
    const auto t0 = std::chrono::steady_clock::now();
    solver::Problem<double> problem;
    build(problem, false);
    if (tracker_ && options_.joint_objects) tracker_->add_to_problem(problem);
    solver::SolverOptions sopt;
    sopt.max_iterations = options_.max_iterations;
    sopt.num_threads = options_.num_threads;
    // The IMU factors are orders of magnitude stiffer than GNSS (information ~1e10 vs ~4 on positions): LM's
    // diagonal damping lambda diag(H) at Ceres' default radius (1e4) would suppress the rigid shift GNSS asks
    // for by ~1e6. Starting near Gauss-Newton (the window starts close to its optimum) avoids that.
    sopt.initial_trust_region_radius = options_.initial_trust_region_radius;
    sopt.function_tolerance = options_.function_tolerance;
    sopt.max_consecutive_invalid_steps = options_.max_consecutive_invalid_steps;
    const solver::SolverSummary summary = window_solver_.solve(problem, sopt);
    ++stats_.solves;
    if (!summary.converged() && summary.termination != solver::Termination::kMaxIterations) ++stats_.failed_solves;
    stats_.last_cost = summary.final_cost;
    stats_.last_iterations = summary.iterations;
    if (tracker_) {
      if (!options_.joint_objects) {
        // The objects given the ego poses just solved (held constant).
        solver::Problem<double> objects;
        tracker_->add_to_problem(objects);
        for (const auto& kf : window_) {
          const int id = objects.block_id(kf->pose.data());
          if (id >= 0) objects.set_constant(id);
        }
        window_solver_.solve(objects, sopt);
      }
      tracker_->update();
      take_object_points();
    }
    // A solve stopped by the iteration limit is not at its optimum, so its residuals do not tell outliers from
    // views it has not fitted yet: removing them then made a slow first solve after the initialisation (seed 2 of
    // test_estimator's scene with a keyframe every 0.5 s) drop 355 good observations and diverge (RMS 28 m).
    // Huber bounds the outliers' pull until a solve converges.
    if (summary.termination != solver::Termination::kMaxIterations) remove_outliers(0, options_.outlier_pixels);
    latest_ = state_of(*window_.back()), latest_frame_ = window_.back()->frame;
    stats_.last_solve_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  }

  // Drops the observations of keyframes `first`... that do not reproject within max_pixels (moving points the
  // front-end took for static, bad tracks) or fall outside the depth range; a point left with no observation is
  // dropped too.
  void remove_outliers(int first, double max_pixels) {
    std::unordered_map<std::int64_t, int> count;
    for (int k = 0; k < int(window_.size()); ++k) {
      const Keyframe& kf = *window_[k];
      auto& fs = window_[k]->features;
      if (k >= first) {
        fs.erase(std::remove_if(fs.begin(), fs.end(), [&](const FeatureMeasurement& f) {
                   auto it = landmarks_.find(f.id);
                   if (it == landmarks_.end() || !it->second.triangulated) return false;
                   const bool bad = !reprojects(Eigen::Map<const Eigen::Vector3d>(it->second.P.data()), kf, f.pixel, max_pixels);
                   stats_.removed_outliers += bad;
                   return bad;
                 }),
                 fs.end());
      }
      for (const auto& f : fs) ++count[f.id];
    }
    int points = 0, observations = 0;
    for (auto it = landmarks_.begin(); it != landmarks_.end();) {
      const int c = count.count(it->first) ? count[it->first] : 0;
      if (c == 0) {  // no longer seen in the window
        it = landmarks_.erase(it);
        continue;
      }
      if (it->second.triangulated && c >= 2) ++points, observations += c;
      ++it;
    }
    stats_.points = points;
    stats_.observations = observations;
  }

  void marginalize_oldest() {
    const auto t0 = std::chrono::steady_clock::now();
    solver::Problem<double> problem;
    if (!marginalize_points_ && options_.use_vision && options_.marginalize_points_yaw_sigma > 0) {
      const auto sigma = newest_yaw_sigma();
      marginalize_points_ = sigma && *sigma < options_.marginalize_points_yaw_sigma;
    }
    build(problem, true);
    std::vector<double*> marginalized = {window_[0]->pose.data(), window_[0]->speed_bias.data()};
    std::vector<std::int64_t> points;  // the oldest keyframe's points in the problem
    for (const auto& f : window_[0]->features) {
      const auto it = landmarks_.find(f.id);
      if (it == landmarks_.end() || problem.block_id(it->second.P.data()) < 0) continue;
      if (std::find(points.begin(), points.end(), f.id) != points.end()) continue;  // a repeated id
      points.push_back(f.id);
      marginalized.push_back(it->second.P.data());
    }
    // Keyframes the problem holds only as unused blocks (no factor links them to the oldest) would make the
    // prior rank-deficient in their directions; the eigenvalue floor of marginalize() drops those.
    solver::LinearPrior<double> prior;
    if (solver::marginalize(problem, marginalized, &prior)) {
      prior_ = std::move(prior);
      forget_points(points);
    } else {
      prior_.reset();  // lose the old information rather than keep a prior on a state about to vanish
      first_prior_.emplace(imu::NavStatePrior<double>(state_of(*window_[1]), first_prior_sigma()));
    }
    release_oldest();
    window_.front()->from_previous.reset();
    stats_.last_marginalize_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  }

  // The newest keyframe's marginal covariance in the window, [pose (p, rotation tangent in B); speed-bias] (15 x 15):
  // the inverse of the reduced information (points eliminated) at the current estimate. Empty if that information
  // is not positive definite.
  std::optional<Eigen::Matrix<double, 15, 15>> newest_covariance() {
    solver::Problem<double> problem;
    build(problem, false);
    solver::Solver<double> solver;
    Eigen::MatrixXd S;
    Eigen::VectorXd b;
    if (!solver.reduced_system(problem, solver::SolverOptions{}, &S, &b)) return std::nullopt;
    const Keyframe& kf = *window_.back();
    const int pose_off = solver.layout().pose_offset[problem.block_id(kf.pose.data())];
    const int sb_off = solver.layout().pose_offset[problem.block_id(kf.speed_bias.data())];
    if (pose_off < 0 || sb_off < 0) return std::nullopt;
    const Eigen::LDLT<Eigen::MatrixXd> ldlt(S);
    if (ldlt.info() != Eigen::Success || !(ldlt.vectorD().minCoeff() > 0)) return std::nullopt;
    Eigen::MatrixXd E = Eigen::MatrixXd::Zero(S.rows(), 15);
    E.block<6, 6>(pose_off, 0).setIdentity();
    E.block<9, 9>(sb_off, 6).setIdentity();
    const Eigen::MatrixXd X = ldlt.solve(E);
    Eigen::Matrix<double, 15, 15> Sigma;
    Sigma.block<6, 15>(0, 0) = X.block(pose_off, 0, 6, 15);
    Sigma.block<9, 15>(6, 0) = X.block(sb_off, 0, 9, 15);
    return Sigma;
  }

  // The newest keyframe's yaw sigma in the window (rad): its rotation covariance about N's vertical. Empty if the
  // window's information is not positive definite.
  std::optional<double> newest_yaw_sigma() {
    const auto covariance = newest_covariance();
    if (!covariance) return std::nullopt;
    const Eigen::Matrix3d C = covariance->block<3, 3>(3, 3);
    const Eigen::Vector3d up_B = pose_of(*window_.back()).so3().inverse() * Eigen::Vector3d::UnitZ();
    const double variance = up_B.dot(C * up_B);
    if (!(variance >= 0)) return std::nullopt;
    return std::sqrt(variance);
  }

  // Removes points (marginalised, or an object's again) and their observations from the window.
  void forget_points(const std::vector<std::int64_t>& ids) {
    if (ids.empty()) return;
    const std::unordered_set<std::int64_t> gone(ids.begin(), ids.end());
    for (auto& kf : window_) {
      auto& fs = kf->features;
      fs.erase(std::remove_if(fs.begin(), fs.end(), [&](const FeatureMeasurement& f) { return gone.count(f.id) > 0; }), fs.end());
    }
    for (const std::int64_t id : ids) landmarks_.erase(id);
  }

  // A loose prior to restart from when marginalisation fails (should not happen; kept so the window never
  // loses its gauge).
  Eigen::Matrix<double, 15, 1> first_prior_sigma() const {
    Eigen::Matrix<double, 15, 1> s;
    s << Eigen::Vector3d::Constant(1.0), Eigen::Vector3d::Constant(0.05), Eigen::Vector3d::Constant(0.5),
        Eigen::Vector3d::Constant(options_.init_sigma_gyro_bias), Eigen::Vector3d::Constant(options_.init_sigma_accel_bias);
    return s;
  }

  // Static objects' triangulated points join the map with their observations (as pixels); the features of an object
  // that moves again leave it.
  void take_object_points() {
    for (const MapPointHandoff& h : tracker_->take_map_points()) {
      // A point placed from the object's estimate (too little parallax to triangulate) would leave its
      // 3x3 block near singular: the solve would fail (it did, on dynavig-sim urban) rather than improve.
      if (!h.triangulated) continue;
      Landmark& l = landmarks_[h.feature_id];
      l.P = {h.P_N.x(), h.P_N.y(), h.P_N.z()};
      l.triangulated = true;
      for (const auto& [frame, xy] : h.observations) {
        for (auto& kf : window_) {
          if (kf->frame != frame) continue;
          const bool known = std::any_of(kf->features.begin(), kf->features.end(),
                                         [&](const FeatureMeasurement& f) { return f.id == h.feature_id; });
          const Eigen::Vector2d pixel(options_.camera.fx * xy.x() + options_.camera.cx, options_.camera.fy * xy.y() + options_.camera.cy);
          if (!known) kf->features.push_back({h.feature_id, pixel});
        }
      }
    }
    forget_points(tracker_->take_revoked_features());
  }

  // Without an IMU, a frame between keyframes i and j (s = dt / T of the way): the constant-velocity
  // model's smoothed mean given both states, the cubic Hermite curve through (p_i, v_i) and (p_j, v_j) (the
  // white-noise-acceleration posterior mean between two known states), and R_i Exp(s Log(R_i^T R_j)) (the
  // rotation random walk's). Extrapolating from i alone would keep R_i through a turn.
  static NavState<double> between_keyframes(const NavState<double>& xi, const NavState<double>& xj, double dt, double T) {
    if (!(T > 0)) return xi;
    const double s = dt / T, s2 = s * s, s3 = s2 * s;
    NavState<double> x = xi;
    x.p = (2 * s3 - 3 * s2 + 1) * xi.p + (s3 - 2 * s2 + s) * T * xi.v + (3 * s2 - 2 * s3) * xj.p + (s3 - s2) * T * xj.v;
    x.v = (6 * s2 - 6 * s) / T * xi.p + (3 * s2 - 4 * s + 1) * xi.v + (6 * s - 6 * s2) / T * xj.p + (3 * s2 - 2 * s) * xj.v;
    x.R = xi.R * SO3d::exp(s * (xi.R.inverse() * xj.R).log());
    return x;
  }

  // Emits the oldest keyframe and its followers as final estimates and removes it (and its object states).
  void release_oldest() {
    if (tracker_) tracker_->remove_oldest_keyframe();
    const Keyframe& kf = *window_.front();
    const NavState<double> x = state_of(kf);
    const FrameEstimate e = estimate(kf.frame, kf.t, x, "");
    finished_.push_back(e);
    if (kf.frame <= standing_through_frame_) standing_state_ = x;
    // Fixes at the pivot say nothing of psi; a vehicle that stops short of init_min_displacement keeps the newest.
    if (kf.waiting_fix && !(whitened_sq(kf.waiting_fix->p_N - standing_p_, kf.waiting_fix->sigma) <= kStandingChi2)) {
      departed_fixes_.emplace_back(x.p + x.v * (kf.waiting_fix->t - kf.t), *kf.waiting_fix);
      if (int(departed_fixes_.size()) > options_.max_buffered_frames) departed_fixes_.erase(departed_fixes_.begin());
    }
    for (const Follower& follower : kf.followers) {
      FrameEstimate f;
      f.frame = follower.frame;
      f.t = follower.t;
      NavState<double> xf = x;
      if (follower.from_keyframe) {
        xf = follower.from_keyframe->predict(x, options_.gravity);
      } else if (!options_.use_imu && follower.skipped.empty()) {
        xf = window_.size() > 1 ? between_keyframes(x, state_of(*window_[1]), follower.t - kf.t, window_[1]->t - kf.t)
                                : motion::ConstantVelocityFactor<double>::predict(x, follower.t - kf.t);
      }
      f.T_NB = SE3d(xf.R, xf.p);
      f.v_N = xf.v;
      f.estimated = follower.skipped.empty();
      f.reason = follower.skipped;
      finished_.push_back(f);
    }
    window_.pop_front();
    if (window_.empty()) return;
    // The IMU before the new oldest keyframe is no longer needed.
    while (imu_.size() > 2 && imu_[1].t <= window_.front()->t) imu_.pop_front();
  }

  EstimatorOptions options_;
  std::deque<imu::ImuSample<double>> imu_;
  std::deque<FrameMeasurement> buffer_;  // frames before initialisation
  std::vector<Fix> fixes_;
  bool initialized_ = false;
  std::deque<std::unique_ptr<Keyframe>> window_;
  std::unordered_map<std::int64_t, Landmark> landmarks_;
  std::optional<imu::NavStatePrior<double>> first_prior_;
  std::optional<solver::LinearPrior<double>> prior_;
  bool marginalize_points_ = false;  // see EstimatorOptions::marginalize_points_yaw_sigma
  NavState<double> latest_;
  int latest_frame_ = -1;  // the frame of latest_
  std::vector<FrameEstimate> finished_;
  EstimatorStats stats_;
  std::optional<ObjectTracker> tracker_;
  // Kept across the window's solves: its workspace and thread pool are reused instead of reallocated.
  solver::Solver<double> window_solver_;
  // The GNSS gate's reference: the time of the last taken fix and e^2, its keyframe's squared disagreement
  // with it after the solve (per axis).
  struct GateState {
    double t;
    Eigen::Vector3d e2;
  };
  std::optional<GateState> gate_;
  // Standing start (see the top of this file): whether psi is known, whether the vehicle has stood since, the pivot
  // (the standing fixes' mean, in N and L alike), the fixes of the frames that left the window while waiting
  // (their position in L, the fix), and the outputs held meanwhile.
  bool heading_known_ = true;
  bool standing_ = false;
  double standing_checked_t_ = 0;  // the IMU found still up to here
  int off_pivot_fixes_ = 0;        // fixes off the pivot in a row while standing
  double standstill_end_t_ = 0;
  int standing_through_frame_ = -1;               // the standstill's newest keyframe
  std::optional<NavState<double>> standing_state_;  // its state, once final (released)
  Eigen::Vector3d standing_p_ = Eigen::Vector3d::Zero();
  SE3d T_NL_;
  std::vector<std::pair<Eigen::Vector3d, GnssMeasurement>> departed_fixes_;
  std::vector<ObjectEstimate> held_objects_;
  int released_assumed_through_ = -1;  // the newest frame released with the heading assumed
  bool input_finished_ = false;
};

}  // namespace dynavig::system
