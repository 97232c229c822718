// Object factors: residuals against direct evaluation, Jacobians against central differences (float and
// double), and the scale's role (it scales object-frame points).
#include <doctest/doctest.h>

#include <random>
#include <type_traits>

#include "dynavig/object/box_factor.hpp"
#include "dynavig/object/ctrv_factor.hpp"
#include "dynavig/object/ground_factor.hpp"
#include "dynavig/object/heading_factor.hpp"
#include "dynavig/object/motion_factors.hpp"
#include "dynavig/lie/pose4.hpp"
#include "dynavig/object/object_feature_factor.hpp"
#include "dynavig/solver/manifold.hpp"
#include "support/residual_check.hpp"

using namespace dynavig;

TEST_CASE_TEMPLATE("object feature factor", S, double, float) {
  using Vector3 = Eigen::Matrix<S, 3, 1>;
  camera::Pinhole<S> K;
  K.fx = K.fy = S(721.5), K.cx = S(609.6), K.cy = S(172.9);
  Eigen::Matrix<S, 3, 3> R_BC;
  R_BC << S(0), S(0), S(1), S(-1), S(0), S(0), S(0), S(-1), S(0);
  const SE3<S> T_BC(SO3<S>(R_BC), Vector3(S(0.3), S(0), S(1.5)));
  std::mt19937 rng(17);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int trial = 0; trial < 20; ++trial) {
    const SO3<S> R_NB = SO3<S>::exp(Vector3(S(0.05 * u(rng)), S(0.05 * u(rng)), S(3 * u(rng))));
    const Vector3 p_NB(S(5 * u(rng)), S(5 * u(rng)), S(0.2 * u(rng)));
    // Object 10-20 m ahead of the body, a point on its box.
    const Vector3 ahead = R_NB * Vector3(S(15 + 5 * u(rng)), S(3 * u(rng)), S(0));
    const std::vector<S> pose = {p_NB.x(), p_NB.y(), p_NB.z(), R_NB.quaternion().x(), R_NB.quaternion().y(),
                                 R_NB.quaternion().z(), R_NB.quaternion().w()};
    const std::vector<S> object = {p_NB.x() + ahead.x(), p_NB.y() + ahead.y(), S(0.8), S(3 * u(rng))};
    const std::vector<S> scale = {S(1 + 0.2 * u(rng))};
    const std::vector<S> point = {S(2 * u(rng)), S(0.9 * u(rng)), S(0.7 * u(rng))};
    const object::ObjectFeatureFactor<S> factor(K, T_BC, Eigen::Matrix<S, 2, 1>(S(600), S(180)), S(1.2));
    // Residual against the direct chain pi(T_CN T_NO (s P_O)).
    const Pose4<S> T_NO(Vector3(object[0], object[1], object[2]), object[3]);
    const Vector3 P_N = T_NO * (scale[0] * Vector3(point[0], point[1], point[2]));
    const Vector3 P_C = (SE3<S>(R_NB, p_NB) * T_BC).inverse() * P_N;
    const Eigen::Matrix<S, 2, 1> expected = (K.project(P_C) - Eigen::Matrix<S, 2, 1>(S(600), S(180))) / S(1.2);
    const S* blocks[4] = {pose.data(), object.data(), scale.data(), point.data()};
    S r[2];
    REQUIRE(factor.evaluate(blocks, r, nullptr));
    CHECK((Eigen::Map<Eigen::Matrix<S, 2, 1>>(r) - expected).norm() <= S(1e-3) * (S(1) + expected.norm()));
    // Jacobian entries reach ~100 with inputs ~20 m: the derived bound times that magnitude.
    const S magnitude = S(100);
    CHECK(test::residual_jacobian_error(factor, {pose, object, scale, point},
                                        {&solver::PoseManifold::plus<S>, &solver::Euclidean<4>::plus<S>,
                                         &solver::Euclidean<1>::plus<S>, &solver::Euclidean<3>::plus<S>}) <=
          test::jacobian_tolerance<S>() * magnitude);
  }
}

