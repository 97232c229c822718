#pragma once
// Static feature factor (DESIGN §4): r = (pi((T_NB T_BC)^-1 P_N) - z) / sigma.
//
// Blocks: the body pose [p_NB, q_NB(x, y, z, w)] (ambient 7, tangent [dp, dphi], p + dp, R Exp(dphi):
// solver::PoseManifold, the leading part of a navigation state) and the map point P_N (3). T_BC and the
// intrinsics are fixed. With P_B = R_NB^T (P_N - p_NB) and P_C = R_BC^T (P_B - t_BC):
//   d P_B / d dp = -R_NB^T,   d P_B / d dphi = [P_B]x   (R Exp(dphi))^T = (I - [dphi]x) R^T),
//   d P_B / d P_N = R_NB^T,   d P_C / d P_B = R_BC^T,   d r / d P_C = (d pi / d P_C) / sigma.
// The units are the intrinsics' (pixels, or the normalised plane with Pinhole::normalized_plane()).
// A point at depth below min_depth has no valid projection: evaluate returns false (the solver then
// rejects the step that led there).

#include <array>

#include "dynavig/camera/pinhole.hpp"
#include "dynavig/lie/se3.hpp"

namespace dynavig::camera {

// The chain shared by every factor that observes a point of N from a body pose: r(pose, P_N) with its
// Jacobians with respect to the pose tangent and to P_N. Factors whose point is itself a function of
// other blocks (object features) chain J_r_PN.
template <typename Scalar>
class BodyPointObservation {
 public:
  using Vector2 = Eigen::Matrix<Scalar, 2, 1>;
  using Vector3 = Eigen::Matrix<Scalar, 3, 1>;
  using Matrix3 = Eigen::Matrix<Scalar, 3, 3>;

  BodyPointObservation(const Pinhole<Scalar>& intrinsics, const SE3<Scalar>& T_BC, const Vector2& observed,
                       Scalar sigma, Scalar min_depth)
      : K_(intrinsics),
        R_CB_(T_BC.so3().matrix().transpose()),
        t_BC_(T_BC.translation()),
        observed_(observed),
        inv_sigma_(Scalar(1) / sigma),
        min_depth_(min_depth) {}

  // pose: [p_NB, q_NB(x, y, z, w)]. J_pose (row-major 2 x 6) and J_r_PN may be null.
  bool evaluate(const Scalar* pose, const Vector3& P_N, Scalar* residual, Scalar* J_pose,
                Eigen::Matrix<Scalar, 2, 3>* J_r_PN) const {
    const Eigen::Map<const Vector3> p_NB(pose);
    const Eigen::Quaternion<Scalar> q_NB(pose[6], pose[3], pose[4], pose[5]);
    const Matrix3 R_BN = q_NB.toRotationMatrix().transpose();
    const Vector3 P_B = R_BN * (P_N - p_NB);
    const Vector3 P_C = R_CB_ * (P_B - t_BC_);
    if (!(P_C.z() > min_depth_)) return false;
    Eigen::Map<Vector2> r(residual);
    if (!J_pose && !J_r_PN) {
      r = (K_.project(P_C) - observed_) * inv_sigma_;
      return true;
    }
    Eigen::Matrix<Scalar, 2, 3> J_pixel_PC;
    r = (K_.project(P_C, &J_pixel_PC) - observed_) * inv_sigma_;
    // d pixel / d P_C of the pinhole (pinhole.hpp) is [fx/z, 0, -fx x/z; 0, fy/z, -fy y/z]: its zeros spare a
    // third of the product with R_CB.
    Eigen::Matrix<Scalar, 2, 3> J_r_PB;
    J_r_PB.row(0) = (inv_sigma_ * J_pixel_PC(0, 0)) * R_CB_.row(0) + (inv_sigma_ * J_pixel_PC(0, 2)) * R_CB_.row(2);
    J_r_PB.row(1) = (inv_sigma_ * J_pixel_PC(1, 1)) * R_CB_.row(1) + (inv_sigma_ * J_pixel_PC(1, 2)) * R_CB_.row(2);
    const Eigen::Matrix<Scalar, 2, 3> J_PN = J_r_PB * R_BN;
    if (J_pose) {
      Eigen::Map<Eigen::Matrix<Scalar, 2, 6, Eigen::RowMajor>> J(J_pose);
      J.template leftCols<3>() = -J_PN;
      // u [P]x = (u x P)^T for a row u.
      J.template block<1, 3>(0, 3) = J_r_PB.row(0).cross(P_B.transpose());
      J.template block<1, 3>(1, 3) = J_r_PB.row(1).cross(P_B.transpose());
    }
    if (J_r_PN) *J_r_PN = J_PN;
    return true;
  }

  const Vector2& observed() const { return observed_; }

 private:
  Pinhole<Scalar> K_;
  Matrix3 R_CB_;
  Vector3 t_BC_;
  Vector2 observed_;
  Scalar inv_sigma_;
  Scalar min_depth_;
};

template <typename Scalar_>
class ReprojectionFactor {
 public:
  using Scalar = Scalar_;
  static constexpr int kNumResiduals = 2;
  static constexpr std::array<int, 2> kAmbientSizes = {7, 3};
  static constexpr std::array<int, 2> kTangentSizes = {6, 3};
  using Vector2 = Eigen::Matrix<Scalar, 2, 1>;
  using Vector3 = Eigen::Matrix<Scalar, 3, 1>;

  ReprojectionFactor(const Pinhole<Scalar>& intrinsics, const SE3<Scalar>& T_BC, const Vector2& observed, Scalar sigma,
                     Scalar min_depth = Scalar(1e-3))
      : observation_(intrinsics, T_BC, observed, sigma, min_depth) {}

  bool evaluate(const Scalar* const* blocks, Scalar* residual, Scalar* const* jacobians) const {
    const Eigen::Map<const Vector3> P_N(blocks[1]);
    if (!jacobians) return observation_.evaluate(blocks[0], P_N, residual, nullptr, nullptr);
    Eigen::Matrix<Scalar, 2, 3> J_r_PN;
    if (!observation_.evaluate(blocks[0], P_N, residual, jacobians[0], jacobians[1] ? &J_r_PN : nullptr)) return false;
    if (jacobians[1]) {
      Eigen::Map<Eigen::Matrix<Scalar, 2, 3, Eigen::RowMajor>> J(jacobians[1]);
      J = J_r_PN;
    }
    return true;
  }

  const Vector2& observed() const { return observation_.observed(); }

 private:
  BodyPointObservation<Scalar> observation_;
};

}  // namespace dynavig::camera
