// Preintegration on analytic trajectories (exact 100 Hz samples): deltas vs truth within a derived bound,
// bias Jacobians against central differences of re-integration, bias correction vs re-integration within a
// derived bound, re-integration thresholds, strapdown consistency.
#include <doctest/doctest.h>

#include <cmath>
#include <random>
#include <string>

#include "dynavig/imu/preintegration.hpp"
#include "dynavig/imu/strapdown.hpp"
#include "imu/analytic_trajectory.hpp"
#include "support/numeric_diff.hpp"

using namespace dynavig;
using namespace dynavig::imu;
using dynavig::test::AnalyticTrajectory;
using dynavig::test::jacobian_error;
using dynavig::test::jacobian_tolerance;
using dynavig::test::numeric_jacobian;
using V3 = Eigen::Vector3d;

namespace {

struct TruthDeltas {
  SO3d dR;
  V3 dv, dp;
};
TruthDeltas truth_deltas(const AnalyticTrajectory& traj, double ti, double tj) {
  const NavState<double> si = traj.state(ti), sj = traj.state(tj);
  const double T = tj - ti;
  const Eigen::Matrix3d RiT = si.R.matrix().transpose();
  return {si.R.inverse() * sj.R, RiT * (sj.v - si.v - traj.gravity() * T),
          RiT * (sj.p - si.p - si.v * T - 0.5 * traj.gravity() * T * T)};
}

template <typename S>
Preintegration<S> integrate(const std::vector<ImuSample<double>>& samples, double ti, double tj,
                            const Eigen::Matrix<S, 3, 1>& bg, const Eigen::Matrix<S, 3, 1>& ba,
                            IntegrationScheme scheme = IntegrationScheme::kMidpoint) {
  PreintegrationOptions<S> opt;
  opt.scheme = scheme;
  Preintegration<S> pim(bg, ba, ImuNoise<S>(), opt);
  std::vector<ImuSample<S>> cast;
  for (const auto& s : samples) cast.push_back({s.t, s.gyro.template cast<S>(), s.acc.template cast<S>()});
  REQUIRE(pim.integrate_interval(cast, ti, tj));
  return pim;
}

}  // namespace

TEST_CASE("analytic trajectory: the IMU samples are the true body rates and specific forces") {
  // Check of the test's own truth: w_B = vee(R^T dR/dt), a_N = dv/dt, v = dp/dt by central differences
  // (step 1e-5 s: truncation e^2/6 |f'''| ~ 1e-10, rounding eps/e ~ 1e-11 relative).
  for (const auto& params : {dynavig::test::curving(), dynavig::test::accelerating(), dynavig::test::climbing()}) {
    const AnalyticTrajectory traj(params);
    const double e = 1e-5;
    for (double t : {0.3, 2.0, 4.7}) {
      const Eigen::Matrix3d Rdot = (traj.rotation(t + e) - traj.rotation(t - e)) / (2 * e);
      const V3 w = SO3d::vee(traj.rotation(t).transpose() * Rdot);
      CHECK((w - traj.gyro(t)).norm() < 1e-8);
      CHECK(((traj.velocity(t + e) - traj.velocity(t - e)) / (2 * e) - traj.acceleration(t)).norm() < 1e-6);
      CHECK(((traj.position(t + e) - traj.position(t - e)) / (2 * e) - traj.velocity(t)).norm() < 1e-6);
    }
  }
}