TEST_CASE("scaling the object-frame points and the object's distance together leaves the image unchanged") {
  // With the camera at the origin of N, s P_O and a pose at distance d give the same pixels as s' = k s and
  // the pose at k d: the scale is observable only with camera translation or a height prior (DESIGN §4).
  camera::Pinhole<double> K;
  K.fx = K.fy = 700.0;
  const SE3d T_BC(SO3d((Eigen::Matrix3d() << 0, 0, 1, -1, 0, 0, 0, -1, 0).finished()), Eigen::Vector3d::Zero());
  const object::ObjectFeatureFactor<double> factor(K, T_BC, Eigen::Vector2d::Zero(), 1.0);
  const std::vector<double> pose = {0, 0, 0, 0, 0, 0, 1};
  const std::vector<double> point = {0.5, -0.3, 0.4};
  double r1[2] = {}, r2[2] = {};
  const std::vector<double> near = {10, 1, 0.5, 0.3}, far = {20, 2, 1.0, 0.3};
  const std::vector<double> s1 = {1.0}, s2 = {2.0};
  const double* b1[4] = {pose.data(), near.data(), s1.data(), point.data()};
  const double* b2[4] = {pose.data(), far.data(), s2.data(), point.data()};
  REQUIRE(factor.evaluate(b1, r1, nullptr));
  REQUIRE(factor.evaluate(b2, r2, nullptr));
  CHECK(r1[0] == doctest::Approx(r2[0]).epsilon(1e-12));
  CHECK(r1[1] == doctest::Approx(r2[1]).epsilon(1e-12));
}

TEST_CASE("kinematic and dynamics factors") {
  const object::KinematicFactor<double> kinematic(0.1, 0.2, 0.05);
  const std::vector<double> x0 = {1, 2, 0.5, 0.3}, v0 = {0.1, 10, -2, 0.05};
  // x1 exactly on the constant-velocity prediction: zero residual.
  const std::vector<double> x1 = {1 + 1.0, 2 - 0.2, 0.5 + 0.005, 0.3 + 0.01};
  const double* blocks[3] = {x0.data(), x1.data(), v0.data()};
  double r[4] = {};
  REQUIRE(kinematic.evaluate(blocks, r, nullptr));
  CHECK(Eigen::Map<Eigen::Vector4d>(r).norm() <= 1e-12);
  const std::vector<double> x1_off = {2.1, 1.9, 0.6, 0.4};
  CHECK(test::residual_jacobian_error(kinematic, {x0, x1_off, v0},
                                      {&solver::Euclidean<4>::plus<double>, &solver::Euclidean<4>::plus<double>,
                                       &solver::Euclidean<4>::plus<double>}) <= test::jacobian_tolerance<double>());

  const Eigen::Vector4d k_O(0.1, 0.2, 0.2, 0.3);
  const Eigen::Vector4d v_prev(0.1, 10, -2, 0.05);
  const Eigen::Vector4d w = object::dynamics_sqrt_information(v_prev, k_O);
  // Sigma = exp(|v| k_O): the whitening is its inverse square root.
  for (int i = 0; i < 4; ++i) CHECK(w(i) * w(i) * std::exp(v_prev.norm() * k_O(i)) == doctest::Approx(1.0).epsilon(1e-12));
  const object::DynamicsFactor<double> dynamics(w);
  CHECK(test::residual_jacobian_error(dynamics, {v0, x1_off},
                                      {&solver::Euclidean<4>::plus<double>, &solver::Euclidean<4>::plus<double>}) <=
        test::jacobian_tolerance<double>());
}

