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
//
// Two ways to the same quantities. `evaluate` goes from the pose directly, the cheapest for one observation.
// `prepare` computes what depends on the pose alone (kPreparedSize scalars): R_CN = R_CB R_BN and
// t_CN = -R_CB (R_BN p_NB + t_BC), so that `evaluate_prepared` needs P_C = R_CN P_N + t_CN,
// P_B = R_CB^T P_C + t_BC and d r / d P_N = d r / d P_C R_CN only. The solver prepares each pose once per
// evaluation for all the observations from it (solver/residual.hpp, prepared blocks): half the time an
// observation takes in `evaluate`, which converts the pose's quaternion in every one (bench/RESULTS.md).
template <typename Scalar>
class BodyPointObservation {
 public:
  using Vector2 = Eigen::Matrix<Scalar, 2, 1>;
  using Vector3 = Eigen::Matrix<Scalar, 3, 1>;
  using Matrix3 = Eigen::Matrix<Scalar, 3, 3>;
  using Matrix23 = Eigen::Matrix<Scalar, 2, 3>;
  static constexpr int kPreparedSize = 12;  // R_CN (column-major), t_CN

  BodyPointObservation(const Pinhole<Scalar>& intrinsics, const SE3<Scalar>& T_BC, const Vector2& observed,
                       Scalar sigma, Scalar min_depth)
      : K_(intrinsics),
        R_CB_(T_BC.so3().matrix().transpose()),
        t_BC_(T_BC.translation()),
        observed_(observed),
        inv_sigma_(Scalar(1) / sigma),
        min_depth_(min_depth) {}

  // pose: [p_NB, q_NB(x, y, z, w)]. J_pose (row-major 2 x 6) and J_r_PN may be null.
  bool evaluate(const Scalar* pose, const Vector3& P_N, Scalar* residual, Scalar* J_pose, Matrix23* J_r_PN) const {
    const Eigen::Map<const Vector3> p_NB(pose);
    const Eigen::Quaternion<Scalar> q_NB(pose[6], pose[3], pose[4], pose[5]);
    const Matrix3 R_BN = q_NB.toRotationMatrix().transpose();
    const Vector3 P_B = R_BN * (P_N - p_NB);
    const Vector3 P_C = R_CB_ * (P_B - t_BC_);
    if (!J_pose && !J_r_PN) return residual_at(P_C, residual, nullptr);
    Slopes k;
    if (!residual_at(P_C, residual, &k)) return false;
    const Matrix23 J_r_PB = k.times(R_CB_);
    const Matrix23 J_PN = J_r_PB * R_BN;
    if (J_pose) pose_jacobian(J_PN, J_r_PB, P_B, J_pose);
    if (J_r_PN) *J_r_PN = J_PN;
    return true;
  }

  void prepare(const Scalar* pose, Scalar* prepared) const {
    const Eigen::Map<const Vector3> p_NB(pose);
    const Eigen::Quaternion<Scalar> q_NB(pose[6], pose[3], pose[4], pose[5]);
    const Matrix3 R_BN = q_NB.toRotationMatrix().transpose();
    Eigen::Map<Matrix3> R_CN(prepared);
    Eigen::Map<Vector3> t_CN(prepared + 9);
    R_CN = R_CB_ * R_BN;
    t_CN = -(R_CB_ * (R_BN * p_NB + t_BC_));
  }
  // True if `other` prepares the same values from the same pose (the same camera on the body).
  bool shares_prepared(const BodyPointObservation& other) const { return R_CB_ == other.R_CB_ && t_BC_ == other.t_BC_; }

  // evaluate, from prepare(pose)'s result instead of the pose.
  bool evaluate_prepared(const Scalar* prepared, const Vector3& P_N, Scalar* residual, Scalar* J_pose,
                         Matrix23* J_r_PN) const {
    const Eigen::Map<const Matrix3> R_CN(prepared);
    const Vector3 P_C = R_CN * P_N + Eigen::Map<const Vector3>(prepared + 9);
    if (!J_pose && !J_r_PN) return residual_at(P_C, residual, nullptr);
    Slopes k;
    if (!residual_at(P_C, residual, &k)) return false;
    const Matrix23 J_PN = k.times(R_CN);
    if (J_pose) pose_jacobian(J_PN, k.times(R_CB_), R_CB_.transpose() * P_C + t_BC_, J_pose);
    if (J_r_PN) *J_r_PN = J_PN;
    return true;
  }

  // evaluate (kPrepared false: `pose` is the pose) or evaluate_prepared (true: `pose` is prepare's result), for
  // the factors that chain it, written once for both.
  template <bool kPrepared>
  bool evaluate_from(const Scalar* pose, const Vector3& P_N, Scalar* residual, Scalar* J_pose, Matrix23* J_r_PN) const {
    if constexpr (kPrepared) return evaluate_prepared(pose, P_N, residual, J_pose, J_r_PN);
    else return evaluate(pose, P_N, residual, J_pose, J_r_PN);
  }

