#pragma once
// Back ends for the reduced (Schur-complement) system S dx = rhs, S symmetric positive definite, given by
// its lower triangle in a dense column-major matrix together with its block sparsity pattern:
//   dense   Eigen LLT on the dense matrix (small windows);
//   simplicial  Eigen SimplicialLLT on the sparse pattern (no dependency beyond Eigen);
//   cholmod SuiteSparse CHOLMOD supernodal (cholmod_backend.hpp, when built with DYNAVIG_HAVE_CHOLMOD).
// The sparse back ends analyse the pattern once and refactorise numerically while it holds.

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <Eigen/SparseCholesky>
#include <Eigen/SparseCore>

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include "dynavig/solver/parallel.hpp"

namespace dynavig::solver {

enum class LinearSolverType { kAuto, kDense, kSimplicial, kCholmod };

inline const char* to_string(LinearSolverType type) {
  switch (type) {
    case LinearSolverType::kAuto: return "auto";
    case LinearSolverType::kDense: return "dense";
    case LinearSolverType::kSimplicial: return "simplicial";
    case LinearSolverType::kCholmod: return "cholmod";
  }
  return "?";
}

// Scalar positions of the lower triangle of a block pattern, in column-major (CSC) order.
struct LowerPattern {
  int size = 0;
  std::vector<int> col_begin;  // size + 1
  std::vector<int> rows;       // row of each stored entry
};

// Builds the scalar lower pattern from block pairs (row block >= col block) given block offsets/sizes.
inline LowerPattern make_lower_pattern(int size, const std::vector<int>& offsets, const std::vector<int>& sizes,
                                       const std::vector<std::vector<int>>& lower_neighbours) {
  // lower_neighbours[c] lists the row blocks r (offset r >= offset c) coupled to column block c, sorted.
  LowerPattern pattern;
  pattern.size = size;
  pattern.col_begin.assign(size + 1, 0);
  std::vector<int> column_of_block(size, -1);
  for (std::size_t c = 0; c < offsets.size(); ++c) {
    for (int j = 0; j < sizes[c]; ++j) column_of_block[offsets[c] + j] = int(c);
  }
  for (int col = 0; col < size; ++col) {
    const int c = column_of_block[col];
    pattern.col_begin[col] = int(pattern.rows.size());
    for (int r : lower_neighbours[c]) {
      for (int i = 0; i < sizes[r]; ++i) {
        const int row = offsets[r] + i;
        if (row >= col) pattern.rows.push_back(row);
      }
    }
  }
  pattern.col_begin[size] = int(pattern.rows.size());
  return pattern;
}

// The solver hands the back ends a Jacobi-scaled system (unit diagonal), so a squared pivot L_ii^2 is
// the fraction of variable i's information left after conditioning on the variables before it. Below
// 10 n eps the variable is a linear combination of the others up to rounding: the system is rank
// deficient (an unfixed gauge leaves such pivots instead of exact zeros) and the step is refused.
template <typename Scalar>
bool pivot_ratio_acceptable(double min_squared_pivot, int n) {
  return std::isfinite(min_squared_pivot) && min_squared_pivot > 10.0 * n * double(std::numeric_limits<Scalar>::epsilon());
}
template <typename Scalar, typename Diagonal>
bool pivots_well_conditioned(const Diagonal& diagonal_of_L) {
  if (diagonal_of_L.size() == 0) return true;
  const double lo = double(diagonal_of_L.cwiseAbs().minCoeff());
  return pivot_ratio_acceptable<Scalar>(lo * lo, int(diagonal_of_L.size()));
}

template <typename Scalar>
class ReducedSystemSolver {
 public:
  using MatrixX = Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic>;
  using VectorX = Eigen::Matrix<Scalar, Eigen::Dynamic, 1>;
  virtual ~ReducedSystemSolver() = default;
  // Factorises S (lower triangle of `S_lower`) and solves S x = rhs; false if S is not positive definite.
  // The dense back end factorises in place: S_lower's lower triangle is overwritten.
  virtual bool solve(MatrixX& S_lower, const VectorX& rhs, VectorX& x) = 0;
};

// Right-looking blocked Cholesky in place on the lower triangle (as Eigen's LLT: per panel of kPanel
// columns, L11 = chol(A11), L21 = A21 L11^-T, A22 -= L21 L21^T), with the trailing update cut into column
// strips of kPanel that run on the thread pool. The strips and the order of every sum depend on the size
// only, so the factor is bit-identical for any thread count. No copy of S (Eigen's LLT copies it and
// reads its rows for an L1 norm the solver does not use).
template <typename Scalar>
class DenseSolver final : public ReducedSystemSolver<Scalar> {
 public:
  using typename ReducedSystemSolver<Scalar>::MatrixX;
  using typename ReducedSystemSolver<Scalar>::VectorX;
  explicit DenseSolver(int size, ThreadPool* pool = nullptr, int num_threads = 1)
      : size_(size), pool_(pool), num_threads_(num_threads) {}
  bool solve(MatrixX& S_lower, const VectorX& rhs, VectorX& x) override {
    if (!factorize(S_lower)) return false;
    const auto L = S_lower.template triangularView<Eigen::Lower>();
    if (!pivots_well_conditioned<Scalar>(S_lower.diagonal())) return false;
    x = L.solve(rhs);
    L.adjoint().solveInPlace(x);
    return x.allFinite();
  }

