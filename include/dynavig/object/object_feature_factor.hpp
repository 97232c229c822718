#pragma once
// Object feature factor (DESIGN §4): r = (pi(T_CN T_NO (s P_O)) - z) / sigma.
//
// s scales the object-frame point (the object's size), not the camera-frame point: pi(s X) = pi(X), so a
// scale applied after the transform would be unobservable. Blocks (ambient / tangent):
//   body pose [p_NB, q_NB] 7 / 6 (solver::PoseManifold), object pose [p_NO, yaw] 4 / 4 (solver::Euclidean<4>:
//   the decoupled update p + dp, yaw + dyaw, R_NO = Rz(yaw)), scale s 1 / 1, object point P_O 3 / 3.
// With Q = s P_O, P_N = Rz(yaw) Q + p_NO, P_B = R_NB^T (P_N - p_NB), P_C = R_BC^T (P_B - t_BC):
//   d P_N / d dp_NO = I,  d P_N / d dyaw = Rz(yaw) (e_z x Q) = Rz(yaw) (-Q_y, Q_x, 0),
//   d P_N / d s = Rz(yaw) P_O,  d P_N / d P_O = s Rz(yaw),
// and d r / d P_N, d r / d (body pose) as in the static feature factor (camera/reprojection_factor.hpp).

#include <array>

#include "dynavig/camera/pinhole.hpp"
#include "dynavig/lie/se3.hpp"

namespace dynavig::object {

template <typename Scalar_>
class ObjectFeatureFactor {
 public:
  using Scalar = Scalar_;
  static constexpr int kNumResiduals = 2;
  static constexpr std::array<int, 4> kAmbientSizes = {7, 4, 1, 3};
  static constexpr std::array<int, 4> kTangentSizes = {6, 4, 1, 3};
  using Vector2 = Eigen::Matrix<Scalar, 2, 1>;
  using Vector3 = Eigen::Matrix<Scalar, 3, 1>;
  using Matrix3 = Eigen::Matrix<Scalar, 3, 3>;

  ObjectFeatureFactor(const camera::Pinhole<Scalar>& intrinsics, const SE3<Scalar>& T_BC, const Vector2& observed,
                      Scalar sigma, Scalar min_depth = Scalar(1e-3))
      : K_(intrinsics),
        R_CB_(T_BC.so3().matrix().transpose()),
        t_BC_(T_BC.translation()),
        observed_(observed),
        inv_sigma_(Scalar(1) / sigma),
        min_depth_(min_depth) {}

  bool evaluate(const Scalar* const* blocks, Scalar* residual, Scalar* const* jacobians) const {
    using std::cos;
    using std::sin;
    const Eigen::Map<const Vector3> p_NB(blocks[0]);
    const Eigen::Quaternion<Scalar> q_NB(blocks[0][6], blocks[0][3], blocks[0][4], blocks[0][5]);
    const Eigen::Map<const Vector3> p_NO(blocks[1]);
    const Scalar yaw = blocks[1][3];
    const Scalar s = blocks[2][0];
    const Eigen::Map<const Vector3> P_O(blocks[3]);
    const Scalar c = cos(yaw), sn = sin(yaw);
    Matrix3 R_NO;
    R_NO << c, -sn, Scalar(0), sn, c, Scalar(0), Scalar(0), Scalar(0), Scalar(1);
    const Vector3 Q = s * P_O;
    const Vector3 P_N = R_NO * Q + p_NO;
    const Matrix3 R_BN = q_NB.toRotationMatrix().transpose();
    const Vector3 P_B = R_BN * (P_N - p_NB);
    const Vector3 P_C = R_CB_ * (P_B - t_BC_);
    if (!(P_C.z() > min_depth_)) return false;
    Eigen::Matrix<Scalar, 2, 3> J_pixel_PC;
    const Vector2 pixel = K_.project(P_C, jacobians ? &J_pixel_PC : nullptr);
    Eigen::Map<Vector2> r(residual);
    r = (pixel - observed_) * inv_sigma_;
    if (!jacobians) return true;
    const Eigen::Matrix<Scalar, 2, 3> J_r_PB = inv_sigma_ * J_pixel_PC * R_CB_;
    const Eigen::Matrix<Scalar, 2, 3> J_r_PN = J_r_PB * R_BN;
    if (jacobians[0]) {
      Eigen::Map<Eigen::Matrix<Scalar, 2, 6, Eigen::RowMajor>> J(jacobians[0]);
      J.template leftCols<3>() = -J_r_PN;
      J.template rightCols<3>() = J_r_PB * SO3<Scalar>::hat(P_B);
    }
    if (jacobians[1]) {
      Eigen::Map<Eigen::Matrix<Scalar, 2, 4, Eigen::RowMajor>> J(jacobians[1]);
      J.template leftCols<3>() = J_r_PN;
      J.col(3) = J_r_PN * (R_NO * Vector3(-Q.y(), Q.x(), Scalar(0)));
    }
    if (jacobians[2]) {
      Eigen::Map<Eigen::Matrix<Scalar, 2, 1>> J(jacobians[2]);
      J = J_r_PN * (R_NO * P_O);
    }
    if (jacobians[3]) {
      Eigen::Map<Eigen::Matrix<Scalar, 2, 3, Eigen::RowMajor>> J(jacobians[3]);
      J = s * J_r_PN * R_NO;
    }
    return true;
  }

 private:
  camera::Pinhole<Scalar> K_;
  Matrix3 R_CB_;
  Vector3 t_BC_;
  Vector2 observed_;
  Scalar inv_sigma_;
  Scalar min_depth_;
};

}  // namespace dynavig::object
