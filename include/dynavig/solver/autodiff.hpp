#pragma once
// AutoDiffResidual: turns a templated functor into a residual of the solver's concept (residual.hpp),
// differentiating r(x_0 (+) d_0, x_1 (+) d_1, ...) with respect to the tangent perturbations d_k at 0 with
// jets, so Jacobians come out directly in tangent coordinates. The functor provides
//   template <typename T> bool operator()(const T* const* blocks, T* residual) const;
// with blocks in ambient coordinates and the residual whitened. For quick factors and for tests; the
// project's hot residuals have hand-written Jacobians.

#include <algorithm>
#include <array>
#include <utility>

#include "dynavig/solver/jet.hpp"

namespace dynavig::solver {

template <typename Scalar_, typename Functor, int M, typename... Manifolds>
class AutoDiffResidual {
 public:
  using Scalar = Scalar_;
  static constexpr int kNumResiduals = M;
  static constexpr std::array<int, sizeof...(Manifolds)> kAmbientSizes = {Manifolds::kAmbient...};
  static constexpr std::array<int, sizeof...(Manifolds)> kTangentSizes = {Manifolds::kTangent...};
  static constexpr int K = int(sizeof...(Manifolds));
  static constexpr int kTotalTangent = (Manifolds::kTangent + ... + 0);
  using JetType = Jet<Scalar, kTotalTangent>;

  explicit AutoDiffResidual(const Functor& functor) : functor_(functor) {}
  const Functor& functor() const { return functor_; }

  bool evaluate(const Scalar* const* blocks, Scalar* residual, Scalar* const* jacobians) const {
    if (!jacobians) return functor_(blocks, residual);
    constexpr int kMaxAmbient = std::max({Manifolds::kAmbient...});
    JetType points[K][kMaxAmbient];
    const JetType* point_ptrs[K];
    lift_all(blocks, points, std::make_index_sequence<K>());
    for (int b = 0; b < K; ++b) point_ptrs[b] = points[b];
    JetType out[M];
    if (!functor_(point_ptrs, out)) return false;
    for (int i = 0; i < M; ++i) residual[i] = out[i].a;
    int tangent_offset = 0;
    for (int b = 0; b < K; ++b) {
      if (jacobians[b]) {
        for (int i = 0; i < M; ++i) {
          for (int j = 0; j < kTangentSizes[b]; ++j) jacobians[b][i * kTangentSizes[b] + j] = out[i].v(tangent_offset + j);
        }
      }
      tangent_offset += kTangentSizes[b];
    }
    return true;
  }

 private:
  template <std::size_t... ks, int kMaxAmbient>
  static void lift_all(const Scalar* const* blocks, JetType (&points)[K][kMaxAmbient], std::index_sequence<ks...>) {
    int offset = 0;
    (lift<Manifolds>(blocks[ks], offset, points[ks]), ...);
  }

  // x (+) d evaluated on jets, with d's parts the independent variables [offset, offset + kTangent).
  template <typename Manifold>
  static void lift(const Scalar* x, int& offset, JetType* out) {
    JetType x_jet[Manifold::kAmbient];
    JetType delta[Manifold::kTangent];
    for (int i = 0; i < Manifold::kAmbient; ++i) x_jet[i] = JetType(x[i]);
    for (int i = 0; i < Manifold::kTangent; ++i) delta[i] = JetType(Scalar(0), offset + i);
    Manifold::template plus<JetType>(x_jet, delta, out);
    offset += Manifold::kTangent;
  }

  Functor functor_;
};

}  // namespace dynavig::solver
