#pragma once
// On-manifold IMU preintegration (Forster, Carlone, Dellaert, Scaramuzza, "On-Manifold Preintegration for
// Real-Time Visual-Inertial Odometry", IEEE T-RO 2017; equations cited as [F eq. N]).
//
// Between states i and j the preintegrated deltas, expressed in B_i and independent of the states, are
//   dR_ij = prod_k Exp((w_k - bg) dt_k),  dv_ij = sum_k dR_ik (a_k - ba) dt_k,
//   dp_ij = sum_k [dv_ik dt_k + 1/2 dR_ik (a_k - ba) dt_k^2]                     [F eq. 35]
// so that R_j = R_i dR_ij, v_j = v_i + g dt_ij + R_i dv_ij, p_j = p_i + v_i dt_ij + 1/2 g dt_ij^2 + R_i dp_ij.
//
// Error state x = [dphi, dv, dp] (9, order R-v-p as in Forster and in the window files §3.4), with
// dR_true = dR Exp(dphi), dv_true = dv + dv_err, dp_true = dp + dp_err. One step is linearised as
//   x_{k+1} = F x_k + B db + G n,    db = [dbg, dba],  n = [n_g, n_a] with Cov(n) = diag(sg^2, sa^2)/dt,
// and because the noise enters exactly as a one-step bias change, G = -B. Then
//   covariance   P_{k+1} = F P F^T + G Q G^T  (+ s_int^2 dt I on the p block)        [F eq. 62-63]
//   bias Jacobian J_{k+1} = F J_k + B  (J = d[dphi, dv, dp] / d[bg, ba], 9 x 6)      [F eq. 69, App. B]
// and the first-order bias correction is
//   dR(b) = dR Exp(J_Rg dbg), dv(b) = dv + J_vg dbg + J_va dba, dp(b) = dp + J_pg dbg + J_pa dba  [F eq. 44]
//
// Two integration schemes (Options::scheme):
// * kMidpoint (default): between consecutive samples (w0, a0), (w1, a1), dt = t1 - t0:
//     w = (w0 + w1)/2 - bg, E = Exp(w dt), dR1 = dR0 E,
//     f = 1/2 (dR0 (a0 - ba) + dR1 (a1 - ba)),  dp += dv dt + 1/2 f dt^2,  dv += f dt.
//   Global error O(dt^2) (the bound is derived in tests/imu/test_preintegration.cpp). Linearisation, with
//   A0 = [a0 - ba]x, A1 = [a1 - ba]x, Jr = Jr(w dt):
//     F_RR = E^T, F_vR = -1/2 (dR0 A0 + dR1 A1 E^T) dt, F_pR = 1/2 F_vR dt, F_pv = I dt,
//     B_Rg = -Jr dt, B_vg = 1/2 dR1 A1 Jr dt^2, B_pg = 1/2 B_vg dt,
//     B_va = -1/2 (dR0 + dR1) dt, B_pa = 1/2 B_va dt.
//   Noise: consecutive intervals share a sample, and the telescoped sum carries each sample's noise once
//   (up to the half-weight end samples, an O(1/n) effect), so each interval is given one sample's noise,
//   variance sigma^2/dt, mapped by G = -B. The Monte Carlo test checks this model.
// * kSampleHold: each sample is held constant for a fixed period h (Options::sample_period), centred on its
//   time stamp; Forster's discrete form, exactly the window files' §3.4:
//     F_RR = E^T, F_vR = -dR A h, F_pR = -1/2 dR A h^2, F_pv = I h; B_Rg = -Jr h, B_va = -dR h, B_pa = -1/2 dR h^2.
// Options::integration_sigma adds s_int^2 dt I to the position block each step (GTSAM's
// integrationCovariance), for the window files; 0 by default.
//
// Re-integration: the steps are stored; relinearise(bg, ba) re-integrates at a new linearisation bias, and
// relinearise_if_needed() does so only when the bias has moved beyond Options' thresholds, beyond which the
// first-order correction's second-order error (bounded in the tests) is no longer negligible.
//
// No exceptions, no RTTI; std::vector holds the steps (its growth is the only allocation).

#include <Eigen/Core>

#include <cmath>
#include <iterator>
#include <vector>

#include "dynavig/imu/imu_types.hpp"
#include "dynavig/imu/nav_state.hpp"
#include "dynavig/lie/so3.hpp"

