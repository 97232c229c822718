#pragma once
// The object back-end (DESIGN §1, §4; issue 7): every object's states over the window's keyframes, its
// factors in the caller's solver::Problem next to the caller's ego states, and its lifecycle. The
// sliding-window estimator owns the ego states and the solve; per keyframe it calls
//   add_keyframe(frame, t, body pose block, observations)   new keyframe: predict, initialise, associate
//   add_to_problem(problem)                                  before each solve
//   update()                                                 after each solve: motion states, switches
//   remove_oldest_keyframe()                                 before the caller drops its oldest keyframe
// and collects take_finished() (fixed-lag estimates), take_map_points() (static objects' points for the
// map) and take_revoked_features() (map points of an object that started moving again).
//
// States per object: per keyframe x = [p_NO, psi] and v (solver::Euclidean<4> each), one scale s, object
// points P_O (Euclidean<3>, eliminated by the Schur complement). v = [v_psi, v_NO] with the dynamics and
// constant-velocity models (KinematicFactor), [omega, v_O] with CTRV (CtrvKinematicFactor).
// Factors: object features (Huber) on (caller's body pose, x_k, s, P_O); the box (object/box_factor.hpp) on (body pose, x_k, s)
// when the box is not truncated, its covariance widened by the class's length and width spread (shape spread,
// set at the current estimate when add_to_problem builds it); the ground contact (object/ground_factor.hpp: the box's
// bottom on the road, object/road_surface.hpp, from the keyframes' body poses; its deviation widened by the camera's
// pitch error times the object's range at the current estimate) on (x_k, s); the heading
// (object/heading_factor.hpp: no velocity across the heading) on (x_k, v_k); kinematic and dynamics between
// consecutive keyframes; the class's scale
// prior; a weak shape prior per point (P_O within about point_prior_sigma of its initial value: keeps points
// seen without relative motion determined); a gauge prior on the first state until the first
// marginalisation (origin and yaw of O relative to its points are otherwise free).
// Dynamics: Sigma = sigma_velocity^2 exp(|v_{k-1}| k_O) (DESIGN §4 with a base deviation; object::
// dynamics_sqrt_information), evaluated at the current estimate when add_to_problem builds the factor.
//
// Lifecycle:
// - Entering: an object with a class prior is initialised after init_views consecutive keyframes with a
//   box (object/prior_height.hpp): centres where the class's 3-D box projects onto the boxes (box_centre) or,
//   when any of those boxes is truncated, on the box-centre rays beyond d = h / (y2 - y1) (the prior height
//   model), in all views alike; velocity fitted to them, psi = atan2(v_n, v_e) or from the box when slower
//   than still_speed.
// - Occlusion and leaving: a keyframe without the object's observation gets a predicted state tied only by
//   the motion model; after max_missed such keyframes in a row the object is dropped (its states finalised).
//   A keyframe with a box but too few features keeps the box factor. States stay finite: a solve that
//   would leave a non-finite value restores the values before it.
// - Motion model switch: after each solve the classifier (object/motion_state.hpp) runs on the window's
//   features; an object not classified moving whose estimated speed stays below still_speed for
//   static_confirm keyframes becomes static: its velocities are set to zero and held, its points
//   (triangulated as static, else from the estimate) are handed to the map with their observations, and
//   from then on the map owns those features and the object adds no factors to the window. Each new box
//   is checked against the held pose; revive_keyframes boxes in a row off by more than revive_gate sigmas
//   make it moving again: its features are revoked from the map and re-initialised. With refine_static,
//   the window's information on the held pose and the scale at the confirmation (the track's factors,
//   features and motion included, marginalised onto the newest pose and the scale, or the pose alone when
//   the scale is held then; body poses held) becomes a linear prior, and after each solve the held pose
//   is re-fitted to it, to the boxes seen since (those within revive_gate, the newest static_max_views,
//   each with the body pose it was seen from) and to the ground contact, at the scale of the confirmation:
//   a car confirmed static far away no longer keeps the depth error of its confirmation while the ego
//   drives up to it. The scale stays held because the boxes of a static object move it along the held
//   yaw's error (docs/objects.md: a parked car of scale 0.954 went 0.987 -> 1.032 with a yaw 0.3 rad off).
// - Scale held: when the camera travels less than min_baseline over the window, depth (hence the scale)
//   is unobservable from the features (DESIGN §4); the scale block is then constant and keeps its value
//   (which its prior keeps near 1), instead of drifting along the gauge.
// - Window slide: the oldest keyframe's object states are marginalised (solver/marginalization.hpp) into a
//   linear prior on the next keyframe's states and the scale, from the factors touching them (motion and
//   heading factors, that keyframe's box and ground contact, the previous prior), with the caller's body pose held. That
//   keyframe's features are left out (see add_track): with one eliminated block per residual they could
//   only enter with their points held, and held points fix the object's depth at its current value. The
//   information the oldest keyframe carried about the object's motion and scale is kept rather than
//   dropped, which the scale estimate needs (it is built over seconds, longer than a window).

#include <Eigen/Core>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <deque>
#include <map>
#include <optional>
#include <vector>

#include "dynavig/lie/pose4.hpp"
#include "dynavig/object/box_factor.hpp"
#include "dynavig/object/ctrv_factor.hpp"
#include "dynavig/object/ground_factor.hpp"
#include "dynavig/object/heading_factor.hpp"
#include "dynavig/object/motion_factors.hpp"
#include "dynavig/object/motion_state.hpp"
#include "dynavig/object/object_feature_factor.hpp"
#include "dynavig/object/prior_height.hpp"
#include "dynavig/object/road_surface.hpp"
#include "dynavig/object/scale_prior_factor.hpp"
#include "dynavig/solver/manifold.hpp"
#include "dynavig/solver/marginalization.hpp"
#include "dynavig/solver/problem.hpp"
#include "dynavig/solver/solver.hpp"

