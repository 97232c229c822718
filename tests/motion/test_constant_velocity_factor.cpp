// Constant-velocity motion factor (the estimator's no-IMU mode): zero residual on a constant-velocity
// track, whitening against the white-noise-acceleration covariance built independently, the whitened
// residual's covariance on simulated white-noise-acceleration tracks, every Jacobian against central
// differences (typed and raw-pointer API), invalid input. Float and double.
#include <doctest/doctest.h>

#include <array>
#include <cmath>
#include <limits>
#include <random>

#include "dynavig/motion/constant_velocity_factor.hpp"
#include "support/numeric_diff.hpp"

using namespace dynavig;
using dynavig::motion::ConstantVelocityFactor;
using dynavig::motion::ConstantVelocityNoise;
using dynavig::test::jacobian_error;
using dynavig::test::jacobian_tolerance;
using dynavig::test::numeric_jacobian;

namespace {

template <typename S>
NavState<S> some_state(std::mt19937& rng) {
  NavState<S> x;
  x.R = SO3<S>::exp(dynavig::test::random_vector<S, 3>(rng, 2.0));
  x.p = dynavig::test::random_vector<S, 3>(rng, 5.0);
  x.v = dynavig::test::random_vector<S, 3>(rng, 10.0);
  x.bg = dynavig::test::random_vector<S, 3>(rng, 0.01);
  x.ba = dynavig::test::random_vector<S, 3>(rng, 0.1);
  return x;
}

}  // namespace

TEST_CASE_TEMPLATE("constant-velocity factor: zero on a constant-velocity track, whitening = WNA covariance", S, double, float) {
  using Vec15 = Eigen::Matrix<S, 15, 1>;
  using Mat15 = Eigen::Matrix<S, 15, 15>;
  std::mt19937 rng(3);
  ConstantVelocityNoise<S> noise;
  noise.accel = S(0.7);
  noise.gyro = S(0.05);
  noise.bias = S(1e-3);
  const S dt = S(0.4);
  const ConstantVelocityFactor<S> f(dt, noise);
  REQUIRE(f.valid());
  const NavState<S> si = some_state<S>(rng);
  Vec15 r = Vec15::Zero();
  REQUIRE(f.evaluate(si, ConstantVelocityFactor<S>::predict(si, dt), &r));
  CHECK(r.norm() < S(1e3) * std::numeric_limits<S>::epsilon() * (S(1) + si.p.norm() + si.v.norm()));

  // W^T W must be the inverse of the covariance Q of e = [e_p, e_R, e_v, e_bg, e_ba], assembled here from
  // the model: per axis q_a^2 [dt^3/3, dt^2/2; dt^2/2, dt] on (p, v), q_w^2 dt on R, sigma_b^2 on the biases.
  Mat15 Q = Mat15::Zero();
  const S qa2 = noise.accel * noise.accel;
  for (int k = 0; k < 3; ++k) {
    Q(0 + k, 0 + k) = qa2 * dt * dt * dt / S(3);
    Q(0 + k, 6 + k) = Q(6 + k, 0 + k) = qa2 * dt * dt / S(2);
    Q(6 + k, 6 + k) = qa2 * dt;
    Q(3 + k, 3 + k) = noise.gyro * noise.gyro * dt;
    Q(9 + k, 9 + k) = Q(12 + k, 12 + k) = noise.bias * noise.bias;
  }
  const Mat15 W = f.sqrt_information();
  const Mat15 should_be_identity = W * Q * W.transpose();  // W Q W^T = I  <=>  W^T W = Q^-1 (W square, regular)
  CHECK((should_be_identity - Mat15::Identity()).cwiseAbs().maxCoeff() < S(1e3) * std::numeric_limits<S>::epsilon());
  // Marginal sigmas the issue states: q_a dt^1.5 / sqrt 3 on position, q_a sqrt dt on velocity.
  CHECK(std::sqrt(Q(0, 0)) == doctest::Approx(double(noise.accel * std::pow(dt, S(1.5)) / std::sqrt(S(3)))).epsilon(1e-5));
}

TEST_CASE("constant-velocity factor: whitened residuals of simulated white-noise-acceleration tracks have unit covariance") {
  // Tracks over dt from piecewise-constant accelerations on `steps` sub-intervals (variance q_a^2 / h each,
  // the discrete white noise of density q_a^2); their covariance tends to the continuous one as h -> 0 (the
  // position variance's relative error is 1 / (2 steps^2): 1e-5 here). With N tracks the sample variance of a
  // unit-variance residual has standard error sqrt(2 / N) = 0.016 (N = 8000) and a sample covariance 1 / sqrt N
  // = 0.011: bounds 0.08 and 0.06 are ~5 standard errors.
  const int N = 8000, steps = 200;
  const double dt = 0.5;
  ConstantVelocityNoise<double> noise;
  noise.accel = 0.8;
  const ConstantVelocityFactor<double> f(dt, noise);
  std::mt19937 rng(11);
  std::normal_distribution<double> g(0.0, 1.0);
  NavState<double> si;
  si.v = Eigen::Vector3d(8, -2, 0.5);
  Eigen::Matrix<double, 6, 6> C = Eigen::Matrix<double, 6, 6>::Zero();  // of the whitened [r_p, r_v]
  const double h = dt / steps;
  for (int n = 0; n < N; ++n) {
    NavState<double> sj = si;
    for (int s = 0; s < steps; ++s) {
      const Eigen::Vector3d a(g(rng), g(rng), g(rng));
      const Eigen::Vector3d acc = a * noise.accel / std::sqrt(h);
      sj.p += sj.v * h + 0.5 * acc * h * h;
      sj.v += acc * h;
    }
    Eigen::Matrix<double, 15, 1> r = Eigen::Matrix<double, 15, 1>::Zero();
    REQUIRE(f.evaluate(si, sj, &r));
    Eigen::Matrix<double, 6, 1> pv;
    pv << r.segment<3>(0), r.segment<3>(6);
    C += pv * pv.transpose() / N;
  }
  MESSAGE("covariance of the whitened [r_p, r_v]:\n" << C);
  CHECK((C.diagonal().array() - 1.0).abs().maxCoeff() < 0.08);
  CHECK((C - Eigen::Matrix<double, 6, 6>(C.diagonal().asDiagonal())).cwiseAbs().maxCoeff() < 0.06);
}

