// Motion-state classifier and static triangulation on synthetic objects with exact ground truth: a
// camera driving forward at 10 m/s, keyframes at 10 Hz, points on the faces of a car-sized box.
#include <doctest/doctest.h>

#include <cmath>
#include <limits>
#include <random>
#include <tuple>
#include <utility>

#include "dynavig/object/motion_state.hpp"

using namespace dynavig;

namespace {

// R_NC of a camera looking along +x of N (ENU): C's z = N's x, C's x = -N's y, C's y = -N's z.
template <typename S>
SE3<S> camera_pose(const Eigen::Matrix<S, 3, 1>& c, S yaw = S(0)) {
  Eigen::Matrix<S, 3, 3> R;
  R << S(0), S(0), S(1), S(-1), S(0), S(0), S(0), S(-1), S(0);
  return SE3<S>(SO3<S>::rot_z(yaw) * SO3<S>(R), c);
}

// An object with 20 points on its box, moving with `velocity` (and `yaw_rate`) in N, observed from a camera
// moving along x at ego_speed, with normalised-plane noise sigma.
template <typename S>
struct Scene {
  std::vector<SE3<S>> T_NC;
  std::vector<object::FeatureTrack<S>> tracks;
  std::vector<Eigen::Matrix<S, 3, 1>> first_positions;  // points in N at the first keyframe
};

template <typename S>
Scene<S> make_scene(const Eigen::Vector3d& centre, const Eigen::Vector3d& velocity, double yaw_rate, double ego_speed,
                    double sigma, int keyframes, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> n01(0.0, 1.0);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Scene<S> scene;
  for (int k = 0; k < keyframes; ++k) {
    scene.T_NC.push_back(camera_pose<S>(Eigen::Matrix<S, 3, 1>(S(ego_speed * 0.1 * k), S(0), S(1.65))));
  }
  const Eigen::Vector3d half(1.94, 0.82, 0.77);
  for (int j = 0; j < 20; ++j) {
    Eigen::Vector3d P_O = half.cwiseProduct(Eigen::Vector3d(u(rng), u(rng), u(rng)));
    P_O(j % 3) = half(j % 3) * (u(rng) < 0 ? -1 : 1);  // on a face
    object::FeatureTrack<S> track;
    for (int k = 0; k < keyframes; ++k) {
      const double t = 0.1 * k;
      const Eigen::Vector3d P_N = centre + velocity * t + Eigen::AngleAxisd(yaw_rate * t, Eigen::Vector3d::UnitZ()) * P_O;
      if (k == 0) scene.first_positions.push_back(P_N.cast<S>());
      const Eigen::Vector3d P_C = scene.T_NC[k].template cast<double>().inverse() * P_N;
      object::FeatureObservation<S> obs;
      obs.frame = k;
      obs.xy = Eigen::Vector2d(P_C.x() / P_C.z() + sigma * n01(rng), P_C.y() / P_C.z() + sigma * n01(rng)).cast<S>();
      track.push_back(obs);
    }
    scene.tracks.push_back(track);
  }
  return scene;
}

constexpr double kSigma = 1.0 / 721.5;  // 1 px at KITTI's focal length

}  // namespace