namespace dynavig::system {

enum class ObjectMotionModel {
  kDynamics,          // velocity in N, Sigma = sigma_velocity^2 exp(|v| k_O)
  kConstantVelocity,  // velocity in N, fixed Sigma = sigma_velocity^2
  kCtrv,              // constant turn rate, velocity in O, Sigma = sigma_velocity^2 exp(|v| k_O)
};

enum class ObjectStatus { kMoving, kStatic };

// Unary prior r = (x - x0) / sigma on a Euclidean<N> block.
template <int N>
struct EuclideanPrior {
  using Scalar = double;
  static constexpr int kNumResiduals = N;
  static constexpr std::array<int, 1> kAmbientSizes = {N};
  static constexpr std::array<int, 1> kTangentSizes = {N};
  Eigen::Matrix<double, N, 1> x0, inv_sigma;
  bool evaluate(const double* const* blocks, double* residual, double* const* jacobians) const {
    for (int i = 0; i < N; ++i) residual[i] = inv_sigma(i) * (blocks[0][i] - x0(i));
    if (jacobians && jacobians[0]) {
      Eigen::Map<Eigen::Matrix<double, N, N, Eigen::RowMajor>> J(jacobians[0]);
      J = inv_sigma.asDiagonal();
    }
    return true;
  }
};

struct ObjectFeature {
  std::int64_t id = -1;
  Eigen::Vector2d xy = Eigen::Vector2d::Zero();  // normalised plane
};

// One object in one keyframe, as the front-end associates it.
struct ObjectObservation {
  int object_id = -1;
  object::ObjectClass cls = object::ObjectClass::kUnknown;
  object::NormalizedBox<double> box;
  bool truncated = false;  // box cut by the image border: not used for the box factor
  std::vector<ObjectFeature> features;
};

struct ObjectTrackerOptions {
  object::PriorHeights<double> priors;
  ObjectMotionModel model = ObjectMotionModel::kDynamics;
  double feature_sigma = 1.0 / 721.5377;  // normalised plane: 1 px at KITTI's focal length
  double huber = 2.0;                     // whitened units
  double box_sigma = 2.0 / 721.5377;
  // Constant-velocity step over one keyframe interval (m, rad): how far the pose may leave the prediction.
  double sigma_position = 0.05, sigma_yaw = 0.01;
  // Velocity change per keyframe at standstill [v_psi (rad/s), v (m/s) x 3] and the dynamics model's growth.
  // 0.5 m/s per 0.1 s: the braking and turning of urban traffic (~5 m/s^2 combined); tighter values bias
  // turning objects (tests/system/test_object_tracker.cpp, docs/objects.md).
  Eigen::Vector4d sigma_velocity = Eigen::Vector4d(0.05, 0.5, 0.5, 0.05);
  Eigen::Vector4d k_O = Eigen::Vector4d(0.15, 0.1, 0.1, 0.0);
  // Velocity across the heading (object/heading_factor.hpp), m/s: slip, and a yaw rate that changes between
  // keyframes (the factor takes the heading halfway along the chord).
  double sigma_lateral_velocity = 1.5;
  // Moving objects' kinematic and dynamics factors with their translational rows divided by the scale
  // (object::ScaleNormalised): without it the motion factors shrink the scale of a monocular object, ~3% at 1 px
  // for a car moving with the camera (docs/objects.md). false: the paper's factors as DESIGN §4 writes them.
  bool scale_normalised_motion = true;
  double static_sigma_position = 0.01, static_sigma_yaw = 0.002;
  double point_prior_sigma = 1.5;  // m, in O
  double gauge_sigma_position = 2.0, gauge_sigma_yaw = 0.3;
  int init_views = 3;
  double still_speed = 0.7;  // m/s
  int max_missed = 3;
  int static_confirm = 3;
  object::MotionStateOptions<double> motion_state;
  double min_baseline = 1.0;  // m of camera travel over the window
  // The heading is re-set once from the estimated velocity when it is this fast over this many states.
  double align_speed = 2.0;
  int align_states = 5;
  double revive_gate = 5.0;
  int revive_keyframes = 2;
  // A static object's pose re-fitted after each solve to the boxes since its confirmation (the newest
  // static_max_views of them) and the window's information at the confirmation (lifecycle above).
  bool refine_static = true;
  int static_max_views = 30;
  // Ground contact (object/ground_factor.hpp): each moving object's box bottom on the road the ego has driven
  // (object/road_surface.hpp: the keyframes' body poses, the window's and those that left it), and a static
  // object's in refine_static.
  bool ground_contact = true;
  object::RoadSurfaceOptions<double> road;
  // The camera's pitch against the road when it sees the object, rad: the estimate's attitude error, and the
  // ground truth's in KITTI (label bottoms against the road the ego later drives: 0.06-0.39 m at 20-30 m).
  double ground_sigma_pitch = 0.01;
};

struct ObjectEstimate {
  int object_id = -1;
  int frame = 0;
  double t = 0;
  object::ObjectClass cls = object::ObjectClass::kUnknown;
  Pose4d T_NO;
  Eigen::Vector4d velocity = Eigen::Vector4d::Zero();  // as the model defines it
  double scale = 1;
  ObjectStatus status = ObjectStatus::kMoving;
  bool observed = false;  // false: predicted through an occlusion
};

// A static object's point for the map, with its observations in the window.
struct MapPointHandoff {
  int object_id = -1;
  std::int64_t feature_id = -1;
  Eigen::Vector3d P_N = Eigen::Vector3d::Zero();
  bool triangulated = false;  // false: from the object's estimate (too little parallax to triangulate)
  std::vector<std::pair<int, Eigen::Vector2d>> observations;  // (frame, normalised xy)
};

class ObjectTracker {
 public:
  ObjectTracker(const ObjectTrackerOptions& options, const SE3d& T_BC) : options_(options), T_BC_(T_BC) {}

  // A new keyframe (after the previous one). body_pose: the caller's [p_NB, q_NB(x, y, z, w)] block,
  // holding its current estimate; it must stay valid until remove_oldest_keyframe() drops this keyframe.
  void add_keyframe(int frame, double t, double* body_pose, const std::vector<ObjectObservation>& observations) {
    keyframes_.push_back({frame, t, body_pose});
    const SE3d T_NC = camera_pose(body_pose);
    std::map<int, const ObjectObservation*> seen;
    for (const auto& o : observations) {
      if (o.object_id >= 0 && options_.priors.find(o.cls)) seen[o.object_id] = &o;
    }
    for (auto it = tracks_.begin(); it != tracks_.end();) {
      Track& track = it->second;
      const auto found = seen.find(track.id);
      const ObjectObservation* obs = found == seen.end() ? nullptr : found->second;
      if (obs) seen.erase(found);
      if (!obs && track.missed + 1 > options_.max_missed) {
        finish_track(track);
        it = tracks_.erase(it);
        continue;
      }
      append_state(track, frame, t, body_pose, T_NC, obs);
      ++it;
    }
    for (const auto& [id, obs] : seen) add_view(id, *obs, frame, t, T_NC);
    for (auto it = pending_.begin(); it != pending_.end();) {
      if (it->second.back().frame != frame) {
        it = pending_.erase(it);  // not seen in consecutive keyframes: start again
      } else if (int(it->second.size()) >= options_.init_views) {
        initialise(it->first, it->second);
        it = pending_.erase(it);
      } else {
        ++it;
      }
    }
  }

