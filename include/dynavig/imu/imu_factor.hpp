#pragma once
// IMU factor between navigation states i and j (DESIGN §4), Forster et al. T-RO 2017 [F].
//
// Residual (15), ordered like the NavState tangent [p, R, v, bg, ba]:
//   r_p  = R_i^T (p_j - p_i - v_i dt - 1/2 g dt^2) - dp(b_i)          [F eq. 45]
//   r_R  = Log( dR(bg_i)^T R_i^T R_j ),  dR(bg_i) = dR Exp(J_Rg (bg_i - bg_lin))
//   r_v  = R_i^T (v_j - v_i - g dt) - dv(b_i)
//   r_bg = bg_j - bg_i,   r_ba = ba_j - ba_i                          (bias random walk)
// with the first-order bias-corrected deltas of Preintegration (only the biases of state i enter).
// Covariance: the preintegrated 9 x 9 [R, v, p] covariance, permuted into [p, R, v], block-diagonal with
// the random-walk covariance diag(sigma_bgw^2 dt I, sigma_baw^2 dt I) (the two factors of the window files
// §3.4 + §3.5 in one). The whitened residual is L^-1 r with Sigma = L L^T (Cholesky), so that
// 0.5 |L^-1 r|^2 = 0.5 r^T Sigma^-1 r.
//
// Jacobians w.r.t. the tangents [dp, dphi, dv, dbg, dba] of i and j (right perturbations, p + dp):
//   d r_p/d dp_i = -R_i^T,  d r_p/d dphi_i = [R_i^T (p_j - p_i - v_i dt - 1/2 g dt^2)]x,
//   d r_p/d dv_i = -R_i^T dt,  d r_p/d dbg_i = -J_pg,  d r_p/d dba_i = -J_pa,  d r_p/d dp_j = R_i^T
//   d r_R/d dphi_i = -Jr^-1(r_R) R_j^T R_i,  d r_R/d dphi_j = Jr^-1(r_R),
//   d r_R/d dbg_i = -Jr^-1(r_R) Exp(r_R)^T Jr(J_Rg dbg) J_Rg                        [F eq. 47-49, App. C]
//   d r_v/d dphi_i = [R_i^T (v_j - v_i - g dt)]x,  d r_v/d dv_i = -R_i^T,  d r_v/d dv_j = R_i^T,
//   d r_v/d dbg_i = -J_vg,  d r_v/d dba_i = -J_va,  d r_b/d db_i = -I,  d r_b/d db_j = I.
//
// Satisfies the solver's residual concept (include/dynavig/solver/residual.hpp) without including it:
// two blocks of ambient 16 / tangent 15, whitened residual, row-major 15 x 15 tangent Jacobians.

#include <Eigen/Cholesky>
#include <Eigen/Core>

#include <array>

#include "dynavig/imu/nav_state.hpp"
#include "dynavig/imu/preintegration.hpp"

namespace dynavig::imu {

template <typename Scalar_>
class ImuFactor {
 public:
  using Scalar = Scalar_;
  static constexpr int kNumResiduals = 15;
  static constexpr std::array<int, 2> kAmbientSizes = {16, 16};
  static constexpr std::array<int, 2> kTangentSizes = {15, 15};
  using Vector3 = Eigen::Matrix<Scalar, 3, 1>;
  using Matrix3 = Eigen::Matrix<Scalar, 3, 3>;
  using Vector15 = Eigen::Matrix<Scalar, 15, 1>;
  using Matrix15 = Eigen::Matrix<Scalar, 15, 15>;
  using State = NavState<Scalar>;
  static constexpr int kP = 0, kR = 3, kV = 6, kBg = 9, kBa = 12;

  ImuFactor(const Preintegration<Scalar>& pim, const Vector3& gravity = default_gravity<Scalar>())
      : pim_(pim), gravity_(gravity) {
    covariance_.setZero();
    // Permute [R, v, p] -> [p, R, v].
    const int from[3] = {Preintegration<Scalar>::kP, Preintegration<Scalar>::kR, Preintegration<Scalar>::kV};
    for (int a = 0; a < 3; ++a)
      for (int b = 0; b < 3; ++b)
        covariance_.template block<3, 3>(3 * a, 3 * b) = pim.covariance().template block<3, 3>(from[a], from[b]);
    const Scalar T = pim.delta_t();
    const ImuNoise<Scalar>& n = pim.noise();
    covariance_.template block<3, 3>(kBg, kBg) = Matrix3::Identity() * n.gyro_bias_walk * n.gyro_bias_walk * T;
    covariance_.template block<3, 3>(kBa, kBa) = Matrix3::Identity() * n.accel_bias_walk * n.accel_bias_walk * T;
    const Eigen::LLT<Matrix15> llt(covariance_);
    valid_ = llt.info() == Eigen::Success && T > Scalar(0);
    if (valid_) {
      sqrt_information_ = llt.matrixL().solve(Matrix15::Identity());
    } else {
      sqrt_information_.setZero();
    }
  }

