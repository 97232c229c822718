#pragma once
// Marginalisation into a dense linear prior (DESIGN §5), as in sliding-window VIO (Leutenegger et al.,
// "Keyframe-based visual-inertial odometry", IJRR 2015, §IV.E; VINS-Mono's MarginalizationFactor).
//
// Given a problem holding the factors that touch the blocks to marginalise (at their current values),
// the blocks' tangents split into marginalised (m) and kept (r). Linearising gives H dx = -b; the
// marginal of the kept blocks is H* = H_rr - H_rm H_mm^-1 H_mr, b* = b_r - H_rm H_mm^-1 b_m. Marginalised
// 3-D points are removed by the solver's per-point Schur complement first, the other marginalised blocks
// by a dense one. H* = U L U^T gives the prior residual
//   r(x) = r0 + J (x (-) x0),   J = L^1/2 U^T,   r0 = L^-1/2 U^T b*,
// whose cost 0.5 |r|^2 equals the linearised marginal up to a constant. x0 are the kept blocks'
// linearisation points, frozen in the prior (first-estimate Jacobians): the prior's Jacobian is J for
// every later x, so the information it carries is never re-linearised at a different point.

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <memory>
#include <vector>

#include "dynavig/solver/solver.hpp"

namespace dynavig::solver {

template <typename Scalar>
struct LinearPrior {
  using MatrixX = Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic>;
  using VectorX = Eigen::Matrix<Scalar, Eigen::Dynamic, 1>;
  std::vector<Scalar*> blocks;                        // kept blocks (the caller's memory)
  std::vector<int> tangent_sizes;
  std::vector<std::vector<Scalar>> linearization_points;  // x0 per block, ambient
  std::vector<typename ParameterBlock<Scalar>::MinusFn> minus;
  MatrixX J;   // rank x sum(tangent_sizes)
  VectorX r0;  // rank
};

// The prior as a residual group of a problem; its blocks must already be in that problem.
template <typename Scalar>
class LinearPriorGroup final : public ResidualGroupBase<Scalar> {
 public:
  using MatrixX = Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic>;
  using VectorX = Eigen::Matrix<Scalar, Eigen::Dynamic, 1>;

  LinearPriorGroup(const LinearPrior<Scalar>& prior, std::vector<int> block_ids)
      : prior_(prior), ids_(std::move(block_ids)), slots_(ids_.size(), -1) {
    int offset = 0;
    for (int t : prior_.tangent_sizes) {
      offsets_.push_back(offset);
      offset += t;
    }
    total_tangent_ = offset;
  }

  int size() const override { return 1; }
  int num_blocks() const override { return int(ids_.size()); }
  int num_residuals() const override { return int(prior_.r0.size()); }
  int tangent_size(int k) const override { return prior_.tangent_sizes[k]; }
  const int* block_table() const override { return ids_.data(); }
  int* w_slot_table() override { return slots_.data(); }
  std::size_t storage_size() const override { return std::size_t(prior_.r0.size()); }

  Scalar evaluate(int begin, int end, const Scalar* const* values, const SystemLayout&, bool,
                  Scalar* storage) const override {
    if (begin >= end) return Scalar(0);
    VectorX delta(total_tangent_);
    for (std::size_t k = 0; k < ids_.size(); ++k) {
      prior_.minus[k](values[ids_[k]], prior_.linearization_points[k].data(), delta.data() + offsets_[k]);
    }
    Eigen::Map<VectorX> r(storage, prior_.r0.size());
    r = prior_.r0 + prior_.J * delta;
    if (!r.allFinite()) return std::numeric_limits<Scalar>::quiet_NaN();
    return Scalar(0.5) * r.squaredNorm();
  }