  const Vector2& observed() const { return observed_; }

 private:
  // d r / d P_C = [a, 0, b; 0, c, d]: the pinhole's d pixel / d P_C (pinhole.hpp, [fx/z, 0, -fx x/z^2; 0, fy/z,
  // -fy y/z^2]) over sigma. Its zeros spare a third of each product with a rotation.
  struct Slopes {
    Scalar a, b, c, d;
    EIGEN_ALWAYS_INLINE Matrix23 times(const Matrix3& R) const {
      Matrix23 out;
      out.row(0) = a * R.row(0) + b * R.row(2);
      out.row(1) = c * R.row(1) + d * R.row(2);
      return out;
    }
  };

  // r at P_C, and its slopes unless null. False for a point below min_depth.
  bool residual_at(const Vector3& P_C, Scalar* residual, Slopes* slopes) const {
    if (!(P_C.z() > min_depth_)) return false;
    Eigen::Map<Vector2> r(residual);
    if (!slopes) {
      r = (K_.project(P_C) - observed_) * inv_sigma_;
      return true;
    }
    Matrix23 J_pixel_PC;
    r = (K_.project(P_C, &J_pixel_PC) - observed_) * inv_sigma_;
    *slopes = Slopes{inv_sigma_ * J_pixel_PC(0, 0), inv_sigma_ * J_pixel_PC(0, 2), inv_sigma_ * J_pixel_PC(1, 1),
                     inv_sigma_ * J_pixel_PC(1, 2)};
    return true;
  }

  // d r / d [dp, dphi] = [-J_PN, rows of J_r_PB x P_B] (the header's chain; u [P]x = (u x P)^T for a row u).
  // Always inlined, as Slopes::times: GCC's unit-wide inlining budget otherwise drops them out of the hot
  // evaluate as the translation unit grows (0.15 ms of Window10's 5.5 ms, bench/RESULTS.md session 30).
  static EIGEN_ALWAYS_INLINE void pose_jacobian(const Matrix23& J_PN, const Matrix23& J_r_PB, const Vector3& P_B, Scalar* J_pose) {
    Eigen::Map<Eigen::Matrix<Scalar, 2, 6, Eigen::RowMajor>> J(J_pose);
    J.template leftCols<3>() = -J_PN;
    for (int i = 0; i < 2; ++i) {  // written out: Eigen's cross is a call of its own once the unit's budget is spent
      J(i, 3) = J_r_PB(i, 1) * P_B(2) - J_r_PB(i, 2) * P_B(1);
      J(i, 4) = J_r_PB(i, 2) * P_B(0) - J_r_PB(i, 0) * P_B(2);
      J(i, 5) = J_r_PB(i, 0) * P_B(1) - J_r_PB(i, 1) * P_B(0);
    }
  }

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

  // Prepared per body pose (solver/residual.hpp): the pose's share of the chain, BodyPointObservation::prepare.
  static constexpr int kPreparedSize = BodyPointObservation<Scalar>::kPreparedSize;
  static constexpr std::array<int, 1> kPreparedBlocks = {0};
  void prepare(const Scalar* const* blocks, Scalar* prepared) const { observation_.prepare(blocks[0], prepared); }
  bool shares_prepared(const ReprojectionFactor& other) const { return observation_.shares_prepared(other.observation_); }

  bool evaluate(const Scalar* const* blocks, Scalar* residual, Scalar* const* jacobians) const {
    return evaluate_from<false>(blocks[0], blocks, residual, jacobians);
  }
  bool evaluate(const Scalar* const* blocks, const Scalar* prepared, Scalar* residual, Scalar* const* jacobians) const {
    return evaluate_from<true>(prepared, blocks, residual, jacobians);
  }

  const Vector2& observed() const { return observation_.observed(); }

 private:
  template <bool kPrepared>
  bool evaluate_from(const Scalar* pose, const Scalar* const* blocks, Scalar* residual, Scalar* const* jacobians) const {
    const Eigen::Map<const Vector3> P_N(blocks[1]);
    if (!jacobians) return observation_.template evaluate_from<kPrepared>(pose, P_N, residual, nullptr, nullptr);
    Eigen::Matrix<Scalar, 2, 3> J_r_PN;
    if (!observation_.template evaluate_from<kPrepared>(pose, P_N, residual, jacobians[0], jacobians[1] ? &J_r_PN : nullptr))
      return false;
    if (jacobians[1]) {
      Eigen::Map<Eigen::Matrix<Scalar, 2, 3, Eigen::RowMajor>> J(jacobians[1]);
      J = J_r_PN;
    }
    return true;
  }

  BodyPointObservation<Scalar> observation_;
};

}  // namespace dynavig::camera
