#pragma once
// SupernodalSolver: sparse Cholesky of the reduced system on its block pattern, with dense supernodes. A
// sliding window's S is sparse but made of small dense blocks (6-dim poses, 9-dim speed-bias, 4-dim object
// poses and velocities, 1-dim scales) whose elimination fills whole cliques (an object's states, then the
// camera poses): a scalar up-looking factorisation (Eigen's simplicial) spends its time on index work
// there, CHOLMOD's supernodal on call overhead at these sizes.
// Analysis, once per pattern: an approximate minimum degree ordering of the block graph (Eigen's AMD), the
// block structure of L (each column's rows: its own couplings and its elimination-tree children's rows),
// supernodes (maximal runs of columns each nested in the next: L_j = {j+1} u L_{j+1}), and the plans that
// copy S into the supernodes' dense panels and scatter each supernode's update into its ancestors'.
// Factorisation, right-looking over the supernodes: per supernode, L_D = chol(D) and L_B = B L_D^-T in one
// pass down its panel's columns, then U = L_B L_B^T is subtracted from the panels of the supernodes owning
// its columns. Both steps are one kernel, y -= sum_k a_k c_k over columns a_k (portable, and AVX2 / AVX-512
// where the CPU has them: simd.hpp; the same operations per entry in the same order, so bit-identical);
// Eigen's LLT, TRSM and GEMM spent more on calls and packing than on arithmetic at a window's panel sizes
// (4-101 columns, bench/RESULTS.md). The order of every operation depends on the pattern only, never on the
// values, the thread count or the CPU.

#include <Eigen/Core>
#include <Eigen/OrderingMethods>
#include <Eigen/SparseCore>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstring>
#include <limits>
#include <type_traits>
#include <vector>

#include "dynavig/solver/linear_solvers.hpp"
#include "dynavig/solver/simd.hpp"