TEST_CASE_TEMPLATE("a static object is static, moving objects are moving", S, double, float) {
  // Parked car 20 m ahead, 4 m to the right, 1 s of 10 m/s driving: the pairs' parallax grows from 0.01 to
  // 0.14 rad; the first pairs fall under min_parallax (0.02), the others have relative depth errors of
  // ~sqrt(2) sigma / parallax, 0.07 down to 0.01, rms ~0.03 over the pairs, which bounds their spread
  // (measured: 0.017-0.021 over the five seeds).
  for (unsigned seed = 1; seed <= 5; ++seed) {
    const auto parked = make_scene<S>({20, -4, 0.77}, Eigen::Vector3d::Zero(), 0.0, 10.0, kSigma, 11, seed);
    const auto result = object::classify_motion_state(parked.T_NC, parked.tracks);
    CHECK(result.state == object::MotionState::kStatic);
    CHECK(result.statistic < S(0.035));
    CHECK(result.features_used >= 15);
  }
  // Crossing the road at 5 m/s; turning towards the ego lane; approaching slowly while drifting sideways
  // (the last is the hardest: mostly parallel to the camera's translation, spread ~0.08): motions not
  // parallel to the camera's translation give depth sequences far from constant.
  const std::vector<std::pair<Eigen::Vector3d, double>> motions = {
      {{0, 5, 0}, 0.0}, {{4, 3, 0}, 0.4}, {{-3, 2, 0}, -0.3}};
  // Named references, not structured bindings: doctest's INFO captures in a lambda, which C++17 forbids for
  // structured bindings (GCC accepts it, clang does not).
  for (const auto& motion : motions) {
    const Eigen::Vector3d& velocity = motion.first;
    const double yaw_rate = motion.second;
    for (unsigned seed = 1; seed <= 3; ++seed) {
      const auto moving = make_scene<S>({25, -6, 0.77}, velocity, yaw_rate, 10.0, kSigma, 11, seed);
      const auto result = object::classify_motion_state(moving.T_NC, moving.tracks);
      INFO("velocity ", velocity.transpose(), ": spread ", result.statistic);
      CHECK(result.state != object::MotionState::kStatic);
      CHECK(std::isfinite(double(result.statistic)));
    }
  }
}

TEST_CASE("motion parallel to the camera's translation at constant speed looks static (documented)") {
  // X_j = X_0 + alpha u t_j seen from c_j = c_0 + u t_j: every pair meets at depth d / (1 - alpha), the same
  // for all pairs. The classifier cannot separate this case; the tracker checks the estimated speed too.
  const auto lead = make_scene<double>({20, -3.5, 0.77}, {5, 0, 0}, 0.0, 10.0, 0.0, 11, 1);
  const auto result = object::classify_motion_state(lead.T_NC, lead.tracks);
  CHECK(result.state == object::MotionState::kStatic);
  CHECK(result.statistic < 1e-9);
}

TEST_CASE_TEMPLATE("static triangulation recovers the points", S, double, float) {
  const auto parked = make_scene<S>({20, -4, 0.77}, Eigen::Vector3d::Zero(), 0.0, 10.0, kSigma, 11, 7);
  // Depth error ~ d^2 sigma / b = 20^2 / 721.5 / 10 m = 0.055 m at the full 10 m baseline (the midpoint
  // weights all rays, so somewhat more): 0.3 m is five of those; lateral errors are far smaller.
  for (std::size_t j = 0; j < parked.tracks.size(); ++j) {
    Eigen::Matrix<S, 3, 1> P;
    REQUIRE(object::triangulate_static(parked.T_NC, parked.tracks[j], &P));
    CHECK((P - parked.first_positions[j]).norm() < S(0.3));
  }
  // Noise-free: exact up to rounding.
  const auto exact = make_scene<double>({20, -4, 0.77}, Eigen::Vector3d::Zero(), 0.0, 10.0, 0.0, 11, 7);
  Eigen::Vector3d P;
  REQUIRE(object::triangulate_static(exact.T_NC, exact.tracks[0], &P));
  CHECK((P - exact.first_positions[0]).norm() < 1e-9);
}

