#pragma once
// Heading factor: a road vehicle (and a walking person) moves along its heading, its velocity across the
// heading is zero up to slip (the non-holonomic constraint of vehicle models, e.g. Rajamani, "Vehicle
// Dynamics and Control", §2.2 kinematic bicycle model at small slip). With the object pose x = [p_NO, psi]
// and velocity v = [v_psi, v_x, v_y, v_z] (solver::Euclidean<4> each) of keyframe i-1, dt to keyframe i:
//   velocity in N (KinematicFactor): its v is the chord velocity (p_i - p_{i-1}) / dt, whose direction is
//   the heading halfway, a = psi + v_psi dt / 2 (exact for a constant turn):
//     r = (-sin(a) v_x + cos(a) v_y) / sigma,  u = (cos(a) v_x + sin(a) v_y) / sigma,
//     d r / d psi = -u,  d r / d v = [-u dt / 2, -sin(a) / sigma, cos(a) / sigma, 0];
//   velocity in O (CtrvKinematicFactor, which integrates the turn): r = v_y / sigma,
//     d r / d v = [0, 0, 1, 0] / sigma.
// In N the yaw's information grows with the speed squared (d r / d psi = -|v| / sigma along the heading):
// a fast object's heading follows its track, a still one's is left to its motion model, which is what the
// features (yaw is a gauge of the feature factor, the points rotate with it) cannot give.

#include <Eigen/Core>

#include <array>
#include <cmath>

namespace dynavig::object {

template <typename Scalar_>
class HeadingFactor {
 public:
  using Scalar = Scalar_;
  static constexpr int kNumResiduals = 1;
  static constexpr std::array<int, 2> kAmbientSizes = {4, 4};
  static constexpr std::array<int, 2> kTangentSizes = {4, 4};

  // sigma: the velocity across the heading, m/s; velocity_in_object_frame as the kinematic factor has it;
  // dt: to the next keyframe (0 for the newest state).
  HeadingFactor(Scalar sigma, bool velocity_in_object_frame, Scalar dt)
      : inv_sigma_(Scalar(1) / sigma), object_frame_(velocity_in_object_frame), half_dt_(Scalar(0.5) * dt) {}

  bool evaluate(const Scalar* const* blocks, Scalar* residual, Scalar* const* jacobians) const {
    using std::cos;
    using std::sin;
    const Scalar* v = blocks[1];
    const Scalar a = blocks[0][3] + half_dt_ * v[0];
    const Scalar c = cos(a), s = sin(a);
    residual[0] = object_frame_ ? inv_sigma_ * v[2] : inv_sigma_ * (-s * v[1] + c * v[2]);
    if (!jacobians) return true;
    const Scalar u = inv_sigma_ * (c * v[1] + s * v[2]);
    if (jacobians[0]) {
      Eigen::Map<Eigen::Matrix<Scalar, 1, 4>> J(jacobians[0]);
      J.setZero();
      if (!object_frame_) J(3) = -u;
    }
    if (jacobians[1]) {
      Eigen::Map<Eigen::Matrix<Scalar, 1, 4>> J(jacobians[1]);
      J.setZero();
      if (object_frame_) {
        J(2) = inv_sigma_;
      } else {
        J(0) = -u * half_dt_;
        J(1) = -inv_sigma_ * s;
        J(2) = inv_sigma_ * c;
      }
    }
    return true;
  }

 private:
  Scalar inv_sigma_;
  bool object_frame_;
  Scalar half_dt_;
};

}  // namespace dynavig::object
