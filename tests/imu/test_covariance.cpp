// Monte Carlo check of the propagated preintegration covariance (both schemes).
//
// Model: each 100 Hz sample carries independent white noise of variance sigma^2 / dt (the discrete form of
// the densities, imu_types.hpp); the deltas of a noisy run are compared with the noise-free deltas at the
// same bias, e = [Log(dR0^T dR), dv - dv0, dp - dp0] (9, R-v-p), which to first order is N(0, P).
//
// Statistical tests, each at level alpha = 0.001 (fixed seed, so the outcome is deterministic):
// 1. NEES: with d_k = e_k^T P^-1 e_k, sum_k d_k ~ chi^2(9 N) under H0. Accept if it lies inside the
//    two-sided 0.999 interval (Wilson-Hilferty quantiles: q = k (1 - 2/(9k) + z sqrt(2/(9k)))^3, z = 3.2905).
// 2. Covariance equality: whitened samples w_k = L^-1 e_k (P = L L^T) have covariance I under H0. With
//    S = 1/N sum w w^T (known zero mean), the likelihood-ratio statistic lambda = N (tr S - ln det S - p)
//    is asymptotically chi^2(p (p + 1) / 2) = chi^2(45) (Anderson, "An Introduction to Multivariate
//    Statistical Analysis", §10.8). Reject if lambda > chi^2_45(0.999) = 80.1 (Wilson-Hilferty: 80.16).
// The noise is sized so that the linearisation holds (rotation error ~5e-3 rad: second-order terms are
// ~5e-3 relative, far below the NEES resolution of sqrt(2/(9 N)) = 2.7 % at N = 300).
// N = 300 runs (the issue asks for >= 300) of 100 samples per scheme: 0.06 s natively in Release, but 10-20 s under
// qemu-aarch64 (the aarch64_core_tests budget is shared by every core test).
#include <doctest/doctest.h>

#include <Eigen/Cholesky>
#include <Eigen/LU>

#include <cmath>
#include <random>

#include "dynavig/imu/preintegration.hpp"
#include "imu/analytic_trajectory.hpp"

using namespace dynavig;
using namespace dynavig::imu;
using V3 = Eigen::Vector3d;

namespace {
double chi2_quantile(double k, double z) {  // Wilson-Hilferty
  const double c = 2.0 / (9.0 * k);
  return k * std::pow(1.0 - c + z * std::sqrt(c), 3);
}
}  // namespace