// Bound for midpoint integration (sample spacing h, interval T = n h, maxima over the interval of
// W0 = |w|, W1 = |w'|, W2 = |w''|, P3 = |p'''|, P4 = |p''''|, F0 = |f_B|), leading order in h:
// * Rotation. Per step the scheme applies Exp(h (w0 + w1)/2); the true increment is the Magnus series
//   Exp(int w + 1/2 int int [w(t), w(s)] + ...). Trapezoidal int w errs by h^3/12 |w''|, and for w linear
//   in t the commutator term is (1/2) |w x w'| int_0^h int_0^t (t - s) ds dt = h^3/12 |w x w'|. Rotations
//   are isometries, so the n local errors add:  e_R <= T h^2 (W2 + W0 W1) / 12.
// * Velocity. dv = int f, f(t) = R_i^T R(t) f_B(t) = R_i^T (a_N(t) - g), so f'' = R_i^T p''''. The scheme is
//   the trapezoidal rule on f at the computed rotations: h^3/12 |f''| per step, plus |f_B| times the rotation
//   error at the nodes, which grows linearly to e_R:  e_v <= T h^2 P4 / 12 + F0 T e_R / 2.
// * Position. Per step the scheme adds dv h + h^2 (f0 + f1)/4 against the exact dv h + int_0^h (h - s) f ds;
//   for f = f0 + f' s the difference is f' h^3 / 12, which sums to h^2/12 (f(T) - f(0)), |.| <= T h^2 P3 / 12;
//   plus the integral of the velocity error (growing at most linearly): e_p <= T h^2 P3 / 12 + T e_v / 2.
// Neglected: O(h^4) terms, relative size (W0 h)^2 < 1e-4 here, and the 1 ms grid of the maxima (< 1e-3
// relative for these signals); a factor 1.01 covers both. The bound is not loosened beyond that.
TEST_CASE("midpoint preintegration of exact 100 Hz samples matches the true deltas within the derived bound") {
  const double h = 0.01;
  struct Case {
    const char* name;
    dynavig::test::TrajectoryParams params;
  };
  for (const Case& c : {Case{"curving", dynavig::test::curving()}, Case{"accelerating", dynavig::test::accelerating()},
                        Case{"climbing", dynavig::test::climbing()}}) {
    const AnalyticTrajectory traj(c.params);
    const auto samples = traj.samples(0.0, 8.0, 1.0 / h);
    for (double T : {0.1, 1.0, 5.0}) {
      const double ti = 2.0, tj = ti + T;
      const auto pim = integrate<double>(samples, ti, tj, V3::Zero(), V3::Zero());
      const TruthDeltas truth = truth_deltas(traj, ti, tj);
      const auto m = traj.maxima(ti, tj);
      const double bound_R = 1.01 * T * h * h * (m.w2 + m.w0 * m.w1) / 12;
      const double bound_v = 1.01 * (T * h * h * m.p4 / 12 + m.f0 * T * bound_R / 2);
      const double bound_p = 1.01 * (T * h * h * m.p3 / 12 + T * bound_v / 2);
      const double err_R = pim.delta_R().minus(truth.dR).norm();
      const double err_v = (pim.delta_v() - truth.dv).norm();
      const double err_p = (pim.delta_p() - truth.dp).norm();
      MESSAGE(std::string(c.name) << " T=" << T << " s: |e_R| " << err_R << " <= " << bound_R << " rad, |e_v| " << err_v
                     << " <= " << bound_v << " m/s, |e_p| " << err_p << " <= " << bound_p << " m");
      CHECK(std::abs(pim.delta_t() - T) < 1e-12);
      CHECK(err_R <= bound_R);
      CHECK(err_v <= bound_v);
      CHECK(err_p <= bound_p);
    }
  }
}

TEST_CASE("midpoint error is second order: halving the sample spacing divides it by ~4") {
  const AnalyticTrajectory traj(dynavig::test::climbing());
  const double ti = 2.0, tj = 3.0;
  const TruthDeltas truth = truth_deltas(traj, ti, tj);
  double prev_v = 0, prev_p = 0;
  for (double rate : {100.0, 200.0, 400.0}) {
    const auto pim = integrate<double>(traj.samples(0.0, 4.0, rate), ti, tj, V3::Zero(), V3::Zero());
    const double ev = (pim.delta_v() - truth.dv).norm(), ep = (pim.delta_p() - truth.dp).norm();
    if (prev_v > 0) {
      MESSAGE("rate " << rate << ": e_v ratio " << prev_v / ev << ", e_p ratio " << prev_p / ep);
      // O(h^2): ratio 4, with O(h^3) terms at most a few % here.
      CHECK(prev_v / ev > 3.6);
      CHECK(prev_v / ev < 4.4);
      CHECK(prev_p / ep > 3.6);
      CHECK(prev_p / ep < 4.4);
    }
    prev_v = ev;
    prev_p = ep;
  }
}

