#pragma once
// Prior on a navigation state's position and heading only: the four directions visual-inertial odometry cannot
// observe (a translation of the whole trajectory and a rotation of it about gravity), so a window without
// absolute measurements can be held in them (gauge fixation; Zhang, Gallego and Scaramuzza, "On the comparison
// of gauge freedom handling in optimization-based visual-inertial state estimation", IEEE RA-L 2018):
//   r_p   = (p - p0) / sigma_p                      (N),
//   r_psi = e_z^T R0 Log(R0^T R) / sigma_psi        (the rotation from R0 to R about N's vertical),
// on the navigation state (tangent [dp, dphi, dv, dbg, dba], p + dp, R Exp(dphi), DESIGN §3). With
// R0^T R Exp(dphi) = Exp(phi + Jr^-1(phi) dphi + ...), phi = Log(R0^T R) (Solà et al. eq. 148):
//   d r_p / d dp = I / sigma_p,   d r_psi / d dphi = e_z^T R0 Jr^-1(phi) / sigma_psi,   zero elsewhere.
// Roll and pitch (observed through gravity), velocity and biases stay free. R0 Log(R0^T R) is the rotation
// vector in N, so r_psi is the heading change to first order: the factor is meant to hold a state at its own
// current estimate, where phi stays small.
// Satisfies the solver's residual concept (one block, ambient 16, tangent 15) without including it.

#include <Eigen/Core>

#include <array>
#include <cmath>

#include "dynavig/imu/nav_state.hpp"

namespace dynavig::imu {

template <typename Scalar_>
class HeadingPositionPrior {
 public:
  using Scalar = Scalar_;
  static constexpr int kNumResiduals = 4;
  static constexpr std::array<int, 1> kAmbientSizes = {16};
  static constexpr std::array<int, 1> kTangentSizes = {15};
  using Vector3 = Eigen::Matrix<Scalar, 3, 1>;
  using Vector4 = Eigen::Matrix<Scalar, 4, 1>;
  using Matrix4x15 = Eigen::Matrix<Scalar, 4, 15>;
  using State = NavState<Scalar>;

  // The prior's mean is x0's position and attitude; sigma_position (m) and sigma_heading (rad) > 0 and finite,
  // else the factor is invalid (it refuses to evaluate).
  HeadingPositionPrior(const State& x0, Scalar sigma_position, Scalar sigma_heading)
      : p0_(x0.p),
        R0_(x0.R),
        up_in_R0_(x0.R.matrix().transpose().col(2)),  // e_z^T R0 = (R0^T e_z)^T
        valid_(positive(sigma_position) && positive(sigma_heading) && x0.p.allFinite() && x0.R.matrix().allFinite()),
        inv_sigma_p_(valid_ ? Scalar(1) / sigma_position : Scalar(0)),
        inv_sigma_psi_(valid_ ? Scalar(1) / sigma_heading : Scalar(0)) {}

  bool valid() const { return valid_; }

  bool evaluate(const State& x, Vector4* r, Matrix4x15* J = nullptr) const {
    if (!valid_) return false;
    const Vector3 phi = (R0_.inverse() * x.R).log();
    if (r) {
      r->template head<3>() = inv_sigma_p_ * (x.p - p0_);
      (*r)(3) = inv_sigma_psi_ * up_in_R0_.dot(phi);
    }
    if (J) {
      J->setZero();
      J->template block<3, 3>(0, State::kP).diagonal().setConstant(inv_sigma_p_);
      J->template block<1, 3>(3, State::kR) = inv_sigma_psi_ * up_in_R0_.transpose() * SO3<Scalar>::right_jacobian_inverse(phi);
    }
    return true;
  }

  bool evaluate(const Scalar* const* blocks, Scalar* residual, Scalar* const* jacobians) const {
    return evaluate_state<kNumResiduals>(*this, blocks, residual, jacobians);
  }

 private:
  static bool positive(Scalar sigma) { return std::isfinite(double(sigma)) && sigma > Scalar(0); }

  Vector3 p0_;
  SO3<Scalar> R0_;
  Vector3 up_in_R0_;
  bool valid_;
  Scalar inv_sigma_p_;
  Scalar inv_sigma_psi_;
};

}  // namespace dynavig::imu