  // Typed API: unwhitened residual r and its Jacobians (any of them may be null). Returns false when the
  // covariance is not positive definite (e.g. zero noise) and so no whitening exists; r and J are still filled.
  bool evaluate_raw(const State& si, const State& sj, Vector15* r, Matrix15* J_i, Matrix15* J_j) const {
    const Scalar T = pim_.delta_t();
    const Matrix3 RiT = si.R.matrix().transpose();
    const Vector3 dbg = si.bg - pim_.bg_lin();
    const Vector3 phi_corr = pim_.J_R_bg() * dbg;
    const SO3<Scalar> dR_c = pim_.delta_R().plus(phi_corr);
    const Vector3 dv_c = pim_.corrected_v(si.bg, si.ba);
    const Vector3 dp_c = pim_.corrected_p(si.bg, si.ba);
    const Vector3 p_rel = RiT * (sj.p - si.p - si.v * T - Scalar(0.5) * gravity_ * T * T);
    const Vector3 v_rel = RiT * (sj.v - si.v - gravity_ * T);
    const SO3<Scalar> R_rel = dR_c.inverse() * si.R.inverse() * sj.R;
    const Vector3 r_R = R_rel.log();
    if (r) {
      r->template segment<3>(kP) = p_rel - dp_c;
      r->template segment<3>(kR) = r_R;
      r->template segment<3>(kV) = v_rel - dv_c;
      r->template segment<3>(kBg) = sj.bg - si.bg;
      r->template segment<3>(kBa) = sj.ba - si.ba;
    }
    if (J_i || J_j) {
      const Matrix3 Jr_inv = SO3<Scalar>::right_jacobian_inverse(r_R);
      const Matrix3 I = Matrix3::Identity();
      if (J_i) {
        Matrix15& J = *J_i;
        J.setZero();
        J.template block<3, 3>(kP, kP) = -RiT;
        J.template block<3, 3>(kP, kR) = SO3<Scalar>::hat(p_rel);
        J.template block<3, 3>(kP, kV) = -RiT * T;
        J.template block<3, 3>(kP, kBg) = -pim_.J_p_bg();
        J.template block<3, 3>(kP, kBa) = -pim_.J_p_ba();
        J.template block<3, 3>(kR, kR) = -Jr_inv * (sj.R.matrix().transpose() * si.R.matrix());
        J.template block<3, 3>(kR, kBg) =
            -Jr_inv * R_rel.matrix().transpose() * SO3<Scalar>::right_jacobian(phi_corr) * pim_.J_R_bg();
        J.template block<3, 3>(kV, kR) = SO3<Scalar>::hat(v_rel);
        J.template block<3, 3>(kV, kV) = -RiT;
        J.template block<3, 3>(kV, kBg) = -pim_.J_v_bg();
        J.template block<3, 3>(kV, kBa) = -pim_.J_v_ba();
        J.template block<3, 3>(kBg, kBg) = -I;
        J.template block<3, 3>(kBa, kBa) = -I;
      }
      if (J_j) {
        Matrix15& J = *J_j;
        J.setZero();
        J.template block<3, 3>(kP, kP) = RiT;
        J.template block<3, 3>(kR, kR) = Jr_inv;
        J.template block<3, 3>(kV, kV) = RiT;
        J.template block<3, 3>(kBg, kBg) = I;
        J.template block<3, 3>(kBa, kBa) = I;
      }
    }
    return valid_;
  }

  // Typed API, whitened: r = L^-1 r_raw, J = L^-1 J_raw.
  bool evaluate(const State& si, const State& sj, Vector15* r, Matrix15* J_i = nullptr, Matrix15* J_j = nullptr) const {
    Vector15 r_raw;
    Matrix15 Ji_raw, Jj_raw;
    if (!evaluate_raw(si, sj, &r_raw, J_i ? &Ji_raw : nullptr, J_j ? &Jj_raw : nullptr)) return false;
    if (r) *r = sqrt_information_ * r_raw;
    if (J_i) *J_i = sqrt_information_ * Ji_raw;
    if (J_j) *J_j = sqrt_information_ * Jj_raw;
    return true;
  }

  // The solver's concept: blocks[0], blocks[1] are 16-ambient NavStates; row-major 15 x 15 Jacobians.
  bool evaluate(const Scalar* const* blocks, Scalar* residual, Scalar* const* jacobians) const {
    return evaluate_state_pair(*this, blocks, residual, jacobians);
  }

  // Covariance in residual order [p, R, v, bg, ba], and L^-1.
  const Matrix15& covariance() const { return covariance_; }
  const Matrix15& sqrt_information() const { return sqrt_information_; }
  const Preintegration<Scalar>& preintegration() const { return pim_; }
  bool valid() const { return valid_; }

 private:
  Preintegration<Scalar> pim_;
  Vector3 gravity_;
  Matrix15 covariance_;
  Matrix15 sqrt_information_;
  bool valid_ = false;
};

}  // namespace dynavig::imu
