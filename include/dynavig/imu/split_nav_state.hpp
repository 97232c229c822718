#pragma once
// SplitNavState<R>: a residual on K navigation-state blocks (ambient 16 [p, q, v, bg, ba], tangent 15)
// seen as 2K blocks: a pose [p, q] (7 / tangent [dp, dphi]) and a speed-bias [v, bg, ba] (9 / 9) per
// state. The split changes no value: the ambient layouts concatenate to the state's, and the tangent
// Jacobian splits into its first 6 and last 9 columns. It lets the solver couple points to 6-dof poses
// only (a camera factor never touches speed or biases), so the Schur complement works on 6 x 6 blocks
// instead of 15 x 15, as VINS-Mono's separate pose and speed-bias blocks do.
//
// Satisfies the solver's residual concept (residual.hpp) without including it.

#include <Eigen/Core>

#include <array>

namespace dynavig::imu {

template <typename R>
class SplitNavState {
 public:
  using Scalar = typename R::Scalar;
  static constexpr int K = int(R::kTangentSizes.size());
  static constexpr int kNumResiduals = R::kNumResiduals;
  static constexpr std::array<int, 2 * K> kAmbientSizes = [] {
    std::array<int, 2 * K> sizes{};
    for (int k = 0; k < K; ++k) sizes[2 * k] = 7, sizes[2 * k + 1] = 9;
    return sizes;
  }();
  static constexpr std::array<int, 2 * K> kTangentSizes = [] {
    std::array<int, 2 * K> sizes{};
    for (int k = 0; k < K; ++k) sizes[2 * k] = 6, sizes[2 * k + 1] = 9;
    return sizes;
  }();
  static_assert(R::kAmbientSizes[0] == 16 && R::kTangentSizes[0] == 15, "wraps residuals on NavState blocks");

  explicit SplitNavState(const R& inner) : inner_(inner) {}
  const R& inner() const { return inner_; }

  bool evaluate(const Scalar* const* blocks, Scalar* residual, Scalar* const* jacobians) const {
    constexpr int M = kNumResiduals;
    Scalar states[K][16];
    const Scalar* state_ptrs[K];
    for (int k = 0; k < K; ++k) {
      for (int i = 0; i < 7; ++i) states[k][i] = blocks[2 * k][i];
      for (int i = 0; i < 9; ++i) states[k][7 + i] = blocks[2 * k + 1][i];
      state_ptrs[k] = states[k];
    }
    if (!jacobians) return inner_.evaluate(state_ptrs, residual, nullptr);
    Scalar full[K][M * 15];
    Scalar* full_ptrs[K];
    for (int k = 0; k < K; ++k) full_ptrs[k] = (jacobians[2 * k] || jacobians[2 * k + 1]) ? full[k] : nullptr;
    if (!inner_.evaluate(state_ptrs, residual, full_ptrs)) return false;
    for (int k = 0; k < K; ++k) {
      if (!full_ptrs[k]) continue;
      const Eigen::Map<const Eigen::Matrix<Scalar, M, 15, Eigen::RowMajor>> J(full[k]);
      if (jacobians[2 * k]) {
        Eigen::Map<Eigen::Matrix<Scalar, M, 6, Eigen::RowMajor>> J_pose(jacobians[2 * k]);
        J_pose = J.template leftCols<6>();
      }
      if (jacobians[2 * k + 1]) {
        Eigen::Map<Eigen::Matrix<Scalar, M, 9, Eigen::RowMajor>> J_sb(jacobians[2 * k + 1]);
        J_sb = J.template rightCols<9>();
      }
    }
    return true;
  }

 private:
  R inner_;
};

}  // namespace dynavig::imu
