#pragma once
// The Snavely camera of "Bundle Adjustment in the Large" (Agarwal, Snavely, Seitz, Szeliski, ECCV 2010;
// the BAL files, Ceres' SnavelyReprojectionError): 9 parameters a camera, [w (angle-axis, 3), t (3), f, k1, k2],
//   P = R(w) X + t,   p = -P_xy / P_z,   s = |p|^2,   d = 1 + k1 s + k2 s^2,   u = f d p,
// residual u - z in pixels (origin at the image centre, no whitening: the cost is BAL's 0.5 sum |u - z|^2).
//
// Blocks: the camera (ambient 9, tangent 9: Euclidean, w + dw as in BAL and Ceres) and the point X (3).
// Jacobians (R(w) by Rodrigues' formula, J_l(w) the left Jacobian of SO(3), Sola et al., "A micro Lie
// theory", eq. 146: R(w + dw) ~ Exp(J_l(w) dw) R(w), so d(R X)/d w = -[R X]x J_l(w)):
//   d u / d p = f (d I + 2 (k1 + 2 k2 s) p p^T),   d p / d P = -1/P_z [I_2 | p],   D = du/dp dp/dP (2 x 3),
//   d u / d w = -D [R X]x J_l(w),  d u / d t = D,  d u / d f = d p,  d u / d k1 = f s p,  d u / d k2 = f s^2 p,
//   d u / d X = D R.
// Satisfies the solver's residual concept (solver/residual.hpp) without including it. Eigen only, no
// exceptions, any floating Scalar. P_z = 0 has no projection: evaluate returns false. Points with P_z > 0
// (behind a BAL camera, which looks down -z) are not rejected, as neither BAL nor Ceres rejects them.

#include <Eigen/Core>

#include <array>
#include <cmath>
#include <limits>

namespace dynavig::camera {

// Rotation of angle-axis w and, when asked, the left Jacobian J_l(w) (Sola et al. eq. 146):
//   R = cos(a) I + sin(a) [n]x + (1 - cos(a)) n n^T,  J_l = I + (1 - cos a)/a^2 [w]x + (a - sin a)/a^3 [w]x^2,
// with a = |w|, n = w / a; below a^2 = eps their first-order forms I + [w]x and I + [w]x / 2.
template <typename Scalar>
void angle_axis_to_rotation(const Eigen::Matrix<Scalar, 3, 1>& w, Eigen::Matrix<Scalar, 3, 3>* R,
                            Eigen::Matrix<Scalar, 3, 3>* J_l = nullptr) {
  using std::cos;
  using std::sin;
  using std::sqrt;
  Eigen::Matrix<Scalar, 3, 3> W;
  W << Scalar(0), -w.z(), w.y(), w.z(), Scalar(0), -w.x(), -w.y(), w.x(), Scalar(0);
  const Scalar a2 = w.squaredNorm();
  if (a2 <= std::numeric_limits<Scalar>::epsilon()) {
    *R = Eigen::Matrix<Scalar, 3, 3>::Identity() + W;
    if (J_l) *J_l = Eigen::Matrix<Scalar, 3, 3>::Identity() + Scalar(0.5) * W;
    return;
  }
  const Scalar a = sqrt(a2);
  const Scalar c = cos(a), s = sin(a);
  const Scalar one_minus_c_over_a2 = (Scalar(1) - c) / a2;
  // R = I + sin(a)/a [w]x + (1 - cos a)/a^2 [w]x^2 (the same rotation, in terms of w).
  const Eigen::Matrix<Scalar, 3, 3> W2 = W * W;
  *R = Eigen::Matrix<Scalar, 3, 3>::Identity() + (s / a) * W + one_minus_c_over_a2 * W2;
  if (J_l) *J_l = Eigen::Matrix<Scalar, 3, 3>::Identity() + one_minus_c_over_a2 * W + ((a - s) / (a2 * a)) * W2;
}

template <typename Scalar_>
struct SnavelyReprojection {
  using Scalar = Scalar_;
  static constexpr int kNumResiduals = 2;
  static constexpr std::array<int, 2> kAmbientSizes = {9, 3};
  static constexpr std::array<int, 2> kTangentSizes = {9, 3};
  using Vector2 = Eigen::Matrix<Scalar, 2, 1>;
  using Vector3 = Eigen::Matrix<Scalar, 3, 1>;
  using Matrix3 = Eigen::Matrix<Scalar, 3, 3>;