TEST_CASE("Monte Carlo: sample covariance of the deltas agrees with the propagated covariance") {
  const dynavig::test::AnalyticTrajectory traj(dynavig::test::climbing());
  const double dt = 0.01, ti = 1.0, tj = 2.0;
  const auto clean = traj.samples(ti, tj, 1.0 / dt);
  ImuNoise<double> noise;
  noise.gyro_noise = 5e-3;   // rad/s/sqrt(Hz): 0.05 rad/s per 100 Hz sample
  noise.accel_noise = 5e-2;  // m/s^2/sqrt(Hz): 0.5 m/s^2 per sample
  const int N = 300;
  for (IntegrationScheme scheme : {IntegrationScheme::kMidpoint, IntegrationScheme::kSampleHold}) {
    PreintegrationOptions<double> opt;
    opt.scheme = scheme;
    opt.sample_period = dt;
    // Sample-hold integrates the samples strictly inside (ti, tj), each for dt; cover the interval with
    // samples ti + dt/2 + k dt for it (the window files' layout).
    std::vector<ImuSample<double>> base = clean;
    if (scheme == IntegrationScheme::kSampleHold) {
      base.clear();
      for (int k = 0; k < 100; ++k) {
        const double t = ti + dt * (k + 0.5);
        base.push_back({t, traj.gyro(t), traj.specific_force(t)});
      }
    }
    Preintegration<double> ref(V3::Zero(), V3::Zero(), noise, opt);
    REQUIRE(ref.integrate_interval(base, ti, tj));
    const Eigen::Matrix<double, 9, 9> P = ref.covariance();
    const Eigen::LLT<Eigen::Matrix<double, 9, 9>> llt(P);
    REQUIRE(llt.info() == Eigen::Success);
    const Eigen::Matrix<double, 9, 9> Linv = llt.matrixL().solve(Eigen::Matrix<double, 9, 9>::Identity());

    std::mt19937_64 rng(20261213);
    std::normal_distribution<double> gauss;
    const double sg = noise.gyro_noise / std::sqrt(dt), sa = noise.accel_noise / std::sqrt(dt);
    double nees_sum = 0;
    Eigen::Matrix<double, 9, 9> S = Eigen::Matrix<double, 9, 9>::Zero();
    for (int run = 0; run < N; ++run) {
      std::vector<ImuSample<double>> noisy = base;
      for (auto& s : noisy) {
        s.gyro += sg * V3(gauss(rng), gauss(rng), gauss(rng));
        s.acc += sa * V3(gauss(rng), gauss(rng), gauss(rng));
      }
      Preintegration<double> pim(V3::Zero(), V3::Zero(), noise, opt);
      REQUIRE(pim.integrate_interval(noisy, ti, tj));
      Eigen::Matrix<double, 9, 1> e;
      e.head<3>() = pim.delta_R().minus(ref.delta_R());  // Log(dR0^T dR): the right-perturbation error
      e.segment<3>(3) = pim.delta_v() - ref.delta_v();
      e.tail<3>() = pim.delta_p() - ref.delta_p();
      const Eigen::Matrix<double, 9, 1> w = Linv * e;
      nees_sum += w.squaredNorm();
      S += w * w.transpose();
    }
    S /= N;
    const double k = 9.0 * N;
    const double lo = chi2_quantile(k, -3.2905), hi = chi2_quantile(k, 3.2905);
    const double lambda = N * (S.trace() - std::log(S.determinant()) - 9.0);
    const double lambda_max = chi2_quantile(45.0, 3.0902);
    MESSAGE("scheme " << int(scheme) << ": NEES sum " << nees_sum << " in [" << lo << ", " << hi << "] (mean NEES/dof "
                      << nees_sum / k << "); LRT lambda " << lambda << " <= " << lambda_max
                      << "; sqrt diag P (rot, vel, pos) " << std::sqrt(P(0, 0)) << " " << std::sqrt(P(3, 3)) << " "
                      << std::sqrt(P(6, 6)));
    CHECK(nees_sum > lo);
    CHECK(nees_sum < hi);
    CHECK(lambda < lambda_max);
  }
}

TEST_CASE("integration_sigma adds sigma^2 dt I per step to the position block only") {
  const dynavig::test::AnalyticTrajectory traj(dynavig::test::curving());
  const auto samples = traj.samples(0.0, 2.0, 100.0);
  PreintegrationOptions<double> a, b;
  b.integration_sigma = 1e-2;
  ImuNoise<double> noise;
  Preintegration<double> pa(V3::Zero(), V3::Zero(), noise, a), pb(V3::Zero(), V3::Zero(), noise, b);
  REQUIRE(pa.integrate_interval(samples, 0.5, 1.5));
  REQUIRE(pb.integrate_interval(samples, 0.5, 1.5));
  const Eigen::Matrix<double, 9, 9> d = pb.covariance() - pa.covariance();
  // The added term enters P_pp only, and P_pp's own propagation is the identity (F_pp = I): exactly
  // sum sigma^2 dt = sigma^2 T on the diagonal, up to rounding.
  CHECK((d.block<3, 3>(6, 6) - 1e-4 * 1.0 * Eigen::Matrix3d::Identity()).norm() < 1e-15);
  CHECK(d.topLeftCorner<6, 6>().norm() == 0.0);
  CHECK(d.block<6, 3>(0, 6).norm() < 1e-18);
}