namespace dynavig::imu {

enum class IntegrationScheme { kMidpoint, kSampleHold };

template <typename Scalar>
struct PreintegrationOptions {
  IntegrationScheme scheme = IntegrationScheme::kMidpoint;
  Scalar sample_period = Scalar(0.01);      // s; the hold period h of kSampleHold
  Scalar integration_sigma = Scalar(0);     // m/s/sqrt(Hz); adds sigma^2 dt I to the position block
  Scalar gyro_bias_threshold = Scalar(0.01);  // rad/s; relinearise_if_needed beyond |bg - bg_lin|
  Scalar accel_bias_threshold = Scalar(0.2);  // m/s^2; relinearise_if_needed beyond |ba - ba_lin|
};

template <typename Scalar>
class Preintegration {
 public:
  using Vector3 = Eigen::Matrix<Scalar, 3, 1>;
  using Matrix3 = Eigen::Matrix<Scalar, 3, 3>;
  using Matrix9 = Eigen::Matrix<Scalar, 9, 9>;
  using Matrix96 = Eigen::Matrix<Scalar, 9, 6>;
  using Options = PreintegrationOptions<Scalar>;
  static constexpr int kR = 0, kV = 3, kP = 6;  // error-state offsets (R-v-p)

  Preintegration() { reset(); }
  Preintegration(const Vector3& bg_lin, const Vector3& ba_lin, const ImuNoise<Scalar>& noise,
                 const Options& options = Options())
      : bg_lin_(bg_lin), ba_lin_(ba_lin), noise_(noise), options_(options) {
    reset();
  }

  // Midpoint step between two samples (kMidpoint). Ignores dt <= 0.
  void integrate_midpoint(const Vector3& w0, const Vector3& a0, const Vector3& w1, const Vector3& a1,
                          const Scalar& dt) {
    if (!(dt > Scalar(0))) return;
    steps_.push_back(Step{w0, a0, w1, a1, dt, false});
    apply(steps_.back());
  }

  // One sample held constant for h (kSampleHold). Ignores h <= 0.
  void integrate_hold(const Vector3& w, const Vector3& a, const Scalar& h) {
    if (!(h > Scalar(0))) return;
    steps_.push_back(Step{w, a, w, a, h, true});
    apply(steps_.back());
  }

  // Integrates a time-ordered sample stream over [t_i, t_j] with the configured scheme.
  // kMidpoint: the samples must bracket the interval (first.t <= t_i, last.t >= t_j); the end points are
  //   linearly interpolated. kSampleHold: the samples with t_i < t < t_j, each held for sample_period.
  // Returns false (and integrates nothing) when the samples do not cover the interval.
  template <typename SampleRange>
  bool integrate_interval(const SampleRange& samples, double t_i, double t_j) {
    if (!(t_j > t_i)) return false;
    if (options_.scheme == IntegrationScheme::kSampleHold) {
      bool any = false;
      for (const auto& s : samples) {
        if (s.t > t_i && s.t < t_j) {
          integrate_hold(s.gyro, s.acc, options_.sample_period);
          any = true;
        }
      }
      return any;
    }
    const auto begin = std::begin(samples), end = std::end(samples);
    if (begin == end || begin->t > t_i) return false;
    auto prev = begin;
    bool covered = false;
    for (auto it = std::next(begin); it != end; prev = it, ++it) {
      const double t0 = prev->t, t1 = it->t;
      if (t1 <= t_i) continue;
      if (t0 >= t_j) break;
      if (!(t1 > t0)) continue;
      const double s0 = t0 < t_i ? t_i : t0, s1 = t1 > t_j ? t_j : t1;
      const Scalar u0 = Scalar((s0 - t0) / (t1 - t0)), u1 = Scalar((s1 - t0) / (t1 - t0));
      const Vector3 w0 = prev->gyro + u0 * (it->gyro - prev->gyro), a0 = prev->acc + u0 * (it->acc - prev->acc);
      const Vector3 w1 = prev->gyro + u1 * (it->gyro - prev->gyro), a1 = prev->acc + u1 * (it->acc - prev->acc);
      integrate_midpoint(w0, a0, w1, a1, Scalar(s1 - s0));
      if (t1 >= t_j) covered = true;
    }
    return covered;
  }

