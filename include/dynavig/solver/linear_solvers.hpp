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

#include <cmath>
#include <limits>
#include <vector>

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
  virtual bool solve(const MatrixX& S_lower, const VectorX& rhs, VectorX& x) = 0;
};

template <typename Scalar>
class DenseSolver final : public ReducedSystemSolver<Scalar> {
 public:
  using typename ReducedSystemSolver<Scalar>::MatrixX;
  using typename ReducedSystemSolver<Scalar>::VectorX;
  explicit DenseSolver(int size) : llt_(size) {}
  bool solve(const MatrixX& S_lower, const VectorX& rhs, VectorX& x) override {
    llt_.compute(S_lower);
    if (llt_.info() != Eigen::Success || !pivots_well_conditioned<Scalar>(llt_.matrixLLT().diagonal())) return false;
    x = llt_.solve(rhs);
    return x.allFinite();
  }

 private:
  Eigen::LLT<MatrixX, Eigen::Lower> llt_;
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
  bool solve(const MatrixX& S_lower, const VectorX& rhs, VectorX& x) override {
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
