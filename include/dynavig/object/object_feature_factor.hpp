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
// and d r / d P_N, d r / d (body pose) from the static feature factor's chain (camera::BodyPointObservation).

#include <array>

#include "dynavig/camera/reprojection_factor.hpp"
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

  ObjectFeatureFactor(const camera::Pinhole<Scalar>& intrinsics, const SE3<Scalar>& T_BC, const Vector2& observed,
                      Scalar sigma, Scalar min_depth = Scalar(1e-3))
      : observation_(intrinsics, T_BC, observed, sigma, min_depth) {}

  // Prepared per (body pose, object pose) pair (solver/residual.hpp): the body pose's share of the chain
  // (camera::BodyPointObservation::prepare), then cos and sin of the object's yaw.
  static constexpr int kPreparedSize = camera::BodyPointObservation<Scalar>::kPreparedSize + 2;
  static constexpr std::array<int, 2> kPreparedBlocks = {0, 1};
  void prepare(const Scalar* const* blocks, Scalar* prepared) const {
    using std::cos;
    using std::sin;
    observation_.prepare(blocks[0], prepared);
    prepared[kPreparedSize - 2] = cos(blocks[1][3]);
    prepared[kPreparedSize - 1] = sin(blocks[1][3]);
  }
  bool shares_prepared(const ObjectFeatureFactor& other) const { return observation_.shares_prepared(other.observation_); }

  bool evaluate(const Scalar* const* blocks, Scalar* residual, Scalar* const* jacobians) const {
    using std::cos;
    using std::sin;
    return evaluate_from<false>(blocks[0], cos(blocks[1][3]), sin(blocks[1][3]), blocks, residual, jacobians);
  }
  bool evaluate(const Scalar* const* blocks, const Scalar* prepared, Scalar* residual, Scalar* const* jacobians) const {
    return evaluate_from<true>(prepared, prepared[kPreparedSize - 2], prepared[kPreparedSize - 1], blocks, residual, jacobians);
  }

 private:
  // pose: the body pose, or its preparation (kPrepared); c, sn: cos and sin of the object's yaw.
  template <bool kPrepared>
  bool evaluate_from(const Scalar* pose, Scalar c, Scalar sn, const Scalar* const* blocks, Scalar* residual,
                     Scalar* const* jacobians) const {
    const Eigen::Map<const Vector3> p_NO(blocks[1]);
    const Scalar s = blocks[2][0];
    const Eigen::Map<const Vector3> P_O(blocks[3]);
    const Vector3 Q = s * P_O;
    // R_NO = Rz(yaw) by its non-zero entries.
    const Vector3 P_N(c * Q.x() - sn * Q.y() + p_NO.x(), sn * Q.x() + c * Q.y() + p_NO.y(), Q.z() + p_NO.z());
    if (!jacobians) return observation_.template evaluate_from<kPrepared>(pose, P_N, residual, nullptr, nullptr);
    Eigen::Matrix<Scalar, 2, 3> J_r_PN;
    if (!observation_.template evaluate_from<kPrepared>(pose, P_N, residual, jacobians[0], &J_r_PN)) return false;
    // d r / d Q = J_r_PN Rz(yaw), which the other blocks chain.
    Eigen::Matrix<Scalar, 2, 3> J_r_Q;
    J_r_Q.col(0) = c * J_r_PN.col(0) + sn * J_r_PN.col(1);
    J_r_Q.col(1) = c * J_r_PN.col(1) - sn * J_r_PN.col(0);
    J_r_Q.col(2) = J_r_PN.col(2);
    if (jacobians[1]) {
      Eigen::Map<Eigen::Matrix<Scalar, 2, 4, Eigen::RowMajor>> J(jacobians[1]);
      J.template leftCols<3>() = J_r_PN;
      // Rz(yaw) (e_z x Q) = Rz(yaw) (-Q_y, Q_x, 0).
      J.col(3) = J_r_Q.col(1) * Q.x() - J_r_Q.col(0) * Q.y();
    }
    if (jacobians[2]) {
      Eigen::Map<Eigen::Matrix<Scalar, 2, 1>> J(jacobians[2]);
      J = J_r_Q * P_O;
    }
    if (jacobians[3]) {
      Eigen::Map<Eigen::Matrix<Scalar, 2, 3, Eigen::RowMajor>> J(jacobians[3]);
      J = s * J_r_Q;
    }
    return true;
  }

  camera::BodyPointObservation<Scalar> observation_;
};

}  // namespace dynavig::object
