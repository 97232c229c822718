#pragma once
// The residual concept of the solver (DESIGN §5).
//
// A residual type R is any class (no base class, no include of this header needed, so that imu/, gnss/,
// camera/ and object/ stay independent of the solver) that provides
//
//   using Scalar = ...;                                   // float or double
//   static constexpr int kNumResiduals = M;               // size of the whitened residual
//   static constexpr std::array<int, K> kAmbientSizes;    // ambient size of each parameter block
//   static constexpr std::array<int, K> kTangentSizes;    // tangent size of each parameter block
//   bool evaluate(const Scalar* const* blocks, Scalar* residual, Scalar* const* jacobians) const;
//
// `blocks[k]` points at parameter block k's ambient values; `residual` receives M whitened values
// (the square-root information is applied inside, so the cost is 0.5 |residual|^2); `jacobians` is null
// when no Jacobian is wanted, else `jacobians[k]` is null or points at a row-major M x kTangentSizes[k]
// array that receives d residual / d delta_k, the derivative with respect to block k's *tangent*
// perturbation (the block's own `plus`), not its ambient coordinates. evaluate returns false when the
// residual cannot be computed (e.g. a point behind the camera); the solver then treats the step as failed.
//
// SizedResidualOf<Scalar, M, BlockSize<A0, T0>, ...> is an optional base that spells these members.
//
// Prepared blocks (optional): work that depends on a few of the blocks only and is the same for every
// residual on them (a body pose's rotation for all the points seen from it) is done once per evaluation if R
// also provides
//
//   static constexpr int kPreparedSize = P;                     // scalars of shared work
//   static constexpr std::array<int, Q> kPreparedBlocks;        // the blocks it depends on (indices into blocks)
//   void prepare(const Scalar* const* blocks, Scalar* prepared) const;   // reads only kPreparedBlocks
//   bool shares_prepared(const R& other) const;  // other's prepare gives the same on the same blocks
//   bool evaluate(const Scalar* const* blocks, const Scalar* prepared, Scalar* residual,
//                 Scalar* const* jacobians) const;               // as evaluate, with prepare(blocks)'s result
//
// The problem's group prepares each distinct set of those blocks (and sharing class) once before each
// evaluation and hands the result to every residual on it. The plain evaluate stays (tests, other callers).

#include <Eigen/Core>

#include <array>
#include <type_traits>

namespace dynavig::solver {

// Parameter block size pair: ambient A, tangent T.
template <int A, int T>
struct BlockSize {
  static constexpr int ambient = A;
  static constexpr int tangent = T;
};

template <typename R, typename = void>
struct HasPreparedBlocks : std::false_type {};
template <typename R>
struct HasPreparedBlocks<R, std::void_t<decltype(R::kPreparedSize), decltype(R::kPreparedBlocks)>> : std::true_type {};
template <typename R>
inline constexpr bool kHasPreparedBlocks = HasPreparedBlocks<R>::value;

template <typename Scalar_, int M, typename... Blocks>
struct SizedResidualOf {
  using Scalar = Scalar_;
  static constexpr int kNumResiduals = M;
  static constexpr int kNumBlocks = int(sizeof...(Blocks));
  static constexpr std::array<int, sizeof...(Blocks)> kAmbientSizes = {Blocks::ambient...};
  static constexpr std::array<int, sizeof...(Blocks)> kTangentSizes = {Blocks::tangent...};

  using ResidualVector = Eigen::Matrix<Scalar, M, 1>;
  template <int k>
  using JacobianBlock =
      Eigen::Matrix<Scalar, M, kTangentSizes[k], (kTangentSizes[k] == 1 && M != 1) ? Eigen::ColMajor : Eigen::RowMajor>;
};

}  // namespace dynavig::solver