  // Re-integrates all stored steps at a new linearisation bias.
  void relinearise(const Vector3& bg_lin, const Vector3& ba_lin) {
    bg_lin_ = bg_lin;
    ba_lin_ = ba_lin;
    reset_deltas();
    for (const Step& s : steps_) apply(s);
  }

  // Re-integrates when |bg - bg_lin| or |ba - ba_lin| exceeds its threshold; returns whether it did.
  bool relinearise_if_needed(const Vector3& bg, const Vector3& ba) {
    if ((bg - bg_lin_).norm() > options_.gyro_bias_threshold || (ba - ba_lin_).norm() > options_.accel_bias_threshold) {
      relinearise(bg, ba);
      return true;
    }
    return false;
  }

  void reset() {
    steps_.clear();
    reset_deltas();
  }

  // Deltas at the linearisation bias.
  const SO3<Scalar>& delta_R() const { return dR_; }
  const Vector3& delta_v() const { return dv_; }
  const Vector3& delta_p() const { return dp_; }
  Scalar delta_t() const { return dt_; }
  // Covariance of [dphi, dv, dp] (R-v-p order) and bias Jacobian d[dphi, dv, dp]/d[bg, ba].
  const Matrix9& covariance() const { return P_; }
  const Matrix96& bias_jacobian() const { return J_; }
  Matrix3 J_R_bg() const { return J_.template block<3, 3>(kR, 0); }
  Matrix3 J_v_bg() const { return J_.template block<3, 3>(kV, 0); }
  Matrix3 J_v_ba() const { return J_.template block<3, 3>(kV, 3); }
  Matrix3 J_p_bg() const { return J_.template block<3, 3>(kP, 0); }
  Matrix3 J_p_ba() const { return J_.template block<3, 3>(kP, 3); }
  const Vector3& bg_lin() const { return bg_lin_; }
  const Vector3& ba_lin() const { return ba_lin_; }
  const ImuNoise<Scalar>& noise() const { return noise_; }
  const Options& options() const { return options_; }

  // First-order bias-corrected deltas at bias (bg, ba) [F eq. 44].
  SO3<Scalar> corrected_R(const Vector3& bg) const { return dR_.plus(J_R_bg() * (bg - bg_lin_)); }
  Vector3 corrected_v(const Vector3& bg, const Vector3& ba) const {
    return dv_ + J_v_bg() * (bg - bg_lin_) + J_v_ba() * (ba - ba_lin_);
  }
  Vector3 corrected_p(const Vector3& bg, const Vector3& ba) const {
    return dp_ + J_p_bg() * (bg - bg_lin_) + J_p_ba() * (ba - ba_lin_);
  }

  // Strapdown prediction of state j from state i with the bias-corrected deltas (biases carried over).
  NavState<Scalar> predict(const NavState<Scalar>& i, const Vector3& gravity = default_gravity<Scalar>()) const {
    NavState<Scalar> j;
    const Scalar T = dt_;
    j.R = i.R * corrected_R(i.bg);
    j.v = i.v + gravity * T + i.R * corrected_v(i.bg, i.ba);
    j.p = i.p + i.v * T + Scalar(0.5) * gravity * T * T + i.R * corrected_p(i.bg, i.ba);
    j.bg = i.bg;
    j.ba = i.ba;
    return j;
  }

  // d predict(i).p / d i on i's tangent [dp, dphi, v, bg, ba] (NavState order, right-perturbed R): maps a
  // covariance of state i to one of the predicted position (the GNSS gate, system/estimator.hpp).
  Eigen::Matrix<Scalar, 3, 15> predicted_position_jacobian(const NavState<Scalar>& i) const {
    Eigen::Matrix<Scalar, 3, 15> J = Eigen::Matrix<Scalar, 3, 15>::Zero();
    const Matrix3 R = i.R.matrix();
    J.template block<3, 3>(0, NavState<Scalar>::kP).setIdentity();
    J.template block<3, 3>(0, NavState<Scalar>::kR) = -R * SO3<Scalar>::hat(corrected_p(i.bg, i.ba));
    J.template block<3, 3>(0, NavState<Scalar>::kV) = dt_ * Matrix3::Identity();
    J.template block<3, 3>(0, NavState<Scalar>::kBg) = R * J_p_bg();
    J.template block<3, 3>(0, NavState<Scalar>::kBa) = R * J_p_ba();
    return J;
  }

