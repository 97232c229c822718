#pragma once
// CHOLMOD supernodal back end for the reduced system (linear_solvers.hpp). Compiled only with
// DYNAVIG_HAVE_CHOLMOD (the dynavig::cholmod CMake target defines it), so the core builds without it.
// Symbolic analysis (ordering, supernodes) runs once per pattern; each solve refactorises numerically.

#ifdef DYNAVIG_HAVE_CHOLMOD

#include <cholmod.h>

#include "dynavig/solver/linear_solvers.hpp"

namespace dynavig::solver {

// CHOLMOD computes in double; a float problem is converted at the boundary.
template <typename Scalar>
class CholmodSolver final : public ReducedSystemSolver<Scalar> {
 public:
  using typename ReducedSystemSolver<Scalar>::MatrixX;
  using typename ReducedSystemSolver<Scalar>::VectorX;

  explicit CholmodSolver(const LowerPattern& pattern) : pattern_(pattern) {
    cholmod_start(&common_);
    common_.supernodal = CHOLMOD_SUPERNODAL;
    common_.print = 0;
    common_.error_handler = nullptr;
    const int n = pattern.size;
    S_ = cholmod_allocate_sparse(n, n, pattern.rows.size(), /*sorted=*/1, /*packed=*/1, /*stype=*/-1, CHOLMOD_REAL,
                                 &common_);
    auto* col_begin = static_cast<int*>(S_->p);
    auto* rows = static_cast<int*>(S_->i);
    for (int c = 0; c <= n; ++c) col_begin[c] = pattern.col_begin[c];
    for (std::size_t e = 0; e < pattern.rows.size(); ++e) rows[e] = pattern.rows[e];
    factor_ = cholmod_analyze(S_, &common_);
    rhs_ = cholmod_allocate_dense(n, 1, n, CHOLMOD_REAL, &common_);
  }
  ~CholmodSolver() override {
    if (solution_) cholmod_free_dense(&solution_, &common_);
    cholmod_free_dense(&rhs_, &common_);
    if (factor_) cholmod_free_factor(&factor_, &common_);
    cholmod_free_sparse(&S_, &common_);
    cholmod_finish(&common_);
  }
  CholmodSolver(const CholmodSolver&) = delete;
  CholmodSolver& operator=(const CholmodSolver&) = delete;

  bool solve(MatrixX& S_lower, const VectorX& rhs, VectorX& x) override {
    if (!factor_) return false;
    auto* values = static_cast<double*>(S_->x);
    for (int col = 0; col < pattern_.size; ++col) {
      for (int e = pattern_.col_begin[col]; e < pattern_.col_begin[col + 1]; ++e) {
        values[e] = double(S_lower(pattern_.rows[e], col));
      }
    }
    if (!cholmod_factorize(S_, factor_, &common_) || common_.status == CHOLMOD_NOT_POSDEF) return false;
    // cholmod_rcond: (min diag L / max diag L)^2; with the unit diagonal of the Jacobi-scaled system
    // max diag L <= 1, so this is no weaker than the other back ends' pivot test.
    if (!pivot_ratio_acceptable<Scalar>(cholmod_rcond(factor_, &common_), pattern_.size)) return false;
    auto* b = static_cast<double*>(rhs_->x);
    for (int i = 0; i < pattern_.size; ++i) b[i] = double(rhs(i));
    if (solution_) cholmod_free_dense(&solution_, &common_);
    solution_ = cholmod_solve(CHOLMOD_A, factor_, rhs_, &common_);
    if (!solution_) return false;
    const auto* xs = static_cast<const double*>(solution_->x);
    x.resize(pattern_.size);
    for (int i = 0; i < pattern_.size; ++i) x(i) = Scalar(xs[i]);
    return x.allFinite();
  }

 private:
  LowerPattern pattern_;
  cholmod_common common_;
  cholmod_sparse* S_ = nullptr;
  cholmod_factor* factor_ = nullptr;
  cholmod_dense* rhs_ = nullptr;
  cholmod_dense* solution_ = nullptr;
};

}  // namespace dynavig::solver

#endif  // DYNAVIG_HAVE_CHOLMOD