TEST_CASE_TEMPLATE("CTRV kinematic factor: zero on exact constant-turn motion, Jacobians", S, double, float) {
  // Exact CTRV motion integrated finely (midpoint rule, 2000 steps) from x0 with v_O and omega.
  for (const double omega : {0.0, 1e-4, 0.05, 0.4, -1.2}) {
    const double dt = 0.1, psi0 = 0.7;
    const Eigen::Vector3d v_O(9.0, 0.3, 0.1);
    Eigen::Vector3d p(3.0, -2.0, 0.8);
    const int n = 2000;
    for (int i = 0; i < n; ++i) {
      const double psi = psi0 + omega * dt * (i + 0.5) / n;
      p += dt / n * (Eigen::AngleAxisd(psi, Eigen::Vector3d::UnitZ()) * v_O);
    }
    const std::vector<S> x0 = {S(3), S(-2), S(0.8), S(psi0)};
    const std::vector<S> x1 = {S(p.x()), S(p.y()), S(p.z()), S(psi0 + omega * dt)};
    const std::vector<S> v0 = {S(omega), S(v_O.x()), S(v_O.y()), S(v_O.z())};
    const object::CtrvKinematicFactor<S> factor(S(dt), S(0.05), S(0.01));
    const S* blocks[3] = {x0.data(), x1.data(), v0.data()};
    S r[4];
    REQUIRE(factor.evaluate(blocks, r, nullptr));
    // Midpoint rule error ~ dt^3 omega^2 |v| / (24 n^2) ~ 1e-10 m; float rounding of 3 m: ~4e-7 m: over
    // sigma 0.05 m the residual stays below 1e-4 in float.
    const S bound = std::is_same<S, double>::value ? S(1e-7) : S(1e-4);
    CHECK(Eigen::Map<Eigen::Matrix<S, 4, 1>>(r).norm() <= bound);
    const std::vector<S> x1_off = {S(p.x() + 0.3), S(p.y() - 0.2), S(p.z()), S(psi0 + omega * dt + 0.05)};
    CHECK(test::residual_jacobian_error(factor, {x0, x1_off, v0},
                                        {&solver::Euclidean<4>::plus<S>, &solver::Euclidean<4>::plus<S>,
                                         &solver::Euclidean<4>::plus<S>}) <=
          test::jacobian_tolerance<S>() * S(10));  // entries up to 1 / sigma = 20 with inputs ~10
  }
  // Across the series switch (|theta| = 0.1) both branches agree to rounding.
  S f1, g1, df1, dg1, f2, g2, df2, dg2;
  object::ctrv_detail::turn_coefficients(S(0.0999999), &f1, &g1, &df1, &dg1);
  object::ctrv_detail::turn_coefficients(S(0.1000001), &f2, &g2, &df2, &dg2);
  const S tol = std::is_same<S, double>::value ? S(1e-6) : S(1e-5);
  CHECK(std::abs(f1 - f2) < tol);
  CHECK(std::abs(g1 - g2) < tol);
  CHECK(std::abs(df1 - df2) < tol);
  CHECK(std::abs(dg1 - dg2) < tol);
}

TEST_CASE_TEMPLATE("scale-normalised motion factors: translational rows over s, Jacobians", S, double, float) {
  const std::vector<S> x0 = {S(1), S(2), S(0.5), S(0.3)}, x1 = {S(2.1), S(1.9), S(0.6), S(0.4)};
  const std::vector<S> v0 = {S(0.1), S(10), S(-2), S(0.05)}, v1 = {S(0.15), S(9.5), S(-1.8), S(0.1)};
  const std::vector<S> s = {S(0.9)};
  const auto plus4 = &solver::Euclidean<4>::plus<S>;
  const auto plus1 = &solver::Euclidean<1>::plus<S>;
  // Rows [first, first + 3) are the plain factor's divided by s, the others unchanged.
  auto check_rows = [&](const auto& plain, const auto& normalised, std::vector<const S*> blocks, int first) {
    S r[4], rn[4];
    REQUIRE(plain.evaluate(blocks.data(), r, nullptr));
    blocks.push_back(s.data());
    REQUIRE(normalised.evaluate(blocks.data(), rn, nullptr));
    for (int i = 0; i < 4; ++i) CHECK(rn[i] == doctest::Approx(i >= first && i < first + 3 ? r[i] / s[0] : r[i]).epsilon(1e-6));
  };
  const object::KinematicFactor<S> kinematic(S(0.1), S(0.2), S(0.05));
  const object::ScaleNormalised<object::KinematicFactor<S>, 0> kinematic_n(kinematic);
  check_rows(kinematic, kinematic_n, {x0.data(), x1.data(), v0.data()}, 0);
  CHECK(test::residual_jacobian_error(kinematic_n, {x0, x1, v0, s}, {plus4, plus4, plus4, plus1}) <= test::jacobian_tolerance<S>());
  const object::CtrvKinematicFactor<S> ctrv(S(0.1), S(0.05), S(0.01));
  const object::ScaleNormalised<object::CtrvKinematicFactor<S>, 0> ctrv_n(ctrv);
  check_rows(ctrv, ctrv_n, {x0.data(), x1.data(), v0.data()}, 0);
  CHECK(test::residual_jacobian_error(ctrv_n, {x0, x1, v0, s}, {plus4, plus4, plus4, plus1}) <=
        test::jacobian_tolerance<S>() * S(10));  // entries up to 1 / (0.05 s) = 22 with inputs ~10, as the CTRV case
  const object::DynamicsFactor<S> dynamics(Eigen::Matrix<S, 4, 1>(S(2), S(1.5), S(1.5), S(3)));
  const object::ScaleNormalised<object::DynamicsFactor<S>, 1> dynamics_n(dynamics);
  check_rows(dynamics, dynamics_n, {v0.data(), v1.data()}, 1);
  CHECK(test::residual_jacobian_error(dynamics_n, {v0, v1, s}, {plus4, plus4, plus1}) <= test::jacobian_tolerance<S>());
  // A non-positive scale is not evaluated.
  const std::vector<S> zero = {S(0)};
  const S* blocks[3] = {v0.data(), v1.data(), zero.data()};
  S r[4];
  CHECK_FALSE(dynamics_n.evaluate(blocks, r, nullptr));
}