// d[Log(dR0^T dR(b)), dv(b) - dv0, dp(b) - dp0] / d[bg, ba] by re-integrating at b_lin + d, against the
// propagated bias Jacobian (exact for the discrete scheme, since J_{k+1} = F J_k + B is its chain rule).
TEST_CASE_TEMPLATE("bias Jacobians match central differences of re-integration", S, double, float) {
  using Vec3 = Eigen::Matrix<S, 3, 1>;
  const AnalyticTrajectory traj(dynavig::test::climbing());
  const auto samples = traj.samples(0.0, 3.0, 100.0);
  const Vec3 bg(S(0.002), S(-0.003), S(0.001)), ba(S(0.05), S(-0.02), S(0.08));
  for (IntegrationScheme scheme : {IntegrationScheme::kMidpoint, IntegrationScheme::kSampleHold}) {
    const auto pim = integrate<S>(samples, 1.0, 2.0, bg, ba, scheme);
    const auto delta = [&](const Eigen::Matrix<S, 6, 1>& dp, const Eigen::Matrix<S, 6, 1>& dm) {
      const auto a = integrate<S>(samples, 1.0, 2.0, Vec3(bg + dp.template head<3>()), Vec3(ba + dp.template tail<3>()), scheme);
      const auto b = integrate<S>(samples, 1.0, 2.0, Vec3(bg + dm.template head<3>()), Vec3(ba + dm.template tail<3>()), scheme);
      Eigen::Matrix<S, 9, 1> d;
      d.template head<3>() = a.delta_R().minus(b.delta_R());
      d.template segment<3>(3) = a.delta_v() - b.delta_v();
      d.template tail<3>() = a.delta_p() - b.delta_p();
      return d;
    };
    const Eigen::Matrix<S, 9, 6> J_num = numeric_jacobian<9, 6, S>(delta);
    const S err = jacobian_error(pim.bias_jacobian(), J_num);
    MESSAGE("scheme " << int(scheme) << ": bias Jacobian error " << err << " (tolerance " << jacobian_tolerance<S>() << ")");
    CHECK(err < jacobian_tolerance<S>());
  }
}

