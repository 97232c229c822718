// NavState manifold, IMU factor: residual at the truth, whitening, every Jacobian against central
// differences (typed API and the solver's raw-pointer concept, row-major), float and double.
#include <doctest/doctest.h>

#include <cmath>
#include <random>

#include "dynavig/imu/imu_factor.hpp"
#include "dynavig/imu/nav_state.hpp"
#include "imu/analytic_trajectory.hpp"
#include "support/numeric_diff.hpp"

using namespace dynavig;
using namespace dynavig::imu;
using dynavig::test::AnalyticTrajectory;
using dynavig::test::jacobian_error;
using dynavig::test::jacobian_tolerance;
using dynavig::test::numeric_jacobian;

namespace {

template <typename S>
Eigen::Matrix<S, 15, 1> random_tangent(std::mt19937& rng, double scale) {
  return dynavig::test::random_vector<S, 15>(rng, scale);
}

template <typename S>
std::vector<ImuSample<S>> cast_samples(const std::vector<ImuSample<double>>& in) {
  std::vector<ImuSample<S>> out;
  for (const auto& s : in) out.push_back({s.t, s.gyro.template cast<S>(), s.acc.template cast<S>()});
  return out;
}

// A factor over [ti, tj] of the climbing trajectory with a noise model that keeps Sigma well conditioned.
template <typename S>
ImuFactor<S> make_factor(const AnalyticTrajectory& traj, double ti, double tj, const Eigen::Matrix<S, 3, 1>& bg,
                         const Eigen::Matrix<S, 3, 1>& ba, IntegrationScheme scheme = IntegrationScheme::kMidpoint) {
  ImuNoise<S> noise;
  noise.gyro_noise = S(2e-3);
  noise.accel_noise = S(2e-2);
  noise.gyro_bias_walk = S(1e-3);
  noise.accel_bias_walk = S(1e-2);
  PreintegrationOptions<S> opt;
  opt.scheme = scheme;
  Preintegration<S> pim(bg, ba, noise, opt);
  const auto samples = cast_samples<S>(traj.samples(0.0, tj + 1.0, 100.0));
  REQUIRE(pim.integrate_interval(samples, ti, tj));
  return ImuFactor<S>(pim, traj.gravity().template cast<S>());
}

}  // namespace

TEST_CASE_TEMPLATE("NavState: ambient layout, plus/minus inverse, decoupled update", S, double, float) {
  std::mt19937 rng(7);
  NavState<S> x;
  x.R = SO3<S>::exp(Eigen::Matrix<S, 3, 1>(S(0.3), S(-1.2), S(2.0)));
  x.p << S(1), S(2), S(3);
  x.v << S(4), S(5), S(6);
  x.bg << S(0.01), S(0.02), S(0.03);
  x.ba << S(0.1), S(0.2), S(0.3);
  S a[16];
  x.to_ambient(a);
  CHECK(a[0] == S(1));
  CHECK(a[7] == S(4));
  CHECK(a[10] == S(0.01));
  CHECK(a[13] == S(0.1));
  CHECK(a[6] == x.R.quaternion().w());  // [p, qx, qy, qz, qw, ...]
  CHECK(a[3] == x.R.quaternion().x());
  const NavState<S> y = NavState<S>::from_ambient(a);
  CHECK(y.minus(x).norm() < S(10) * std::numeric_limits<S>::epsilon());
  const auto d = random_tangent<S>(rng, 0.5);
  const NavState<S> z = x.plus(d);
  CHECK((z.minus(x) - d).norm() < S(100) * std::numeric_limits<S>::epsilon());
  // p <- p + dp (not R dp), R <- R Exp(dphi).
  CHECK((z.p - (x.p + d.template segment<3>(0))).norm() < S(10) * std::numeric_limits<S>::epsilon());
  CHECK(z.R.minus(x.R * SO3<S>::exp(d.template segment<3>(3))).norm() < S(10) * std::numeric_limits<S>::epsilon());
}