TEST_CASE_TEMPLATE("heading factor: zero along the heading, the lateral speed across it, Jacobians", S, double, float) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int trial = 0; trial < 20; ++trial) {
    const double psi = 3.0 * u(rng), speed = 10.0 * u(rng), lateral = 2.0 * u(rng), yaw_rate = u(rng);
    const double dt = trial % 4 == 0 ? 0.0 : 0.4 * (1 + u(rng));
    const std::vector<S> x = {S(5 * u(rng)), S(5 * u(rng)), S(u(rng)), S(psi)};
    // In N the velocity is taken against the heading halfway along the chord, a = psi + v_psi dt / 2:
    // v_N = speed (cos a, sin a) + lateral (-sin a, cos a) gives r = lateral / sigma. In O, v_y is lateral.
    const double a = psi + 0.5 * yaw_rate * dt;
    const std::vector<S> v_N = {S(yaw_rate), S(speed * std::cos(a) - lateral * std::sin(a)),
                                S(speed * std::sin(a) + lateral * std::cos(a)), S(u(rng))};
    const std::vector<S> v_O = {S(yaw_rate), S(speed), S(lateral), S(u(rng))};
    const S sigma(0.5);
    for (const bool in_O : {false, true}) {
      const object::HeadingFactor<S> factor(sigma, in_O, S(dt));
      const S* blocks[2] = {x.data(), in_O ? v_O.data() : v_N.data()};
      S r[1] = {S(0)};
      REQUIRE(factor.evaluate(blocks, r, nullptr));
      // Rounding of |v| ~ 10 in float: ~1e-6 m/s, over sigma.
      CHECK(std::abs(r[0] - S(lateral) / sigma) <= (std::is_same<S, double>::value ? S(1e-12) : S(1e-5)));
      // Entries and third derivatives up to |v| / sigma = 20: relative to 1 + |J| within the plain bound.
      CHECK(test::residual_jacobian_error(factor, {x, in_O ? v_O : v_N},
                                          {&solver::Euclidean<4>::plus<S>, &solver::Euclidean<4>::plus<S>}) <=
            test::jacobian_tolerance<S>());
    }
  }
}

TEST_CASE_TEMPLATE("ground-contact factor: zero with the box's bottom on the road, Jacobians", S, double, float) {
  std::mt19937 rng(23);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int trial = 0; trial < 20; ++trial) {
    const double h = 1.5 + 0.3 * u(rng), s = 1 + 0.2 * u(rng), z_road = 3 * u(rng), sigma = 0.1 + 0.05 * u(rng);
    const double lift = 0.2 * u(rng);  // bottom this far above the road
    const std::vector<S> x = {S(20 * u(rng)), S(20 * u(rng)), S(z_road + 0.5 * s * h + lift), S(3 * u(rng))};
    const std::vector<S> scale = {S(s)};
    const object::GroundContactFactor<S> factor{S(h), S(z_road), S(sigma)};
    const S* blocks[2] = {x.data(), scale.data()};
    S r[1] = {S(0)};
    REQUIRE(factor.evaluate(blocks, r, nullptr));
    // Rounding of heights ~ 4 m in float (~5e-7 m) over sigma >= 0.05.
    CHECK(std::abs(r[0] - S(lift / sigma)) <= (std::is_same<S, double>::value ? S(1e-12) : S(2e-5)));
    CHECK(test::residual_jacobian_error(factor, {x, scale}, {&solver::Euclidean<4>::plus<S>, &solver::Euclidean<1>::plus<S>}) <=
          test::jacobian_tolerance<S>());
  }
}