// Bias correction vs re-integration. With dba only, dv and dp are affine in ba (dR does not depend on it)
// in both schemes: the correction is exact up to rounding, n steps of eps each: 10 n eps (1 + |delta|).
// With dbg = d (|d| = delta), the second-order remainder, to leading order in |d| T:
// * rotation: the correction composes the per-step increments -Jr d h linearly; their BCH cross terms,
//   1/2 a x b with |a| <= t |d| the accumulated correction and b = -Jr d h, are non-zero only through the
//   rotation W0 (t - s) between the step at s and the accumulated one:  e_R <= W0 |d|^2 T^3 / 12;
// * velocity: dR_k(b) = dR_k Exp(J_k d + q_k), with |J_k| <= t_k (|Jr| <= 1) and |q_k| <= e_R(t_k); the
//   second-order terms of Exp are 1/2 [J_k d]x^2 + [q_k]x, acting on |a| <= F0:
//   e_v <= F0 |d|^2 (T^3 / 6 + W0 T^4 / 48);
// * position: the integral of that,  e_p <= F0 |d|^2 (T^4 / 24 + W0 T^5 / 240);
// * with dba = c as well, the bilinear term sum_k dR_k [J_k d]x c h (dv = sum dR_k(bg) (a_k - ba) h mixes
//   the two biases) adds |c| |d| T^2 / 2 to e_v and |c| |d| T^3 / 6 to e_p.
// Third-order terms are below (|d| T)/3 relative: a factor (1 + |d| T) covers them.
TEST_CASE("first-order bias correction agrees with re-integration within the derived second-order bound") {
  const AnalyticTrajectory traj(dynavig::test::climbing());
  const auto samples = traj.samples(0.0, 4.0, 100.0);
  const double ti = 1.0, tj = 2.0, T = tj - ti;
  const auto m = traj.maxima(ti, tj);
  const auto pim = integrate<double>(samples, ti, tj, V3::Zero(), V3::Zero());
  const double n = T / 0.01;
  std::mt19937 rng(3);
  std::normal_distribution<double> gauss;
  for (double mag_g : {0.005, 0.02, 0.05}) {
    const V3 dbg = mag_g * V3(gauss(rng), gauss(rng), gauss(rng)).normalized();
    const V3 dba = 0.3 * V3(gauss(rng), gauss(rng), gauss(rng)).normalized();
    // Accelerometer bias alone: exact up to rounding.
    {
      const auto re = integrate<double>(samples, ti, tj, V3::Zero(), dba);
      const double eps = std::numeric_limits<double>::epsilon();
      CHECK((pim.corrected_v(V3::Zero(), dba) - re.delta_v()).norm() <= 10 * n * eps * (1 + re.delta_v().norm()));
      CHECK((pim.corrected_p(V3::Zero(), dba) - re.delta_p()).norm() <= 10 * n * eps * (1 + re.delta_p().norm()));
      CHECK(pim.corrected_R(V3::Zero()).minus(re.delta_R()).norm() <= 10 * n * eps);
    }
    const auto re = integrate<double>(samples, ti, tj, dbg, dba);
    const double d2 = mag_g * mag_g, k = 1 + mag_g * T;
    const double bound_R = k * m.w0 * d2 * T * T * T / 12;
    const double c = dba.norm();
    const double bound_v = k * (m.f0 * d2 * (T * T * T / 6 + m.w0 * std::pow(T, 4) / 48) + c * mag_g * T * T / 2);
    const double bound_p = k * (m.f0 * d2 * (std::pow(T, 4) / 24 + m.w0 * std::pow(T, 5) / 240) + c * mag_g * T * T * T / 6);
    const double eR = pim.corrected_R(dbg).minus(re.delta_R()).norm();
    const double ev = (pim.corrected_v(dbg, dba) - re.delta_v()).norm();
    const double ep = (pim.corrected_p(dbg, dba) - re.delta_p()).norm();
    MESSAGE("|dbg| " << mag_g << ": e_R " << eR << " <= " << bound_R << ", e_v " << ev << " <= " << bound_v << ", e_p "
                     << ep << " <= " << bound_p);
    CHECK(eR <= bound_R);
    CHECK(ev <= bound_v);
    CHECK(ep <= bound_p);
  }
}

TEST_CASE("re-integration happens beyond the bias thresholds and reproduces a fresh integration") {
  const AnalyticTrajectory traj(dynavig::test::curving());
  const auto samples = traj.samples(0.0, 2.0, 100.0);
  auto pim = integrate<double>(samples, 0.5, 1.5, V3::Zero(), V3::Zero());
  const V3 small_bg(0.004, 0, 0), small_ba(0, 0.1, 0);
  CHECK_FALSE(pim.relinearise_if_needed(small_bg, small_ba));  // below 0.01 rad/s and 0.2 m/s^2
  CHECK(pim.bg_lin().norm() == 0.0);
  const V3 big_bg(0.0, 0.03, 0.0);
  CHECK(pim.relinearise_if_needed(big_bg, small_ba));
  const auto fresh = integrate<double>(samples, 0.5, 1.5, big_bg, small_ba);
  CHECK(pim.delta_R().minus(fresh.delta_R()).norm() == doctest::Approx(0.0).epsilon(1e-15));
  CHECK((pim.delta_v() - fresh.delta_v()).norm() < 1e-13);
  CHECK((pim.delta_p() - fresh.delta_p()).norm() < 1e-13);
  CHECK((pim.covariance() - fresh.covariance()).norm() < 1e-15);
  CHECK((pim.bias_jacobian() - fresh.bias_jacobian()).norm() < 1e-13);
}

