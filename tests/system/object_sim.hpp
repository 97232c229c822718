#pragma once
// Object observations from dynavig-sim ground truth, for the object back-end's tests: the ego's true camera
// poses (held constant by the tests), objects' true boxes moving along their routes, features on the
// box faces that face the camera projected with pixel noise, 2-D boxes from the 8 projected corners with
// pixel noise, clipped to the 1242 x 375 image (truncated when clipped), and a loop that runs the
// ObjectTracker over a sliding window of keyframes with the solver, collecting its fixed-lag estimates.

#include <cmath>
#include <map>
#include <random>
#include <vector>

#include "dynavig/eval/object_metrics.hpp"
#include "dynavig/sim/calib.hpp"
#include "dynavig/sim/scenario.hpp"
#include "dynavig/solver/solver.hpp"
#include "dynavig/system/object_tracker.hpp"

namespace dynavig::test {

struct SimObject {
  int id = 0;
  sim::ObjectTrack track;
  object::ObjectClass cls = object::ObjectClass::kCar;
  std::vector<Eigen::Vector3d> points_O;  // on the box faces, origin at the box centre
};

struct ObjectScene {
  sim::EgoTrajectory ego;
  std::vector<sim::Route> routes;
  sim::Terrain terrain;
  std::vector<SimObject> objects;
  SE3d T_BC;
  camera::Pinhole<double> K;
  int width = 1242, height = 375;
  double pixel_sigma = 1.0, box_sigma_px = 1.0;
  double max_range = 60.0;