  // Adds every object's blocks and factors to `problem`; the caller's body pose blocks are added (or
  // found) with solver::PoseManifold and their constness is the caller's. Snapshots the states so that
  // update() can restore them if the solve left anything non-finite.
  void add_to_problem(solver::Problem<double>& problem) {
    const bool hold_scale = camera_baseline() < options_.min_baseline;
    const object::RoadSurface<double> road = road_now();
    for (auto& [id, track] : tracks_) {
      track.snapshot = snapshot_of(track);
      if (track.status == ObjectStatus::kStatic) continue;
      add_track(problem, track, hold_scale, road);
    }
  }

  // After the solve: restores non-finite objects, runs the classifier, switches models, hands off points,
  // refines static objects' held poses (refine_static).
  void update() {
    const object::RoadSurface<double> road = road_now();
    for (auto& [id, track] : tracks_) {
      if (!finite(track)) restore(track, track.snapshot);
      reset_stray_points(track);
      if (track.status == ObjectStatus::kStatic) {
        const bool box_fits = check_revival(track);
        if (track.status == ObjectStatus::kStatic && track.static_prior) refine_static(track, box_fits, road);
      } else {
        align_yaw(track);
        check_static(track, road);
      }
    }
  }

  // Marginalises the object states of the oldest keyframe and drops it. Call before the caller drops its
  // oldest keyframe (its body pose block is read here).
  void remove_oldest_keyframe() {
    if (keyframes_.empty()) return;
    const int frame = keyframes_.front().frame;
    const object::RoadSurface<double> road = road_now();
    for (auto it = tracks_.begin(); it != tracks_.end();) {
      Track& track = it->second;
      if (track.states.empty() || track.states.front().frame != frame) {
        ++it;
        continue;
      }
      if (track.states.size() == 1) {
        finish_track(track);
        it = tracks_.erase(it);
        continue;
      }
      if (track.status == ObjectStatus::kMoving) marginalize_front(track, road);
      finished_.push_back(estimate_of(track, track.states.front()));
      track.states.pop_front();
      ++it;
    }
    for (auto& [id, views] : pending_) {
      while (!views.empty() && views.front().frame == frame) views.erase(views.begin());
    }
    add_road_sample(keyframes_.front().body_pose, &road_history_);
    keyframes_.pop_front();
  }

  // Estimates of object states that left the window (or whose object was dropped), in order of leaving.
  std::vector<ObjectEstimate> take_finished() {
    std::vector<ObjectEstimate> out;
    out.swap(finished_);
    return out;
  }
  // The current estimates of every tracked object at every keyframe of the window.
  std::vector<ObjectEstimate> current() const {
    std::vector<ObjectEstimate> out;
    for (const auto& [id, track] : tracks_) {
      for (const auto& state : track.states) out.push_back(estimate_of(track, state));
    }
    return out;
  }
  std::vector<MapPointHandoff> take_map_points() {
    std::vector<MapPointHandoff> out;
    out.swap(handoffs_);
    return out;
  }
  std::vector<std::int64_t> take_revoked_features() {
    std::vector<std::int64_t> out;
    out.swap(revoked_);
    return out;
  }
  int num_tracks() const { return int(tracks_.size()); }
  bool tracking(int object_id) const { return tracks_.count(object_id) > 0; }
  std::optional<ObjectStatus> status(int object_id) const {
    const auto it = tracks_.find(object_id);
    if (it == tracks_.end()) return std::nullopt;
    return it->second.status;
  }
  // The last classifier result of an object (kUnknown before its first).
  object::MotionStateResult<double> motion_state(int object_id) const {
    const auto it = tracks_.find(object_id);
    return it == tracks_.end() ? object::MotionStateResult<double>() : it->second.last_classification;
  }
  const ObjectTrackerOptions& options() const { return options_; }

 private:
  struct KeyframeRef {
    int frame;
    double t;
    double* body_pose;
  };
  struct State {
    int frame = 0;
    double t = 0;
    double* body_pose = nullptr;
    std::array<double, 4> x{}, v{};
    bool observed = false;
    bool use_box = false;
    object::NormalizedBox<double> box;
    std::vector<ObjectFeature> features;
  };
  struct Point {
    std::array<double, 3> P_O{};
    Eigen::Vector3d P_O0 = Eigen::Vector3d::Zero();  // shape prior's centre
  };
  struct View {
    int frame;
    double t;
    SE3d T_NC;
    ObjectObservation obs;
  };
  // A box of a static object, with the body pose (solver::PoseManifold's [p_NB, q_NB]) it was seen from: the
  // window's current estimate while its keyframe is in the window, the last one after it left.
  struct StaticView {
    int frame = 0;
    std::array<double, 7> body_pose{};
    object::NormalizedBox<double> box;
  };
  struct Snapshot {
    std::vector<std::array<double, 4>> x, v;
    double scale = 1;
    std::map<std::int64_t, std::array<double, 3>> points;
  };
  struct Track {
    int id = -1;
    object::ObjectClass cls = object::ObjectClass::kUnknown;
    object::ClassPrior<double> prior;
    ObjectStatus status = ObjectStatus::kMoving;
    std::deque<State> states;  // deque: push_back / pop_front keep the other elements' addresses
    std::array<double, 1> scale{{1.0}};
    std::map<std::int64_t, Point> points;
    std::optional<std::array<double, 4>> gauge;  // prior on states.front().x until the first marginalisation
    std::optional<solver::LinearPrior<double>> prior_info;
    // Static only (refine_static): the held pose, the window's information on it and the scale at the
    // confirmation (blocks: static_x, and scale unless it was held then), the confirmation's keyframe and the
    // boxes seen after it.
    std::array<double, 4> static_x{};
    int static_frame = -1;
    std::optional<solver::LinearPrior<double>> static_prior;
    std::vector<StaticView> static_views;
    int missed = 0;
    int static_count = 0;
    int revive_count = 0;
    bool yaw_aligned = false;
    Snapshot snapshot;
    object::MotionStateResult<double> last_classification;
  };

  SE3d camera_pose(const double* body_pose) const {
    const SE3d T_NB(SO3d(Eigen::Quaterniond(body_pose[6], body_pose[3], body_pose[4], body_pose[5])),
                    Eigen::Vector3d(body_pose[0], body_pose[1], body_pose[2]));
    return T_NB * T_BC_;
  }
  static Pose4d pose_of(const std::array<double, 4>& x) { return Pose4d(Eigen::Vector3d(x[0], x[1], x[2]), x[3]); }