namespace dynavig::solver {

namespace supernodal_detail {

// y[i] -= a_k[i] c_k for i < len, k = 0 .. nk - 1 in that order, with a_k = a + k ld and c_k = c[k ld]: in the
// factorisation a = c, the columns from the panel row of y's first entry down. Every variant subtracts each
// entry's products one by one in k's order.
template <typename Scalar>
inline void subtract_products_portable(Scalar* y, int len, const Scalar* a, const Scalar* c, int lda, int nk) {
  for (int k = 0; k < nk; ++k) {
    const Scalar* ak = a + std::size_t(k) * std::size_t(lda);
    const Scalar ck = c[std::size_t(k) * std::size_t(lda)];
    for (int i = 0; i < len; ++i) y[i] -= ak[i] * ck;
  }
}

#if DYNAVIG_SOLVER_AVX2_DISPATCH
// Rows in chunks of 16 (four 4-wide vectors held over all k), then of 4, then one at a time.
__attribute__((target("avx2"))) inline void subtract_products_avx2(double* y, int len, const double* a,
                                                                             const double* c, int lda, int nk) {
  using Packet4 = double __attribute__((vector_size(32)));
  const std::size_t ld = std::size_t(lda);
  int i = 0;
  for (; i + 16 <= len; i += 16) {
    Packet4 y0, y1, y2, y3;
    std::memcpy(&y0, y + i, sizeof(Packet4));
    std::memcpy(&y1, y + i + 4, sizeof(Packet4));
    std::memcpy(&y2, y + i + 8, sizeof(Packet4));
    std::memcpy(&y3, y + i + 12, sizeof(Packet4));
    for (int k = 0; k < nk; ++k) {
      const double* ak = a + std::size_t(k) * ld + std::size_t(i);
      const double ck = c[std::size_t(k) * ld];
      Packet4 a0, a1, a2, a3;
      std::memcpy(&a0, ak, sizeof(Packet4));
      std::memcpy(&a1, ak + 4, sizeof(Packet4));
      std::memcpy(&a2, ak + 8, sizeof(Packet4));
      std::memcpy(&a3, ak + 12, sizeof(Packet4));
      y0 -= a0 * ck;
      y1 -= a1 * ck;
      y2 -= a2 * ck;
      y3 -= a3 * ck;
    }
    std::memcpy(y + i, &y0, sizeof(Packet4));
    std::memcpy(y + i + 4, &y1, sizeof(Packet4));
    std::memcpy(y + i + 8, &y2, sizeof(Packet4));
    std::memcpy(y + i + 12, &y3, sizeof(Packet4));
  }
  for (; i + 4 <= len; i += 4) {
    Packet4 y0;
    std::memcpy(&y0, y + i, sizeof(Packet4));
    for (int k = 0; k < nk; ++k) {
      Packet4 a0;
      std::memcpy(&a0, a + std::size_t(k) * ld + std::size_t(i), sizeof(Packet4));
      y0 -= a0 * c[std::size_t(k) * ld];
    }
    std::memcpy(y + i, &y0, sizeof(Packet4));
  }
  for (; i < len; ++i) {
    double yi = y[i];
    for (int k = 0; k < nk; ++k) yi -= a[std::size_t(k) * ld + std::size_t(i)] * c[std::size_t(k) * ld];
    y[i] = yi;
  }
}

// GCC 12's AVX-512 header fills unused lanes from a self-initialised value, which its warnings flag in every
// intrinsic inlined here (GCC bug 105593).
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wuninitialized"
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif
// The last len (1..32) rows as kVectors 8-wide vectors held over all k, so that their sums run side by side
// rather than one chunk after another; the last vector's lanes past len are zero (masked loads; it is stored
// through a buffer, as a masked store would hold up the next loads of its 64 bytes).
template <int kVectors>
__attribute__((target("avx512f"))) inline void subtract_products_tail_avx512(double* y, int len, const double* a,
                                                                            const double* c, std::size_t ld, int nk) {
  constexpr int kRound = _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC;
  const int tail = len - 8 * (kVectors - 1);  // rows in the last vector, 1..8
  __mmask8 masks[kVectors];
  for (int v = 0; v < kVectors; ++v) masks[v] = v + 1 < kVectors || tail >= 8 ? __mmask8(0xff) : __mmask8((1u << tail) - 1u);
  __m512d acc[kVectors];
  for (int v = 0; v < kVectors; ++v) acc[v] = _mm512_maskz_loadu_pd(masks[v], y + 8 * v);
  for (int k = 0; k < nk; ++k) {
    const double* ak = a + std::size_t(k) * ld;
    const __m512d ck = _mm512_set1_pd(c[std::size_t(k) * ld]);
    for (int v = 0; v < kVectors; ++v) {
      acc[v] = _mm512_sub_round_pd(acc[v], _mm512_mul_round_pd(_mm512_maskz_loadu_pd(masks[v], ak + 8 * v), ck, kRound), kRound);
    }
  }
  for (int v = 0; v + 1 < kVectors; ++v) _mm512_storeu_pd(y + 8 * v, acc[v]);
  alignas(64) double last[8];
  _mm512_store_pd(last, acc[kVectors - 1]);
  for (int t = 0; t < tail; ++t) y[8 * (kVectors - 1) + t] = last[t];
}
// Rows in chunks of 32 (four 8-wide vectors), then the rest at once (subtract_products_tail_avx512). The
// multiplies and subtracts carry an explicit round-to-nearest (the default mode) so that the compiler cannot
// contract them into AVX-512F's FMA, whose fused result differs from the other kernels' in the last bit.
__attribute__((target("avx512f"))) inline void subtract_products_avx512(double* y, int len, const double* a, const double* c,
                                                                       int lda, int nk) {
  constexpr int kRound = _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC;
  const std::size_t ld = std::size_t(lda);
  int i = 0;
  for (; i + 32 <= len; i += 32) {
    __m512d y0 = _mm512_loadu_pd(y + i), y1 = _mm512_loadu_pd(y + i + 8);
    __m512d y2 = _mm512_loadu_pd(y + i + 16), y3 = _mm512_loadu_pd(y + i + 24);
    for (int k = 0; k < nk; ++k) {
      const double* ak = a + std::size_t(k) * ld;
      const __m512d ck = _mm512_set1_pd(c[std::size_t(k) * ld]);
      y0 = _mm512_sub_round_pd(y0, _mm512_mul_round_pd(_mm512_loadu_pd(ak + i), ck, kRound), kRound);
      y1 = _mm512_sub_round_pd(y1, _mm512_mul_round_pd(_mm512_loadu_pd(ak + i + 8), ck, kRound), kRound);
      y2 = _mm512_sub_round_pd(y2, _mm512_mul_round_pd(_mm512_loadu_pd(ak + i + 16), ck, kRound), kRound);
      y3 = _mm512_sub_round_pd(y3, _mm512_mul_round_pd(_mm512_loadu_pd(ak + i + 24), ck, kRound), kRound);
    }
    _mm512_storeu_pd(y + i, y0);
    _mm512_storeu_pd(y + i + 8, y1);
    _mm512_storeu_pd(y + i + 16, y2);
    _mm512_storeu_pd(y + i + 24, y3);
  }
  switch ((len - i + 7) / 8) {
    case 1: return subtract_products_tail_avx512<1>(y + i, len - i, a + i, c, ld, nk);
    case 2: return subtract_products_tail_avx512<2>(y + i, len - i, a + i, c, ld, nk);
    case 3: return subtract_products_tail_avx512<3>(y + i, len - i, a + i, c, ld, nk);
    case 4: return subtract_products_tail_avx512<4>(y + i, len - i, a + i, c, ld, nk);
    default: return;  // no rows left
  }
}
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic pop
#endif
#endif

template <typename Scalar>
inline void subtract_products(int simd, Scalar* y, int len, const Scalar* a, int lda, int nk) {
#if DYNAVIG_SOLVER_AVX2_DISPATCH
  if constexpr (std::is_same_v<Scalar, double>) {
    if (simd >= detail::kSimdAvx512) return subtract_products_avx512(y, len, a, a, lda, nk);
    if (simd >= detail::kSimdAvx2) return subtract_products_avx2(y, len, a, a, lda, nk);
  }
#endif
  (void)simd;
  subtract_products_portable(y, len, a, a, lda, nk);
}

}  // namespace supernodal_detail

template <typename Scalar>
class SupernodalSolver final : public ReducedSystemSolver<Scalar> {
 public:
  using typename ReducedSystemSolver<Scalar>::MatrixX;
  using typename ReducedSystemSolver<Scalar>::VectorX;

