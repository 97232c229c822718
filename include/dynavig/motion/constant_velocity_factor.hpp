#pragma once
// Constant-velocity motion factor between two navigation states i, j (dt = t_j - t_i > 0): the estimator's
// motion model without an IMU (issue 8, "no IMU" ablation), in the IMU factor's place.
//
// Translation: white-noise acceleration (continuous-time q_a^2, m^2 s^-3) on each N axis, whose exact
// discretisation over dt (Bar-Shalom et al., "Estimation with Applications to Tracking and Navigation",
// §6.2.2, eq. 6.2.2-12) gives, per axis,
//   [p_j; v_j] = [p_i + v_i dt; v_i] + w,   Cov(w) = q_a^2 [dt^3/3, dt^2/2; dt^2/2, dt]
// (marginal sigmas q_a dt^1.5 / sqrt 3 on position, q_a sqrt dt on velocity, correlated by sqrt 3 / 2; the
// full 2 x 2 covariance is whitened, not only its diagonal).
// Rotation: a random walk, Log(R_i^T R_j) ~ N(0, q_w^2 dt I) (q_w: rad / sqrt s).
// Biases: not measured without an IMU; they are tied, b_j - b_i ~ N(0, sigma_b^2 I), so they stay at the
// first state's prior value (zero) and the normal equations stay regular.
//
// Residual, ordered like the NavState tangent [p, R, v, bg, ba] (DESIGN §3):
//   e = [p_j - p_i - v_i dt, Log(R_i^T R_j), v_j - v_i, bg_j - bg_i, ba_j - ba_i],   r = W e,
// W = [L^-1 (x) I3 on (p, v)] with L L^T = the 2 x 2 covariance above, 1 / (q_w sqrt dt) on R, 1 / sigma_b on
// the biases. Jacobians w.r.t. the tangents [dp, dphi, dv, dbg, dba] (p + dp, R Exp(dphi), v + dv):
//   d e_p: -I (dp_i), -dt I (dv_i), I (dp_j);   d e_v: -I (dv_i), I (dv_j);
//   d e_R: -Jl^-1(e_R) (dphi_i), Jr^-1(e_R) (dphi_j)   (Solà et al., A micro Lie theory, eq. 157-158);
//   d e_b: -I (i), I (j);   each then multiplied by W.
// Satisfies the solver's residual concept (two blocks of ambient 16 / tangent 15; wrap in
// imu::SplitNavState for [pose, speed-bias] block pairs) without including it. Eigen only, no exceptions.

#include <Eigen/Core>

#include <array>
#include <cmath>

#include "dynavig/imu/nav_state.hpp"

namespace dynavig::motion {

template <typename Scalar_>
struct ConstantVelocityNoise {
  using Scalar = Scalar_;
  Scalar accel = Scalar(1.0);    // q_a, m / s^1.5 (white-noise acceleration density)
  Scalar gyro = Scalar(0.1);     // q_w, rad / s^0.5 (rotation random walk)
  Scalar bias = Scalar(1e-3);    // sigma_b per factor (rad/s and m/s^2), only keeps the unmeasured biases put
};

template <typename Scalar_>
class ConstantVelocityFactor {
 public:
  using Scalar = Scalar_;
  static constexpr int kNumResiduals = 15;
  static constexpr std::array<int, 2> kAmbientSizes = {16, 16};
  static constexpr std::array<int, 2> kTangentSizes = {15, 15};
  using State = NavState<Scalar>;
  using Vector3 = Eigen::Matrix<Scalar, 3, 1>;
  using Matrix3 = Eigen::Matrix<Scalar, 3, 3>;
  using Vector15 = Eigen::Matrix<Scalar, 15, 1>;
  using Matrix15 = Eigen::Matrix<Scalar, 15, 15>;
  static constexpr int kP = State::kP, kR = State::kR, kV = State::kV, kBg = State::kBg, kBa = State::kBa;