  // The road so far: the samples of keyframes that left the window, and the window's at their current estimates.
  object::RoadSurface<double> road_now() const {
    object::RoadSurface<double> road = road_history_;
    for (const auto& kf : keyframes_) add_road_sample(kf.body_pose, &road);
    return road;
  }
  static void add_road_sample(const double* body_pose, object::RoadSurface<double>* road) {
    const Eigen::Quaterniond q_NB(body_pose[6], body_pose[3], body_pose[4], body_pose[5]);
    road->add(Eigen::Vector3d(body_pose[0], body_pose[1], body_pose[2]), q_NB.normalized() * Eigen::Vector3d::UnitZ());
  }

  double camera_baseline() const {
    if (keyframes_.size() < 2) return 0.0;
    return (camera_pose(keyframes_.back().body_pose).translation() - camera_pose(keyframes_.front().body_pose).translation())
        .norm();
  }

  bool velocity_in_object_frame() const { return options_.model == ObjectMotionModel::kCtrv; }

  // x, v one keyframe interval dt later under the track's model.
  void predict(const Track& track, const State& from, double dt, State* to) const {
    to->x = from.x;
    to->v = from.v;
    if (track.status == ObjectStatus::kStatic) return;
    if (velocity_in_object_frame()) {
      double f, g, df, dg;
      object::ctrv_detail::turn_coefficients(from.v[0] * dt, &f, &g, &df, &dg);
      const Eigen::Vector3d v_O(from.v[1], from.v[2], from.v[3]);
      const Eigen::Vector3d local(f * v_O.x() - g * v_O.y(), g * v_O.x() + f * v_O.y(), v_O.z());
      const Eigen::Vector3d step = dt * (pose_of(from.x).rotation() * local);
      for (int i = 0; i < 3; ++i) to->x[i] += step(i);
      to->x[3] += from.v[0] * dt;
    } else {
      for (int i = 0; i < 3; ++i) to->x[i] += from.v[1 + i] * dt;
      to->x[3] += from.v[0] * dt;
    }
  }

  void fill_observation(State& state, const ObjectObservation* obs) const {
    state.observed = obs != nullptr;
    state.use_box = obs && !obs->truncated && obs->box.valid();
    if (obs) state.box = obs->box;
    state.features.clear();
    if (!obs) return;
    for (const auto& f : obs->features) {
      if (f.id >= 0 && f.xy.allFinite()) state.features.push_back(f);
    }
  }

  // Depth along the ray xy at which a new point of the track starts: the estimated centre's depth minus
  // half the object's extent (its visible near part), as the prior height model does at initialisation.
  void add_new_points(Track& track, const State& state, const SE3d& T_NC) {
    const Pose4d T_NO = pose_of(state.x);
    const double s = track.scale[0];
    const Eigen::Vector3d centre_C = T_NC.inverse() * T_NO.translation();
    double along = 0, across = 0;
    object::box_extents(track.prior, T_NO.yaw(), object::ray_heading(T_NC, Eigen::Vector2d(centre_C.x() / centre_C.z(), centre_C.y() / centre_C.z())),
                        &along, &across);
    const double depth = std::max(options_.motion_state.min_depth, centre_C.z() - 0.5 * s * along);
    for (const auto& f : state.features) {
      if (track.points.count(f.id)) continue;
      const Eigen::Vector3d P_N = T_NC * Eigen::Vector3d(depth * f.xy.x(), depth * f.xy.y(), depth);
      Point p;
      p.P_O0 = object::to_object_frame(T_NO, s, P_N);
      for (int i = 0; i < 3; ++i) p.P_O[i] = p.P_O0(i);
      track.points.emplace(f.id, p);
    }
  }

  void append_state(Track& track, int frame, double t, double* body_pose, const SE3d& T_NC, const ObjectObservation* obs) {
    State state;
    state.frame = frame;
    state.t = t;
    state.body_pose = body_pose;
    predict(track, track.states.back(), t - track.states.back().t, &state);
    if (track.status == ObjectStatus::kStatic) {
      state.v = {0, 0, 0, 0};
      fill_observation(state, obs);
      state.features.clear();  // the map owns a static object's features
    } else {
      fill_observation(state, obs);
    }
    track.missed = obs ? 0 : track.missed + 1;
    track.states.push_back(state);
    if (track.status == ObjectStatus::kMoving) add_new_points(track, track.states.back(), T_NC);
  }

  void add_view(int id, const ObjectObservation& obs, int frame, double t, const SE3d& T_NC) {
    if (!obs.box.valid()) return;
    View view{frame, t, T_NC, obs};
    view.obs.features.clear();
    for (const auto& f : obs.features) {
      if (f.id >= 0 && f.xy.allFinite()) view.obs.features.push_back(f);
    }
    pending_[id].push_back(view);
  }

  void initialise(int id, const std::vector<View>& views) {
    const object::ClassPrior<double>& prior = *options_.priors.find(views.back().obs.cls);
    // Centres with the box's heading first, then with the heading of the fitted velocity.
    const double box_yaw = object::yaw_from_box(views.back().T_NC, views.back().obs.box, prior);
    std::vector<Eigen::Vector3d> centres;
    std::vector<double> times;
    std::vector<object::PriorHeightView<double>> pviews(views.size());
    // The box model in all views or in none (a truncated box, or one where it does not settle): its start and
    // the prior-height start differ by 0.3-0.4 m, which a mix would put into the velocity fitted across the
    // views (docs/objects.md).
    const bool untruncated = std::none_of(views.begin(), views.end(), [](const View& v) { return v.obs.truncated; });
    auto compute_with = [&](double psi, bool box_model) {
      centres.clear();
      times.clear();
      for (std::size_t i = 0; i < views.size(); ++i) {
        std::vector<Eigen::Vector2d> xy;
        for (const auto& f : views[i].obs.features) xy.push_back(f.xy);
        if (!object::prior_height_view(views[i].T_NC, views[i].obs.box, prior, psi, xy, &pviews[i], box_model)) {
          return false;
        }
        centres.push_back(pviews[i].centre_N);
        times.push_back(views[i].t);
      }
      return true;
    };
    auto compute = [&](double psi) {
      if (!compute_with(psi, untruncated)) return false;
      const bool mixed = std::any_of(pviews.begin(), pviews.end(), [](const auto& v) { return !v.box_model; });
      return untruncated && mixed ? compute_with(psi, false) : true;
    };
    Eigen::Vector3d v_N = Eigen::Vector3d::Zero();
    if (!compute(box_yaw) || !object::fit_velocity(centres, times, &v_N)) return;
    const double psi = object::yaw_from_velocity(v_N, options_.still_speed, box_yaw);
    if (!compute(psi) || !object::fit_velocity(centres, times, &v_N)) return;
    if (std::hypot(v_N.x(), v_N.y()) < options_.still_speed) v_N.setZero();

    Track track;
    track.id = id;
    track.cls = views.back().obs.cls;
    track.prior = prior;
    // The fitted line through the centres: less noisy than the centres one by one.
    double t_mean = 0;
    Eigen::Vector3d c_mean = Eigen::Vector3d::Zero();
    for (std::size_t i = 0; i < views.size(); ++i) t_mean += times[i], c_mean += centres[i];
    t_mean /= double(views.size());
    c_mean /= double(views.size());
    for (std::size_t i = 0; i < views.size(); ++i) {
      State state;
      state.frame = views[i].frame;
      state.t = views[i].t;
      state.body_pose = body_pose_of(views[i].frame);
      const Eigen::Vector3d p = c_mean + v_N * (times[i] - t_mean);
      state.x = {p.x(), p.y(), p.z(), psi};
      if (velocity_in_object_frame()) {
        const Eigen::Vector3d v_O = Pose4d(Eigen::Vector3d::Zero(), psi).rotation().transpose() * v_N;
        state.v = {0.0, v_O.x(), v_O.y(), v_O.z()};
      } else {
        state.v = {0.0, v_N.x(), v_N.y(), v_N.z()};
      }
      fill_observation(state, &views[i].obs);
      track.states.push_back(state);
      // Points at their prior-height depth in the first view that sees them.
      const Pose4d T_NO = pose_of(state.x);
      for (std::size_t k = 0; k < views[i].obs.features.size(); ++k) {
        const auto& f = views[i].obs.features[k];
        if (track.points.count(f.id) || !f.xy.allFinite()) continue;
        Point point;
        point.P_O0 = object::to_object_frame(T_NO, 1.0, pviews[i].points_N[k]);
        for (int j = 0; j < 3; ++j) point.P_O[j] = point.P_O0(j);
        track.points.emplace(f.id, point);
      }
    }
    track.gauge = track.states.front().x;
    tracks_.emplace(id, std::move(track));
  }