TEST_CASE_TEMPLATE("degenerate input gives unknown, never NaN", S, double, float) {
  // One observation per feature.
  auto single = make_scene<S>({20, -4, 0.77}, Eigen::Vector3d::Zero(), 0.0, 10.0, kSigma, 1, 3);
  auto result = object::classify_motion_state(single.T_NC, single.tracks);
  CHECK(result.state == object::MotionState::kUnknown);
  CHECK(result.statistic == S(0));
  Eigen::Matrix<S, 3, 1> P = Eigen::Matrix<S, 3, 1>::Constant(S(42));
  CHECK_FALSE(object::triangulate_static(single.T_NC, single.tracks[0], &P));
  CHECK(P == Eigen::Matrix<S, 3, 1>::Constant(S(42)));

  // Stationary camera: no parallax for a static object; a moving one has parallax but meets the ray at
  // the camera centre (depth 0 < min_depth).
  for (const Eigen::Vector3d& v : {Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(0, 5, 0)}) {
    auto still = make_scene<S>({20, -4, 0.77}, v, 0.0, 0.0, kSigma, 11, 4);
    result = object::classify_motion_state(still.T_NC, still.tracks);
    CHECK(result.state == object::MotionState::kUnknown);
    CHECK(result.pairs_rejected > 0);
    CHECK_FALSE(object::triangulate_static(still.T_NC, still.tracks[0], &P));
  }

  // Points behind the camera (the camera drives away from them; x / z, y / z of negative depths): the rays
  // in front of the camera meet at negative depths.
  auto behind = make_scene<S>({-20, -4, 0.77}, Eigen::Vector3d::Zero(), 0.0, 10.0, 0.0, 11, 5);
  result = object::classify_motion_state(behind.T_NC, behind.tracks);
  CHECK(result.state == object::MotionState::kUnknown);
  CHECK_FALSE(object::triangulate_static(behind.T_NC, behind.tracks[0], &P));

  // Non-finite observations and poses, and frames out of range, are skipped.
  auto bad = make_scene<S>({20, -4, 0.77}, Eigen::Vector3d::Zero(), 0.0, 10.0, kSigma, 11, 6);
  for (auto& track : bad.tracks) {
    for (auto& obs : track) obs.xy.x() = std::numeric_limits<S>::quiet_NaN();
  }
  bad.tracks[0][3].frame = 99;
  result = object::classify_motion_state(bad.T_NC, bad.tracks);
  CHECK(result.state == object::MotionState::kUnknown);
  CHECK(std::isfinite(double(result.statistic)));
  CHECK_FALSE(object::triangulate_static(bad.T_NC, bad.tracks[1], &P));
  auto bad_pose = make_scene<S>({20, -4, 0.77}, Eigen::Vector3d::Zero(), 0.0, 10.0, kSigma, 11, 6);
  for (auto& T : bad_pose.T_NC) T.translation().y() = std::numeric_limits<S>::infinity();
  result = object::classify_motion_state(bad_pose.T_NC, bad_pose.tracks);
  CHECK(result.state == object::MotionState::kUnknown);

  // No tracks at all.
  result = object::classify_motion_state(bad.T_NC, std::vector<object::FeatureTrack<S>>{});
  CHECK(result.state == object::MotionState::kUnknown);
}

namespace {

// The boxes of a car (prior height 1.52 m, true size `scale` times the class mean 3.91 x 1.62 x 1.52 m) moving
// with `velocity` in N, seen from the camera of make_scene at 10 Hz: each box is the projection of the car's
// 8 corners, each edge with normalised-plane noise sigma; depth by the prior height model. Frames where the
// box leaves KITTI's 1242 x 375 image (the front-end drops such boxes) have no box.
template <typename S>
std::pair<std::vector<SE3<S>>, std::vector<object::BoxObservation<S>>> make_boxes(const Eigen::Vector3d& centre,
                                                                                  const Eigen::Vector3d& velocity,
                                                                                  double ego_speed, double scale,
                                                                                  double sigma, int frames, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> n01(0.0, 1.0);
  std::vector<SE3<S>> T_NC;
  std::vector<object::BoxObservation<S>> boxes;
  const Eigen::Vector3d half = scale * Eigen::Vector3d(1.955, 0.81, 0.76);
  for (int k = 0; k < frames; ++k) {
    const double t = 0.1 * k;
    T_NC.push_back(camera_pose<S>(Eigen::Matrix<S, 3, 1>(S(ego_speed * t), S(0), S(1.65))));
    const SE3<double> T_CN = T_NC.back().template cast<double>().inverse();
    double x1 = 1e9, y1 = 1e9, x2 = -1e9, y2 = -1e9;
    bool in_front = true;
    for (int c = 0; c < 8; ++c) {
      const Eigen::Vector3d corner = centre + velocity * t +
          half.cwiseProduct(Eigen::Vector3d((c & 1) ? 1 : -1, (c & 2) ? 1 : -1, (c & 4) ? 1 : -1));
      const Eigen::Vector3d P = T_CN * corner;
      in_front = in_front && P.z() > 1.0;
      x1 = std::min(x1, P.x() / P.z()), x2 = std::max(x2, P.x() / P.z());
      y1 = std::min(y1, P.y() / P.z()), y2 = std::max(y2, P.y() / P.z());
    }
    if (!in_front || x1 < -609.6 / 721.5 || x2 > 632.4 / 721.5 || y1 < -172.9 / 721.5 || y2 > 202.1 / 721.5) continue;
    x1 += sigma * n01(rng), x2 += sigma * n01(rng), y1 += sigma * n01(rng), y2 += sigma * n01(rng);
    object::BoxObservation<S> b;
    b.frame = k, b.time = S(t);
    b.centre = Eigen::Vector2d(0.5 * (x1 + x2), 0.5 * (y1 + y2)).cast<S>();
    b.depth = S(1.52 / (y2 - y1));
    b.relative_sigma = S(sigma / (y2 - y1));
    boxes.push_back(b);
  }
  return {T_NC, boxes};
}

}  // namespace

