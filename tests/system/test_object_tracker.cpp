// The object back-end (ObjectTracker) on dynavig-sim ground truth: ego camera poses true and held constant,
// object observations from the simulated boxes with 1 px feature and box-edge noise (tests/system/object_sim.hpp).
#include <doctest/doctest.h>

#include <cstdio>

#include "system/object_sim.hpp"

using namespace dynavig;

namespace {

constexpr double kPi = 3.14159265358979323846;

test::ObjectScene base_scene(const sim::Profile& ego_speed, const sim::Profile& ego_yaw_rate, const sim::Terrain& terrain = {}) {
  test::ObjectScene scene;
  scene.T_BC = test::sim_T_BC();
  scene.K = test::sim_intrinsics();
  scene.terrain = terrain;
  scene.ego = sim::EgoTrajectory(Eigen::Vector2d::Zero(), 0.0, ego_yaw_rate, ego_speed, scene.terrain, 0.93, 30.0);
  return scene;
}

// The ego brakes from 8 to 4 m/s and speeds up again while weaving (yaw-rate pulses of 0.1 rad/s).
test::ObjectScene weaving_ego_scene(const sim::Terrain& terrain = {}) {
  sim::Profile yaw_rate(0.0);
  yaw_rate.pulse(1.5, 1.0, 0.5, 0.1).pulse(4.0, 1.0, 0.5, -0.1);
  return base_scene(sim::Profile(8.0).ramp(1.2, 2.0, -4.0).ramp(3.5, 2.0, 3.0), yaw_rate, terrain);
}

// A car (h 1.45, w 1.7, l 4.2 m) on a straight lane parallel to the ego's, from x ahead and 3.5 m right.
test::ObjectScene lane_car_scene(double x, const sim::Profile& speed) {
  auto scene = weaving_ego_scene();
  scene.routes.push_back(sim::Route::from_segments(Eigen::Vector2d(x, -3.5), 0.0, {{200.0, 0.0}}));
  sim::ObjectTrack car;
  car.h = 1.45, car.w = 1.7, car.l = 4.2;
  car.speed = speed;
  scene.objects.push_back(test::make_sim_object(1, car, object::ObjectClass::kCar, 60, 11));
  return scene;
}

// The weaving ego; a car (h 1.45 m: true scale 1.45 / 1.52 = 0.954) on a side road 30 m ahead and 14 m right
// drives towards the ego's road, turns right onto it (radius 8 m) and accelerates from 3 to 9 m/s.
test::ObjectScene turning_scene(const sim::Terrain& terrain = {}) {
  auto scene = weaving_ego_scene(terrain);
  scene.routes.push_back(sim::Route::from_segments(Eigen::Vector2d(30.0, -14.0), 0.5 * kPi,
                                                   {{6.0, 0.0}, {0.5 * kPi * 8.0, -1.0 / 8.0}, {200.0, 0.0}}));
  sim::ObjectTrack car;
  car.h = 1.45, car.w = 1.7, car.l = 4.2;
  car.speed = sim::Profile(3.0).ramp(1.5, 3.0, 6.0);
  scene.objects.push_back(test::make_sim_object(1, car, object::ObjectClass::kCar, 60, 11));
  return scene;
}

system::ObjectTrackerOptions options_for(const test::ObjectScene& scene, system::ObjectMotionModel model) {
  system::ObjectTrackerOptions options;
  options.model = model;
  options.feature_sigma = scene.pixel_sigma / scene.K.fx;
  options.box_sigma = scene.box_sigma_px / scene.K.fx;
  return options;
}

}  // namespace