  Vector2 observed = Vector2::Zero();  // pixel z, origin at the image centre

  SnavelyReprojection() = default;
  SnavelyReprojection(Scalar x, Scalar y) : observed(x, y) {}

  // The predicted pixel u of point X in camera `camera` (9 values); false when P_z = 0.
  static bool project(const Scalar* camera, const Scalar* point, Vector2* u) {
    Matrix3 R;
    angle_axis_to_rotation<Scalar>(Eigen::Map<const Vector3>(camera), &R);
    const Vector3 P = R * Eigen::Map<const Vector3>(point) + Eigen::Map<const Vector3>(camera + 3);
    if (P.z() == Scalar(0)) return false;
    const Eigen::Matrix<Scalar, 2, 1> p = -P.template head<2>() / P.z();
    const Scalar s = p.squaredNorm();
    *u = camera[6] * (Scalar(1) + s * (camera[7] + camera[8] * s)) * p;
    return true;
  }

  // blocks[0]: camera [w, t, f, k1, k2]; blocks[1]: point X. Jacobians row-major 2 x 9 and 2 x 3.
  bool evaluate(const Scalar* const* blocks, Scalar* residual, Scalar* const* jacobians) const {
    const Scalar* camera = blocks[0];
    const Eigen::Map<const Vector3> w(camera), t(camera + 3), X(blocks[1]);
    const Scalar f = camera[6], k1 = camera[7], k2 = camera[8];
    Matrix3 R, J_l;
    const bool want_camera = jacobians && jacobians[0];
    angle_axis_to_rotation<Scalar>(Vector3(w), &R, want_camera ? &J_l : nullptr);
    const Vector3 RX = R * X;
    const Vector3 P = RX + t;
    if (P.z() == Scalar(0)) return false;
    const Scalar inv_z = Scalar(1) / P.z();
    const Vector2 p = -P.template head<2>() * inv_z;
    const Scalar s = p.squaredNorm();
    const Scalar d = Scalar(1) + s * (k1 + k2 * s);
    Eigen::Map<Vector2> r(residual);
    r = f * d * p - observed;
    if (!jacobians) return true;

    // D = du/dp dp/dP, du/dp = f (d I + 2 d'(s) p p^T) with d'(s) = k1 + 2 k2 s, dp/dP = -inv_z [I | p].
    const Scalar two_dds = Scalar(2) * (k1 + Scalar(2) * k2 * s);
    Eigen::Matrix<Scalar, 2, 2> du_dp = two_dds * p * p.transpose();
    du_dp.diagonal().array() += d;
    du_dp *= -f * inv_z;
    Eigen::Matrix<Scalar, 2, 3> D;
    D.template leftCols<2>() = du_dp;
    D.col(2) = du_dp * p;

    if (jacobians[0]) {
      Eigen::Map<Eigen::Matrix<Scalar, 2, 9, Eigen::RowMajor>> Jc(jacobians[0]);
      Matrix3 RXx;
      RXx << Scalar(0), -RX.z(), RX.y(), RX.z(), Scalar(0), -RX.x(), -RX.y(), RX.x(), Scalar(0);
      Jc.template block<2, 3>(0, 0).noalias() = -(D * RXx) * J_l;
      Jc.template block<2, 3>(0, 3) = D;
      Jc.col(6) = d * p;
      Jc.col(7) = (f * s) * p;
      Jc.col(8) = (f * s * s) * p;
    }
    if (jacobians[1]) {
      Eigen::Map<Eigen::Matrix<Scalar, 2, 3, Eigen::RowMajor>> Jp(jacobians[1]);
      Jp.noalias() = D * R;
    }
    return true;
  }
};

}  // namespace dynavig::camera