  void add_pose_row(int, int k, const SystemLayout& layout, const Scalar* storage,
                    Scalar* H, int ld, Scalar* g) const override {
    const int row = layout.pose_offset[ids_[k]];
    const int tk = prior_.tangent_sizes[k];
    const auto Jk = prior_.J.middleCols(offsets_[k], tk);
    Eigen::Map<VectorX>(g + row, tk) += Jk.transpose() * stored_residual(storage);
    for (std::size_t m = 0; m < ids_.size(); ++m) {
      const int col = layout.pose_offset[ids_[m]];
      if (col < 0 || col > row) continue;
      const int tm = prior_.tangent_sizes[m];
      Eigen::Map<MatrixX, 0, Eigen::OuterStride<>> block(H + row + std::size_t(col) * ld, tk, tm, Eigen::OuterStride<>(ld));
      block.noalias() += Jk.transpose() * prior_.J.middleCols(offsets_[m], tm);
    }
  }

  void add_point(int, int k, const SystemLayout& layout, const Scalar* storage,
                 Scalar* V, Scalar* gp, Scalar* W, int w_ld) const override {
    const auto Jp = prior_.J.middleCols(offsets_[k], 3);
    Eigen::Map<Eigen::Matrix<Scalar, 3, 3>>(V).noalias() += Jp.transpose() * Jp;
    Eigen::Map<Eigen::Matrix<Scalar, 3, 1>>(gp).noalias() += Jp.transpose() * stored_residual(storage);
    for (std::size_t m = 0; m < ids_.size(); ++m) {
      if (int(m) == k || layout.pose_offset[ids_[m]] < 0) continue;
      const int tm = prior_.tangent_sizes[m];
      point_w_block<Eigen::Dynamic>(W + slots_[m], w_ld, tm).noalias() +=
          prior_.J.middleCols(offsets_[m], tm).transpose() * Jp;
    }
  }

  const Scalar* residual(int, const Scalar* storage) const override { return storage; }
  // The prior keeps its Jacobian as one dense matrix; block k is a column range of it (column-major).
  const Scalar* jacobian(int, int, const Scalar*) const override { return nullptr; }

 private:
  Eigen::Map<const VectorX> stored_residual(const Scalar* storage) const { return {storage, prior_.r0.size()}; }