TEST_CASE("accelerating and turning car: dynamics model vs constant velocity vs CTRV") {
  // Bounds, from the noise (1 px features and box edges, f = 721.5 px, the car 25-50 m away, ~20 features):
  // - RPE_R: the yaw of a 4 m object from 1 px features at 35 m is uncertain by ~(35 / 721.5) / 4 / sqrt(20)
  //   ... up to 0.012 rad (0.7 deg) per frame without smoothing; the car moves ~0.6 m per frame, so
  //   ~1.2 deg/m unsmoothed: bound 2 deg/m.
  // - RPE_t: the depth from the object's apparent size, 35 m x 1 px / 100 px / sqrt(20) ~ 0.08 m per frame,
  //   ~0.11 m per 0.6 m frame-to-frame: bound 0.25 m/m.
  // - scale: below 10% (the bound, the class prior spreads 8.1%).
  // - ATE: the scale error moves the whole track along the line of sight, 5% of ~30 m: bound 1.5 m.
  // Measured over the five seeds (dynamics / constant velocity / CTRV): see docs/objects.md.
  const auto scene = turning_scene();
  double rpe_r_sum[3] = {0, 0, 0};
  const system::ObjectMotionModel models[3] = {system::ObjectMotionModel::kDynamics,
                                               system::ObjectMotionModel::kConstantVelocity,
                                               system::ObjectMotionModel::kCtrv};
  for (unsigned seed = 1; seed <= 5; ++seed) {
    for (int m = 0; m < 3; ++m) {
      test::RunSpec spec;
      spec.frames = 50;
      spec.seed = seed;
      const auto result = test::run_tracker(scene, options_for(scene, models[m]), spec);
      REQUIRE(result.estimates.count(1));
      const auto& est = result.estimates.at(1);
      const auto e = test::track_errors(scene, scene.objects[0], est, 1.52);
      std::printf("turning car, seed %u, model %d: %d estimates, ATE %.3f m, RPE_t %.4f m/m, RPE_R %.4f deg/m, scale %.3f (error %.2f%%)\n",
                  seed, m, e.estimates, e.metrics.ate.rmse, e.metrics.rpe_t_m_per_m, e.metrics.rpe_r_deg_per_m,
                  est.back().scale, e.final_scale_error_percent);
      CHECK(result.all_finite);
      CHECK(result.failed_solves == 0);
      CHECK(e.status == eval::Status::kOk);
      CHECK(e.metrics.rpe_status == eval::Status::kOk);
      CHECK(e.duration >= 4.0);
      rpe_r_sum[m] += e.metrics.rpe_r_deg_per_m;
      if (models[m] == system::ObjectMotionModel::kConstantVelocity) continue;  // measured, not bounded
      CHECK(e.metrics.ate.rmse < 1.5);
      CHECK(e.metrics.rpe_t_m_per_m < 0.25);
      CHECK(e.metrics.rpe_r_deg_per_m < 2.0);
      CHECK(e.final_scale_error_percent < 10.0);
    }
  }
  std::printf("mean RPE_R (deg/m): dynamics %.3f, constant velocity %.3f, CTRV %.3f\n", rpe_r_sum[0] / 5, rpe_r_sum[1] / 5,
              rpe_r_sum[2] / 5);
  CHECK(rpe_r_sum[0] < rpe_r_sum[1]);
}

