#pragma once
// Object motion factors (DESIGN §4) on object poses x = [p_NO, yaw] (4, solver::Euclidean<4>) and object
// velocities v = [v_yaw, v_NO] (4, solver::Euclidean<4>), both with the decoupled additive update.
//
// Kinematic factor between keyframes i-1 and i, with dt between them:
//   e_k = [p_i - p_{i-1} - v_NO,{i-1} dt;  yaw_i - yaw_{i-1} - v_yaw,{i-1} dt],  r = L_k e_k
//   blocks (x_{i-1}, x_i, v_{i-1}); J_{x_{i-1}} = -L_k, J_{x_i} = L_k, J_{v_{i-1}} = -dt L_k P
//   where P maps [v_yaw, v_NO] to the residual's [p, yaw] order.
// Dynamics factor: e_dm = v_i - v_{i-1}, covariance Sigma = diag(exp(|v_{i-1}| k_O)) evaluated at the
// current estimate of v_{i-1} and held constant within one linearisation (dynamics_sqrt_information
// computes it; the caller rebuilds the factor when it relinearises).
// Scale-normalised (ScaleNormalised<F, first>): F's translational rows [first, first + 3) divided by the
// object's scale s, an extra 1-dim block after F's:
//   r' = D r, D = diag(1/s on those rows, 1 elsewhere);  J'_k = D J_k;  J'_s = -r'/s on those rows, 0 elsewhere.
// Why: an object's pixels (features s P_O, box s * class size) do not change when its camera-relative track and
// its size are scaled together (p_NO -> c + k (p_NO - c), s -> k s, c the camera centre), while the motion
// factors' cost of the track's roughness (noise the smoothing leaves, unmodelled acceleration) shrinks with k:
// the joint optimum then shrinks s and draws the object towards the camera (docs/objects.md: a car moving with
// the camera, 1 px, s 0.966 instead of 1). Divided by s, that cost is invariant to k, while the ego's own
// accelerations still inform k through p's (1 - k) c part.

#include <Eigen/Core>

#include <array>
#include <cmath>
#include <cstddef>

namespace dynavig::object {

template <typename Scalar_>
class KinematicFactor {
 public:
  using Scalar = Scalar_;
  static constexpr int kNumResiduals = 4;
  static constexpr std::array<int, 3> kAmbientSizes = {4, 4, 4};
  static constexpr std::array<int, 3> kTangentSizes = {4, 4, 4};
  using Vector4 = Eigen::Matrix<Scalar, 4, 1>;
  using Matrix4 = Eigen::Matrix<Scalar, 4, 4>;

  // sigmas: [position (m), yaw (rad)] of the constant-velocity step over dt.
  KinematicFactor(Scalar dt, Scalar sigma_position, Scalar sigma_yaw) : dt_(dt) {
    inv_sigma_ << Scalar(1) / sigma_position, Scalar(1) / sigma_position, Scalar(1) / sigma_position,
        Scalar(1) / sigma_yaw;
  }

  bool evaluate(const Scalar* const* blocks, Scalar* residual, Scalar* const* jacobians) const {
    const Eigen::Map<const Vector4> x0(blocks[0]), x1(blocks[1]), v0(blocks[2]);
    // v = [v_yaw, v_x, v_y, v_z] -> residual order [x, y, z, yaw].
    const Vector4 v_in_x_order(v0(1), v0(2), v0(3), v0(0));
    Eigen::Map<Vector4> r(residual);
    r = inv_sigma_.cwiseProduct(x1 - x0 - v_in_x_order * dt_);
    if (!jacobians) return true;
    const Matrix4 L = inv_sigma_.asDiagonal();
    if (jacobians[0]) Eigen::Map<Eigen::Matrix<Scalar, 4, 4, Eigen::RowMajor>>{jacobians[0]} = -L;
    if (jacobians[1]) Eigen::Map<Eigen::Matrix<Scalar, 4, 4, Eigen::RowMajor>>{jacobians[1]} = L;
    if (jacobians[2]) {
      Matrix4 P = Matrix4::Zero();
      P(0, 1) = P(1, 2) = P(2, 3) = P(3, 0) = Scalar(1);
      Eigen::Map<Eigen::Matrix<Scalar, 4, 4, Eigen::RowMajor>>{jacobians[2]} = -dt_ * L * P;
    }
    return true;
  }