TEST_CASE_TEMPLATE("boxes alone: parked cars static, moving cars moving, the co-moving lead car too", S, double, float) {
  // 2 s at 10 Hz, box edges with 1 px noise, the classifier's defaults (2 px bearing noise, 0.5 m extent).
  // Parked cars ahead, beside the road and being passed (the box's centre ray and near face slide over the
  // car, within the 0.5 m extent), 5 % taller or 8 % smaller than the class mean: static, with the scale
  // recovered: it is the ratio of the ego's 20 m of travel to the change of the box depths, sigma ~0.6 m / 20 m
  // = 0.03 (0.6 m: the depth noise along the ray, 1 px on a 40-110 px box plus the extent), 0.1 is 3 sigma.
  for (unsigned seed = 1; seed <= 5; ++seed) {
    for (const auto& parked : std::vector<std::pair<Eigen::Vector3d, double>>{
             {{30, -0.5, 0.76}, 1.05}, {{20, -4, 0.76}, 0.92}, {{28, 3.5, 0.76}, 1.0}}) {
      const Eigen::Vector3d& centre = parked.first;  // named, not bound: INFO captures it (see above)
      const double scale = parked.second;
      const auto [T_NC, boxes] = make_boxes<S>(centre, Eigen::Vector3d::Zero(), 10.0, scale, kSigma, 21, seed);
      const auto r = object::classify_box_motion(T_NC, boxes);
      INFO("parked at ", centre.transpose(), " seed ", seed, ": chi2 ", r.chi2, " dof ", r.dof, " scale ", r.scale);
      CHECK(r.state == object::MotionState::kStatic);
      CHECK(std::abs(double(r.scale) - scale) < 0.1);
    }
  }
  // The lead car at the ego's speed and at half of it (the feature classifier's blind spot, above), an
  // oncoming car, one crossing at 5 m/s; and a car moving at 5 m/s seen from a standing ego.
  const std::vector<std::tuple<Eigen::Vector3d, Eigen::Vector3d, double>> moving = {
      {{15, 0, 0.76}, {10, 0, 0}, 10.0}, {{20, -3.5, 0.76}, {5, 0, 0}, 10.0}, {{40, 3.5, 0.76}, {-10, 0, 0}, 10.0},
      {{25, -6, 0.76}, {0, 5, 0}, 10.0}, {{20, -4, 0.76}, {5, 0, 0}, 0.0}};
  for (const auto& motion : moving) {
    const Eigen::Vector3d& centre = std::get<0>(motion);  // named, not bound: INFO captures them (see above)
    const Eigen::Vector3d& velocity = std::get<1>(motion);
    const double ego = std::get<2>(motion);
    for (unsigned seed = 1; seed <= 3; ++seed) {
      const auto [T_NC, boxes] = make_boxes<S>(centre, velocity, ego, 1.0, kSigma, 21, seed);
      const auto r = object::classify_box_motion(T_NC, boxes);
      INFO("velocity ", velocity.transpose(), " ego ", ego, ": chi2 ", r.chi2, " dof ", r.dof);
      CHECK(r.state == object::MotionState::kMoving);
    }
  }
  // A parked car seen from a standing ego fits, but the boxes say nothing about its scale: unknown.
  const auto [T_still, still] = make_boxes<S>({20, -4, 0.76}, Eigen::Vector3d::Zero(), 0.0, 1.0, kSigma, 21, 9);
  const auto r = object::classify_box_motion(T_still, still);
  CHECK(r.state == object::MotionState::kUnknown);
  CHECK(r.chi2 < object::chi2_quantile_999<S>(r.dof));
}

