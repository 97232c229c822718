// The static feature factor: residual against a direct projection, Jacobians against central differences
// (in float and double), cheirality.
#include <doctest/doctest.h>

#include <random>

#include "dynavig/camera/reprojection_factor.hpp"
#include "dynavig/solver/manifold.hpp"
#include "support/numeric_diff.hpp"

using namespace dynavig;

TEST_CASE_TEMPLATE("reprojection factor residual and Jacobians", S, double, float) {
  using Vector3 = Eigen::Matrix<S, 3, 1>;
  using Vector2 = Eigen::Matrix<S, 2, 1>;
  camera::Pinhole<S> K;
  K.fx = S(721.5), K.fy = S(721.5), K.cx = S(609.6), K.cy = S(172.9);
  // KITTI-like: camera looks along body x (forward), 1.5 m above, 0.3 m ahead.
  Eigen::Matrix<S, 3, 3> R_BC;
  R_BC << S(0), S(0), S(1), S(-1), S(0), S(0), S(0), S(-1), S(0);
  const SE3<S> T_BC(SO3<S>(R_BC), Vector3(S(0.3), S(0), S(1.5)));
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const S sigma = S(1.5);
  // Scale of the residual: unit-scale inputs give Jacobian entries up to ~fx / depth / sigma ~ 100; the
  // derived tolerance is relative to the Jacobian's magnitude (numeric_diff.hpp).
  for (int trial = 0; trial < 20; ++trial) {
    const SO3<S> R_NB = SO3<S>::exp(Vector3(S(0.1 * u(rng)), S(0.1 * u(rng)), S(3.0 * u(rng))));
    const Vector3 p_NB(S(10 * u(rng)), S(10 * u(rng)), S(u(rng)));
    const Vector3 P_B(S(8 + 4 * u(rng)), S(3 * u(rng)), S(1 + u(rng)));
    const Vector3 P_N = R_NB * P_B + p_NB;
    std::array<S, 7> pose = {p_NB.x(), p_NB.y(), p_NB.z(), R_NB.quaternion().x(), R_NB.quaternion().y(),
                             R_NB.quaternion().z(), R_NB.quaternion().w()};
    std::array<S, 3> point = {P_N.x(), P_N.y(), P_N.z()};
    const Vector3 P_C = (SE3<S>(R_NB, p_NB) * T_BC).inverse() * P_N;
    const Vector2 observed = K.project(P_C) + Vector2(S(2), S(-1));
    const camera::ReprojectionFactor<S> factor(K, T_BC, observed, sigma);

    const S* blocks[2] = {pose.data(), point.data()};
    S r[2], J0[12], J1[6];
    S* jac[2] = {J0, J1};
    REQUIRE(factor.evaluate(blocks, r, jac));
    CHECK(r[0] == doctest::Approx(double(S(-2) / sigma)).epsilon(1e-4));  // r = pi(P) - observed
    CHECK(r[1] == doctest::Approx(double(S(1) / sigma)).epsilon(1e-4));

    auto residual_at = [&](const std::array<S, 7>& x, const std::array<S, 3>& X) {
      const S* b[2] = {x.data(), X.data()};
      Vector2 out;
      factor.evaluate(b, out.data(), nullptr);
      return out;
    };
    const auto J0_num = test::numeric_jacobian<2, 6, S>([&](const auto& dp, const auto& dm) {
      std::array<S, 7> xp, xm;
      solver::PoseManifold::plus(pose.data(), dp.data(), xp.data());
      solver::PoseManifold::plus(pose.data(), dm.data(), xm.data());
      return Vector2(residual_at(xp, point) - residual_at(xm, point));
    });
    const auto J1_num = test::numeric_jacobian<2, 3, S>([&](const auto& dp, const auto& dm) {
      std::array<S, 3> Xp = point, Xm = point;
      for (int i = 0; i < 3; ++i) Xp[i] += dp[i], Xm[i] += dm[i];
      return Vector2(residual_at(pose, Xp) - residual_at(pose, Xm));
    });
    const Eigen::Map<const Eigen::Matrix<S, 2, 6, Eigen::RowMajor>> J0a(J0);
    const Eigen::Map<const Eigen::Matrix<S, 2, 3, Eigen::RowMajor>> J1a(J1);
    // Entries reach ~100 and coordinates ~10 here, so the numeric error scales with them (|f| ~ 1e3):
    // the bound of numeric_diff.hpp times that magnitude.
    const S scale = S(1) + J0_num.cwiseAbs().maxCoeff() + S(10);
    CHECK(test::jacobian_error(J0a, J0_num) <= test::jacobian_tolerance<S>() * scale);
    CHECK(test::jacobian_error(J1a, J1_num) <= test::jacobian_tolerance<S>() * scale);
  }
}

TEST_CASE("a point behind the camera has no residual") {
  const camera::ReprojectionFactor<double> factor(camera::Pinhole<double>::normalized_plane(), SE3d(),
                                                  Eigen::Vector2d::Zero(), 1.0);
  std::array<double, 7> pose = {0, 0, 0, 0, 0, 0, 1};
  std::array<double, 3> behind = {0.1, 0.2, -1.0};
  const double* blocks[2] = {pose.data(), behind.data()};
  double r[2];
  CHECK_FALSE(factor.evaluate(blocks, r, nullptr));
}