TEST_CASE_TEMPLATE("constant-velocity factor Jacobians match central differences (raw, whitened, raw-pointer)", S, double, float) {
  using Vec15 = Eigen::Matrix<S, 15, 1>;
  using Mat15 = Eigen::Matrix<S, 15, 15>;
  using RowMat15 = Eigen::Matrix<S, 15, 15, Eigen::RowMajor>;
  std::mt19937 rng(5);
  ConstantVelocityNoise<S> noise;
  const S dt = S(0.3);
  const ConstantVelocityFactor<S> f(dt, noise);
  for (int trial = 0; trial < 3; ++trial) {
    // Unrelated states: a large relative rotation (so Jr^-1, Jl^-1 are far from I) and a large e_p, e_v.
    const NavState<S> si = some_state<S>(rng), sj = some_state<S>(rng);
    Vec15 e = Vec15::Zero();
    Mat15 Ji, Jj;
    REQUIRE(f.evaluate_raw(si, sj, &e, &Ji, &Jj));
    CHECK(e.template segment<3>(3).norm() > S(0.3));
    auto raw = [&](bool wrt_i) {
      return [&, wrt_i](const Vec15& dp, const Vec15& dm) {
        Vec15 a = Vec15::Zero(), b = Vec15::Zero();
        f.evaluate_raw(wrt_i ? si.plus(dp) : si, wrt_i ? sj : sj.plus(dp), &a, nullptr, nullptr);
        f.evaluate_raw(wrt_i ? si.plus(dm) : si, wrt_i ? sj : sj.plus(dm), &b, nullptr, nullptr);
        return Vec15(a - b);
      };
    };
    const S ei = jacobian_error(Ji, numeric_jacobian<15, 15, S>(raw(true)));
    const S ej = jacobian_error(Jj, numeric_jacobian<15, 15, S>(raw(false)));
    MESSAGE("J_i error " << ei << ", J_j error " << ej << " (tolerance " << jacobian_tolerance<S>() << ")");
    CHECK(ei < jacobian_tolerance<S>());
    CHECK(ej < jacobian_tolerance<S>());

    // Whitened, through the raw-pointer API the solver calls (row-major Jacobians); compared relative to the
    // whitening's scale, as W's entries reach 1 / sigma_b = 1e3.
    std::array<S, 16> xi, xj;
    si.to_ambient(xi.data());
    sj.to_ambient(xj.data());
    const S* blocks[2] = {xi.data(), xj.data()};
    RowMat15 Jwi, Jwj;
    S* jac[2] = {Jwi.data(), Jwj.data()};
    Vec15 r = Vec15::Zero();
    REQUIRE(f.evaluate(blocks, r.data(), jac));
    const Mat15 W = f.sqrt_information();
    CHECK((r - W * e).norm() <= S(10) * std::numeric_limits<S>::epsilon() * (W * e).norm());
    auto whitened = [&](bool wrt_i) {
      return [&, wrt_i](const Vec15& dp, const Vec15& dm) {
        Vec15 a = Vec15::Zero(), b = Vec15::Zero();
        f.evaluate(wrt_i ? si.plus(dp) : si, wrt_i ? sj : sj.plus(dp), &a);
        f.evaluate(wrt_i ? si.plus(dm) : si, wrt_i ? sj : sj.plus(dm), &b);
        return Vec15(a - b);
      };
    };
    const S scale = W.cwiseAbs().maxCoeff();
    CHECK(jacobian_error(Mat15(Jwi / scale), Mat15(numeric_jacobian<15, 15, S>(whitened(true)) / scale)) < jacobian_tolerance<S>());
    CHECK(jacobian_error(Mat15(Jwj / scale), Mat15(numeric_jacobian<15, 15, S>(whitened(false)) / scale)) < jacobian_tolerance<S>());
  }
}

TEST_CASE("constant-velocity factor: non-positive dt or noise is reported invalid instead of producing inf") {
  ConstantVelocityNoise<double> noise;
  NavState<double> x;
  Eigen::Matrix<double, 15, 1> r = Eigen::Matrix<double, 15, 1>::Zero();
  CHECK_FALSE(ConstantVelocityFactor<double>(0.0, noise).evaluate(x, x, &r));
  CHECK_FALSE(ConstantVelocityFactor<double>(-0.1, noise).valid());
  CHECK_FALSE(ConstantVelocityFactor<double>(std::nan(""), noise).valid());
  noise.accel = 0;
  CHECK_FALSE(ConstantVelocityFactor<double>(0.1, noise).valid());
  noise.accel = 1;
  noise.gyro = 0;
  CHECK_FALSE(ConstantVelocityFactor<double>(0.1, noise).valid());
}