  double* body_pose_of(int frame) const {
    for (const auto& kf : keyframes_) {
      if (kf.frame == frame) return kf.body_pose;
    }
    return nullptr;
  }

  // The factors of the track; when `only_front`, those touching the first state (for its marginalisation),
  // with the body poses and points constant.
  // road: road_now(), once per solve or slide.
  void add_track(solver::Problem<double>& problem, Track& track, bool hold_scale, const object::RoadSurface<double>& road,
                 bool only_front = false) {
    using solver::Euclidean;
    const bool is_static = track.status == ObjectStatus::kStatic;
    const int s_id = problem.add_parameter_block<Euclidean<1>>(track.scale.data());
    if (hold_scale) problem.set_constant(s_id);
    std::vector<int> x_ids, v_ids;
    const std::size_t n = only_front ? std::min<std::size_t>(2, track.states.size()) : track.states.size();
    for (std::size_t k = 0; k < n; ++k) {
      State& st = track.states[k];
      x_ids.push_back(problem.add_parameter_block<Euclidean<4>>(st.x.data()));
      v_ids.push_back(problem.add_parameter_block<Euclidean<4>>(st.v.data()));
      if (is_static) problem.set_constant(v_ids.back());
    }
    const solver::Loss<double> huber = solver::Loss<double>::huber(options_.huber);
    const std::size_t n_obs = only_front ? 1 : n;
    for (std::size_t k = 0; k < n_obs; ++k) {
      State& st = track.states[k];
      const int pose_id = problem.add_parameter_block<solver::PoseManifold>(st.body_pose);
      if (only_front) problem.set_constant(pose_id);
      // The marginalised keyframe's features are left out of its prior: with the points held they would fix
      // the object's distance along the line of sight (the gauge s P_O -> k s P_O, p_NO - c -> k (p_NO - c))
      // at its current value, and every slide would add that overconfident belief again, so the track kept
      // its prior-height start (docs/objects.md: measured).
      for (const auto& f : st.features) {
        if (only_front) break;
        auto it = track.points.find(f.id);
        if (it == track.points.end()) continue;
        const int p_id = problem.add_parameter_block<Euclidean<3>>(it->second.P_O.data());
        problem.set_eliminated(p_id);
        const object::ObjectFeatureFactor<double> factor(camera::Pinhole<double>::normalized_plane(), T_BC_, f.xy,
                                                         options_.feature_sigma);
        // An observation the current values cannot explain (point behind the camera) would make the whole
        // solve fail at its initial values: it waits (reset_stray_points re-initialises such points).
        if (evaluable(factor, std::array<const double*, 4>{st.body_pose, st.x.data(), track.scale.data(), it->second.P_O.data()})) {
          problem.add_residual(factor, {pose_id, x_ids[k], s_id, p_id}, huber);
        }
      }
      if (st.use_box) add_box(problem, track, st.box, st.body_pose, st.x.data(), {pose_id, x_ids[k], s_id});
      if (!is_static) add_ground_contact(problem, track, st.x, camera_pose(st.body_pose).translation(), road, x_ids[k], s_id);
      if (!is_static) {
        const double dt = k + 1 < track.states.size() ? track.states[k + 1].t - track.states[k].t : 0.0;
        problem.add_residual(object::HeadingFactor<double>(options_.sigma_lateral_velocity, velocity_in_object_frame(), dt),
                             {x_ids[k], v_ids[k]});
      }
    }
    for (std::size_t k = 1; k < n; ++k) add_motion(problem, track, k, x_ids[k - 1], x_ids[k], v_ids[k - 1], v_ids[k], s_id);
    if (only_front) {
      if (track.prior_info) solver::add_linear_prior(problem, *track.prior_info);
      if (track.gauge) add_gauge(problem, track, x_ids[0]);
      return;
    }
    // Unary terms that do not touch the first state alone: the marginalisation above leaves them out.
    problem.add_residual(object::ScalePriorFactor<double>(track.prior.sigma_scale), {s_id});
    for (auto& [fid, point] : track.points) {
      const int p_id = problem.block_id(point.P_O.data());
      if (p_id < 0) continue;  // not observed in the window
      EuclideanPrior<3> shape;
      shape.x0 = point.P_O0;
      shape.inv_sigma.setConstant(1.0 / options_.point_prior_sigma);
      problem.add_residual(shape, {p_id});
    }
    if (track.prior_info) solver::add_linear_prior(problem, *track.prior_info);
    if (track.gauge) add_gauge(problem, track, x_ids[0]);
  }

