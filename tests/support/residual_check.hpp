#pragma once
// Checks every tangent Jacobian of a residual of the solver's concept against central differences taken
// through each block's manifold plus (tolerance: numeric_diff.hpp).

#include <array>
#include <limits>
#include <vector>

#include "support/numeric_diff.hpp"

namespace dynavig::test {

template <typename Scalar>
using PlusFn = void (*)(const Scalar*, const Scalar*, Scalar*);

// Largest jacobian_error over the blocks, each relative to (1 + max|J|) and scaled by `magnitude`
// (the size of the residual's inputs: rounding error of the difference grows with them).
template <typename R>
typename R::Scalar residual_jacobian_error(const R& residual, const std::vector<std::vector<typename R::Scalar>>& blocks,
                                           const std::array<PlusFn<typename R::Scalar>, R::kTangentSizes.size()>& plus) {
  using Scalar = typename R::Scalar;
  constexpr int M = R::kNumResiduals;
  constexpr int K = int(R::kTangentSizes.size());
  using MatrixX = Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic>;
  std::vector<const Scalar*> ptrs(K);
  for (int k = 0; k < K; ++k) ptrs[k] = blocks[k].data();
  std::vector<std::vector<Scalar>> J(K);
  std::vector<Scalar*> jptrs(K);
  for (int k = 0; k < K; ++k) {
    J[k].assign(M * R::kTangentSizes[k], Scalar(0));
    jptrs[k] = J[k].data();
  }
  Scalar r0[M];
  if (!residual.evaluate(ptrs.data(), r0, jptrs.data())) return std::numeric_limits<Scalar>::infinity();
  Scalar worst(0);
  const Scalar h = diff_step<Scalar>();
  for (int k = 0; k < K; ++k) {
    const int T = R::kTangentSizes[k];
    MatrixX numeric(M, T);
    for (int j = 0; j < T; ++j) {
      std::vector<Scalar> delta(T, Scalar(0)), xp(blocks[k].size()), xm(blocks[k].size());
      delta[j] = h;
      plus[k](blocks[k].data(), delta.data(), xp.data());
      delta[j] = -h;
      plus[k](blocks[k].data(), delta.data(), xm.data());
      Scalar rp[M], rm[M];
      auto p = ptrs;
      p[k] = xp.data();
      const bool evaluated_p = residual.evaluate(p.data(), rp, nullptr);
      p[k] = xm.data();
      // A residual that fails beside the point has no numeric derivative there: the check fails.
      if (!evaluated_p || !residual.evaluate(p.data(), rm, nullptr)) return std::numeric_limits<Scalar>::infinity();
      for (int i = 0; i < M; ++i) numeric(i, j) = (rp[i] - rm[i]) / (Scalar(2) * h);
    }
    const Eigen::Map<const Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>> analytic(J[k].data(), M, T);
    worst = std::max(worst, jacobian_error(MatrixX(analytic), numeric));
  }
  return worst;
}

}  // namespace dynavig::test