TEST_CASE_TEMPLATE("boxes alone: the scale test is the prior's innovation against the boxes' own scale", S, double, float) {
  // A car oncoming at 9 m/s on a lane 7 m to the left, 70 -> 44 m ahead of an ego at 8 m/s (urban clip, track
  // 20, frames 10-25), its boxes noise-free (the sim's labels) and the classifier's 2 px noise model: it fits
  // the boxes as a static point at scale 8 / 17 = 0.47, the prior holds the posterior near 0.8, within the
  // prior's 3 sigma (0.24 for sigma_scale 0.081) that the earlier test used, but the innovation is > 3.3 sigma.
  object::BoxMotionOptions<S> options;
  options.sigma_scale = S(0.081);
  // Noise-free boxes, the front-end's 2 px on the box height: relative_sigma = 2 px / (y2 - y1).
  const auto with_noise_model = [](std::vector<object::BoxObservation<S>> boxes) {
    for (auto& b : boxes) b.relative_sigma = S(2.0 / 721.5) * b.depth / S(1.52);
    return boxes;
  };
  const auto [T_NC, exact] = make_boxes<S>({70, 7, 0.76}, {-9, 0, 0}, 8.0, 1.0, 0.0, 16, 1);
  REQUIRE(exact.size() == 16);
  const auto boxes = with_noise_model(exact);
  const auto r = object::classify_box_motion(T_NC, boxes, options);
  INFO("scale ", r.scale, " +- ", r.scale_sigma, ", innovation chi2 ", r.scale_chi2, ", shape chi2 ", r.chi2, " dof ", r.dof);
  CHECK(r.state == object::MotionState::kMoving);
  CHECK(std::abs(double(r.scale) - 1.0) < 3 * 0.081);
  CHECK(r.chi2 < object::chi2_quantile_999<S>(r.dof));  // the shape alone does not see it
  CHECK(r.scale_chi2 > object::chi2_quantile_999<S>(1));
  // The innovation against the fit without a prior (sigma_scale 1e4: the boxes' own scale s_d and sigma_d),
  // in the fit's parameter q = 1 / s (the prior N(1, sigma_scale^2) is on q, s's to first order):
  // (q_d - 1)^2 / (sigma_qd^2 + sigma_scale^2), sigma_qd = sigma_d q_d^2.
  object::BoxMotionOptions<S> flat = options;
  flat.sigma_scale = S(1e4);
  const auto d = object::classify_box_motion(T_NC, boxes, flat);
  const double s_d = double(d.scale), sigma_d = double(d.scale_sigma);
  INFO("boxes alone: scale ", s_d, " +- ", sigma_d);
  CHECK(std::abs(s_d - 8.0 / 17.0) < 3 * sigma_d);
  const double q_d = 1 / s_d, sigma_qd = sigma_d * q_d * q_d;
  const double innovation = (q_d - 1) * (q_d - 1) / (sigma_qd * sigma_qd + 0.081 * 0.081);
  CHECK(double(r.scale_chi2) == doctest::Approx(innovation).epsilon(std::is_same_v<S, float> ? 1e-3 : 1e-6));
  // A parked car 8 % smaller than the class mean at the same place: innovation well inside the bound.
  const auto [T_p, parked] = make_boxes<S>({70, 7, 0.76}, Eigen::Vector3d::Zero(), 8.0, 0.92, 0.0, 16, 1);
  const auto p = object::classify_box_motion(T_p, with_noise_model(parked), options);
  INFO("parked: scale ", p.scale, " innovation ", p.scale_chi2);
  CHECK(p.scale_chi2 < S(2));
  CHECK(p.state != object::MotionState::kMoving);
}

