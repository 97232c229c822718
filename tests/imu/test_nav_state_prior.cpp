// NavStatePrior (the window files' §3.3, decoupled form): residual values against the formula, zero at the
// mean, the Jacobian against central differences on the NavState manifold (typed API and the solver's
// raw-pointer concept, row-major), float and double; SplitNavState keeps the values.
#include <doctest/doctest.h>

#include <cmath>
#include <random>

#include "dynavig/imu/nav_state_prior.hpp"
#include "dynavig/imu/split_nav_state.hpp"
#include "dynavig/lie/se3.hpp"
#include "support/numeric_diff.hpp"

using namespace dynavig;
using namespace dynavig::imu;
using dynavig::test::jacobian_error;
using dynavig::test::jacobian_tolerance;
using dynavig::test::numeric_jacobian;

namespace {

template <typename S>
Eigen::Matrix<S, 15, 1> random_tangent(std::mt19937& rng, double scale) {
  return dynavig::test::random_vector<S, 15>(rng, scale);
}

template <typename S>
NavState<S> some_state() {
  NavState<S> x;
  x.R = SO3<S>::exp(Eigen::Matrix<S, 3, 1>(S(0.3), S(-0.7), S(1.1)));
  x.p << S(1.5), S(-2), S(0.5);
  x.v << S(3), S(-1), S(0.2);
  x.bg << S(0.01), S(-0.02), S(0.03);
  x.ba << S(0.1), S(0.2), S(-0.1);
  return x;
}

template <typename S>
Eigen::Matrix<S, 15, 1> some_sigmas() {
  Eigen::Matrix<S, 15, 1> s;
  s << S(0.5), S(0.4), S(0.3), S(0.05), S(0.04), S(0.06), S(0.2), S(0.3), S(0.1), S(0.01), S(0.02), S(0.015), S(0.1),
      S(0.2), S(0.3);
  return s;
}

}  // namespace

TEST_CASE_TEMPLATE("NavStatePrior: residual is the decoupled (Ceres) form, zero at the mean", S, double, float) {
  const NavState<S> mean = some_state<S>();
  const auto sigma = some_sigmas<S>();
  const NavStatePrior<S> prior(mean, sigma);
  REQUIRE(prior.valid());
  Eigen::Matrix<S, 15, 1> r;
  REQUIRE(prior.evaluate(mean, &r));
  CHECK(r.norm() < S(100) * std::numeric_limits<S>::epsilon());

  std::mt19937 rng(3);
  const NavState<S> x = mean.plus(random_tangent<S>(rng, 0.4));
  REQUIRE(prior.evaluate(x, &r));
  const Eigen::Matrix<S, 3, 3> RT = mean.R.matrix().transpose();
  const Eigen::Matrix<S, 3, 1> dp = x.p - mean.p;
  const Eigen::Matrix<S, 3, 1> rp = RT * dp;
  Eigen::Matrix<S, 15, 1> expected;
  expected.template segment<3>(0) = rp;
  expected.template segment<3>(3) = (mean.R.inverse() * x.R).log();
  expected.template segment<3>(6) = x.v - mean.v;
  expected.template segment<3>(9) = x.bg - mean.bg;
  expected.template segment<3>(12) = x.ba - mean.ba;
  expected = expected.cwiseQuotient(sigma);
  CHECK((r - expected).norm() <= S(100) * std::numeric_limits<S>::epsilon() * (S(1) + expected.norm()));
  // The translation residual is in the mean's frame: the cost does not depend on that frame when sigma_p is
  // isotropic (README §3.3).
  Eigen::Matrix<S, 15, 1> iso = sigma;
  iso.template head<3>().setConstant(S(0.5));
  REQUIRE(NavStatePrior<S>(mean, iso).evaluate(x, &r));
  CHECK(std::abs(r.template head<3>().norm() - (x.p - mean.p).norm() / S(0.5)) <
        S(100) * std::numeric_limits<S>::epsilon() * (S(1) + r.norm()));

  Eigen::Matrix<S, 15, 1> bad = sigma;
  bad(4) = S(0);
  CHECK_FALSE(NavStatePrior<S>(mean, bad).valid());
  CHECK_FALSE(NavStatePrior<S>(mean, bad).evaluate(x, &r));
}