  // The box factor of `box` seen from body_pose on (body pose, x, the track's scale), its shape spread set at the
  // current values; left out when they cannot evaluate it.
  void add_box(solver::Problem<double>& problem, const Track& track, const object::NormalizedBox<double>& box,
               const double* body_pose, const double* x, const std::array<int, 3>& ids,
               const solver::Loss<double>& loss = solver::Loss<double>::trivial()) const {
    object::BoxFactor<double> factor(T_BC_, Eigen::Vector3d(track.prior.length, track.prior.width, track.prior.height), box.x1,
                                     box.y1, box.x2, box.y2, options_.box_sigma);
    const std::array<const double*, 3> blocks{body_pose, x, track.scale.data()};
    if (factor.set_shape_spread(blocks.data(), track.prior.sigma_length, track.prior.sigma_width) && evaluable(factor, blocks))
      problem.add_residual(factor, ids, loss);
  }

  // The ground contact of pose x (with ground_contact, where the road is known), seen from the camera centre c_N:
  // the camera's pitch error moves the ray to the bottom by range x pitch.
  void add_ground_contact(solver::Problem<double>& problem, const Track& track, const std::array<double, 4>& x,
                          const Eigen::Vector3d& c_N, const object::RoadSurface<double>& road, int x_id, int s_id) const {
    double z_ground = 0, sigma_road = 0;
    if (!options_.ground_contact || !road.height_at(Eigen::Vector2d(x[0], x[1]), &z_ground, &sigma_road)) return;
    const double range = (Eigen::Vector3d(x[0], x[1], x[2]) - c_N).norm();
    const double sigma = std::hypot(sigma_road, options_.ground_sigma_pitch * range);
    problem.add_residual(object::GroundContactFactor<double>(track.prior.height, z_ground, sigma), {x_id, s_id});
  }

  template <typename R, std::size_t K>
  static bool evaluable(const R& factor, const std::array<const double*, K>& blocks) {
    double r[R::kNumResiduals];
    return factor.evaluate(blocks.data(), r, nullptr) && Eigen::Map<Eigen::Matrix<double, R::kNumResiduals, 1>>(r).allFinite();
  }

  // Points far outside the object's box (a weakly observed depth slid along its ray) start again from their
  // newest observation, at the depth of the object's centre.
  void reset_stray_points(Track& track) {
    const Eigen::Vector3d limit(track.prior.length, track.prior.width, track.prior.height);
    for (auto& [id, point] : track.points) {
      const Eigen::Vector3d P(point.P_O[0], point.P_O[1], point.P_O[2]);
      if ((P.cwiseAbs().array() <= limit.array()).all()) continue;
      for (auto st = track.states.rbegin(); st != track.states.rend(); ++st) {
        const auto f = std::find_if(st->features.begin(), st->features.end(), [&, feature_id = id](const ObjectFeature& o) { return o.id == feature_id; });
        if (f == st->features.end()) continue;
        const SE3d T_NC = camera_pose(st->body_pose);
        const Pose4d T_NO = pose_of(st->x);
        const double depth = std::max(options_.motion_state.min_depth, (T_NC.inverse() * T_NO.translation()).z());
        point.P_O0 = object::to_object_frame(T_NO, track.scale[0], T_NC * Eigen::Vector3d(depth * f->xy.x(), depth * f->xy.y(), depth));
        point.P_O = {point.P_O0.x(), point.P_O0.y(), point.P_O0.z()};
        break;
      }
    }
  }

  void add_gauge(solver::Problem<double>& problem, const Track& track, int x_id) const {
    EuclideanPrior<4> gauge;
    gauge.x0 = Eigen::Map<const Eigen::Vector4d>(track.gauge->data());
    gauge.inv_sigma << 1.0 / options_.gauge_sigma_position, 1.0 / options_.gauge_sigma_position,
        1.0 / options_.gauge_sigma_position, 1.0 / options_.gauge_sigma_yaw;
    problem.add_residual(gauge, {x_id});
  }

  // s_id: the track's scale block, which the scale-normalised factors also take.
  void add_motion(solver::Problem<double>& problem, Track& track, std::size_t k, int x0, int x1, int v0, int v1, int s_id) const {
    const double dt = track.states[k].t - track.states[k - 1].t;
    if (track.status == ObjectStatus::kStatic) {
      problem.add_residual(object::KinematicFactor<double>(dt, options_.static_sigma_position, options_.static_sigma_yaw),
                           {x0, x1, v0});
      return;
    }
    // The kinematic step's noise grows with the interval (a random walk: sigma sqrt(dt / 0.1 s)).
    const double grow = std::sqrt(std::max(dt, 1e-3) / 0.1);
    if (velocity_in_object_frame()) {
      add_moving<0>(problem, object::CtrvKinematicFactor<double>(dt, options_.sigma_position * grow, options_.sigma_yaw * grow),
                    std::array<int, 3>{x0, x1, v0}, s_id);
    } else {
      add_moving<0>(problem, object::KinematicFactor<double>(dt, options_.sigma_position * grow, options_.sigma_yaw * grow),
                    std::array<int, 3>{x0, x1, v0}, s_id);
    }
    Eigen::Vector4d w = options_.sigma_velocity.cwiseInverse() / grow;
    if (options_.model != ObjectMotionModel::kConstantVelocity) {
      const Eigen::Map<const Eigen::Vector4d> v_prev(track.states[k - 1].v.data());
      w = w.cwiseProduct(object::dynamics_sqrt_information(Eigen::Vector4d(v_prev), options_.k_O));
    }
    add_moving<1>(problem, object::DynamicsFactor<double>(w), std::array<int, 2>{v0, v1}, s_id);
  }

  // A moving object's motion factor; scale-normalised (rows kFirst .. kFirst + 2 divided by s) unless the options say not.
  template <int kFirst, typename F, std::size_t K>
  void add_moving(solver::Problem<double>& problem, const F& factor, const std::array<int, K>& ids, int s_id) const {
    if (!options_.scale_normalised_motion) {
      problem.add_residual(factor, ids);
      return;
    }
    std::array<int, K + 1> with_scale;
    std::copy(ids.begin(), ids.end(), with_scale.begin());
    with_scale[K] = s_id;
    problem.add_residual(object::ScaleNormalised<F, kFirst>(factor), with_scale);
  }

  void marginalize_front(Track& track, const object::RoadSurface<double>& road) {
    solver::Problem<double> problem;
    add_track(problem, track, camera_baseline() < options_.min_baseline, road, true);
    solver::LinearPrior<double> prior;
    if (solver::marginalize(problem, {track.states[0].x.data(), track.states[0].v.data()}, &prior)) {
      track.prior_info = prior;
      track.gauge.reset();
    } else {
      // Linearisation failed (should not happen): re-anchor on the next state's estimate instead.
      track.prior_info.reset();
      track.gauge = track.states[1].x;
    }
  }

