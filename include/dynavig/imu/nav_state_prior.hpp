#pragma once
// Prior factor on one navigation state: mean (p_, R_, v_, bg_, ba_) and 15 standard deviations s, in the
// decoupled ("Ceres") form of the window files (../shared/data/windows/README.md §3.3):
//   r_p  = R_^T (p - p_) / s_p,   r_R = Log(R_^T R) / s_R,   r_v = (v - v_) / s_v,
//   r_bg = (bg - bg_) / s_bg,     r_ba = (ba - ba_) / s_ba                 (element-wise division by s)
// ordered like the NavState tangent [p, R, v, bg, ba]. PriorForm::kSe3Log is GTSAM's PriorFactor<Pose3> form
// instead: [r_p, r_R] = Log_SE3(T_^-1 T) = [Jl^-1(phi) R_^T (p - p_), phi] with phi = Log(R_^T R) (the
// window files' README §3.3; the two agree to first order, and the files' "Ceres" costs use kDecoupled).
//
// Jacobians w.r.t. the tangent [dp, dphi, dv, dbg, dba] (p + dp, R Exp(dphi), DESIGN §3):
//   kDecoupled: d r_p / d dp = R_^T / s_p,   d r_R / d dphi = Jr^-1(Log(R_^T R)) / s_R   (Solà et al.
//     eq. 148 with R_^T R Exp(dphi) = Exp(r + Jr^-1(r) dphi + ...));
//   kSe3Log: the decoupled update is, to first order, the SE(3) right perturbation tau = [R^T dp, dphi]
//     (T Exp(tau) = (p + R rho + O(2), R Exp(phi))), so d [r_p, r_R] / d [dp, dphi] =
//     Jr^-1(Log(T_^-1 T)) diag(R^T, I) / s   (SE(3) right Jacobian, Solà eq. 179-180);
//   the identity / s for v, bg, ba; 0 elsewhere.
//
// Satisfies the solver's residual concept (include/dynavig/solver/residual.hpp) without including it: one
// block of ambient 16 / tangent 15 (wrap it in SplitNavState for the [pose, speed-bias] block pair).

#include <Eigen/Core>

#include <array>

#include "dynavig/imu/nav_state.hpp"
#include "dynavig/lie/se3.hpp"

namespace dynavig::imu {

enum class PriorForm {
  kDecoupled,  // r_p = R_^T (p - p_), r_R = Log(R_^T R): the window files' "Ceres" form (default)
  kSe3Log,     // [r_p, r_R] = Log_SE3(T_^-1 T): GTSAM's PriorFactor<Pose3>
};

template <typename Scalar_>
class NavStatePrior {
 public:
  using Scalar = Scalar_;
  static constexpr int kNumResiduals = 15;
  static constexpr std::array<int, 1> kAmbientSizes = {16};
  static constexpr std::array<int, 1> kTangentSizes = {15};
  using Vector3 = Eigen::Matrix<Scalar, 3, 1>;
  using Matrix3 = Eigen::Matrix<Scalar, 3, 3>;
  using Vector15 = Eigen::Matrix<Scalar, 15, 1>;
  using Matrix15 = Eigen::Matrix<Scalar, 15, 15>;
  using State = NavState<Scalar>;
  static constexpr int kP = State::kP, kR = State::kR, kV = State::kV, kBg = State::kBg, kBa = State::kBa;

  // sigma: 15 positive standard deviations in tangent order [p, R, v, bg, ba] (m, rad, m/s, rad/s, m/s^2).
  NavStatePrior(const State& mean, const Vector15& sigma, PriorForm form = PriorForm::kDecoupled)
      : mean_(mean), RT_(mean.R.matrix().transpose()), inv_sigma_(sigma.cwiseInverse()), form_(form) {
    valid_ = (sigma.array() > Scalar(0)).all() && inv_sigma_.allFinite();
  }

  // Typed API: whitened residual and Jacobian (either may be null). False for non-positive sigmas.
  bool evaluate(const State& x, Vector15* r, Matrix15* J = nullptr) const {
    if (!valid_) return false;
    const Vector3 r_R = (mean_.R.inverse() * x.R).log();
    const Vector3 t_rel = RT_ * (x.p - mean_.p);  // translation of T_^-1 T
    Eigen::Matrix<Scalar, 6, 1> tau = Eigen::Matrix<Scalar, 6, 1>::Zero();  // [rho, phi] = Log_SE3(T_^-1 T)
    if (form_ == PriorForm::kSe3Log) {
      tau.template head<3>() = SO3<Scalar>::left_jacobian_inverse(r_R) * t_rel;
      tau.template tail<3>() = r_R;
    }
    if (r) {
      Vector15 raw;
      raw.template segment<3>(kP) = form_ == PriorForm::kSe3Log ? Vector3(tau.template head<3>()) : t_rel;
      raw.template segment<3>(kR) = r_R;
      raw.template segment<3>(kV) = x.v - mean_.v;
      raw.template segment<3>(kBg) = x.bg - mean_.bg;
      raw.template segment<3>(kBa) = x.ba - mean_.ba;
      *r = inv_sigma_.cwiseProduct(raw);
    }
    if (J) {
      J->setIdentity();
      if (form_ == PriorForm::kSe3Log) {
        Eigen::Matrix<Scalar, 6, 6> to_se3 = Eigen::Matrix<Scalar, 6, 6>::Identity();
        to_se3.template topLeftCorner<3, 3>() = x.R.matrix().transpose();
        J->template topLeftCorner<6, 6>() = SE3<Scalar>::right_jacobian_inverse(tau) * to_se3;
      } else {
        J->template block<3, 3>(kP, kP) = RT_;
        J->template block<3, 3>(kR, kR) = SO3<Scalar>::right_jacobian_inverse(r_R);
      }
      *J = inv_sigma_.asDiagonal() * (*J);
    }
    return true;
  }

  bool evaluate(const Scalar* const* blocks, Scalar* residual, Scalar* const* jacobians) const {
    return evaluate_state<kNumResiduals>(*this, blocks, residual, jacobians);
  }

  const State& mean() const { return mean_; }
  Vector15 sigma() const { return inv_sigma_.cwiseInverse(); }
  PriorForm form() const { return form_; }
  bool valid() const { return valid_; }

 private:
  State mean_;
  Matrix3 RT_;
  Vector15 inv_sigma_;
  PriorForm form_ = PriorForm::kDecoupled;
  bool valid_ = false;
};

}  // namespace dynavig::imu