TEST_CASE("scale converges for cars taller and lower than the prior, on a flat road and over a hill") {
  // Cars of the class's proportions (3.91 x 1.62 x 1.52 m) scaled to 1.70 m and 1.34 m tall (true scale 1.118 and
  // 0.882, 1.5 sigma of the class's 8.1% height spread off the prior) drive the turning car's route, seen for 5 s; the
  // road flat, or over a 3 m hill (the urban scenario's: tanh over 30 m, 5% grade at x = 25 m, between the ego's
  // start and the car's turn). Bound: the issue's, final scale error below 10%, and ATE within the turning car's
  // 1.5 m. Without the ground-contact factor the scale stays near its prior (9-15% off, measured); with it the
  // bottom's height on the road fixes the depth: sigma_g d / h_c of depth per state (h_c = 1.65 m), ~1.5 m at 12 m
  // for sigma_g 0.2 m, over the 50 states seen ~0.2 m, 1-2% of the depth (docs/objects.md: measured).
  double error_sum[2] = {0, 0};
  for (const double amplitude : {0.0, 3.0}) {
    for (const double h : {1.70, 1.34}) {
      sim::Terrain hill;
      hill.amplitude = amplitude, hill.s0 = 25.0, hill.length = 30.0;
      auto scene = turning_scene(hill);
      sim::ObjectTrack car = scene.objects[0].track;
      car.h = h, car.l = 3.91 * h / 1.52, car.w = 1.62 * h / 1.52;
      scene.objects[0] = test::make_sim_object(1, car, object::ObjectClass::kCar, 60, 11);
      for (const bool ground : {true, false}) {
        auto options = options_for(scene, system::ObjectMotionModel::kDynamics);
        options.ground_contact = ground;
        for (unsigned seed = 1; seed <= 3; ++seed) {
          test::RunSpec spec;
          spec.frames = 50;
          spec.seed = seed;
          const auto result = test::run_tracker(scene, options, spec);
          REQUIRE(result.estimates.count(1));
          const auto& est = result.estimates.at(1);
          const auto e = test::track_errors(scene, scene.objects[0], est, 1.52);
          std::printf("car h %.2f m, hill %.0f m, ground contact %s, seed %u: ATE %.3f m, scale %.3f (error %.2f%%)\n", h, amplitude,
                      ground ? "on" : "off", seed, e.metrics.ate.rmse, est.back().scale, e.final_scale_error_percent);
          CHECK(result.all_finite);
          CHECK(result.failed_solves == 0);
          CHECK(e.duration >= 3.0);
          error_sum[ground] += e.final_scale_error_percent;
          if (!ground) continue;  // measured, not bounded
          CHECK(e.final_scale_error_percent < 10.0);
          CHECK(e.metrics.ate.rmse < 1.5);
        }
      }
    }
  }
  std::printf("mean final scale error: ground contact %.2f%%, without %.2f%%\n", error_sum[1] / 12, error_sum[0] / 12);
  CHECK(error_sum[1] < error_sum[0]);
}

TEST_CASE("a car moving with the camera: pixel noise does not shrink its scale with scale-normalised motion") {
  // The ego straight at 8 m/s, a car of the prior's size (true scale 1) 30 m ahead at the same speed: its pixels
  // do not change when its camera-relative track and its size are scaled together, so only the scale prior (and
  // the start) fix its depth. The paper's motion factors pay for the track's roughness in metres, which that
  // scaling shrinks: with 1 px of feature and box noise the final scale comes out below the noise-free run's
  // (1.3% here, 3.4% with the gauge prior relaxed). Scale-normalised (the default), the mean over 8 seeds must
  // stay within 3 sigma of the noise-free run's: sigma = the seed spread of the final scale over sqrt(8), measured
  // 0.009 / sqrt(8) = 0.003 for both models, bound 0.01; the paper's factors end 0.013 below theirs
  // (docs/objects.md).
  auto mean_final_scale = [](double pixel_sigma, bool normalised) {
    test::ObjectScene scene = base_scene(sim::Profile(8.0), sim::Profile(0.0));
    scene.routes.push_back(sim::Route::from_segments(Eigen::Vector2d(0.0, 0.0), 0.0, {{400.0, 0.0}}));
    scene.pixel_sigma = scene.box_sigma_px = pixel_sigma;
    sim::ObjectTrack car;
    car.h = 1.52, car.w = 1.62, car.l = 3.91;
    car.s0 = 30.0, car.speed = sim::Profile(8.0);
    scene.objects.push_back(test::make_sim_object(1, car, object::ObjectClass::kCar, 40, 11));
    system::ObjectTrackerOptions options;
    options.feature_sigma = options.box_sigma = 1.0 / scene.K.fx;
    options.scale_normalised_motion = normalised;
    double sum = 0;
    for (unsigned seed = 1; seed <= 8; ++seed) {
      test::RunSpec spec;
      spec.frames = 60;
      spec.seed = seed;
      const auto result = test::run_tracker(scene, options, spec);
      REQUIRE(result.estimates.count(1));
      CHECK(result.all_finite);
      sum += result.estimates.at(1).back().scale;
    }
    return sum / 8;
  };
  double noisy[2];
  for (const bool normalised : {true, false}) {
    const double exact = mean_final_scale(0.0, normalised);
    noisy[normalised] = mean_final_scale(1.0, normalised);
    std::printf("car moving with the camera, %s motion factors: final scale %.4f noise-free, %.4f at 1 px (mean of 8 seeds)\n",
                normalised ? "scale-normalised" : "the paper's", exact, noisy[normalised]);
    if (normalised) CHECK(std::abs(noisy[1] - exact) < 0.01);
  }
  CHECK(noisy[0] < noisy[1]);  // the paper's factors shrink it further (measured 0.971 vs 0.985: 4.5 sigma apart)
}