  Snapshot snapshot_of(const Track& track) const {
    Snapshot s;
    for (const auto& st : track.states) s.x.push_back(st.x), s.v.push_back(st.v);
    s.scale = track.scale[0];
    for (const auto& [id, p] : track.points) s.points[id] = p.P_O;
    return s;
  }
  static bool finite(const Track& track) {
    if (!std::isfinite(track.scale[0])) return false;
    for (const auto& st : track.states) {
      for (int i = 0; i < 4; ++i) {
        if (!std::isfinite(st.x[i]) || !std::isfinite(st.v[i])) return false;
      }
    }
    for (const auto& [id, p] : track.points) {
      for (double c : p.P_O) {
        if (!std::isfinite(c)) return false;
      }
    }
    return true;
  }
  static void restore(Track& track, const Snapshot& s) {
    for (std::size_t k = 0; k < track.states.size() && k < s.x.size(); ++k) track.states[k].x = s.x[k], track.states[k].v = s.v[k];
    track.scale[0] = s.scale;
    for (auto& [id, p] : track.points) {
      const auto it = s.points.find(id);
      if (it != s.points.end()) p.P_O = it->second;
    }
  }

  // The track's features over the window as the classifier takes them.
  void window_tracks(const Track& track, std::vector<SE3d>* T_NC, std::map<std::int64_t, object::FeatureTrack<double>>* tracks) const {
    for (std::size_t k = 0; k < track.states.size(); ++k) {
      T_NC->push_back(camera_pose(track.states[k].body_pose));
      for (const auto& f : track.states[k].features) {
        object::FeatureObservation<double> obs;
        obs.frame = int(k);
        obs.xy = f.xy;
        (*tracks)[f.id].push_back(obs);
      }
    }
  }

  double speed(const Track& track) const {
    // Horizontal speed of the newest states (v[1], v[2] are the horizontal velocity in both frames).
    const std::size_t n = std::min<std::size_t>(3, track.states.size());
    double sum = 0;
    for (std::size_t k = track.states.size() - n; k < track.states.size(); ++k) {
      sum += std::hypot(track.states[k].v[1], track.states[k].v[2]);
    }
    return sum / double(n);
  }

  // The first heading comes from the box or from a velocity differenced over the first prior-height
  // positions (noisy: the box height's noise makes each depth uncertain by several percent). The yaw of O
  // is a gauge of the feature factor (points rotate with it), so once the solver's velocity is reliable
  // the frame is rotated by the mean heading error, Delta = mean_k (atan2(v_n, v_e)_k - psi_k):
  // psi_k += Delta, P_O <- Rz(-Delta) P_O (and v_O <- Rz(-Delta) v_O with CTRV), which leaves every point
  // and velocity in N unchanged. Only before the first marginalisation: a prior holds the old frame.
  void align_yaw(Track& track) {
    if (track.yaw_aligned || track.prior_info || int(track.states.size()) < options_.align_states) return;
    double sin_sum = 0, cos_sum = 0;
    for (const auto& st : track.states) {
      Eigen::Vector3d v(st.v[1], st.v[2], st.v[3]);
      if (velocity_in_object_frame()) v = pose_of(st.x).rotation() * v;
      if (std::hypot(v.x(), v.y()) < options_.align_speed) return;
      const double d = std::atan2(v.y(), v.x()) - st.x[3];
      sin_sum += std::sin(d), cos_sum += std::cos(d);
    }
    const double delta = std::atan2(sin_sum, cos_sum);
    const Eigen::Matrix3d R_inv = Pose4d(Eigen::Vector3d::Zero(), -delta).rotation();
    for (auto& st : track.states) {
      st.x[3] += delta;
      if (velocity_in_object_frame()) {
        const Eigen::Vector3d v_O = R_inv * Eigen::Vector3d(st.v[1], st.v[2], st.v[3]);
        st.v = {st.v[0], v_O.x(), v_O.y(), v_O.z()};
      }
    }
    for (auto& [id, point] : track.points) {
      const Eigen::Vector3d P = R_inv * Eigen::Vector3d(point.P_O[0], point.P_O[1], point.P_O[2]);
      point.P_O = {P.x(), P.y(), P.z()};
      point.P_O0 = R_inv * point.P_O0;
    }
    if (track.gauge) (*track.gauge)[3] += delta;
    track.yaw_aligned = true;
  }

  void check_static(Track& track, const object::RoadSurface<double>& road) {
    std::vector<SE3d> T_NC;
    std::map<std::int64_t, object::FeatureTrack<double>> by_id;
    window_tracks(track, &T_NC, &by_id);
    std::vector<object::FeatureTrack<double>> feature_tracks;
    for (auto& [id, t] : by_id) feature_tracks.push_back(t);
    track.last_classification = object::classify_motion_state(T_NC, feature_tracks, options_.motion_state);
    const bool not_moving = track.last_classification.state != object::MotionState::kMoving;
    if (!(not_moving && speed(track) < options_.still_speed && track.states.back().observed)) {
      track.static_count = 0;
      return;
    }
    if (++track.static_count < options_.static_confirm) return;
    // Static: zero velocity, the pose held at the newest estimate, points to the map.
    track.static_prior.reset();
    if (options_.refine_static) track.static_prior = window_information(track, road);
    track.status = ObjectStatus::kStatic;
    track.revive_count = 0;
    const std::array<double, 4> held = track.states.back().x;
    track.static_x = held;
    track.static_frame = track.states.back().frame;
    track.static_views.clear();
    for (auto& st : track.states) st.v = {0, 0, 0, 0};
    for (auto& [id, point] : track.points) {
      const auto found = by_id.find(id);
      if (found == by_id.end()) continue;
      MapPointHandoff h;
      h.object_id = track.id;
      h.feature_id = id;
      h.triangulated = object::triangulate_static(T_NC, found->second, &h.P_N, options_.motion_state.min_parallax,
                                                  options_.motion_state.min_depth);
      if (!h.triangulated) {
        // From the estimate at the keyframe of the feature's newest observation.
        const Pose4d T_k = pose_of(track.states[found->second.back().frame].x);
        h.P_N = T_k * (track.scale[0] * Eigen::Vector3d(point.P_O[0], point.P_O[1], point.P_O[2]));
      }
      for (const auto& o : found->second) h.observations.emplace_back(track.states[o.frame].frame, o.xy);
      handoffs_.push_back(h);
      handed_[track.id].push_back(id);
    }
    for (auto& st : track.states) st.x = held, st.features.clear();
    track.points.clear();
    track.prior_info.reset();
    track.gauge.reset();
  }