TEST_CASE_TEMPLATE("box factor: zero at the true box, Jacobians, scale and lateral sensitivity", S, double, float) {
  using Vector3 = Eigen::Matrix<S, 3, 1>;
  Eigen::Matrix<S, 3, 3> R_BC;
  R_BC << S(0), S(0), S(1), S(-1), S(0), S(0), S(0), S(-1), S(0);
  const SE3<S> T_BC(SO3<S>(R_BC), Vector3(S(0.3), S(0), S(1.5)));
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const Vector3 size(S(3.9), S(1.6), S(1.5));
  for (int trial = 0; trial < 20; ++trial) {
    const SO3<S> R_NB = SO3<S>::exp(Vector3(S(0.03 * u(rng)), S(0.03 * u(rng)), S(3 * u(rng))));
    const Vector3 p_NB(S(5 * u(rng)), S(5 * u(rng)), S(0.2 * u(rng)));
    const Vector3 ahead = R_NB * Vector3(S(15 + 5 * u(rng)), S(4 * u(rng)), S(0));
    const std::vector<S> pose = {p_NB.x(), p_NB.y(), p_NB.z(), R_NB.quaternion().x(), R_NB.quaternion().y(),
                                 R_NB.quaternion().z(), R_NB.quaternion().w()};
    const std::vector<S> object = {p_NB.x() + ahead.x(), p_NB.y() + ahead.y(), S(0.75), S(3 * u(rng))};
    const S s_true = S(1 + 0.15 * u(rng));
    const std::vector<S> scale = {s_true};
    // The true box: extreme y of the 8 projected corners.
    const SE3<S> T_CN = (SE3<S>(R_NB, p_NB) * T_BC).inverse();
    const Pose4<S> T_NO(Vector3(object[0], object[1], object[2]), object[3]);
    S x_min(1e9), x_max(-1e9), y_min(1e9), y_max(-1e9);
    for (int sx = -1; sx <= 1; sx += 2)
      for (int sy = -1; sy <= 1; sy += 2)
        for (int sz = -1; sz <= 1; sz += 2) {
          const Vector3 P_C = T_CN * (T_NO * (s_true * S(0.5) * Vector3(S(sx) * size.x(), S(sy) * size.y(), S(sz) * size.z())));
          x_min = std::min(x_min, P_C.x() / P_C.z());
          x_max = std::max(x_max, P_C.x() / P_C.z());
          y_min = std::min(y_min, P_C.y() / P_C.z());
          y_max = std::max(y_max, P_C.y() / P_C.z());
        }
    const S sigma = S(2.0 / 721.5);
    const object::BoxFactor<S> factor(T_BC, size, x_min, y_min, x_max, y_max, sigma);
    const S* blocks[3] = {pose.data(), object.data(), scale.data()};
    S r[3];
    REQUIRE(factor.evaluate(blocks, r, nullptr));
    CHECK(std::abs(r[0]) + std::abs(r[1]) + std::abs(r[2]) <= (std::is_same<S, double>::value ? S(1e-9) : S(1e-2)));
    // A 10% larger scale makes the predicted box taller: top up (smaller y), bottom down.
    const std::vector<S> bigger = {S(1.1) * s_true};
    const S* blocks_big[3] = {pose.data(), object.data(), bigger.data()};
    REQUIRE(factor.evaluate(blocks_big, r, nullptr));
    CHECK(r[0] < S(0));
    CHECK(r[1] > S(0));
    // Moving the object 0.5 m to the camera's right (C's x) shifts the box centre right.
    const Vector3 right_N = (SE3<S>(R_NB, p_NB) * T_BC).so3() * Vector3(S(0.5), S(0), S(0));
    const std::vector<S> shifted = {object[0] + right_N.x(), object[1] + right_N.y(), object[2] + right_N.z(), object[3]};
    const S* blocks_shifted[3] = {pose.data(), shifted.data(), scale.data()};
    REQUIRE(factor.evaluate(blocks_shifted, r, nullptr));
    CHECK(r[2] > S(0));
    // Jacobians: entries up to ~|y| / (d sigma) * d ~ 1e3 for sigma = 2.8e-3: the bound times that size.
    const std::vector<S> object_off = {object[0] + S(0.3), object[1] - S(0.2), object[2] + S(0.1), object[3] + S(0.1)};
    CHECK(test::residual_jacobian_error(factor, {pose, object_off, scale},
                                        {&solver::PoseManifold::plus<S>, &solver::Euclidean<4>::plus<S>,
                                         &solver::Euclidean<1>::plus<S>}) <= test::jacobian_tolerance<S>() * S(1000));
  }
  // Behind the camera: no valid residual.
  const std::vector<S> pose = {S(0), S(0), S(0), S(0), S(0), S(0), S(1)};
  const std::vector<S> behind = {S(-10), S(0), S(0.75), S(0)};
  const std::vector<S> scale = {S(1)};
  const object::BoxFactor<S> factor(T_BC, size, S(-0.05), S(-0.05), S(0.05), S(0.05), S(0.003));
  const S* blocks[3] = {pose.data(), behind.data(), scale.data()};
  S r[3];
  CHECK_FALSE(factor.evaluate(blocks, r, nullptr));
}