TEST_CASE("a parked car becomes static and its points go to the map") {
  // Parked 30 m ahead, 3.5 m right, while the ego brakes and weaves past it.
  const auto scene = lane_car_scene(30.0, sim::Profile(0.0));
  test::RunSpec spec;
  spec.frames = 50;
  const auto result = test::run_tracker(scene, options_for(scene, system::ObjectMotionModel::kDynamics), spec);
  REQUIRE(result.estimates.count(1));
  const auto& est = result.estimates.at(1);
  CHECK(result.all_finite);
  CHECK(est.back().status == system::ObjectStatus::kStatic);
  REQUIRE(result.map_points.size() >= 10);
  // Static triangulation over the window (baselines of several metres at ~25 m): depth errors
  // ~ d^2 sigma / (f b) = 25^2 / 721.5 / 4 ~ 0.2 m; the median handed-off point within 0.5 m of the truth.
  std::vector<double> errors;
  int triangulated = 0;
  for (const auto& h : result.map_points) {
    const auto& o = scene.objects[0];
    const Eigen::Vector3d truth = scene.true_pose(o, 1.0) * o.points_O[std::size_t(h.feature_id % 1000)];
    errors.push_back((h.P_N - truth).norm());
    triangulated += h.triangulated ? 1 : 0;
    CHECK(!h.observations.empty());
  }
  std::sort(errors.begin(), errors.end());
  std::printf("parked car: %zu points to the map (%d triangulated), median error %.3f m\n", errors.size(), triangulated,
              errors[errors.size() / 2]);
  CHECK(errors[errors.size() / 2] < 0.5);
  const auto e = test::track_errors(scene, scene.objects[0], est, 1.52);
  std::printf("parked car: ATE %.3f m\n", e.metrics.ate.rmse);
  CHECK(e.metrics.ate.rmse < 1.5);
}

TEST_CASE("a car parked far ahead: its held pose refined by the boxes seen after its confirmation") {
  // Parked 62 m ahead of the first frame's ego, 3.5 m right; the weaving ego closes to ~13 m in 7.9 s. Held as
  // confirmed (refine_static off), the track keeps the depth error it had at ~60 m, and nearer boxes miss it by more
  // than revive_gate: the parked car is revived (falsely) and tracked as moving. Refined, the boxes seen since
  // move the pose. Over three noise seeds (measured in Release: held 2.445 / 0.216 / 0.025 m, revived in seeds 1
  // and 2; refined 1.505 / 0.170 / 0.290 m, revived in seed 1; seed 3's refined pose follows the boxes at its held
  // scale, 0.8% low; the sanitizer build's round-off gives 1.357 / 0.802 / 0.359 -> 1.011 / 0.250 / 0.662 m, two
  // revivals each): the sum of the ATE over the last 3 s (the car 34 -> 13 m away) falls, and no more runs revive it.
  const auto scene = lane_car_scene(70.0, sim::Profile(0.0));
  test::RunSpec spec;
  spec.frames = 80;
  double ate_sum[2] = {0, 0};
  int revived[2] = {0, 0};
  for (unsigned seed = 1; seed <= 3; ++seed) {
    spec.seed = seed;
    double ate[2] = {0, 0};
    for (int refine = 0; refine < 2; ++refine) {
      auto options = options_for(scene, system::ObjectMotionModel::kDynamics);
      options.refine_static = refine == 1;
      const auto result = test::run_tracker(scene, options, spec);
      REQUIRE(result.estimates.count(1));
      const auto& est = result.estimates.at(1);
      CHECK(result.all_finite);
      CHECK(result.failed_solves == 0);
      std::vector<system::ObjectEstimate> late;
      for (const auto& e : est) {
        if (e.t >= spec.t0 + spec.dt * spec.frames - 3.0) late.push_back(e);
      }
      REQUIRE(late.size() >= 10);
      ate[refine] = test::track_errors(scene, scene.objects[0], late, 1.52).metrics.ate.rmse;
      ate_sum[refine] += ate[refine];
      revived[refine] += !result.revoked.empty();
    }
    std::printf("parked car far ahead, seed %u: ATE of the last 3 s %.3f m held, %.3f m refined\n", seed, ate[0], ate[1]);
  }
  std::printf("parked car far ahead: revived (falsely) in %d of 3 runs held, %d refined\n", revived[0], revived[1]);
  CHECK(ate_sum[1] < ate_sum[0]);
  CHECK(revived[1] <= revived[0]);
}