TEST_CASE_TEMPLATE("boxes alone: noisy boxes do not bias the scale (the noise is in the box, not the regressor)", S, double, float) {
  // A parked car 45 -> 30 m ahead, 1.5 m to the side, ego at 8 m/s, 19 boxes with 2 px edge noise and the
  // front-end's noise model for it (height sqrt(2) * 2 px, centre 2 / sqrt(2) px). If the scale test is
  // calibrated its statistic is chi-square with 1 dof: mean 1, above 10.83 in 0.1 % of the windows. Over
  // 200 windows the mean's standard deviation is sqrt(2 / 200) = 0.1, so a mean above 1.5 (5 of them) means
  // a bias; the fit of X = c_k + s a_k had mean 3.4 here (regression dilution: scale ~0.7 from the boxes).
  const double sigma = 2.0 / 721.5;
  object::BoxMotionOptions<S> options;
  options.sigma_scale = S(0.081), options.sigma_bearing = S(sigma / std::sqrt(2.0));
  double sum = 0;
  int above = 0;
  const int windows = 200;
  for (int seed = 1; seed <= windows; ++seed) {
    auto [T_NC, boxes] = make_boxes<S>({45, -1.5, 0.76}, Eigen::Vector3d::Zero(), 8.0, 1.0, sigma, 19, unsigned(seed));
    for (auto& b : boxes) b.relative_sigma *= S(std::sqrt(2.0));
    const auto r = object::classify_box_motion(T_NC, boxes, options);
    sum += double(r.scale_chi2), above += r.scale_chi2 > object::chi2_quantile_999<S>(1);
  }
  MESSAGE("scale test over " << windows << " windows of a parked car: mean " << sum / windows << ", " << above << " above 10.83");
  CHECK(sum / windows < 1.5);
  CHECK(above <= 2);  // expected 0.2; P(>= 3) = 0.1 %
}

TEST_CASE_TEMPLATE("boxes alone: short windows and bad boxes give unknown, never NaN", S, double, float) {
  auto [T_NC, boxes] = make_boxes<S>({20, -4, 0.76}, Eigen::Vector3d::Zero(), 10.0, 1.0, kSigma, 11, 2);
  // Consistent but over 0.5 s only (below min_span): a slow object could look like this.
  const std::vector<object::BoxObservation<S>> short_window(boxes.begin(), boxes.begin() + 6);
  auto r = object::classify_box_motion(T_NC, short_window);
  CHECK(r.state == object::MotionState::kUnknown);
  CHECK(std::isfinite(double(r.chi2)));
  // Too few boxes.
  r = object::classify_box_motion(T_NC, std::vector<object::BoxObservation<S>>(boxes.begin(), boxes.begin() + 4));
  CHECK(r.state == object::MotionState::kUnknown);
  CHECK(r.dof == 0);
  // Non-finite or non-positive depths, NaN centres, frames out of range and non-finite poses are skipped.
  for (std::size_t k = 0; k < boxes.size(); ++k) {
    if (k % 4 == 0) boxes[k].depth = std::numeric_limits<S>::quiet_NaN();
    if (k % 4 == 1) boxes[k].depth = S(-3);
    if (k % 4 == 2) boxes[k].centre.x() = std::numeric_limits<S>::infinity();
    if (k % 4 == 3) boxes[k].frame = 99;
  }
  r = object::classify_box_motion(T_NC, boxes);
  CHECK(r.state == object::MotionState::kUnknown);
  for (auto& T : T_NC) T.translation().x() = std::numeric_limits<S>::quiet_NaN();
  const auto [T_ok, ok] = make_boxes<S>({20, -4, 0.76}, Eigen::Vector3d::Zero(), 10.0, 1.0, kSigma, 11, 2);
  r = object::classify_box_motion(T_NC, ok);
  CHECK(r.state == object::MotionState::kUnknown);
  CHECK(std::isfinite(double(r.chi2)));
}

