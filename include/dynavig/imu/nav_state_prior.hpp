#pragma once
// Prior factor on one navigation state: mean (p_, R_, v_, bg_, ba_) and 15 standard deviations s, in the
// decoupled ("Ceres") form of the window files (../shared/data/windows/README.md §3.3):
//   r_p  = R_^T (p - p_) / s_p,   r_R = Log(R_^T R) / s_R,   r_v = (v - v_) / s_v,
//   r_bg = (bg - bg_) / s_bg,     r_ba = (ba - ba_) / s_ba                 (element-wise division by s)
// ordered like the NavState tangent [p, R, v, bg, ba]. (GTSAM's PriorFactor<Pose3> puts Jl^-1(r_R) in front
// of the translation part; the two agree to first order, and the window files' costs use this form.)
//
// Jacobians w.r.t. the tangent [dp, dphi, dv, dbg, dba] (p + dp, R Exp(dphi), DESIGN §3):
//   d r_p / d dp = R_^T / s_p,   d r_R / d dphi = Jr^-1(Log(R_^T R)) / s_R   (Solà et al. eq. 148 with
//   R_^T R Exp(dphi) = Exp(r + Jr^-1(r) dphi + ...)),   and the identity / s for v, bg, ba; 0 elsewhere.
//
// Satisfies the solver's residual concept (include/dynavig/solver/residual.hpp) without including it: one
// block of ambient 16 / tangent 15 (wrap it in SplitNavState for the [pose, speed-bias] block pair).

#include <Eigen/Core>

#include <array>

#include "dynavig/imu/nav_state.hpp"

namespace dynavig::imu {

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
  using RowMatrix15 = Eigen::Matrix<Scalar, 15, 15, Eigen::RowMajor>;
  using State = NavState<Scalar>;
  static constexpr int kP = State::kP, kR = State::kR, kV = State::kV, kBg = State::kBg, kBa = State::kBa;

  // sigma: 15 positive standard deviations in tangent order [p, R, v, bg, ba] (m, rad, m/s, rad/s, m/s^2).
  NavStatePrior(const State& mean, const Vector15& sigma)
      : mean_(mean), RT_(mean.R.matrix().transpose()), inv_sigma_(sigma.cwiseInverse()) {
    valid_ = (sigma.array() > Scalar(0)).all() && inv_sigma_.allFinite();
  }

  // Typed API: whitened residual and Jacobian (either may be null). False for non-positive sigmas.
  bool evaluate(const State& x, Vector15* r, Matrix15* J = nullptr) const {
    if (!valid_) return false;
    const Vector3 r_R = (mean_.R.inverse() * x.R).log();
    if (r) {
      Vector15 raw;
      raw.template segment<3>(kP) = RT_ * (x.p - mean_.p);
      raw.template segment<3>(kR) = r_R;
      raw.template segment<3>(kV) = x.v - mean_.v;
      raw.template segment<3>(kBg) = x.bg - mean_.bg;
      raw.template segment<3>(kBa) = x.ba - mean_.ba;
      *r = inv_sigma_.cwiseProduct(raw);
    }
    if (J) {
      J->setIdentity();
      J->template block<3, 3>(kP, kP) = RT_;
      J->template block<3, 3>(kR, kR) = SO3<Scalar>::right_jacobian_inverse(r_R);
      *J = inv_sigma_.asDiagonal() * (*J);
    }
    return true;
  }

  bool evaluate(const Scalar* const* blocks, Scalar* residual, Scalar* const* jacobians) const {
    const State x = State::from_ambient(blocks[0]);
    const bool want = jacobians && jacobians[0];
    Vector15 r;
    Matrix15 J;
    if (!evaluate(x, &r, want ? &J : nullptr)) return false;
    Eigen::Map<Vector15> r_out(residual);
    r_out = r;
    if (want) {
      Eigen::Map<RowMatrix15> J_out(jacobians[0]);
      J_out = J;
    }
    return true;
  }

  const State& mean() const { return mean_; }
  Vector15 sigma() const { return inv_sigma_.cwiseInverse(); }
  bool valid() const { return valid_; }

 private:
  State mean_;
  Matrix3 RT_;
  Vector15 inv_sigma_;
  bool valid_ = false;
};

}  // namespace dynavig::imu