TEST_CASE("a car that stands and then drives off: static, then moving again (revival)") {
  // Standing 45 m ahead, 3.5 m right, until t = 2 s, then off at 2 m/s^2 along the ego's road; the ego brakes and
  // weaves behind it. The car must be confirmed static while it stands (static_confirm keyframes still), be
  // revived after it starts (its box leaves the held pose by revive_gate sigmas), hand back its map features,
  // and stay finite throughout. An estimate carries its track's status when it leaves the window, so "moving
  // again from t" is the oldest window state at the revival (measured: revived at 3.7 s, 2.9 m after the start;
  // the window's states from 2.7 s report moving). Bound on the states after it: the turning car's ATE, 1.5 m.
  const auto scene = lane_car_scene(45.0, sim::Profile(0.0).ramp(2.0, 3.0, 6.0));
  test::RunSpec spec;
  spec.frames = 60;
  const auto result = test::run_tracker(scene, options_for(scene, system::ObjectMotionModel::kDynamics), spec);
  REQUIRE(result.estimates.count(1));
  const auto& est = result.estimates.at(1);
  CHECK(result.all_finite);
  CHECK(result.failed_solves == 0);
  double first_static = -1, revived = -1;
  for (const auto& e : est) {
    if (e.status == system::ObjectStatus::kStatic && first_static < 0) first_static = e.t;
    if (e.status == system::ObjectStatus::kMoving && first_static >= 0 && revived < 0) revived = e.t;
  }
  std::printf("stop and go: static from t = %.1f s, moving again from t = %.1f s, %zu points to the map, %zu revoked\n",
              first_static, revived, result.map_points.size(), result.revoked.size());
  CHECK(first_static > 0);
  CHECK(first_static < 2.0);
  CHECK(revived > 2.0);
  CHECK(!result.revoked.empty());
  CHECK(est.back().status == system::ObjectStatus::kMoving);
  std::vector<system::ObjectEstimate> after;
  for (const auto& e : est) {
    if (revived > 0 && e.t >= revived) after.push_back(e);
  }
  REQUIRE(after.size() >= 5);
  const auto e = test::track_errors(scene, scene.objects[0], after, 1.52);
  std::printf("stop and go: after the revival ATE %.3f m over %zu states, final scale %.3f\n", e.metrics.ate.rmse, after.size(),
              after.back().scale);
  CHECK(e.metrics.ate.rmse < 1.5);
}

TEST_CASE("a stationary ego keeps the scale within its prior, tracks stay finite") {
  // The ego stands; the turning car drives past: no camera translation, so depth and scale are not
  // observable from the features and the scale is held at its initial value (1, its prior's centre).
  auto scene = turning_scene();
  scene.ego = sim::EgoTrajectory(Eigen::Vector2d::Zero(), 0.0, sim::Profile(0.0), sim::Profile(0.0), scene.terrain, 0.93, 30.0);
  test::RunSpec spec;
  spec.frames = 50;
  const auto options = options_for(scene, system::ObjectMotionModel::kDynamics);
  const auto result = test::run_tracker(scene, options, spec);
  REQUIRE(result.estimates.count(1));
  CHECK(result.all_finite);
  for (const auto& e : result.estimates.at(1)) {
    CHECK(std::abs(e.scale - 1.0) <= options.priors.find(object::ObjectClass::kCar)->sigma_scale);
  }
  const auto e = test::track_errors(scene, scene.objects[0], result.estimates.at(1), 1.52);
  std::printf("stationary ego: ATE %.3f m, final scale %.3f\n", e.metrics.ate.rmse, result.estimates.at(1).back().scale);
}