TEST_CASE("strapdown mechanisation and Preintegration::predict agree and follow the truth") {
  const AnalyticTrajectory traj(dynavig::test::climbing());
  const auto samples = traj.samples(2.0, 3.0, 100.0);
  NavState<double> x0 = traj.state(2.0);
  x0.bg = V3(0.001, -0.002, 0.0005);
  x0.ba = V3(0.02, 0.01, -0.03);
  std::vector<ImuSample<double>> biased = samples;
  for (auto& s : biased) {
    s.gyro += x0.bg;
    s.acc += x0.ba;
  }
  const NavState<double> xs = strapdown(x0, biased);
  const auto pim = integrate<double>(biased, 2.0, 3.0, x0.bg, x0.ba);
  const NavState<double> xp = pim.predict(x0);
  // Same scheme in two algebraic forms: rounding only (100 steps, |p| ~ 100 m: 1e-11 m).
  CHECK(xs.minus(xp).norm() < 1e-9);
  // Against the truth: within the midpoint bound of the previous test (1 s, climbing: < 1e-4 m).
  const NavState<double> truth = traj.state(3.0);
  CHECK((xs.p - truth.p).norm() < 1e-4);
  CHECK((xs.v - truth.v).norm() < 1e-4);
  CHECK(xs.R.minus(truth.R).norm() < 1e-6);
}

TEST_CASE_TEMPLATE("predicted_position_jacobian matches central differences of predict", S, double, float) {
  const AnalyticTrajectory traj(dynavig::test::curving());
  NavState<double> x0d = traj.state(1.0);
  x0d.bg = V3(0.002, -0.001, 0.003);
  x0d.ba = V3(0.03, -0.02, 0.01);
  const NavState<S> x0 = x0d.template cast<S>();
  // Linearised at zero bias, away from the state's, so the bias-correction terms are exercised.
  const auto pim = integrate<S>(traj.samples(0.0, 3.0, 100.0), 1.0, 2.5, Eigen::Matrix<S, 3, 1>::Zero(),
                                Eigen::Matrix<S, 3, 1>::Zero());
  using Tangent = typename NavState<S>::Tangent;
  const auto numeric = numeric_jacobian<3, 15, S>([&](const Tangent& a, const Tangent& b) {
    return Eigen::Matrix<S, 3, 1>(pim.predict(x0.plus(a)).p - pim.predict(x0.plus(b)).p);
  });
  CHECK(jacobian_error(pim.predicted_position_jacobian(x0), numeric) < jacobian_tolerance<S>());
}

TEST_CASE("integrate_interval refuses samples that do not cover the interval, and interpolates the ends") {
  const AnalyticTrajectory traj(dynavig::test::curving());
  const auto samples = traj.samples(1.0, 2.0, 100.0);
  Preintegration<double> a(V3::Zero(), V3::Zero(), ImuNoise<double>());
  CHECK_FALSE(a.integrate_interval(samples, 0.5, 1.5));  // starts before the first sample
  Preintegration<double> b(V3::Zero(), V3::Zero(), ImuNoise<double>());
  CHECK_FALSE(b.integrate_interval(samples, 1.5, 2.5));  // ends after the last
  Preintegration<double> c(V3::Zero(), V3::Zero(), ImuNoise<double>());
  CHECK(c.integrate_interval(samples, 1.234, 1.876));  // unaligned ends: interpolated
  CHECK(std::abs(c.delta_t() - 0.642) < 1e-12);
  const TruthDeltas truth = truth_deltas(traj, 1.234, 1.876);
  // Linear interpolation of the end samples adds an O(h^2) error of the same order as the scheme's.
  CHECK((c.delta_p() - truth.dp).norm() < 1e-4);
}