  SE3d T_NC(double t) const { return ego.state(t).T_NB * T_BC; }
  // True object pose: centre of the box (the simulator's poses are bottom centres).
  Pose4d true_pose(const SimObject& o, double t) const {
    const sim::ObjectPose p = sim::object_pose(o.track, routes[o.track.route], terrain, t);
    return Pose4d(p.p_N + Eigen::Vector3d(0, 0, 0.5 * o.track.h), p.yaw);
  }
};

inline SE3d sim_T_BC() {
  const sim::KittiCalib calib = sim::make_sim_calib();
  return SE3d(Eigen::Matrix4d(calib.T_C2_B())).inverse();
}

inline camera::Pinhole<double> sim_intrinsics() {
  const sim::KittiCalib calib = sim::make_sim_calib();
  camera::Pinhole<double> K;
  K.fx = calib.fx(), K.fy = calib.fy(), K.cx = calib.cx(), K.cy = calib.cy();
  return K;
}

// n points uniformly on the five faces of the box other than the bottom (by area).
inline std::vector<Eigen::Vector3d> box_surface_points(double l, double w, double h, int n, std::mt19937& rng) {
  std::uniform_real_distribution<double> u(-0.5, 0.5), pick(0.0, 1.0);
  const double areas[5] = {w * h, w * h, l * h, l * h, l * w};  // front, back, left, right, top
  const double total = areas[0] + areas[1] + areas[2] + areas[3] + areas[4];
  std::vector<Eigen::Vector3d> out;
  for (int i = 0; i < n; ++i) {
    double a = pick(rng) * total;
    int face = 0;
    while (face < 4 && a > areas[face]) a -= areas[face++];
    Eigen::Vector3d P(u(rng) * l, u(rng) * w, u(rng) * h);
    switch (face) {
      case 0: P.x() = 0.5 * l; break;
      case 1: P.x() = -0.5 * l; break;
      case 2: P.y() = 0.5 * w; break;
      case 3: P.y() = -0.5 * w; break;
      default: P.z() = 0.5 * h; break;
    }
    out.push_back(P);
  }
  return out;
}

inline SimObject make_sim_object(int id, const sim::ObjectTrack& track, object::ObjectClass cls, int points, unsigned seed) {
  std::mt19937 rng(seed);
  SimObject o;
  o.id = id;
  o.track = track;
  o.cls = cls;
  o.points_O = box_surface_points(track.l, track.w, track.h, points, rng);
  return o;
}

// The observation of object o at time t, false when it is not visible (no feature and no box in the image).
inline bool observe(const ObjectScene& scene, const SimObject& o, double t, std::mt19937& rng, system::ObjectObservation* out) {
  if (t < o.track.t_begin || t > o.track.t_end) return false;
  std::normal_distribution<double> n01(0.0, 1.0);
  const SE3d T_CN = scene.T_NC(t).inverse();
  const Pose4d T_NO = scene.true_pose(o, t);
  const Eigen::Vector3d c_C = T_CN * T_NO.translation();
  if (c_C.z() < 2.0 || c_C.norm() > scene.max_range) return false;
  const Eigen::Vector3d camera_O = T_NO.rotation().transpose() * (scene.T_NC(t).translation() - T_NO.translation());
  const Eigen::Vector3d half(0.5 * o.track.l, 0.5 * o.track.w, 0.5 * o.track.h);
  system::ObjectObservation obs;
  obs.object_id = o.id;
  obs.cls = o.cls;
  // Box from the corners (all in front of the camera, else not observed).
  double x1 = 1e9, y1 = 1e9, x2 = -1e9, y2 = -1e9;
  for (int sx = -1; sx <= 1; sx += 2)
    for (int sy = -1; sy <= 1; sy += 2)
      for (int sz = -1; sz <= 1; sz += 2) {
        const Eigen::Vector3d P_C = T_CN * (T_NO * Eigen::Vector3d(sx * half.x(), sy * half.y(), sz * half.z()));
        if (P_C.z() < 0.5) return false;
        const Eigen::Vector2d px = scene.K.project(P_C);
        x1 = std::min(x1, px.x()), x2 = std::max(x2, px.x()), y1 = std::min(y1, px.y()), y2 = std::max(y2, px.y());
      }
  x1 += scene.box_sigma_px * n01(rng), x2 += scene.box_sigma_px * n01(rng);
  y1 += scene.box_sigma_px * n01(rng), y2 += scene.box_sigma_px * n01(rng);
  const double W = scene.width - 1.0, H = scene.height - 1.0;
  if (x2 < 0 || x1 > W || y2 < 0 || y1 > H) return false;
  obs.truncated = x1 < 0 || y1 < 0 || x2 > W || y2 > H;
  x1 = std::clamp(x1, 0.0, W), x2 = std::clamp(x2, 0.0, W), y1 = std::clamp(y1, 0.0, H), y2 = std::clamp(y2, 0.0, H);
  if (!(x2 - x1 > 2.0 && y2 - y1 > 2.0)) return false;
  const Eigen::Vector3d b1 = scene.K.unproject(Eigen::Vector2d(x1, y1)), b2 = scene.K.unproject(Eigen::Vector2d(x2, y2));
  obs.box.x1 = b1.x(), obs.box.y1 = b1.y(), obs.box.x2 = b2.x(), obs.box.y2 = b2.y();
  for (std::size_t j = 0; j < o.points_O.size(); ++j) {
    const Eigen::Vector3d& P = o.points_O[j];
    // On a face whose outward normal points towards the camera.
    Eigen::Vector3d normal = Eigen::Vector3d::Zero();
    for (int a = 0; a < 3; ++a) {
      if (std::abs(std::abs(P(a)) - half(a)) < 1e-9) normal(a) = P(a) > 0 ? 1 : -1;
    }
    if (normal.dot(camera_O - P) <= 0) continue;
    const Eigen::Vector3d P_C = T_CN * (T_NO * P);
    if (P_C.z() < 1.0) continue;
    const Eigen::Vector2d px = scene.K.project(P_C) + scene.pixel_sigma * Eigen::Vector2d(n01(rng), n01(rng));
    if (px.x() < 0 || px.x() > W || px.y() < 0 || px.y() > H) continue;
    const Eigen::Vector3d xy = scene.K.unproject(px);
    obs.features.push_back({std::int64_t(o.id) * 1000 + std::int64_t(j), xy.head<2>()});
  }
  *out = obs;
  return true;
}

struct RunResult {
  std::map<int, std::vector<system::ObjectEstimate>> estimates;  // per object, in frame order
  std::vector<system::MapPointHandoff> map_points;
  std::vector<std::int64_t> revoked;
  int failed_solves = 0;
  int solves = 0;
  std::map<solver::Termination, int> terminations;
  bool all_finite = true;
};

struct RunSpec {
  double t0 = 1.0;
  int frames = 50;
  double dt = 0.1;
  int window = 10;
  unsigned seed = 1;
  // Frames (by index) at which these objects are hidden (occlusion).
  std::map<int, std::vector<int>> hidden;
};

// The ego's pose blocks are the truth, constant; only object states are estimated.
inline RunResult run_tracker(const ObjectScene& scene, const system::ObjectTrackerOptions& options, const RunSpec& spec) {
  std::mt19937 rng(spec.seed);
  system::ObjectTracker tracker(options, scene.T_BC);
  std::deque<std::array<double, 7>> poses;
  RunResult result;
  auto collect = [&]() {
    for (const auto& e : tracker.take_finished()) {
      result.estimates[e.object_id].push_back(e);
      if (!e.T_NO.translation().allFinite() || !std::isfinite(e.T_NO.yaw()) || !std::isfinite(e.scale) ||
          !e.velocity.allFinite()) {
        result.all_finite = false;
      }
    }
    for (const auto& h : tracker.take_map_points()) result.map_points.push_back(h);
    for (auto id : tracker.take_revoked_features()) result.revoked.push_back(id);
  };
  for (int k = 0; k < spec.frames; ++k) {
    const double t = spec.t0 + spec.dt * k;
    const SE3d T_NB = scene.ego.state(t).T_NB;
    const auto& q = T_NB.so3().quaternion();
    poses.push_back({T_NB.translation().x(), T_NB.translation().y(), T_NB.translation().z(), q.x(), q.y(), q.z(), q.w()});
    std::vector<system::ObjectObservation> observations;
    for (const auto& o : scene.objects) {
      const auto hidden = spec.hidden.find(o.id);
      if (hidden != spec.hidden.end() && std::find(hidden->second.begin(), hidden->second.end(), k) != hidden->second.end()) {
        continue;
      }
      system::ObjectObservation obs;
      if (observe(scene, o, t, rng, &obs)) observations.push_back(obs);
    }
    tracker.add_keyframe(k, t, poses.back().data(), observations);
    solver::Problem<double> problem;
    for (auto& p : poses) problem.set_constant(problem.add_parameter_block<solver::PoseManifold>(p.data()));
    tracker.add_to_problem(problem);
    solver::SolverOptions sopt;
    sopt.max_iterations = 10;
    solver::Solver<double> solver;
    const auto summary = solver.solve(problem, sopt);
    ++result.solves;
    ++result.terminations[summary.termination];
    // As the estimator counts them: a solve that stopped neither converged nor at the iteration limit.
    if (!summary.converged() && summary.termination != solver::Termination::kMaxIterations) ++result.failed_solves;
    tracker.update();
    if (int(poses.size()) > spec.window) {
      tracker.remove_oldest_keyframe();
      poses.pop_front();
    }
    collect();
  }
  while (!poses.empty()) {
    tracker.remove_oldest_keyframe();
    poses.pop_front();
  }
  collect();
  return result;
}

struct TrackErrors {
  eval::ObjectMetrics<double> metrics;
  eval::Status status = eval::Status::kEmpty;
  double final_scale_error_percent = 0;
  double duration = 0;  // s between the first and last estimate
  int estimates = 0;
};

inline TrackErrors track_errors(const ObjectScene& scene, const SimObject& o, const std::vector<system::ObjectEstimate>& est,
                                double prior_height) {
  TrackErrors e;
  std::vector<SE3d> ref, mine;
  for (const auto& x : est) {
    ref.push_back(scene.true_pose(o, x.t).to_se3());
    mine.push_back(x.T_NO.to_se3());
  }
  e.estimates = int(est.size());
  if (est.empty()) return e;
  e.status = eval::object_metrics(ref, mine, &e.metrics);
  const double s_true = o.track.h / prior_height;
  e.final_scale_error_percent = 100.0 * std::abs(est.back().scale - s_true) / s_true;
  e.duration = est.back().t - est.front().t;
  return e;
}

}  // namespace dynavig::test