TEST_CASE_TEMPLATE("box factor with the shape spread: whitened by the spread's covariance, Jacobians", S, double, float) {
  // A car 12 m ahead and 2.8 m right, turned 0.7 rad: its near corners, which set the box's bottom and sides, move
  // with its length and width. Boxes of cars whose length and width differ from the class's by the spreads
  // (12.5%, 8.5%), plus sigma of edge noise: to first order the shaped factor's whitened residual is N(0, I).
  // Over n = 4000 draws the sample covariance's entries have standard errors sqrt(2 / n) = 0.022 (diagonal) and
  // sqrt(1 / n) = 0.016: bound 0.1 on each (4.5 and 6 of them, leaving room for the linearisation in l and w);
  // likewise each standardised residual's mean square is 1. The unshaped factor sees the spread as noise, its
  // |r|^2 averages well above 3.
  using Vector3 = Eigen::Matrix<S, 3, 1>;
  Eigen::Matrix<S, 3, 3> R_BC;
  R_BC << S(0), S(0), S(1), S(-1), S(0), S(0), S(0), S(-1), S(0);
  const SE3<S> T_BC(SO3<S>(R_BC), Vector3(S(0.3), S(0), S(1.5)));
  // A body slightly rolled and pitched: upright, a vertical edge's two corners share their image x, a kink of
  // the extremes at which central differences average two slopes.
  const SO3<S> R_NB = SO3<S>::exp(Vector3(S(0.02), S(-0.015), S(0.1)));
  const std::vector<S> pose = {S(0), S(0), S(0), R_NB.quaternion().x(), R_NB.quaternion().y(), R_NB.quaternion().z(),
                               R_NB.quaternion().w()};
  const std::vector<S> object = {S(12), S(-2.8), S(0.72), S(0.7)};
  const std::vector<S> scale = {S(0.95)};
  const Vector3 size(S(3.91), S(1.62), S(1.52));
  const S sigma = S(1.0 / 721.5), sigma_length = S(0.125), sigma_width = S(0.085);
  const S* blocks[3] = {pose.data(), object.data(), scale.data()};
  const SE3<S> T_CN = (SE3<S>(R_NB, Vector3::Zero()) * T_BC).inverse();
  const Pose4<S> T_NO(Vector3(object[0], object[1], object[2]), object[3]);
  std::mt19937 rng(3);
  std::normal_distribution<double> n01(0.0, 1.0);
  const int n = 4000;
  Eigen::Matrix3d second_moment = Eigen::Matrix3d::Zero();
  Eigen::Vector3d standardised_square = Eigen::Vector3d::Zero();
  double sum_plain = 0;
  for (int draw = 0; draw < n; ++draw) {
    const Vector3 true_size(size.x() * S(1 + double(sigma_length) * n01(rng)), size.y() * S(1 + double(sigma_width) * n01(rng)),
                            size.z());
    S x_min(1e9), x_max(-1e9), y_min(1e9), y_max(-1e9);
    for (int sx = -1; sx <= 1; sx += 2)
      for (int sy = -1; sy <= 1; sy += 2)
        for (int sz = -1; sz <= 1; sz += 2) {
          const Vector3 P_C =
              T_CN * (T_NO * (scale[0] * S(0.5) * Vector3(S(sx) * true_size.x(), S(sy) * true_size.y(), S(sz) * true_size.z())));
          x_min = std::min(x_min, P_C.x() / P_C.z());
          x_max = std::max(x_max, P_C.x() / P_C.z());
          y_min = std::min(y_min, P_C.y() / P_C.z());
          y_max = std::max(y_max, P_C.y() / P_C.z());
        }
    const S centre_noise = S(double(sigma) * n01(rng));
    y_min += S(double(sigma) * n01(rng)), y_max += S(double(sigma) * n01(rng));
    object::BoxFactor<S> shaped(T_BC, size, x_min + centre_noise, y_min, x_max + centre_noise, y_max, sigma);
    const object::BoxFactor<S> plain = shaped;
    REQUIRE(shaped.set_shape_spread(blocks, sigma_length, sigma_width));
    S r[3] = {};
    REQUIRE(shaped.evaluate(blocks, r, nullptr));
    const Eigen::Vector3d whitened = Eigen::Matrix<S, 3, 1>(r[0], r[1], r[2]).template cast<double>();
    second_moment += whitened * whitened.transpose();
    REQUIRE(shaped.standardised_residuals(blocks, r));
    standardised_square += Eigen::Matrix<S, 3, 1>(r[0], r[1], r[2]).template cast<double>().cwiseAbs2();
    REQUIRE(plain.evaluate(blocks, r, nullptr));
    sum_plain += double(r[0] * r[0] + r[1] * r[1] + r[2] * r[2]);
  }
  second_moment /= n;
  standardised_square /= n;
  MESSAGE("shaped: second moment of the whitened residual\n" << second_moment << "\nstandardised mean squares "
          << standardised_square.transpose() << "; plain: mean |r|^2 " << sum_plain / n);
  CHECK((second_moment - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() < 0.1);
  CHECK((standardised_square - Eigen::Vector3d::Ones()).cwiseAbs().maxCoeff() < 0.1);
  CHECK(sum_plain / n > 6.0);
  // Jacobians with the weight held (set at the estimate, evaluated beside it): the bound as in the test above.
  object::BoxFactor<S> factor(T_BC, size, S(0.2), S(-0.02), S(0.5), S(0.1), sigma);
  REQUIRE(factor.set_shape_spread(blocks, sigma_length, sigma_width));
  const std::vector<S> object_off = {object[0] + S(0.3), object[1] - S(0.2), object[2] + S(0.1), object[3] + S(0.1)};
  CHECK(test::residual_jacobian_error(factor, {pose, object_off, scale},
                                      {&solver::PoseManifold::plus<S>, &solver::Euclidean<4>::plus<S>,
                                       &solver::Euclidean<1>::plus<S>}) <= test::jacobian_tolerance<S>() * S(1000));
  // Zero spreads leave the factor as it was, residual and Jacobians.
  object::BoxFactor<S> unshaped(T_BC, size, S(0.2), S(-0.02), S(0.5), S(0.1), sigma);
  const object::BoxFactor<S> reference = unshaped;
  REQUIRE(unshaped.set_shape_spread(blocks, S(0), S(0)));
  S a[3] = {}, b[3] = {}, Ja[3][18] = {}, Jb[3][18] = {};
  S* ja[3] = {Ja[0], Ja[1], Ja[2]};
  S* jb[3] = {Jb[0], Jb[1], Jb[2]};
  REQUIRE(unshaped.evaluate(blocks, a, ja));
  REQUIRE(reference.evaluate(blocks, b, jb));
  for (int i = 0; i < 3; ++i) CHECK(a[i] == b[i]);
  for (int k = 0; k < 3; ++k)
    for (int i = 0; i < 18; ++i) CHECK(Ja[k][i] == Jb[k][i]);
}
