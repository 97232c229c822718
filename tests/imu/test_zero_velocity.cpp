// Zero-velocity update (imu/zero_velocity.hpp): the factor's residual and Jacobian against central
// differences (typed API and the solver's raw-pointer concept through SplitNavState), float and double;
// the SHOE standstill statistic on simulated samples at rest, at constant velocity, braking and turning.
#include <doctest/doctest.h>

#include <random>
#include <vector>

#include "dynavig/imu/zero_velocity.hpp"
#include "support/numeric_diff.hpp"
#include "support/split_check.hpp"

using namespace dynavig;
using namespace dynavig::imu;
using dynavig::test::jacobian_error;
using dynavig::test::jacobian_tolerance;
using dynavig::test::numeric_jacobian;

TEST_CASE_TEMPLATE("zero-velocity factor: residual and Jacobian", S, double, float) {
  using V3 = Eigen::Matrix<S, 3, 1>;
  using V15 = Eigen::Matrix<S, 15, 1>;
  NavState<S> x;
  x.R = SO3<S>::exp(V3(S(0.3), S(-0.7), S(1.1)));
  x.p = V3(S(4), S(-2), S(1));
  x.v = V3(S(0.3), S(-0.2), S(0.05));
  x.bg = V3(S(1e-3), S(-2e-3), S(5e-4));
  x.ba = V3(S(0.02), S(0.01), S(-0.03));
  const S sigma(0.02);
  const ZeroVelocityFactor<S> f(sigma);
  REQUIRE(f.valid());
  V3 r;
  Eigen::Matrix<S, 3, 15> J;
  REQUIRE(f.evaluate(x, &r, &J));
  CHECK((r - x.v / sigma).norm() <= S(10) * std::numeric_limits<S>::epsilon() * r.norm());
  const auto delta = [&](const V15& dp, const V15& dm) {
    V3 a, b;
    f.evaluate(x.plus(dp), &a);
    f.evaluate(x.plus(dm), &b);
    return V3(a - b);
  };
  // The residual is 50 x v: the numeric Jacobian's rounding error scales with it, so the check is relative
  // to the whitening (jacobian_error divides by 1 + max|J| = 51).
  const S err = jacobian_error(J, numeric_jacobian<3, 15, S>(delta));
  MESSAGE("zero-velocity Jacobian error " << err << " (tolerance " << jacobian_tolerance<S>() << ")");
  CHECK(err < jacobian_tolerance<S>());
  // Only the velocity enters.
  CHECK(J.template leftCols<6>().norm() == S(0));
  CHECK(J.template rightCols<6>().norm() == S(0));

  // The solver's concept through SplitNavState: the velocity passes the ambient round trip unchanged.
  test::check_split_matches(f, x, r, J, S(10) * std::numeric_limits<S>::epsilon() * (S(1) + r.norm()));

  // A non-positive sigma is refused, not turned into inf.
  CHECK_FALSE(ZeroVelocityFactor<S>(S(0)).valid());
  CHECK_FALSE(ZeroVelocityFactor<S>(S(-1)).evaluate(x, &r));
}

namespace {

// 1 s of 100 Hz samples of a body with specific force f_B and rate w_B, plus white noise at the given
// densities (per-sample sigma = density / sqrt(dt)).
template <typename S>
std::vector<ImuSample<S>> samples(const Eigen::Matrix<S, 3, 1>& f_B, const Eigen::Matrix<S, 3, 1>& w_B, const ImuNoise<S>& noise,
                                  std::mt19937& rng) {
  std::normal_distribution<double> n01;
  const double dt = 0.01;
  std::vector<ImuSample<S>> out;
  for (int k = 0; k <= 100; ++k) {
    ImuSample<S> s;
    s.t = 1000.0 + k * dt;
    for (int i = 0; i < 3; ++i) {
      s.acc(i) = f_B(i) + S(noise.accel_noise / std::sqrt(dt) * n01(rng));
      s.gyro(i) = w_B(i) + S(noise.gyro_noise / std::sqrt(dt) * n01(rng));
    }
    out.push_back(s);
  }
  return out;
}

}  // namespace

TEST_CASE_TEMPLATE("standstill statistic: ~1 at rest, large when braking or turning", S, double, float) {
  using V3 = Eigen::Matrix<S, 3, 1>;
  std::mt19937 rng(7);
  const ImuNoise<S> noise;
  const S g(9.81);
  // At rest on a 3 deg slope: the specific force is gravity's reaction, tilted; the rate is zero.
  const V3 level = g * V3(std::sin(S(0.05)), S(0), std::cos(S(0.05)));
  const auto rest = standstill_statistic(samples<S>(level, V3::Zero(), noise, rng), 1000.0, 1001.0, noise, g);
  REQUIRE(rest);
  // N 6 T is chi-square with ~6N = 600 degrees of freedom: T = 1 +- 0.06 (1 sigma); 5 sigma both sides.
  MESSAGE("T at rest " << *rest);
  CHECK(*rest > S(0.7));
  CHECK(*rest < S(1.3));
  // Braking at 2 m/s^2 on level ground: a constant specific force is only seen through its magnitude (its
  // direction is taken as gravity's), |f| - g = sqrt(g^2 + 4) - g = 0.20 m/s^2, 10 per-sample sigmas of the
  // default accelerometer noise (0.02 m/s^2): T ~ 1 + 100 / 6 = 18. (On a slope a braking vector can keep
  // |f| = g: that is why the estimator does not take the IMU's word alone.)
  const V3 flat(S(0), S(0), g);
  const auto braking = standstill_statistic(samples<S>(flat + V3(S(-2), S(0), S(0)), V3::Zero(), noise, rng), 1000.0, 1001.0, noise, g);
  REQUIRE(braking);
  MESSAGE("T braking at 2 m/s^2 " << *braking);
  CHECK(*braking > S(10));
  // Turning at 0.02 rad/s (a gentle curve): 12 per-sample gyro sigmas (1.7e-3 rad/s): T ~ 12^2 / 6 = 24.
  const auto turning = standstill_statistic(samples<S>(level, V3(S(0), S(0), S(0.02)), noise, rng), 1000.0, 1001.0, noise, g);
  REQUIRE(turning);
  MESSAGE("T turning at 0.02 rad/s " << *turning);
  CHECK(*turning > S(10));
  // Too few samples in the interval, or a non-finite one: no statement.
  CHECK_FALSE(standstill_statistic(samples<S>(level, V3::Zero(), noise, rng), 1000.0, 1000.05, noise, g));
  auto bad = samples<S>(level, V3::Zero(), noise, rng);
  bad[50].acc(0) = std::numeric_limits<S>::quiet_NaN();
  CHECK_FALSE(standstill_statistic(bad, 1000.0, 1001.0, noise, g));
}