TEST_CASE("occlusion: kept on the dynamics for a few keyframes, then dropped; never NaN") {
  const auto scene = turning_scene();
  test::RunSpec spec;
  spec.frames = 50;
  spec.hidden[1] = {20, 21};  // two keyframes: bridged
  auto result = test::run_tracker(scene, options_for(scene, system::ObjectMotionModel::kDynamics), spec);
  REQUIRE(result.estimates.count(1));
  CHECK(result.all_finite);
  int predicted = 0;
  for (const auto& e : result.estimates.at(1)) predicted += e.observed ? 0 : 1;
  CHECK(predicted == 2);
  CHECK(result.estimates.at(1).size() == 50u);  // one track throughout
  const auto bridged = test::track_errors(scene, scene.objects[0], result.estimates.at(1), 1.52);
  CHECK(bridged.metrics.ate.rmse < 1.5);

  spec.hidden[1] = {20, 21, 22, 23, 24, 25};  // longer than max_missed (3): dropped, then initialised anew
  result = test::run_tracker(scene, options_for(scene, system::ObjectMotionModel::kDynamics), spec);
  REQUIRE(result.estimates.count(1));
  CHECK(result.all_finite);
  int before = 0, after = 0;
  for (const auto& e : result.estimates.at(1)) {
    if (e.frame < 20) ++before;
    if (e.frame > 25) ++after;
  }
  CHECK(before == 20);
  CHECK(after > 15);
  CHECK(result.estimates.at(1).size() < 50u);
}

TEST_CASE("a pedestrian that walks and stops keeps its heading (no flips while slow)") {
  // A pedestrian (h 1.76 m) 40 m ahead walks across the ego's road at 1.4 m/s, slows to a stop from 2.5 s
  // to 3.5 s and stands. The features cannot give the yaw (a gauge of the feature factor: the points rotate
  // with it); the heading factor ties it to the velocity while it walks. Bound: at 1.4 m/s one state's
  // yaw is known to sigma_lateral_velocity / |v| = 1.5 / 1.4 = 1.07 rad, over the 10 states of a window
  // 0.34 rad (19 deg); standing, the yaw-rate model holds it. Largest yaw error below 3 sigma: 58 deg (a
  // flip is 180 deg). Measured: docs/objects.md.
  auto scene = weaving_ego_scene();
  scene.routes.push_back(sim::Route::from_segments(Eigen::Vector2d(40.0, -6.0), 0.5 * kPi, {{50.0, 0.0}}));
  sim::ObjectTrack ped;
  ped.h = 1.76, ped.w = 0.66, ped.l = 0.84;
  ped.speed = sim::Profile(1.4).ramp(2.5, 1.0, -1.4);
  scene.objects.push_back(test::make_sim_object(1, ped, object::ObjectClass::kPedestrian, 40, 13));
  for (const bool heading : {true, false}) {
    auto options = options_for(scene, system::ObjectMotionModel::kDynamics);
    if (!heading) options.sigma_lateral_velocity = 1e6;  // the factor effectively off: measured only
    double worst = 0;
    for (unsigned seed = 1; seed <= 3; ++seed) {
      test::RunSpec spec;
      spec.frames = 40;
      spec.seed = seed;
      const auto result = test::run_tracker(scene, options, spec);
      REQUIRE(result.estimates.count(1));
      CHECK(result.all_finite);
      double max_yaw = 0;
      for (const auto& e : result.estimates.at(1)) {
        const double d = Pose4d::wrap_angle(e.T_NO.yaw() - scene.true_pose(scene.objects[0], e.t).yaw());
        max_yaw = std::max(max_yaw, std::abs(d));
      }
      const auto e = test::track_errors(scene, scene.objects[0], result.estimates.at(1), 1.74);
      std::printf("pedestrian, heading factor %s, seed %u: ATE %.3f m, RPE_R %.3f deg/m over %.1f m, largest yaw error %.1f deg\n",
                  heading ? "on" : "off", seed, e.metrics.ate.rmse, e.metrics.rpe_r_deg_per_m, e.metrics.path_m,
                  max_yaw * 180 / kPi);
      worst = std::max(worst, max_yaw);
    }
    if (heading) CHECK(worst * 180 / kPi < 58.0);
  }
}