TEST_CASE_TEMPLATE("features and boxes: the static depth must fit the class's size (check_static_scale)", S, double, float) {
  // 1 s at 10 m/s, features with 1 px noise and boxes with 1 px edge noise of the same car (class mean
  // 3.91 x 1.62 x 1.52 m). A parked car's features meet at its true depth, so s = z_f / z_box is its true
  // scale times how much deeper than the box's near face they lie (at most half its length over the depth);
  // the lead car at half the ego's speed looks static to the features (the test "motion parallel ...") at
  // twice its depth, s ~2; one oncoming at the ego's speed at half its depth, s ~0.5. Both are far outside
  // the class's 10 % spread.
  const S sigma_scale(0.1), length(3.91);
  const auto check = [&](const Eigen::Vector3d& centre, const Eigen::Vector3d& velocity, double scale, unsigned seed) {
    const auto scene = make_scene<S>(centre, velocity, 0.0, 10.0, kSigma, 11, seed);
    const auto [T_NC, boxes] = make_boxes<S>(centre, velocity, 10.0, scale, kSigma, 11, seed);
    const auto features = object::classify_motion_state(scene.T_NC, scene.tracks);
    REQUIRE(features.state == object::MotionState::kStatic);
    return object::check_static_scale(scene.T_NC, scene.tracks, features.statistic, T_NC, boxes, sigma_scale, length);
  };
  for (unsigned seed = 1; seed <= 3; ++seed) {
    for (const auto& parked : std::vector<std::pair<Eigen::Vector3d, double>>{
             {{20, -4, 0.77}, 1.0}, {{25, 3.5, 0.77}, 0.92}, {{30, -6, 0.77}, 1.14}}) {
      const Eigen::Vector3d& centre = parked.first;  // named, not bound: INFO captures it (see above)
      const double scale = parked.second;
      const auto r = check(centre, Eigen::Vector3d::Zero(), scale, seed);
      // The nearest box is at least centre.x() - 10 m - half the length (the near face) away.
      const double deeper = 0.5 * double(length) / (centre.x() - 10.0 - 1.955);
      INFO("parked at ", centre.transpose(), " scale ", scale, ": s ", r.scale, " chi2 ", r.chi2);
      CHECK(r.checked);
      CHECK(r.plausible());
      CHECK(double(r.scale) > scale - 0.05);
      CHECK(double(r.scale) < scale * (1.0 + deeper) + 0.05);
    }
    const auto lead = check({20, -3.5, 0.77}, {5, 0, 0}, 1.0, seed);
    INFO("lead car at half the ego's speed: s ", lead.scale, " chi2 ", lead.chi2);
    CHECK(lead.checked);
    CHECK_FALSE(lead.plausible());
    CHECK(double(lead.scale) > 1.8);
    const auto oncoming = check({40, 3.5, 0.77}, {-10, 0, 0}, 1.0, seed);
    INFO("oncoming at the ego's speed: s ", oncoming.scale, " chi2 ", oncoming.chi2);
    CHECK_FALSE(oncoming.plausible());
    CHECK(double(oncoming.scale) < 0.65);
  }
  // Nothing to check against: no boxes, no triangulable feature, only unusable boxes. Not checked, and
  // plausible (the check only ever vetoes), never NaN.
  const auto scene = make_scene<S>({20, -4, 0.77}, Eigen::Vector3d::Zero(), 0.0, 10.0, kSigma, 11, 4);
  auto [T_NC, boxes] = make_boxes<S>({20, -4, 0.77}, Eigen::Vector3d::Zero(), 10.0, 1.0, kSigma, 11, 4);
  auto r = object::check_static_scale(scene.T_NC, scene.tracks, S(0.02), T_NC, {}, sigma_scale, length);
  CHECK_FALSE(r.checked);
  CHECK(r.plausible());
  r = object::check_static_scale(scene.T_NC, {}, S(0.02), T_NC, boxes, sigma_scale, length);
  CHECK_FALSE(r.checked);
  for (std::size_t k = 0; k < boxes.size(); ++k) {
    if (k % 3 == 0) boxes[k].depth = std::numeric_limits<S>::quiet_NaN();
    if (k % 3 == 1) boxes[k].relative_sigma = S(0);
    if (k % 3 == 2) boxes[k].frame = 99;
  }
  r = object::check_static_scale(scene.T_NC, scene.tracks, S(0.02), T_NC, boxes, sigma_scale, length);
  CHECK_FALSE(r.checked);
  CHECK(std::isfinite(double(r.scale)));
  CHECK(std::isfinite(double(r.chi2)));
}