  // offsets, sizes: S's blocks in offset order; lower[c]: the blocks r >= c coupled to block c, sorted.
  SupernodalSolver(int size, const std::vector<int>& offsets, const std::vector<int>& sizes,
                   const std::vector<std::vector<int>>& lower)
      : size_(size) {
    const int nb = int(offsets.size());
    if (nb == 0) return;
    order_blocks(nb, lower);
    std::vector<std::vector<int>> structure = block_structure(nb);
    make_supernodes(sizes, structure);
    plan_assembly(offsets, sizes, lower);
    plan_updates();
    // Per elimination position: the block's offset in S and its offset in the solves' permuted vector.
    permuted_offset_.assign(std::size_t(nb) + 1, 0);
    block_offset_.resize(std::size_t(nb));
    block_size_.resize(std::size_t(nb));
    for (std::size_t q = 0; q < std::size_t(nb); ++q) {
      const std::size_t b = std::size_t(order_[q]);
      block_offset_[q] = offsets[b];
      block_size_[q] = sizes[b];
      permuted_offset_[q + 1] = permuted_offset_[q] + sizes[b];
    }
  }

  bool solve(MatrixX& S_lower, const VectorX& rhs, VectorX& x) override {
    if (!factorize(S_lower)) return false;
    VectorX& y = y_;
    y.resize(size_);
    for (std::size_t q = 0; q < block_offset_.size(); ++q) {
      y.segment(permuted_offset_[q], block_size_[q]) = rhs.segment(block_offset_[q], block_size_[q]);
    }
    // L z = y by supernodes in order, then L^T w = z in reverse.
    for (const Supernode& s : supernodes_) {
      auto ys = y.segment(permuted_offset_[std::size_t(s.first)], s.cols);
      diagonal(s).template triangularView<Eigen::Lower>().solveInPlace(ys);
      if (s.rows == s.cols) continue;
      work_.head(s.rows - s.cols).noalias() = below(s) * ys;
      scatter_below(s, y);
    }
    for (auto s = supernodes_.rbegin(); s != supernodes_.rend(); ++s) {
      auto ys = y.segment(permuted_offset_[std::size_t(s->first)], s->cols);
      if (s->rows > s->cols) {
        gather_below(*s, y);
        ys.noalias() -= below(*s).transpose() * work_.head(s->rows - s->cols);
      }
      diagonal(*s).template triangularView<Eigen::Lower>().adjoint().solveInPlace(ys);
    }
    x.resize(size_);
    for (std::size_t q = 0; q < block_offset_.size(); ++q) {
      x.segment(block_offset_[q], block_size_[q]) = y.segment(permuted_offset_[q], block_size_[q]);
    }
    return x.allFinite();
  }

  int num_supernodes() const { return int(supernodes_.size()); }