  LinearPrior<Scalar> prior_;
  std::vector<int> ids_;
  std::vector<int> slots_;
  std::vector<int> offsets_;
  int total_tangent_ = 0;
};

// Adds `prior` to `problem` (its blocks are added if missing, with the prior's minus; plus must then be
// set by the caller's own add_parameter_block before, which is the normal case).
template <typename Scalar>
void add_linear_prior(Problem<Scalar>& problem, const LinearPrior<Scalar>& prior) {
  std::vector<int> ids;
  for (Scalar* values : prior.blocks) ids.push_back(problem.block_id(values));
  problem.add_group(std::make_unique<LinearPriorGroup<Scalar>>(prior, std::move(ids)));
}

struct MarginalizationSummary {
  int marginalized_dims = 0;
  int kept_dims = 0;
  int prior_rank = 0;
  double seconds = 0;
};

// Marginalises the blocks at `marginalized` out of `problem` (the factors touching them; other blocks in
// it are kept unless constant). Marginalised blocks of tangent size 3 are eliminated as points. Returns
// false if the linearisation fails. The eigenvalue floor drops directions the factors did not observe
// (relative threshold `rank_tolerance`).
template <typename Scalar>
bool marginalize(Problem<Scalar>& problem, const std::vector<Scalar*>& marginalized, LinearPrior<Scalar>* prior,
                 MarginalizationSummary* summary = nullptr, const SolverOptions& options = SolverOptions(),
                 Scalar rank_tolerance = Scalar(1e-12)) {
  using MatrixX = Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic>;
  using VectorX = Eigen::Matrix<Scalar, Eigen::Dynamic, 1>;
  const auto t0 = std::chrono::steady_clock::now();
  std::vector<char> is_marginalized(problem.num_blocks(), 0);
  for (Scalar* values : marginalized) {
    const int id = problem.block_id(values);
    if (id < 0) return false;
    is_marginalized[id] = 1;
  }
  for (int b = 0; b < problem.num_blocks(); ++b) {
    auto& block = problem.block(b);
    block.eliminated = is_marginalized[b] && block.tangent == 3 && !block.constant;
  }
  Solver<Scalar> solver;
  MatrixX S;
  VectorX g;
  if (!solver.reduced_system(problem, options, &S, &g)) return false;
  const SystemLayout& layout = solver.layout();

  std::vector<int> m_index, r_index;
  prior->blocks.clear();
  prior->tangent_sizes.clear();
  prior->linearization_points.clear();
  prior->minus.clear();
  for (int b = 0; b < problem.num_blocks(); ++b) {
    const int off = layout.pose_offset[b];
    if (off < 0) continue;
    const auto& block = problem.block(b);
    auto& target = is_marginalized[b] ? m_index : r_index;
    for (int i = 0; i < block.tangent; ++i) target.push_back(off + i);
    if (!is_marginalized[b]) {
      prior->blocks.push_back(block.values);
      prior->tangent_sizes.push_back(block.tangent);
      prior->linearization_points.emplace_back(block.values, block.values + block.ambient);
      prior->minus.push_back(block.minus);
    }
  }
  const int nm = int(m_index.size()), nr = int(r_index.size());
  MatrixX Hmm(nm, nm), Hrm(nr, nm), Hrr(nr, nr);
  VectorX bm(nm), br(nr);
  for (int i = 0; i < nm; ++i) {
    bm(i) = g(m_index[i]);
    for (int j = 0; j < nm; ++j) Hmm(i, j) = S(m_index[i], m_index[j]);
  }
  for (int i = 0; i < nr; ++i) {
    br(i) = g(r_index[i]);
    for (int j = 0; j < nm; ++j) Hrm(i, j) = S(r_index[i], m_index[j]);
    for (int j = 0; j < nr; ++j) Hrr(i, j) = S(r_index[i], r_index[j]);
  }
  MatrixX H = Hrr;
  VectorX b = br;
  if (nm > 0) {
    // H_mm^-1 through its eigen-decomposition, so unobserved directions of the marginalised blocks
    // (e.g. an unobservable yaw) are projected out instead of blowing up.
    Eigen::SelfAdjointEigenSolver<MatrixX> eig_m(Hmm);
    const VectorX lm = eig_m.eigenvalues();
    const Scalar floor_m = rank_tolerance * std::max(Scalar(1), lm.cwiseAbs().maxCoeff());
    VectorX inv_lm = (lm.array() > floor_m).select(lm.cwiseInverse(), VectorX::Zero(nm));
    const MatrixX Hmm_inv = eig_m.eigenvectors() * inv_lm.asDiagonal() * eig_m.eigenvectors().transpose();
    H -= Hrm * Hmm_inv * Hrm.transpose();
    b -= Hrm * Hmm_inv * bm;
  }
  Eigen::SelfAdjointEigenSolver<MatrixX> eig(H);
  const VectorX l = eig.eigenvalues();
  const Scalar floor = rank_tolerance * std::max(Scalar(1), l.cwiseAbs().maxCoeff());
  std::vector<int> kept;
  for (int i = 0; i < nr; ++i) {
    if (l(i) > floor) kept.push_back(i);
  }
  prior->J.resize(int(kept.size()), nr);
  prior->r0.resize(int(kept.size()));
  for (std::size_t k = 0; k < kept.size(); ++k) {
    const Scalar s = std::sqrt(l(kept[k]));
    const auto u = eig.eigenvectors().col(kept[k]);
    prior->J.row(int(k)) = s * u.transpose();
    prior->r0(int(k)) = u.dot(b) / s;
  }
  if (summary) {
    int eliminated_points = 0;
    for (int bb = 0; bb < problem.num_blocks(); ++bb) eliminated_points += problem.block(bb).eliminated ? 1 : 0;
    summary->marginalized_dims = nm + 3 * eliminated_points;
    summary->kept_dims = nr;
    summary->prior_rank = int(kept.size());
    summary->seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  }
  return true;
}

}  // namespace dynavig::solver