TEST_CASE_TEMPLATE("NavStatePrior: the SE(3)-log (GTSAM) form", S, double, float) {
  const NavState<S> mean = some_state<S>();
  const auto sigma = some_sigmas<S>();
  const NavStatePrior<S> prior(mean, sigma, PriorForm::kSe3Log);
  CHECK(prior.form() == PriorForm::kSe3Log);
  std::mt19937 rng(5);
  const NavState<S> x = mean.plus(random_tangent<S>(rng, 0.4));
  Eigen::Matrix<S, 15, 1> r, r_decoupled;
  REQUIRE(prior.evaluate(x, &r));
  REQUIRE(NavStatePrior<S>(mean, sigma).evaluate(x, &r_decoupled));
  // [r_p, r_R] = Log_SE3(T_^-1 T) (translation first, lie/se3.hpp), scaled by the sigmas; the rest as kDecoupled.
  const SE3<S> T_mean(mean.R, mean.p), T_x(x.R, x.p);
  const Eigen::Matrix<S, 6, 1> tau = (T_mean.inverse() * T_x).log();
  const S eps = S(100) * std::numeric_limits<S>::epsilon();
  for (int i = 0; i < 6; ++i) CHECK(std::abs(r(i) - tau(i) / sigma(i)) <= eps * (S(1) + std::abs(r(i))));
  CHECK((r.template tail<12>() - r_decoupled.template tail<12>()).norm() <= eps * (S(1) + r.norm()));
  // First-order agreement: the translation parts differ by (Jl^-1(phi) - I) t = O(|phi| |t|).
  const S phi = r_decoupled.template segment<3>(3).cwiseProduct(sigma.template segment<3>(3)).norm();
  const S t = r_decoupled.template head<3>().cwiseProduct(sigma.template head<3>()).norm();
  CHECK((r.template head<3>() - r_decoupled.template head<3>()).cwiseProduct(sigma.template head<3>()).norm() <=
        S(0.6) * phi * t + eps);
}

TEST_CASE_TEMPLATE("NavStatePrior: Jacobian against central differences (typed and raw, and split)", S, double, float) {
  std::mt19937 rng(11);
  const NavState<S> mean = some_state<S>();
  for (int trial = 0; trial < 10; ++trial) {
    const PriorForm form = trial % 2 ? PriorForm::kSe3Log : PriorForm::kDecoupled;
    CAPTURE(trial);
    const NavStatePrior<S> prior(mean, some_sigmas<S>(), form);
    const NavState<S> x = mean.plus(random_tangent<S>(rng, 0.8));
    Eigen::Matrix<S, 15, 1> r;
    Eigen::Matrix<S, 15, 15> J;
    REQUIRE(prior.evaluate(x, &r, &J));
    const auto J_num = numeric_jacobian<15, 15, S>([&](const auto& dp, const auto& dm) {
      Eigen::Matrix<S, 15, 1> rp, rm;
      prior.evaluate(x.plus(dp), &rp);
      prior.evaluate(x.plus(dm), &rm);
      return Eigen::Matrix<S, 15, 1>(rp - rm);
    });
    // The sigmas scale J up to 1 / 0.01: compare relative to the largest entry (numeric_diff.hpp's measure).
    CHECK(jacobian_error(J, J_num) < jacobian_tolerance<S>());

    // The solver's concept: ambient 16 in, row-major 15 x 15 out, same numbers.
    S ambient[16];
    x.to_ambient(ambient);
    const S* blocks[1] = {ambient};
    S r_raw[15], J_raw[225];
    S* jacobians[1] = {J_raw};
    REQUIRE(prior.evaluate(blocks, r_raw, jacobians));
    const Eigen::Map<const Eigen::Matrix<S, 15, 15, Eigen::RowMajor>> J_map(J_raw);
    CHECK((Eigen::Map<const Eigen::Matrix<S, 15, 1>>(r_raw) - r).norm() <= S(10) * std::numeric_limits<S>::epsilon() * (S(1) + r.norm()));
    CHECK((J_map - J).norm() <= S(10) * std::numeric_limits<S>::epsilon() * (S(1) + J.norm()));

    // Split into [pose(7/6), speed-bias(9/9)]: the same residual, the Jacobian's columns 0-5 and 6-14.
    const SplitNavState<NavStatePrior<S>> split(prior);
    const S* split_blocks[2] = {ambient, ambient + 7};
    S r_split[15], J_pose[15 * 6], J_sb[15 * 9];
    S* split_jacobians[2] = {J_pose, J_sb};
    REQUIRE(split.evaluate(split_blocks, r_split, split_jacobians));
    const Eigen::Map<const Eigen::Matrix<S, 15, 6, Eigen::RowMajor>> Jp(J_pose);
    const Eigen::Map<const Eigen::Matrix<S, 15, 9, Eigen::RowMajor>> Jsb(J_sb);
    // (Through the ambient round trip the quaternion is re-normalised: equal up to rounding.)
    CHECK((Jp - J.template leftCols<6>()).norm() <= S(10) * std::numeric_limits<S>::epsilon() * (S(1) + J.norm()));
    CHECK((Jsb - J.template rightCols<9>()).norm() <= S(10) * std::numeric_limits<S>::epsilon() * (S(1) + J.norm()));
  }
}