 private:
  using PanelMap = Eigen::Map<MatrixX, 0, Eigen::OuterStride<>>;

  struct Supernode {
    int first = 0, end = 0;     // its columns: the blocks at elimination positions [first, end)
    int cols = 0, rows = 0;     // scalar columns; scalar rows (cols, then the rows below)
    std::size_t panel = 0;      // its rows x cols panel (column-major) in panels_
    std::vector<int> below;     // elimination positions of the row blocks below its columns, increasing
    std::vector<int> below_row; // each one's first row in the panel
  };
  // A block copied (S into a panel) or subtracted (an update into an ancestor's panel).
  struct BlockOp {
    std::size_t src, dst;
    int src_ld, dst_ld, rows, cols;
    bool transposed;  // assembly: the panel block is the transpose of S_lower's
    bool lower_only;  // a diagonal block: its lower part only (S_lower's upper part is stale; U is computed there only)
  };

  // AMD on the block graph: order_[q] is the block eliminated q-th, position_[b] its inverse.
  void order_blocks(int nb, const std::vector<std::vector<int>>& lower) {
    std::vector<Eigen::Triplet<double, int>> entries;
    for (int c = 0; c < nb; ++c) {
      for (int r : lower[std::size_t(c)]) {
        entries.emplace_back(r, c, 1.0);
        if (r != c) entries.emplace_back(c, r, 1.0);
      }
    }
    Eigen::SparseMatrix<double, Eigen::ColMajor, int> graph(nb, nb);
    graph.setFromTriplets(entries.begin(), entries.end());
    Eigen::PermutationMatrix<Eigen::Dynamic, Eigen::Dynamic, int> permutation;
    Eigen::AMDOrdering<int>()(graph, permutation);
    order_.assign(permutation.indices().data(), permutation.indices().data() + nb);
    position_.assign(std::size_t(nb), 0);
    for (int q = 0; q < nb; ++q) position_[std::size_t(order_[std::size_t(q)])] = q;
    neighbours_.assign(std::size_t(nb), {});
    for (int c = 0; c < nb; ++c) {
      for (int r : lower[std::size_t(c)]) {
        if (r == c) continue;
        neighbours_[std::size_t(position_[std::size_t(c)])].push_back(position_[std::size_t(r)]);
        neighbours_[std::size_t(position_[std::size_t(r)])].push_back(position_[std::size_t(c)]);
      }
    }
  }

  // The row blocks (positions > q) of each block column q of L: its couplings in S with later positions and
  // the rows of its elimination-tree children (whose parent is their first row below the diagonal).
  std::vector<std::vector<int>> block_structure(int nb) {
    std::vector<std::vector<int>> structure(static_cast<std::size_t>(nb)), children(static_cast<std::size_t>(nb));
    std::vector<int> mark(static_cast<std::size_t>(nb), -1);
    for (int q = 0; q < nb; ++q) {
      std::vector<int>& rows = structure[std::size_t(q)];
      auto add = [&](int r) {
        if (r > q && mark[std::size_t(r)] != q) {
          mark[std::size_t(r)] = q;
          rows.push_back(r);
        }
      };
      for (int r : neighbours_[std::size_t(q)]) add(r);
      for (int child : children[std::size_t(q)]) {
        for (int r : structure[std::size_t(child)]) add(r);
      }
      std::sort(rows.begin(), rows.end());
      if (!rows.empty()) children[std::size_t(rows.front())].push_back(q);
    }
    return structure;
  }

  // Runs of consecutive positions q, q + 1 with L_q = {q + 1} u L_{q+1} share one dense panel.
  void make_supernodes(const std::vector<int>& sizes, const std::vector<std::vector<int>>& structure) {
    const int nb = int(structure.size());
    supernodes_.clear();
    supernode_of_.assign(std::size_t(nb), 0);
    column_in_supernode_.assign(std::size_t(nb), 0);
    std::size_t panel = 0;
    for (int q = 0; q < nb;) {
      int end = q + 1;
      while (end < nb && nested(structure[std::size_t(end) - 1], end, structure[std::size_t(end)])) ++end;
      Supernode s;
      s.first = q;
      s.end = end;
      for (int k = q; k < end; ++k) {
        supernode_of_[std::size_t(k)] = int(supernodes_.size());
        column_in_supernode_[std::size_t(k)] = s.cols;
        s.cols += sizes[std::size_t(order_[std::size_t(k)])];
      }
      s.below = structure[std::size_t(end) - 1];
      s.rows = s.cols;
      for (int r : s.below) {
        s.below_row.push_back(s.rows);
        s.rows += sizes[std::size_t(order_[std::size_t(r)])];
      }
      s.panel = panel;
      panel += std::size_t(s.rows) * std::size_t(s.cols);
      supernodes_.push_back(std::move(s));
      q = end;
    }
    panels_.assign(panel, Scalar(0));
  }
  static bool nested(const std::vector<int>& previous, int q, const std::vector<int>& next) {
    return !previous.empty() && previous.front() == q && previous.size() == next.size() + 1 &&
           std::equal(next.begin(), next.end(), previous.begin() + 1);
  }