 private:
  Scalar dt_;
  Vector4 inv_sigma_;
};

// sqrt-information diag(exp(-|v| k_O / 2)) of Sigma = diag(exp(|v| k_O)), |v| the norm of [v_yaw, v_NO].
template <typename Scalar>
Eigen::Matrix<Scalar, 4, 1> dynamics_sqrt_information(const Eigen::Matrix<Scalar, 4, 1>& v_prev,
                                                      const Eigen::Matrix<Scalar, 4, 1>& k_O) {
  using std::exp;
  const Scalar speed = v_prev.norm();
  Eigen::Matrix<Scalar, 4, 1> w;
  for (int i = 0; i < 4; ++i) w(i) = exp(-Scalar(0.5) * speed * k_O(i));
  return w;
}

template <typename Scalar_>
class DynamicsFactor {
 public:
  using Scalar = Scalar_;
  static constexpr int kNumResiduals = 4;
  static constexpr std::array<int, 2> kAmbientSizes = {4, 4};
  static constexpr std::array<int, 2> kTangentSizes = {4, 4};
  using Vector4 = Eigen::Matrix<Scalar, 4, 1>;

  explicit DynamicsFactor(const Vector4& sqrt_information) : w_(sqrt_information) {}

  bool evaluate(const Scalar* const* blocks, Scalar* residual, Scalar* const* jacobians) const {
    const Eigen::Map<const Vector4> v0(blocks[0]), v1(blocks[1]);
    Eigen::Map<Vector4> r(residual);
    r = w_.cwiseProduct(v1 - v0);
    if (!jacobians) return true;
    if (jacobians[0]) Eigen::Map<Eigen::Matrix<Scalar, 4, 4, Eigen::RowMajor>>{jacobians[0]} = -Eigen::Matrix<Scalar, 4, 4>(w_.asDiagonal());
    if (jacobians[1]) Eigen::Map<Eigen::Matrix<Scalar, 4, 4, Eigen::RowMajor>>{jacobians[1]} = Eigen::Matrix<Scalar, 4, 4>(w_.asDiagonal());
    return true;
  }

 private:
  Vector4 w_;
};

namespace motion_detail {
template <std::size_t K>
constexpr std::array<int, K + 1> with_scale_block(const std::array<int, K>& sizes) {
  std::array<int, K + 1> out{};
  for (std::size_t i = 0; i < K; ++i) out[i] = sizes[i];
  out[K] = 1;
  return out;
}
}  // namespace motion_detail

// F (KinematicFactor, CtrvKinematicFactor: first 0; DynamicsFactor: first 1) with its translational rows divided
// by the scale s (blocks: F's, then s). False for s <= 0.
template <typename F, int kFirst>
class ScaleNormalised {
 public:
  using Scalar = typename F::Scalar;
  static constexpr int kNumResiduals = F::kNumResiduals;
  static constexpr int K = int(F::kTangentSizes.size());
  static constexpr std::array<int, K + 1> kAmbientSizes = motion_detail::with_scale_block(F::kAmbientSizes);
  static constexpr std::array<int, K + 1> kTangentSizes = motion_detail::with_scale_block(F::kTangentSizes);
  static_assert(kFirst >= 0 && kFirst + 3 <= kNumResiduals, "three translational rows");

  explicit ScaleNormalised(const F& factor) : factor_(factor) {}

  bool evaluate(const Scalar* const* blocks, Scalar* residual, Scalar* const* jacobians) const {
    const Scalar s = blocks[K][0];
    if (!(s > Scalar(0)) || !factor_.evaluate(blocks, residual, jacobians)) return false;
    for (int i = kFirst; i < kFirst + 3; ++i) residual[i] /= s;
    if (!jacobians) return true;
    for (int k = 0; k < K; ++k) {
      if (!jacobians[k]) continue;
      const int cols = F::kTangentSizes[std::size_t(k)];
      for (int i = kFirst; i < kFirst + 3; ++i)
        for (int c = 0; c < cols; ++c) jacobians[k][i * cols + c] /= s;
    }
    if (jacobians[K]) {
      for (int i = 0; i < kNumResiduals; ++i) jacobians[K][i] = i >= kFirst && i < kFirst + 3 ? -residual[i] / s : Scalar(0);
    }
    return true;
  }

 private:
  F factor_;
};

}  // namespace dynavig::object
