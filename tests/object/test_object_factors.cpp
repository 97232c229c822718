// Object factors: residuals against direct evaluation, Jacobians against central differences (float and
// double), and the scale's role (it scales object-frame points).
#include <doctest/doctest.h>

#include <random>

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