  // The panel row of block position r in supernode s (r one of its columns or of its rows below).
  int panel_row(const Supernode& s, int r) const {
    if (r < s.end) return column_in_supernode_[std::size_t(r)];
    const auto it = std::lower_bound(s.below.begin(), s.below.end(), r);
    return s.below_row[std::size_t(it - s.below.begin())];
  }
  // Where the block (row position r, column position c), r >= c, lives in the panels.
  std::size_t panel_index(int r, int c) const {
    const Supernode& s = supernodes_[std::size_t(supernode_of_[std::size_t(c)])];
    const std::size_t column = std::size_t(column_in_supernode_[std::size_t(c)]);
    return s.panel + std::size_t(panel_row(s, r)) + column * std::size_t(s.rows);
  }
  int panel_ld(int c) const { return supernodes_[std::size_t(supernode_of_[std::size_t(c)])].rows; }

  void plan_assembly(const std::vector<int>& offsets, const std::vector<int>& sizes,
                     const std::vector<std::vector<int>>& lower) {
    assembly_.clear();
    for (std::size_t c = 0; c < lower.size(); ++c) {
      for (int r : lower[c]) {
        const int pr = position_[std::size_t(r)], pc = position_[c];
        BlockOp op;
        op.src = std::size_t(offsets[std::size_t(r)]) + std::size_t(offsets[c]) * std::size_t(size_);
        op.src_ld = size_;
        op.transposed = pr < pc;
        op.lower_only = int(c) == r;
        const int row = std::max(pr, pc), col = std::min(pr, pc);
        op.dst = panel_index(row, col);
        op.dst_ld = panel_ld(col);
        op.rows = sizes[std::size_t(r)];
        op.cols = sizes[c];
        assembly_.push_back(op);
      }
    }
  }

  // For each supernode, the blocks of U = L_B L_B^T (lower; U's row i is the panel's row cols + i) and where
  // they go: block (r, c) of U into the panel of the supernode owning column c.
  void plan_updates() {
    updates_.clear();
    update_begin_.assign(supernodes_.size() + 1, 0);
    int max_below = 0;
    for (std::size_t k = 0; k < supernodes_.size(); ++k) {
      const Supernode& s = supernodes_[k];
      const int below_rows = s.rows - s.cols;
      max_below = std::max(max_below, below_rows);
      for (std::size_t j = 0; j < s.below.size(); ++j) {
        for (std::size_t i = j; i < s.below.size(); ++i) {
          const int r = s.below[i], c = s.below[j];
          BlockOp op;
          const std::size_t row = std::size_t(s.below_row[i] - s.cols), col = std::size_t(s.below_row[j] - s.cols);
          op.src = row + col * std::size_t(below_rows);
          op.src_ld = below_rows;
          op.dst = panel_index(r, c);
          op.dst_ld = panel_ld(c);
          op.rows = block_rows(s, i);
          op.cols = block_rows(s, j);
          op.transposed = false;
          op.lower_only = i == j;
          updates_.push_back(op);
        }
      }
      update_begin_[k + 1] = updates_.size();
    }
    update_storage_.assign(std::size_t(max_below) * std::size_t(max_below), Scalar(0));
    work_.resize(max_below);
  }
  static int block_rows(const Supernode& s, std::size_t i) {
    return (i + 1 < s.below_row.size() ? s.below_row[i + 1] : s.rows) - s.below_row[i];
  }

