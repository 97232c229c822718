#pragma once
// Non-holonomic constraint for a ground vehicle: its body neither slides sideways nor lifts off the road,
// so the velocity in B (x forward, y left, z up, DESIGN §3) has no y and z component:
//   r = [v_B.y / sigma_lateral; v_B.z / sigma_vertical],  v_B = R_NB^T v_N,
// on the navigation state (tangent [dp, dphi, dv, dbg, dba], R <- R Exp(dphi), v <- v + dv). With
// (R Exp(dphi))^T = (I - [dphi]x) R^T to first order:
//   d v_B / d dphi = [v_B]x,   d v_B / d dv = R_NB^T,   zero for the other components.
// It observes the heading of a moving INS through the velocity (a yaw error psi turns v_N's direction in B
// by psi: v_B.y = |v| psi), which GNSS positions alone tell only through the acceleration (Sukkarieh et al.,
// "A high integrity IMU/GPS navigation loop for autonomous land vehicle applications", IEEE TRA 1999; Dissanayake et
// al., "The aiding of a low-cost strapdown inertial measurement unit using vehicle model constraints for land
// vehicle applications", IEEE TRA 2001).
// The sigmas are the constraint's violation, not a sensor's noise: side slip, the IMU's lever arm to the
// rear axle times the yaw rate, and the IMU's mounting misalignment times the speed (KITTI's oxts, drives of
// the tracking benchmark: lateral 0.02-0.12 m/s RMS, vertical 0.03-0.21 m/s RMS while moving faster than 1 m/s).
// A sigma of 0 turns that row off (its residual and Jacobian row are zero).
// Satisfies the solver's residual concept (one block, ambient 16, tangent 15) without including it.

#include <Eigen/Core>

#include <array>
#include <cmath>

#include "dynavig/imu/nav_state.hpp"

namespace dynavig::imu {

template <typename Scalar_>
class NonHolonomicFactor {
 public:
  using Scalar = Scalar_;
  static constexpr int kNumResiduals = 2;
  static constexpr std::array<int, 1> kAmbientSizes = {16};
  static constexpr std::array<int, 1> kTangentSizes = {15};
  using Vector2 = Eigen::Matrix<Scalar, 2, 1>;
  using Vector3 = Eigen::Matrix<Scalar, 3, 1>;
  using Matrix3 = Eigen::Matrix<Scalar, 3, 3>;
  using Matrix2x15 = Eigen::Matrix<Scalar, 2, 15>;
  using State = NavState<Scalar>;

  // sigma_lateral, sigma_vertical: m/s, >= 0 (0: that row off); a negative or non-finite one, or both 0,
  // makes the factor invalid (it refuses to evaluate).
  NonHolonomicFactor(Scalar sigma_lateral, Scalar sigma_vertical)
      : valid_(usable(sigma_lateral) && usable(sigma_vertical) && (sigma_lateral > Scalar(0) || sigma_vertical > Scalar(0))),
        weight_(inverse(sigma_lateral), inverse(sigma_vertical)) {}

  bool valid() const { return valid_; }

  bool evaluate(const State& x, Vector2* r, Matrix2x15* J = nullptr) const {
    if (!valid_) return false;
    const Matrix3 R_BN = x.R.matrix().transpose();
    const Vector3 v_B = R_BN * x.v;
    if (r) *r = weight_.cwiseProduct(v_B.template tail<2>());
    if (J) {
      J->setZero();
      Matrix3 v_B_hat;
      v_B_hat << Scalar(0), -v_B.z(), v_B.y(), v_B.z(), Scalar(0), -v_B.x(), -v_B.y(), v_B.x(), Scalar(0);
      J->template block<2, 3>(0, State::kR) = weight_.asDiagonal() * v_B_hat.template bottomRows<2>();
      J->template block<2, 3>(0, State::kV) = weight_.asDiagonal() * R_BN.template bottomRows<2>();
    }
    return true;
  }

  bool evaluate(const Scalar* const* blocks, Scalar* residual, Scalar* const* jacobians) const {
    return evaluate_state<kNumResiduals>(*this, blocks, residual, jacobians);
  }

 private:
  static bool usable(Scalar sigma) { return std::isfinite(double(sigma)) && sigma >= Scalar(0); }
  static Scalar inverse(Scalar sigma) { return sigma > Scalar(0) ? Scalar(1) / sigma : Scalar(0); }

  bool valid_;
  Vector2 weight_;  // 1 / sigma per row, 0 for a row turned off
};

}  // namespace dynavig::imu