 private:
  static constexpr int kPanel = 48;

  bool factorize(MatrixX& A) const {
    const int n = size_;
    for (int k = 0; k < n; k += kPanel) {
      const int bs = std::min(kPanel, n - k), rs = n - k - bs;
      Eigen::Ref<MatrixX> A11 = A.block(k, k, bs, bs);
      if (Eigen::internal::llt_inplace<Scalar, Eigen::Lower>::unblocked(A11) >= 0) return false;
      if (rs == 0) break;
      auto A21 = A.block(k + bs, k, rs, bs);
      A11.template triangularView<Eigen::Lower>().adjoint().template solveInPlace<Eigen::OnTheRight>(A21);
      const int strips = (rs + kPanel - 1) / kPanel;
      parallel_for_chunks(pool_, num_threads_, strips, 1, [&](int begin, int end) {
        for (int strip = begin; strip < end; ++strip) {
          const int j = strip * kPanel, w = std::min(kPanel, rs - j);
          const int r0 = k + bs + j;
          A.block(r0, r0, w, w).template selfadjointView<Eigen::Lower>().rankUpdate(A21.middleRows(j, w), Scalar(-1));
          if (rs - j - w > 0) {
            A.block(r0 + w, r0, rs - j - w, w).noalias() -= A21.bottomRows(rs - j - w) * A21.middleRows(j, w).transpose();
          }
        }
      });
    }
    return true;
  }

  int size_;
  ThreadPool* pool_;
  int num_threads_;
};

template <typename Scalar>
class SimplicialSolver final : public ReducedSystemSolver<Scalar> {
 public:
  using typename ReducedSystemSolver<Scalar>::MatrixX;
  using typename ReducedSystemSolver<Scalar>::VectorX;
  explicit SimplicialSolver(const LowerPattern& pattern) : pattern_(pattern), S_(pattern.size, pattern.size) {
    std::vector<Eigen::Triplet<Scalar>> triplets;
    triplets.reserve(pattern.rows.size());
    for (int col = 0; col < pattern.size; ++col) {
      for (int e = pattern.col_begin[col]; e < pattern.col_begin[col + 1]; ++e) {
        triplets.emplace_back(pattern.rows[e], col, Scalar(1));
      }
    }
    S_.setFromTriplets(triplets.begin(), triplets.end());
    S_.makeCompressed();
    ldlt_.analyzePattern(S_);
  }
  bool solve(MatrixX& S_lower, const VectorX& rhs, VectorX& x) override {
    // The compressed matrix stores the pattern's entries in the same column-major order.
    Scalar* values = S_.valuePtr();
    for (int col = 0; col < pattern_.size; ++col) {
      for (int e = pattern_.col_begin[col]; e < pattern_.col_begin[col + 1]; ++e) {
        values[e] = S_lower(pattern_.rows[e], col);
      }
    }
    ldlt_.factorize(S_);
    if (ldlt_.info() != Eigen::Success) return false;
    const auto& L = ldlt_.matrixL().nestedExpression();
    VectorX pivots(pattern_.size);
    for (int c = 0; c < pattern_.size; ++c) pivots(c) = L.coeff(c, c);
    if (!pivots_well_conditioned<Scalar>(pivots)) return false;
    x = ldlt_.solve(rhs);
    return x.allFinite();
  }

 private:
  LowerPattern pattern_;
  Eigen::SparseMatrix<Scalar> S_;
  Eigen::SimplicialLLT<Eigen::SparseMatrix<Scalar>, Eigen::Lower, Eigen::AMDOrdering<int>> ldlt_;
};

}  // namespace dynavig::solver
