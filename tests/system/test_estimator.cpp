// The sliding-window estimator on synthetic runs with exact ground truth (estimator_scene.hpp).
#include <doctest/doctest.h>

#include <cmath>
#include <vector>

#include "estimator_scene.hpp"

// A namespace per file: the system tests build as one translation unit (tests/system/CMakeLists.txt).
namespace test_estimator {

using namespace dynavig;

namespace {

struct Errors {
  double ate = 0;      // position RMSE, m (no alignment: N is global)
  double yaw_max = 0;  // deg
  int estimated = 0;
};

Errors errors(const test::Scene& s, const std::vector<system::FrameEstimate>& est) {
  Errors e;
  double sum = 0;
  for (std::size_t k = 0; k < est.size(); ++k) {
    if (!est[k].estimated) continue;
    const SE3d& T = s.truth[est[k].frame];
    sum += (est[k].T_NB.translation() - T.translation()).squaredNorm();
    const double dyaw = (T.so3().inverse() * est[k].T_NB.so3()).log().z();
    e.yaw_max = std::max(e.yaw_max, std::abs(dyaw) * 180.0 / M_PI);
    ++e.estimated;
  }
  e.ate = std::sqrt(sum / std::max(1, e.estimated));
  return e;
}

void check_outputs(const test::Scene& scene, const std::vector<system::FrameEstimate>& est) {
  REQUIRE(est.size() == scene.frames.size());
  for (std::size_t k = 0; k < est.size(); ++k) {
    CHECK(est[k].frame == int(k));
    CHECK(est[k].T_NB.translation().allFinite());
    CHECK(est[k].T_NB.so3().quaternion().coeffs().allFinite());
  }
}

// Largest yaw error after `settle` seconds (the heading converges as vision and GNSS accumulate).
double yaw_error_after(const test::Scene& scene, const std::vector<system::FrameEstimate>& est, double settle) {
  double worst = 0;
  for (const auto& e : est) {
    if (!e.estimated || e.t < scene.frames.front().t + settle) continue;
    const SE3d& T = scene.truth[e.frame];
    worst = std::max(worst, std::abs((T.so3().inverse() * e.T_NB.so3()).log().z()) * 180.0 / M_PI);
  }
  return worst;
}

// Largest yaw error (deg) of the estimated frames before time t.
double yaw_error_before(const test::Scene& scene, const std::vector<system::FrameEstimate>& est, double t) {
  double worst = 0;
  for (const auto& e : est) {
    if (!e.estimated || e.t >= t) continue;
    const SE3d& T = scene.truth[e.frame];
    worst = std::max(worst, std::abs((T.so3().inverse() * e.T_NB.so3()).log().z()) * 180.0 / M_PI);
  }
  return worst;
}

// The heading's standard deviation (deg) of an ideal fusion of the horizontal fixes up to time t with the path's
// shape between them, which vision and the IMU give far more precisely than the fixes (the gyro's noise moves the
// heading by ~0.01 deg in 10 s): the fixes fit the shape by a shift and a rotation about their centroid, and the
// rotation's information is sum |p_i - centroid|^2 / sigma_h^2 (shift and rotation decouple about the centroid).
double ideal_heading_sigma_deg(const test::Scene& scene, double sigma_h, double t) {
  std::vector<Eigen::Vector2d> fixes;
  for (const auto& f : scene.frames) {
    if (f.gnss && f.t <= t + 1e-9) fixes.push_back(scene.truth[std::size_t(f.frame)].translation().head<2>());
  }
  Eigen::Vector2d centroid = Eigen::Vector2d::Zero();
  for (const auto& p : fixes) centroid += p / double(fixes.size());
  double spread = 0;
  for (const auto& p : fixes) spread += (p - centroid).squaredNorm();
  return sigma_h / std::sqrt(spread) * 180.0 / M_PI;
}

}  // namespace

TEST_CASE("estimator: fused, VIO and IMU + GNSS on the urban trajectory") {
  test::SceneSpec spec;
  const test::Scene scene = test::make_scene(spec);
  auto o = test::options_for(scene, spec);
  system::EstimatorStats stats;
  const auto fused = test::run(scene, o, &stats);
  check_outputs(scene, fused);
  o.use_gnss = false;
  const auto vio = test::run(scene, o);
  check_outputs(scene, vio);
  o.use_gnss = true;
  o.use_vision = false;
  const auto ins = test::run(scene, o);
  check_outputs(scene, ins);
  const Errors ef = errors(scene, fused), ev = errors(scene, vio), ei = errors(scene, ins);
  MESSAGE("fused: ATE ", ef.ate, " m, max yaw error ", ef.yaw_max, " deg (", yaw_error_after(scene, fused, 10.0),
          " after 10 s), ", stats.points, " points, last solve ", stats.last_solve_ms, " ms, ", stats.removed_outliers,
          " outliers removed; VIO: ATE ", ev.ate, " m; IMU + GNSS: ATE ", ei.ate, " m");
  CHECK(ef.estimated == int(scene.frames.size()));
  // The fixes have a 3-D RMS error of sqrt(0.5^2 + 0.5^2 + 1^2) = 1.22 m; the window must do better than the
  // fixes it fuses, and better than each ablation (vision fixes the heading, GNSS the drift).
  CHECK(ef.ate < std::sqrt(spec.gnss_sigma.squaredNorm()));
  CHECK(ef.ate < ei.ate);
  CHECK(ef.ate < ev.ate);
  // Heading from 10 s on (11 fixes over ~95 m of road). Fused, it must beat both ablations, as the ATE does: VIO
  // drifts in yaw, and the IMU with 1 Hz fixes sees the heading only through accelerations (seed 1: ~10 deg).
  const double settle = 10.0;
  const double yaw_fused = yaw_error_after(scene, fused, settle), yaw_vio = yaw_error_after(scene, vio, settle),
               yaw_ins = yaw_error_after(scene, ins, settle);
  MESSAGE("largest yaw error after ", settle, " s: fused ", yaw_fused, " deg, VIO ", yaw_vio, " deg, IMU + GNSS ", yaw_ins, " deg");
  CHECK(yaw_fused < yaw_vio);
  CHECK(yaw_fused < yaw_ins);
  // Within 3 sigma of an ideal fusion of the fixes up to 10 s with the path's shape (0.86 deg here; later frames have
  // more fixes, so a smaller sigma). Met since the oldest keyframe's points go into the marginalisation prior once
  // the heading is known (EstimatorOptions::marginalize_points_yaw_sigma): 0.19 deg for this seed with GCC Release,
  // 0.33 with clang -O1 (0.67 and 1.40 when the oldest keyframe's views were always dropped, which made the vision
  // that ties the heading to the path's shape last one window, 1 s here); seeds 1-8 in a probe: 0.08-0.41 deg.
  const double yaw_goal = 3.0 * ideal_heading_sigma_deg(scene, spec.gnss_sigma.x(), scene.frames.front().t + settle);
  CHECK(yaw_fused < yaw_goal);
}

TEST_CASE("estimator: a keyframe every 0.5 s, scene seeds 1-8") {
  // The front-end's default keyframe spacing (keyframe_max_interval 0.5 s): the window of 10 spans 4.5 s and holds
  // 5 fixes, whose mean has a 3-D RMS error of 1.22 / sqrt(5) = 0.55 m; the window, which also keeps the earlier
  // fixes in its prior, must do better in mean square over the seeds (one run's ATE is one draw of a slowly varying
  // error: seed 4 gave 0.46 m with GCC Release, 0.61 m with clang -O1, before the points were marginalised). Each
  // run must stay within the fixes' own 1.22 m: seed 2 diverged here (RMS 28 m) while the new keyframe's views
  // that disagreed with its IMU prediction by 5 px were removed before its solve (the near views, which correct the
  // prediction) and a solve stopped by the iteration limit removed outliers. Measured: RMS over the seeds 0.31 m
  // (GCC Release), 0.35 m (clang -O1 ASan); yaw after 10 s 0.11-0.24 and 0.13-0.23 deg.
  double sum_squared_ate = 0;
  const unsigned seeds = 8;
  for (unsigned seed = 1; seed <= seeds; ++seed) {
    CAPTURE(seed);
    test::SceneSpec spec;
    spec.seed = seed;
    test::Scene scene = test::make_scene(spec);
    for (auto& f : scene.frames) f.keyframe = f.frame % 5 == 0 || f.gnss.has_value();
    system::EstimatorStats stats;
    const auto est = test::run(scene, test::options_for(scene, spec), &stats);
    check_outputs(scene, est);
    const Errors e = errors(scene, est);
    const double yaw = yaw_error_after(scene, est, 10.0);
    MESSAGE("seed ", seed, ": ATE ", e.ate, " m, largest yaw error after 10 s ", yaw, " deg, ", stats.removed_outliers,
            " observations removed as outliers, ", stats.failed_solves, " failed solves");
    CHECK(e.estimated == int(scene.frames.size()));
    CHECK(e.ate < std::sqrt(spec.gnss_sigma.squaredNorm()));
    sum_squared_ate += e.ate * e.ate;
    // Within 3 sigma of an ideal fusion of the fixes up to 10 s with the path's shape (0.86 deg).
    CHECK(yaw < 3.0 * ideal_heading_sigma_deg(scene, spec.gnss_sigma.x(), scene.frames.front().t + 10.0));
  }
  const double rms_ate = std::sqrt(sum_squared_ate / seeds);
  MESSAGE("ATE, RMS over the seeds: ", rms_ate, " m");
  CHECK(rms_ate < std::sqrt(test::SceneSpec().gnss_sigma.squaredNorm() / 5.0));
}

TEST_CASE("estimator: precise GNSS gives centimetre-level poses") {
  // With 5 cm fixes the window's error is set by the fixes averaged over the window's memory; 0.10 m is
  // two fix sigmas (3-D RMS 0.12 m), reached after the initial heading converges.
  test::SceneSpec spec;
  spec.gnss_sigma = Eigen::Vector3d(0.05, 0.05, 0.1);
  const test::Scene scene = test::make_scene(spec);
  const auto est = test::run(scene, test::options_for(scene, spec));
  check_outputs(scene, est);
  const Errors e = errors(scene, est);
  MESSAGE("5 cm GNSS: ATE ", e.ate, " m, max yaw error ", e.yaw_max, " deg");
  CHECK(e.ate < 0.10);
  CHECK(e.yaw_max < 1.0);
}

TEST_CASE("estimator: stop-and-go runs through the standstill") {
  test::SceneSpec spec;
  spec.scenario = "stop-and-go";
  spec.frames = 300;
  const test::Scene scene = test::make_scene(spec);
  const auto est = test::run(scene, test::options_for(scene, spec));
  check_outputs(scene, est);
  const Errors e = errors(scene, est);
  MESSAGE("stop-and-go: ATE ", e.ate, " m, max yaw error ", e.yaw_max, " deg, ", e.estimated, " of ", est.size(), " estimated");
  CHECK(e.ate < std::sqrt(spec.gnss_sigma.squaredNorm()));
}

// The heading psi a standing start fits when the vehicle drives off (estimator.hpp): its sigma if the window's
// positions were exact, sigma_h / sqrt(sum_i |b_i|^2) over the fixes' true offsets b_i from the standing point, from
// the first fix that moves off to the first at least `reach` metres away.
double standing_heading_sigma_deg(const test::Scene& scene, double sigma_h, double t_off, double reach) {
  const Eigen::Vector2d pivot = scene.truth.front().translation().head<2>();
  double spread = 0;
  for (const auto& f : scene.frames) {
    if (!f.gnss || f.t < t_off) continue;
    const double b = (scene.truth[std::size_t(f.frame)].translation().head<2>() - pivot).norm();
    spread += b * b;
    if (b >= reach) break;
  }
  return sigma_h / std::sqrt(spread) * 180.0 / M_PI;
}

TEST_CASE("estimator: a standing start initialises at once and finds its heading when the vehicle drives off") {
  // stop-and-go stands from 8 s to 16 s and reaches 6 m/s at 21 s: starting at 10 s, four fixes at 1 Hz show the
  // vehicle standing (t = 13 s) and the window starts at the first frame with the heading assumed. Assumed 1 rad
  // and 2 rad off the truth on opposite sides (psi's sign shows; at 0 or pi it would not): psi is fitted to the
  // fixes after 16 s, whatever its size.
  test::SceneSpec spec;
  spec.scenario = "stop-and-go";
  spec.t0 = 10.0;
  spec.frames = 250;
  const test::Scene scene = test::make_scene(spec);
  const double truth_heading = scene.truth.front().so3().log().z();
  auto o = test::options_for(scene, spec);
  // Plus the window's positions at the fixes, which carry the VIO's drift over the 5 s off the standstill: at 1% of
  // the distance, 0.6 deg (the fault suite's 30 s outage drifted 3% over 254 m, growing with time, so less in 5 s).
  const double bound_deg = 4 * standing_heading_sigma_deg(scene, spec.gnss_sigma.x(), 16.0, o.init_min_displacement) + 0.6;
  std::vector<std::vector<system::FrameEstimate>> runs;
  for (const double offset : {-1.0, 2.0}) {
    const double assumed = SO3d::exp(Eigen::Vector3d(0, 0, truth_heading + offset)).log().z();
    CAPTURE(assumed);
    o.init_standing_heading = assumed;
    runs.push_back(test::run(scene, o));
    const auto& est = runs.back();
    check_outputs(scene, est);
    const Errors e = errors(scene, est);
    const double standing_yaw = yaw_error_before(scene, est, 16.0);  // deg, while standing
    double sq_standing = 0, sq_moving = 0;
    int n_standing = 0, n_moving = 0;
    for (const auto& f : est) {
      CHECK(f.estimated);
      CHECK(!f.heading_assumed);
      const double sq = (f.T_NB.translation() - scene.truth[std::size_t(f.frame)].translation()).squaredNorm();
      if (f.t >= 18.0) sq_moving += sq, ++n_moving;
      if (f.t < 16.0) sq_standing += sq, ++n_standing;
    }
    MESSAGE("standing start, heading assumed ", assumed, " rad (truth ", truth_heading, "): ", e.estimated, " of ", est.size(),
            " estimated, yaw error while standing ", standing_yaw, " deg (bound ", bound_deg, "), ATE ", e.ate, " m (standing ", std::sqrt(sq_standing / n_standing), ", from 18 s ", std::sqrt(sq_moving / n_moving), ")");
    CHECK(e.estimated == int(est.size()));
    CHECK(standing_yaw < bound_deg);
    CHECK(e.ate < std::sqrt(spec.gnss_sigma.squaredNorm()));
  }
  // Nothing in the window depends on the assumed heading (L is turned by it, the fixes with it): the outputs agree
  // up to the solver's round-off.
  double apart = 0;
  for (std::size_t k = 0; k < runs[0].size() && k < runs[1].size(); ++k) {
    apart = std::max(apart, (runs[0][k].T_NB.translation() - runs[1][k].T_NB.translation()).norm());
  }
  MESSAGE("the two assumed headings' outputs differ by ", apart, " m at most");
  CHECK(apart < 0.01);

  // A 20 m outlier while standing (14 s) and one among the fixes waiting for psi (19 s): both dropped (the first
  // off the pivot alone, the second by the distances from the pivot disagreeing), the rest as above.
  test::Scene faulty = scene;
  for (const int frame : {40, 90}) {
    REQUIRE(faulty.frames[frame].gnss);
    faulty.frames[frame].gnss->p_N.x() += 20.0;
  }
  system::EstimatorStats stats;
  const auto est = test::run(faulty, o, &stats);
  check_outputs(faulty, est);
  const Errors e = errors(faulty, est);
  const double standing_yaw = yaw_error_before(scene, est, 16.0);
  MESSAGE("with two 20 m outliers: ", e.estimated, " estimated, ", stats.gnss_rejected, " fixes rejected, yaw error while standing ",
          standing_yaw, " deg, ATE ", e.ate, " m");
  CHECK(e.estimated == int(est.size()));
  CHECK(stats.gnss_rejected >= 2);
  CHECK(standing_yaw < bound_deg);
  CHECK(e.ate < std::sqrt(spec.gnss_sigma.squaredNorm()));

  // Among the first four fixes (12 s) an outlier spans the moving start's 10 m: its fit's residuals refuse it (it
  // started 177 deg off before), and the window starts from later fixes.
  test::Scene early = scene;
  early.frames[20].gnss->p_N.x() += 20.0;
  const auto est_early = test::run(early, o);
  check_outputs(early, est_early);
  const Errors e_early = errors(early, est_early);
  MESSAGE("an outlier among the first fixes: ", e_early.estimated, " estimated, largest yaw error ", e_early.yaw_max,
          " deg, ATE ", e_early.ate, " m");
  CHECK(e_early.estimated > 150);
  CHECK(e_early.yaw_max < bound_deg);
  CHECK(e_early.ate < std::sqrt(spec.gnss_sigma.squaredNorm()));
}

TEST_CASE("estimator: a vehicle that never drives off: every frame estimated, its heading assumed") {
  // Standing, the position is the fixes' mean, roll and pitch are gravity's direction with the accelerometer bias
  // inseparable from a tilt (at most |b_a,horizontal| / g, plus the mean specific force's noise over the first 3 s),
  // and the heading keeps the assumed value up to the drift the window leaves: the gyro's noise and its bias' error
  // (the mean rate over the first 3 s, sigma gyro_noise / sqrt(3 s)) integrated over the run; the standstill's
  // frames all take its newest pose, so none is left. Fused and IMU + GNSS alike (the zero-velocity factor while
  // standing needs no vision; with 0.5 px of pixel noise vision's own ZUPT test never passes here).
  test::SceneSpec spec;
  spec.scenario = "stationary";
  spec.frames = 150;
  const test::Scene scene = test::make_scene(spec);
  const double T = spec.frame_dt * spec.frames;
  const double drift_deg = 3 * (spec.gyro_noise * std::sqrt(T) + spec.gyro_noise / std::sqrt(3.0) * T) * 180.0 / M_PI;
  const double tilt_deg = (spec.accel_bias.head<2>().norm() + 3 * spec.accel_noise / std::sqrt(3.0)) / 9.81 * 180.0 / M_PI;
  for (const bool vision : {true, false}) {
    CAPTURE(vision);
    auto o = test::options_for(scene, spec);
    o.use_vision = vision;
    o.init_standing_heading = 1.0;
    const auto est = test::run(scene, o);
    check_outputs(scene, est);
    const Errors e = errors(scene, est);
    double yaw_drift = 0, tilt = 0;
    auto heading = [](const SO3d& R) { return std::atan2(R.matrix()(1, 0), R.matrix()(0, 0)); };
    const double yaw0 = heading(est.front().T_NB.so3());
    for (const auto& f : est) {
      CHECK(f.estimated);
      CHECK(f.heading_assumed);
      const SO3d R_true = scene.truth[std::size_t(f.frame)].so3();
      yaw_drift = std::max(yaw_drift, std::abs(SO3d::exp(Eigen::Vector3d(0, 0, heading(f.T_NB.so3()) - yaw0)).log().z()) * 180.0 / M_PI);
      // Tilt: the angle between the estimated and the true up axis in B.
      const Eigen::Vector3d up_true = R_true.inverse() * Eigen::Vector3d::UnitZ(), up_est = f.T_NB.so3().inverse() * Eigen::Vector3d::UnitZ();
      tilt = std::max(tilt, std::acos(std::min(1.0, up_true.dot(up_est))) * 180.0 / M_PI);
    }
    MESSAGE("never drives off (vision ", vision, "): ", e.estimated, " of ", est.size(), " estimated, ATE ", e.ate, " m, yaw drift ",
            yaw_drift, " deg (bound ", drift_deg, "), tilt ", tilt, " deg (bound ", tilt_deg, "), first yaw ", yaw0);
    CHECK(std::abs(yaw0 - 1.0) < 0.01);
    CHECK(yaw_drift < drift_deg);
    CHECK(tilt < tilt_deg);
    CHECK(e.ate < std::sqrt(spec.gnss_sigma.squaredNorm()));
  }
}

// The replay hands the front-end each frame's newest camera pose (replay.hpp): none before initialisation, then the
// frame just added, at the newest state's pose times T_BC; after a keyframe's solve, that keyframe's refined pose.
// Its error against the truth is bounded as the estimates' ATE is elsewhere in this file (the fixes' 3-D sigma):
// a propagated frame is at most 0.4 s of IMU past the last keyframe's solve (keyframes every 0.5 s here), whose drift
// with the window's biases is millimetres.
TEST_CASE("estimator: the newest camera pose follows each frame") {
  test::SceneSpec spec;
  spec.frames = 120;
  test::Scene scene = test::make_scene(spec);
  for (auto& f : scene.frames) f.keyframe = f.frame % 5 == 0 || f.gnss.has_value();  // as the front-end's 0.5 s
  system::Estimator est(test::options_for(scene, spec));
  int checked = 0, keyframes = 0;
  double sum = 0;
  std::size_t i = 0;
  for (const auto& f : scene.frames) {
    while (i < scene.imu.size() && scene.imu[i].t <= f.t + 1e-9) est.add_imu(scene.imu[i++]);
    if (i < scene.imu.size()) est.add_imu(scene.imu[i++]);
    est.add_frame(f);
    est.take_finished();
    const auto latest = est.latest_camera_pose();
    if (!est.initialized()) {
      CHECK(!latest);
      continue;
    }
    REQUIRE(latest);
    CHECK(latest->first == f.frame);
    const SE3d expected = SE3d(est.latest().R, est.latest().p) * scene.T_BC;
    CHECK((latest->second.translation() - expected.translation()).norm() < 1e-12);
    CHECK((latest->second.so3().inverse() * expected.so3()).log().norm() < 1e-12);
    const auto window = est.keyframe_camera_poses();
    if (!window.empty() && window.back().first == f.frame) {
      ++keyframes;
      CHECK((latest->second.translation() - window.back().second.translation()).norm() < 1e-12);
    }
    const SE3d truth = scene.truth[std::size_t(f.frame)] * scene.T_BC;
    sum += (latest->second.translation() - truth.translation()).squaredNorm();
    ++checked;
  }
  const double rmse = std::sqrt(sum / std::max(1, checked));
  MESSAGE("newest camera pose: ", checked, " frames (", keyframes, " keyframes), position RMSE ", rmse, " m");
  CHECK(checked > 60);
  CHECK(keyframes > 5);
  CHECK(checked > keyframes);  // propagated frames were checked too
  CHECK(rmse < std::sqrt(spec.gnss_sigma.squaredNorm()));
}

TEST_CASE("estimator: bad input degrades, never NaN") {
  test::SceneSpec spec;
  spec.frames = 120;
  test::Scene scene = test::make_scene(spec);
  // Lens covered for 2 s, a NaN pixel, and an IMU gap of 0.5 s at 8 s.
  for (int k = 60; k < 80; ++k) scene.frames[k].features.clear();
  scene.frames[90].features.at(0).pixel.x() = std::nan("");
  scene.imu.erase(std::remove_if(scene.imu.begin(), scene.imu.end(), [](const imu::ImuSample<double>& m) { return m.t > 8.0 && m.t < 8.5; }),
                  scene.imu.end());
  const auto est = test::run(scene, test::options_for(scene, spec));
  check_outputs(scene, est);
  const Errors e = errors(scene, est);
  MESSAGE("bad input: ATE ", e.ate, " m, ", e.estimated, " of ", est.size(), " estimated");
  CHECK(e.ate < std::sqrt(spec.gnss_sigma.squaredNorm()));
}

}  // namespace test_estimator
