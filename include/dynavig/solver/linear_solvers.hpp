#pragma once
// Back ends for the reduced (Schur-complement) system S dx = rhs, S symmetric positive definite, given by
// its lower triangle in a dense column-major matrix together with its block sparsity pattern:
//   dense   Eigen LLT on the dense matrix (small windows);
//   simplicial  Eigen SimplicialLLT on the sparse pattern (no dependency beyond Eigen);
//   cholmod SuiteSparse CHOLMOD supernodal (cholmod_backend.hpp, when built with DYNAVIG_HAVE_CHOLMOD);
//   supernodal  the project's own supernodal Cholesky on the block pattern (supernodal.hpp, Eigen only).
// The sparse back ends analyse the pattern once and refactorise numerically while it holds.

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <Eigen/SparseCholesky>
#include <Eigen/SparseCore>

#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>
#include <vector>

#include "dynavig/solver/parallel.hpp"

namespace dynavig::solver {

enum class LinearSolverType { kAuto, kDense, kSimplicial, kCholmod, kSupernodal };

inline const char* to_string(LinearSolverType type) {
  switch (type) {
    case LinearSolverType::kAuto: return "auto";
    case LinearSolverType::kDense: return "dense";
    case LinearSolverType::kSimplicial: return "simplicial";
    case LinearSolverType::kCholmod: return "cholmod";
    case LinearSolverType::kSupernodal: return "supernodal";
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

// Dense Cholesky of S in one of two ways, chosen per matrix by its zero pattern (never by the thread count):
// - envelope (profile) Cholesky when the rows' leading zeros save at least half the flops: row i of L is
//   zero before the first non-zero f(i) of row i of S, so only the envelope is computed, each entry by one
//   dot product over the overlap of two rows (Jennings' profile method; George & Liu, "Computer Solution of
//   Large Sparse Positive Definite Systems", 1981, ch. 4). With the blocks that points do not couple (a
//   navigation state's speed-bias blocks, chained by IMU factors only) ordered first (set_ordering), a
//   visual-inertial window's S has a narrow band there and dense point-coupled rows at the end.
// - otherwise a right-looking blocked Cholesky in place on the lower triangle (as Eigen's LLT: per panel of
//   kPanel columns, L11 = chol(A11), L21 = A21 L11^-T, A22 -= L21 L21^T), with the trailing update cut into
//   column strips of kPanel that run on the thread pool. The strips and the order of every sum depend on
//   the size only, so the factor is bit-identical for any thread count. No copy of S (Eigen's LLT copies it
//   and reads its rows for an L1 norm the solver does not use).
template <typename Scalar>
class DenseSolver final : public ReducedSystemSolver<Scalar> {
 public:
  using typename ReducedSystemSolver<Scalar>::MatrixX;
  using typename ReducedSystemSolver<Scalar>::VectorX;
  explicit DenseSolver(int size, ThreadPool* pool = nullptr, int num_threads = 1)
      : size_(size), pool_(pool), num_threads_(num_threads) {}
  // order[i]: the index in S of the variable factorised i-th (a permutation of 0..size-1; empty: identity).
  void set_ordering(std::vector<int> order) { order_ = std::move(order); }

  bool solve(MatrixX& S_lower, const VectorX& rhs, VectorX& x) override {
    const int n = size_;
    MatrixX* A = &S_lower;
    if (!order_.empty()) {
      permuted_.resize(n, n);
      for (int j = 0; j < n; ++j) {
        for (int i = j; i < n; ++i) {
          const int a = order_[std::size_t(i)], b = order_[std::size_t(j)];
          permuted_(i, j) = a >= b ? S_lower(a, b) : S_lower(b, a);
        }
      }
      A = &permuted_;
    }
    if (use_envelope(*A)) {
      if (!factorize_envelope(*A)) return false;
      return solve_envelope(*A, rhs, x);
    }
    if (!factorize(*A)) return false;
    const auto L = A->template triangularView<Eigen::Lower>();
    if (!pivots_well_conditioned<Scalar>(A->diagonal())) return false;
    if (order_.empty()) {
      x = L.solve(rhs);
      L.adjoint().solveInPlace(x);
    } else {
      VectorX y(n);
      for (int i = 0; i < n; ++i) y(i) = rhs(order_[std::size_t(i)]);
      L.solveInPlace(y);
      L.adjoint().solveInPlace(y);
      x.resize(n);
      for (int i = 0; i < n; ++i) x(order_[std::size_t(i)]) = y(i);
    }
    return x.allFinite();
  }

 private:
  static constexpr int kPanel = 48;

  // First non-zero of each row of the lower triangle; true when the envelope holds at most half the flops
  // of the dense factorisation (sum over rows of width^2 / 2 against n^3 / 6).
  bool use_envelope(const MatrixX& A) {
    const int n = size_;
    first_.assign(std::size_t(n), 0);
    double flops = 0;
    for (int i = 0; i < n; ++i) {
      int f = 0;
      while (f < i && A(i, f) == Scalar(0)) ++f;
      first_[std::size_t(i)] = f;
      flops += 0.5 * double(i - f) * double(i - f);
    }
    return flops <= 0.5 * double(n) * double(n) * double(n) / 6.0;
  }

  // a . b over n entries with four partial sums in a fixed order (the compiler may vectorise it; the
  // result does not change).
  static Scalar dot(const Scalar* a, const Scalar* b, int n) {
    Scalar s0(0), s1(0), s2(0), s3(0);
    int k = 0;
    for (; k + 4 <= n; k += 4) {
      s0 += a[k] * b[k];
      s1 += a[k + 1] * b[k + 1];
      s2 += a[k + 2] * b[k + 2];
      s3 += a[k + 3] * b[k + 3];
    }
    for (; k < n; ++k) s0 += a[k] * b[k];
    return (s0 + s1) + (s2 + s3);
  }

  // Row i of L goes into column i of A's upper triangle (rows f(i)..i, contiguous), read from the lower
  // triangle's row i, which the upper part never overlaps (the diagonal is read before it is overwritten).
  bool factorize_envelope(MatrixX& A) const {
    const int n = size_;
    for (int i = 0; i < n; ++i) {
      const int fi = first_[std::size_t(i)];
      Scalar* ui = A.data() + std::size_t(i) * std::size_t(n);
      for (int j = fi; j < i; ++j) {
        const Scalar* uj = A.data() + std::size_t(j) * std::size_t(n);
        const int k0 = std::max(fi, first_[std::size_t(j)]);
        ui[j] = (A(i, j) - dot(ui + k0, uj + k0, j - k0)) / uj[j];
      }
      const Scalar d = A(i, i) - dot(ui + fi, ui + fi, i - fi);
      if (!(d > Scalar(0))) return false;
      ui[i] = std::sqrt(d);
    }
    return pivots_well_conditioned<Scalar>(A.diagonal());
  }

  // L y = P rhs by rows of L, then L^T z = y by columns of L^T (rows of L), x = P^T z.
  bool solve_envelope(const MatrixX& A, const VectorX& rhs, VectorX& x) const {
    const int n = size_;
    VectorX y(n);
    for (int i = 0; i < n; ++i) y(i) = rhs(order_.empty() ? i : order_[std::size_t(i)]);
    for (int i = 0; i < n; ++i) {
      const int fi = first_[std::size_t(i)];
      const Scalar* ui = A.data() + std::size_t(i) * std::size_t(n);
      y(i) = (y(i) - dot(ui + fi, y.data() + fi, i - fi)) / ui[i];
    }
    for (int i = n - 1; i >= 0; --i) {
      const Scalar* ui = A.data() + std::size_t(i) * std::size_t(n);
      y(i) /= ui[i];
      const Scalar xi = y(i);
      for (int k = first_[std::size_t(i)]; k < i; ++k) y(k) -= ui[k] * xi;
    }
    x.resize(n);
    for (int i = 0; i < n; ++i) x(order_.empty() ? i : order_[std::size_t(i)]) = y(i);
    return x.allFinite();
  }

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
  std::vector<int> order_;
  std::vector<int> first_;
  MatrixX permuted_;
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