  PanelMap diagonal(const Supernode& s) {
    return PanelMap(panels_.data() + s.panel, s.cols, s.cols, Eigen::OuterStride<>(s.rows));
  }
  PanelMap below(const Supernode& s) {
    return PanelMap(panels_.data() + s.panel + s.cols, s.rows - s.cols, s.cols, Eigen::OuterStride<>(s.rows));
  }
  // work_ (the rows below s, stacked) subtracted from and gathered out of the permuted vector.
  void scatter_below(const Supernode& s, VectorX& y) {
    for (std::size_t i = 0; i < s.below.size(); ++i) {
      const int n = block_rows(s, i);
      y.segment(permuted_offset_[std::size_t(s.below[i])], n) -= work_.segment(s.below_row[i] - s.cols, n);
    }
  }
  void gather_below(const Supernode& s, const VectorX& y) {
    for (std::size_t i = 0; i < s.below.size(); ++i) {
      const int n = block_rows(s, i);
      work_.segment(s.below_row[i] - s.cols, n) = y.segment(permuted_offset_[std::size_t(s.below[i])], n);
    }
  }

  bool factorize(const MatrixX& S_lower) {
    std::fill(panels_.begin(), panels_.end(), Scalar(0));
    const Scalar* S = S_lower.data();
    for (const BlockOp& op : assembly_) {
      Scalar* dst = panels_.data() + op.dst;
      for (int j = 0; j < op.cols; ++j) {
        for (int i = op.lower_only ? j : 0; i < op.rows; ++i) {
          // transposed: panel (j, i) of the block holds S_lower's (i, j), i.e. the block is stored as its transpose.
          if (op.transposed) dst[j + std::size_t(i) * op.dst_ld] = S[op.src + i + std::size_t(j) * op.src_ld];
          else dst[i + std::size_t(j) * op.dst_ld] = S[op.src + i + std::size_t(j) * op.src_ld];
        }
      }
    }
    const int simd = detail::simd_level();
    double min_pivot = std::numeric_limits<double>::infinity();
    for (std::size_t k = 0; k < supernodes_.size(); ++k) {
      const Supernode& s = supernodes_[k];
      Scalar* panel = panels_.data() + s.panel;
      const std::size_t ld = std::size_t(s.rows);
      // Column j of the panel (rows j..) less its products with the columns before it, over the pivot's root:
      // column j of L_D and of L_B together (left-looking inside the supernode).
      for (int j = 0; j < s.cols; ++j) {
        Scalar* column = panel + std::size_t(j) + std::size_t(j) * ld;
        supernodal_detail::subtract_products(simd, column, s.rows - j, panel + j, s.rows, j);
        const Scalar pivot = column[0];
        // A NaN pivot fails the test too.
        if (!(pivot > Scalar(0))) return false;
        min_pivot = std::min(min_pivot, double(pivot));
        column[0] = std::sqrt(pivot);
        const Scalar inverse = Scalar(1) / column[0];
        for (int i = 1; i < s.rows - j; ++i) column[i] *= inverse;
      }
      if (s.rows == s.cols) continue;
      // U = -L_B L_B^T, lower triangle, column by column; then added to the ancestors' panels.
      const int m = s.rows - s.cols;
      Scalar* U = update_storage_.data();
      for (int u = 0; u < m; ++u) {
        Scalar* column = U + std::size_t(u) + std::size_t(u) * std::size_t(m);
        std::fill_n(column, m - u, Scalar(0));
        supernodal_detail::subtract_products(simd, column, m - u, panel + s.cols + u, s.rows, s.cols);
      }
      for (std::size_t e = update_begin_[k]; e < update_begin_[k + 1]; ++e) {
        const BlockOp& op = updates_[e];
        Scalar* dst = panels_.data() + op.dst;
        const Scalar* src = U + op.src;
        for (int j = 0; j < op.cols; ++j) {
          for (int i = op.lower_only ? j : 0; i < op.rows; ++i) {
            dst[std::size_t(i) + std::size_t(j) * std::size_t(op.dst_ld)] += src[std::size_t(i) + std::size_t(j) * std::size_t(m)];
          }
        }
      }
    }
    return supernodes_.empty() || pivot_ratio_acceptable<Scalar>(min_pivot, size_);
  }

  int size_;
  std::vector<int> order_, position_;
  std::vector<std::vector<int>> neighbours_;  // per position: the positions coupled to it in S
  std::vector<Supernode> supernodes_;
  std::vector<int> supernode_of_, column_in_supernode_;  // per position
  std::vector<int> permuted_offset_, block_offset_, block_size_;
  std::vector<BlockOp> assembly_, updates_;
  std::vector<std::size_t> update_begin_;
  std::vector<Scalar> panels_, update_storage_;
  VectorX y_, work_;
};

}  // namespace dynavig::solver