  // dt > 0 and positive, finite noise densities; otherwise valid() is false and evaluate() fails.
  ConstantVelocityFactor(Scalar dt, const ConstantVelocityNoise<Scalar>& noise) : dt_(dt) {
    valid_ = dt > Scalar(0) && noise.accel > Scalar(0) && noise.gyro > Scalar(0) && noise.bias > Scalar(0) &&
             std::isfinite(double(dt)) && std::isfinite(double(noise.accel)) && std::isfinite(double(noise.gyro)) &&
             std::isfinite(double(noise.bias));
    W_.setZero();
    if (!valid_) return;
    // Cholesky of q_a^2 [dt^3/3, dt^2/2; dt^2/2, dt]: L = q_a [a, 0; b, c], a = sqrt(dt^3 / 3),
    // b = sqrt(3 dt) / 2, c = sqrt(dt) / 2; L^-1 = [1/a, 0; -b/(a c), 1/c] / q_a.
    using std::sqrt;
    const Scalar a = sqrt(dt * dt * dt / Scalar(3)), b = sqrt(Scalar(3) * dt) / Scalar(2), c = sqrt(dt) / Scalar(2);
    const Scalar w_pp = Scalar(1) / (noise.accel * a), w_vp = -b / (a * c * noise.accel), w_vv = Scalar(1) / (noise.accel * c);
    const Matrix3 I = Matrix3::Identity();
    W_.template block<3, 3>(kP, kP) = w_pp * I;
    W_.template block<3, 3>(kV, kP) = w_vp * I;
    W_.template block<3, 3>(kV, kV) = w_vv * I;
    W_.template block<3, 3>(kR, kR) = I / (noise.gyro * sqrt(dt));
    W_.template block<6, 6>(kBg, kBg) = Eigen::Matrix<Scalar, 6, 6>::Identity() / noise.bias;
  }

  // Unwhitened error e (see the top) and its Jacobians; any output may be null.
  bool evaluate_raw(const State& si, const State& sj, Vector15* e, Matrix15* J_i, Matrix15* J_j) const {
    if (!valid_) return false;
    Matrix3 Jr_inv, Jl_inv_neg;
    const Vector3 e_R = sj.R.minus(si.R, J_j ? &Jr_inv : nullptr, J_i ? &Jl_inv_neg : nullptr);
    if (e) {
      e->template segment<3>(kP) = sj.p - si.p - si.v * dt_;
      e->template segment<3>(kR) = e_R;
      e->template segment<3>(kV) = sj.v - si.v;
      e->template segment<3>(kBg) = sj.bg - si.bg;
      e->template segment<3>(kBa) = sj.ba - si.ba;
    }
    const Matrix3 I = Matrix3::Identity();
    if (J_i) {
      J_i->setZero();
      J_i->template block<3, 3>(kP, kP) = -I;
      J_i->template block<3, 3>(kP, kV) = -dt_ * I;
      J_i->template block<3, 3>(kR, kR) = Jl_inv_neg;
      J_i->template block<3, 3>(kV, kV) = -I;
      J_i->template block<6, 6>(kBg, kBg) = -Eigen::Matrix<Scalar, 6, 6>::Identity();
    }
    if (J_j) {
      J_j->setZero();
      J_j->template block<3, 3>(kP, kP) = I;
      J_j->template block<3, 3>(kR, kR) = Jr_inv;
      J_j->template block<3, 3>(kV, kV) = I;
      J_j->template block<6, 6>(kBg, kBg) = Eigen::Matrix<Scalar, 6, 6>::Identity();
    }
    return true;
  }

  // Whitened residual r = W e and Jacobians W de/dx.
  bool evaluate(const State& si, const State& sj, Vector15* r, Matrix15* J_i = nullptr, Matrix15* J_j = nullptr) const {
    Vector15 e;
    if (!evaluate_raw(si, sj, &e, J_i, J_j)) return false;
    if (r) *r = W_ * e;
    if (J_i) *J_i = W_ * *J_i;
    if (J_j) *J_j = W_ * *J_j;
    return true;
  }

  bool evaluate(const Scalar* const* blocks, Scalar* residual, Scalar* const* jacobians) const {
    return evaluate_state_pair(*this, blocks, residual, jacobians);
  }

  // The constant-velocity prediction of state j from state i (mean of the model): p + v dt, R, v, biases.
  static State predict(const State& si, Scalar dt) {
    State s = si;
    s.p = si.p + si.v * dt;
    return s;
  }

  Scalar dt() const { return dt_; }
  const Matrix15& sqrt_information() const { return W_; }
  bool valid() const { return valid_; }

 private:
  Scalar dt_;
  Matrix15 W_;
  bool valid_ = false;
};

}  // namespace dynavig::motion