  // The window's information on a track's newest pose and its scale: its factors (as solved, body poses
  // held) with every other state and its points marginalised; the prior's blocks are static_x and (unless
  // held) scale. None when the marginalisation fails or would keep any other block.
  std::optional<solver::LinearPrior<double>> window_information(Track& track, const object::RoadSurface<double>& road) {
    solver::Problem<double> problem;
    add_track(problem, track, camera_baseline() < options_.min_baseline, road);
    std::vector<double*> marginalized;
    for (std::size_t k = 0; k < track.states.size(); ++k) {
      State& st = track.states[k];
      if (const int id = problem.block_id(st.body_pose); id >= 0) problem.set_constant(id);
      if (k + 1 < track.states.size()) marginalized.push_back(st.x.data());
      marginalized.push_back(st.v.data());
    }
    for (auto& [id, point] : track.points) {
      if (problem.block_id(point.P_O.data()) >= 0) marginalized.push_back(point.P_O.data());
    }
    solver::LinearPrior<double> prior;
    if (!solver::marginalize(problem, marginalized, &prior)) return std::nullopt;
    for (double*& block : prior.blocks) {
      if (block == track.states.back().x.data()) block = track.static_x.data();
      if (block != track.static_x.data() && block != track.scale.data()) return std::nullopt;
    }
    return prior;
  }

  // Re-fits a static object's held pose (refine_static) to the window's information at its confirmation,
  // the boxes after it (the newest joins them when add_newest: it passed the revival gate; the
  // confirmation's own is in the prior) and the ground contact at the current road, the scale held; kept
  // only when the solve leaves the pose finite. The prior holds the window's ground contacts at the
  // confirmation too: this one counts the road under the object again, with the road seen since.
  void refine_static(Track& track, bool add_newest, const object::RoadSurface<double>& road) {
    for (auto& view : track.static_views) {
      if (const double* pose = body_pose_of(view.frame)) std::copy(pose, pose + 7, view.body_pose.begin());
    }
    const State& newest = track.states.back();
    if (add_newest && newest.frame > track.static_frame &&
        (track.static_views.empty() || track.static_views.back().frame != newest.frame)) {
      StaticView view;
      view.frame = newest.frame;
      std::copy(newest.body_pose, newest.body_pose + 7, view.body_pose.begin());
      view.box = newest.box;
      track.static_views.push_back(view);
      const std::size_t limit = std::size_t(std::max(1, options_.static_max_views));
      if (track.static_views.size() > limit) track.static_views.erase(track.static_views.begin(), track.static_views.end() - limit);
    }
    if (track.static_views.empty()) return;
    const std::array<double, 4> x_before = track.static_x;
    solver::Problem<double> problem;
    const int x_id = problem.add_parameter_block<solver::Euclidean<4>>(track.static_x.data());
    const int s_id = problem.add_parameter_block<solver::Euclidean<1>>(track.scale.data());
    problem.set_constant(s_id);  // the prior conditioned on the confirmation's scale (lifecycle above)
    solver::add_linear_prior(problem, *track.static_prior);
    const solver::Loss<double> huber = solver::Loss<double>::huber(options_.huber);
    for (auto& view : track.static_views) {
      const int pose_id = problem.add_parameter_block<solver::PoseManifold>(view.body_pose.data());
      problem.set_constant(pose_id);
      add_box(problem, track, view.box, view.body_pose.data(), track.static_x.data(), {pose_id, x_id, s_id}, huber);
    }
    const std::array<double, 4>& x = track.static_x;
    add_ground_contact(problem, track, x, camera_pose(track.static_views.back().body_pose.data()).translation(), road, x_id, s_id);
    solver::SolverOptions options;
    options.max_iterations = 10;
    solver::Solver<double> solver;
    const solver::SolverSummary summary = solver.solve(problem, options);
    if (!std::isfinite(summary.final_cost) || !Eigen::Map<const Eigen::Vector4d>(x.data()).allFinite()) {
      track.static_x = x_before;
      return;
    }
    for (auto& st : track.states) st.x = track.static_x;
  }

  // A static object's newest box against the held pose: the box factor's largest residual, in sigmas.
  // True when the newest state has a box within revive_gate.
  bool check_revival(Track& track) {
    const State& st = track.states.back();
    if (!st.observed || !st.use_box) return false;
    object::BoxFactor<double> box(T_BC_, Eigen::Vector3d(track.prior.length, track.prior.width, track.prior.height),
                                  st.box.x1, st.box.y1, st.box.x2, st.box.y2, options_.box_sigma);
    const double* blocks[3] = {st.body_pose, st.x.data(), track.scale.data()};
    double r[3];
    // A held pose behind the camera cannot explain the box at all.
    const double worst = box.set_shape_spread(blocks, track.prior.sigma_length, track.prior.sigma_width) &&
                                 box.standardised_residuals(blocks, r)
                             ? Eigen::Map<Eigen::Vector3d>(r).cwiseAbs().maxCoeff()
                             : 2 * options_.revive_gate;
    if (worst <= options_.revive_gate) {
      track.revive_count = 0;
      return true;
    }
    if (++track.revive_count < options_.revive_keyframes) return false;
    // Moving again: the map's points of this object are revoked, the features start over.
    track.status = ObjectStatus::kMoving;
    track.static_count = 0;
    revoked_.insert(revoked_.end(), handed_[track.id].begin(), handed_[track.id].end());
    handed_.erase(track.id);
    track.gauge = track.states.front().x;
    track.static_prior.reset();
    track.static_views.clear();
    return false;
  }

  void finish_track(const Track& track) {
    for (const auto& st : track.states) finished_.push_back(estimate_of(track, st));
  }

  static ObjectEstimate estimate_of(const Track& track, const State& st) {
    ObjectEstimate e;
    e.object_id = track.id;
    e.frame = st.frame;
    e.t = st.t;
    e.cls = track.cls;
    e.T_NO = pose_of(st.x);
    e.velocity = Eigen::Map<const Eigen::Vector4d>(st.v.data());
    e.scale = track.scale[0];
    e.status = track.status;
    e.observed = st.observed;
    return e;
  }

  ObjectTrackerOptions options_;
  SE3d T_BC_;
  std::deque<KeyframeRef> keyframes_;
  object::RoadSurface<double> road_history_{options_.road};
  std::map<int, Track> tracks_;  // map: nodes (and the blocks inside them) keep their addresses
  std::map<int, std::vector<View>> pending_;
  std::vector<ObjectEstimate> finished_;
  std::vector<MapPointHandoff> handoffs_;
  std::map<int, std::vector<std::int64_t>> handed_;  // per object: feature ids the map holds
  std::vector<std::int64_t> revoked_;
};

}  // namespace dynavig::system