 private:
  struct Step {
    Vector3 w0, a0, w1, a1;
    Scalar dt;
    bool hold;
  };

  void reset_deltas() {
    dR_ = SO3<Scalar>();
    dv_.setZero();
    dp_.setZero();
    dt_ = Scalar(0);
    P_.setZero();
    J_.setZero();
  }

  void apply(const Step& s) {
    const Scalar dt = s.dt, dt2 = dt * dt;
    const Matrix3 I = Matrix3::Identity();
    const Matrix3 R0 = dR_.matrix();
    const Vector3 w = (s.hold ? s.w0 : Vector3(Scalar(0.5) * (s.w0 + s.w1))) - bg_lin_;
    Matrix3 Jr;
    const SO3<Scalar> E = SO3<Scalar>::exp(w * dt, &Jr);
    const Matrix3 Et = E.matrix().transpose();
    const SO3<Scalar> dR1 = dR_ * E;
    const Matrix3 R1 = dR1.matrix();
    const Vector3 a0 = s.a0 - ba_lin_;
    const Matrix3 A0 = SO3<Scalar>::hat(a0);

    Matrix9 F = Matrix9::Identity();
    Matrix96 B = Matrix96::Zero();
    F.template block<3, 3>(kR, kR) = Et;
    F.template block<3, 3>(kP, kV) = I * dt;
    B.template block<3, 3>(kR, 0) = -Jr * dt;
    Vector3 f;
    if (s.hold) {
      f = R0 * a0;
      F.template block<3, 3>(kV, kR) = -R0 * A0 * dt;
      F.template block<3, 3>(kP, kR) = Scalar(-0.5) * R0 * A0 * dt2;
      B.template block<3, 3>(kV, 3) = -R0 * dt;
      B.template block<3, 3>(kP, 3) = Scalar(-0.5) * R0 * dt2;
    } else {
      const Vector3 a1 = s.a1 - ba_lin_;
      const Matrix3 A1 = SO3<Scalar>::hat(a1);
      f = Scalar(0.5) * (R0 * a0 + R1 * a1);
      const Matrix3 F_vR = Scalar(-0.5) * (R0 * A0 + R1 * A1 * Et) * dt;
      F.template block<3, 3>(kV, kR) = F_vR;
      F.template block<3, 3>(kP, kR) = Scalar(0.5) * F_vR * dt;
      const Matrix3 B_vg = Scalar(0.5) * R1 * A1 * Jr * dt2;
      B.template block<3, 3>(kV, 0) = B_vg;
      B.template block<3, 3>(kP, 0) = Scalar(0.5) * B_vg * dt;
      const Matrix3 B_va = Scalar(-0.5) * (R0 + R1) * dt;
      B.template block<3, 3>(kV, 3) = B_va;
      B.template block<3, 3>(kP, 3) = Scalar(0.5) * B_va * dt;
    }

    // Covariance with G = -B and Q = diag(sg^2 I, sa^2 I) / dt.
    Eigen::Matrix<Scalar, 6, 1> q;
    const Scalar qg = noise_.gyro_noise * noise_.gyro_noise / dt;
    const Scalar qa = noise_.accel_noise * noise_.accel_noise / dt;
    q << qg, qg, qg, qa, qa, qa;
    P_ = F * P_ * F.transpose() + B * q.asDiagonal() * B.transpose();
    if (options_.integration_sigma > Scalar(0)) {
      P_.template block<3, 3>(kP, kP) += options_.integration_sigma * options_.integration_sigma * dt * I;
    }
    J_ = F * J_ + B;

    dp_ += dv_ * dt + Scalar(0.5) * f * dt2;
    dv_ += f * dt;
    dR_ = dR1;
    dt_ += dt;
  }

  Vector3 bg_lin_ = Vector3::Zero();
  Vector3 ba_lin_ = Vector3::Zero();
  ImuNoise<Scalar> noise_;
  Options options_;
  std::vector<Step> steps_;
  SO3<Scalar> dR_;
  Vector3 dv_ = Vector3::Zero();
  Vector3 dp_ = Vector3::Zero();
  Scalar dt_ = Scalar(0);
  Matrix9 P_ = Matrix9::Zero();
  Matrix96 J_ = Matrix96::Zero();
};

}  // namespace dynavig::imu