// Noise-free factor at the true states: the raw residual is the integration error, bounded by the midpoint
// bound of test_preintegration.cpp (climbing trajectory, T = 1 s: e_R < 5.4e-7 rad, e_v < 9.1e-6 m/s,
// e_p < 1.9e-5 m); the bias rows are exactly 0.
TEST_CASE("noise-free IMU factor residual vanishes at the true states") {
  const AnalyticTrajectory traj(dynavig::test::climbing());
  const Eigen::Vector3d zero = Eigen::Vector3d::Zero();
  const auto f = make_factor<double>(traj, 2.0, 3.0, zero, zero);
  Eigen::Matrix<double, 15, 1> r;
  CHECK(f.evaluate_raw(traj.state(2.0), traj.state(3.0), &r, nullptr, nullptr));
  MESSAGE("raw residual at truth: |r_p| " << r.segment<3>(0).norm() << " m, |r_R| " << r.segment<3>(3).norm()
                                          << " rad, |r_v| " << r.segment<3>(6).norm() << " m/s");
  CHECK(r.segment<3>(0).norm() < 1.91318e-05);
  CHECK(r.segment<3>(3).norm() < 5.33797e-07);
  CHECK(r.segment<3>(6).norm() < 9.04688e-06);
  CHECK(r.segment<6>(9).norm() == 0.0);

  // With biased samples and the true biases in both states: same residual up to rounding.
  NavState<double> si = traj.state(2.0), sj = traj.state(3.0);
  si.bg = sj.bg = Eigen::Vector3d(0.003, -0.002, 0.004);
  si.ba = sj.ba = Eigen::Vector3d(0.08, -0.05, 0.12);
  ImuNoise<double> noise;
  Preintegration<double> pim(si.bg, si.ba, noise);
  auto samples = traj.samples(1.0, 4.0, 100.0);
  for (auto& s : samples) {
    s.gyro += si.bg;
    s.acc += si.ba;
  }
  REQUIRE(pim.integrate_interval(samples, 2.0, 3.0));
  const ImuFactor<double> fb(pim);
  Eigen::Matrix<double, 15, 1> rb;
  fb.evaluate_raw(si, sj, &rb, nullptr, nullptr);
  CHECK((rb - r).norm() < 1e-9);
}

TEST_CASE("whitening: 0.5 |r_w|^2 = 0.5 r^T Sigma^-1 r, and the raw-pointer evaluate equals the typed one") {
  const AnalyticTrajectory traj(dynavig::test::climbing());
  const Eigen::Vector3d zero = Eigen::Vector3d::Zero();
  const auto f = make_factor<double>(traj, 2.0, 3.0, zero, zero);
  std::mt19937 rng(11);
  const NavState<double> si = traj.state(2.0).plus(random_tangent<double>(rng, 0.05));
  const NavState<double> sj = traj.state(3.0).plus(random_tangent<double>(rng, 0.05));
  Eigen::Matrix<double, 15, 1> r_raw, r_w;
  f.evaluate_raw(si, sj, &r_raw, nullptr, nullptr);
  Eigen::Matrix<double, 15, 15> Ji, Jj;
  REQUIRE(f.evaluate(si, sj, &r_w, &Ji, &Jj));
  const double cost_w = 0.5 * r_w.squaredNorm();
  const double cost = 0.5 * r_raw.dot(f.covariance().ldlt().solve(r_raw));
  CHECK(std::abs(cost_w - cost) <= 1e-9 * cost);

  double bi[16], bj[16], res[15], jac_i[225], jac_j[225];
  si.to_ambient(bi);
  sj.to_ambient(bj);
  const double* blocks[2] = {bi, bj};
  double* jacs[2] = {jac_i, jac_j};
  static_assert(ImuFactor<double>::kNumResiduals == 15);
  static_assert(ImuFactor<double>::kAmbientSizes[0] == 16 && ImuFactor<double>::kTangentSizes[1] == 15);
  REQUIRE(f.evaluate(blocks, res, jacs));
  for (int a = 0; a < 15; ++a) {
    CHECK(res[a] == doctest::Approx(r_w(a)).epsilon(1e-12));
    for (int b = 0; b < 15; ++b) {
      CHECK(jac_i[a * 15 + b] == doctest::Approx(Ji(a, b)).epsilon(1e-12));  // row-major
      CHECK(jac_j[a * 15 + b] == doctest::Approx(Jj(a, b)).epsilon(1e-12));
    }
  }
  double* only_j[2] = {nullptr, jac_j};
  CHECK(f.evaluate(blocks, res, only_j));
  CHECK(f.evaluate(blocks, res, nullptr));
}

TEST_CASE_TEMPLATE("IMU factor Jacobians match central differences (both schemes, away from the truth)", S, double,
                   float) {
  using Vec3 = Eigen::Matrix<S, 3, 1>;
  using Vec15 = Eigen::Matrix<S, 15, 1>;
  using Mat15 = Eigen::Matrix<S, 15, 15>;
  const AnalyticTrajectory traj(dynavig::test::climbing());
  std::mt19937 rng(5);
  for (IntegrationScheme scheme : {IntegrationScheme::kMidpoint, IntegrationScheme::kSampleHold}) {
    const Vec3 bg_lin(S(0.001), S(0.002), S(-0.001)), ba_lin(S(0.05), S(0), S(-0.1));
    const auto f = make_factor<S>(traj, 2.0, 2.5, bg_lin, ba_lin, scheme);
    // States off the truth (0.1 rad, 0.1 m, ...) and biases off the linearisation point, so r_R != 0 and
    // every bias-correction term is active.
    NavState<S> si = traj.state(2.0).cast<S>().plus(random_tangent<S>(rng, 0.1));
    NavState<S> sj = traj.state(2.5).cast<S>().plus(random_tangent<S>(rng, 0.1));
    Vec15 r;
    Mat15 Ji, Jj;
    f.evaluate_raw(si, sj, &r, &Ji, &Jj);
    CHECK(r.template segment<3>(3).norm() > S(0.05));
    const auto delta_i = [&](const Vec15& dp, const Vec15& dm) {
      Vec15 a = Vec15::Zero(), b = Vec15::Zero();
      f.evaluate_raw(si.plus(dp), sj, &a, nullptr, nullptr);
      f.evaluate_raw(si.plus(dm), sj, &b, nullptr, nullptr);
      return Vec15(a - b);
    };
    const auto delta_j = [&](const Vec15& dp, const Vec15& dm) {
      Vec15 a = Vec15::Zero(), b = Vec15::Zero();
      f.evaluate_raw(si, sj.plus(dp), &a, nullptr, nullptr);
      f.evaluate_raw(si, sj.plus(dm), &b, nullptr, nullptr);
      return Vec15(a - b);
    };
    const S ei = jacobian_error(Ji, numeric_jacobian<15, 15, S>(delta_i));
    const S ej = jacobian_error(Jj, numeric_jacobian<15, 15, S>(delta_j));
    MESSAGE("scheme " << int(scheme) << ": J_i error " << ei << ", J_j error " << ej << " (tolerance "
                      << jacobian_tolerance<S>() << ")");
    CHECK(ei < jacobian_tolerance<S>());
    CHECK(ej < jacobian_tolerance<S>());

    // Whitened Jacobians are L^-1 times the raw ones: check them too, through the typed whitened API.
    Mat15 Jwi, Jwj;
    Vec15 rw;
    REQUIRE(f.evaluate(si, sj, &rw, &Jwi, &Jwj));
    const auto wdelta_i = [&](const Vec15& dp, const Vec15& dm) {
      Vec15 a = Vec15::Zero(), b = Vec15::Zero();
      f.evaluate(si.plus(dp), sj, &a);
      f.evaluate(si.plus(dm), sj, &b);
      return Vec15(a - b);
    };
    CHECK(jacobian_error(Jwi, numeric_jacobian<15, 15, S>(wdelta_i)) < jacobian_tolerance<S>());
  }
}

TEST_CASE("IMU factor with zero noise is reported invalid instead of producing inf") {
  const AnalyticTrajectory traj(dynavig::test::curving());
  ImuNoise<double> zero_noise{0.0, 0.0, 0.0, 0.0};
  Preintegration<double> pim(Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(), zero_noise);
  REQUIRE(pim.integrate_interval(traj.samples(0.0, 2.0, 100.0), 0.5, 1.0));
  const ImuFactor<double> f(pim);
  CHECK_FALSE(f.valid());
  Eigen::Matrix<double, 15, 1> r;
  CHECK_FALSE(f.evaluate(traj.state(0.5), traj.state(1.0), &r));
}
