#pragma once
// A non-linear least-squares problem: parameter blocks with their manifolds, and residuals of the
// residual concept (residual.hpp), grouped by type so the hot loops run on fixed-size Eigen blocks with
// one virtual call per residual and stage, never per scalar.
//
// Blocks are the caller's memory (as in Ceres): the problem keeps pointers, the solver writes the
// solution back in place. A block is free, constant, or eliminated (a 3-D point, tangent size 3, removed
// by the Schur complement; each residual touches at most one eliminated block).

#include <Eigen/Core>

#include <array>
#include <cmath>
#include <initializer_list>
#include <limits>
#include <map>
#include <memory>
#include <type_traits>
#include <unordered_map>
#include <utility>
#include <vector>

#include "dynavig/solver/loss.hpp"
#include "dynavig/solver/manifold.hpp"
#include "dynavig/solver/residual.hpp"
#include "dynavig/solver/simd.hpp"

namespace dynavig::solver {

template <typename Scalar>
struct ParameterBlock {
  using PlusFn = void (*)(const Scalar* x, const Scalar* delta, Scalar* x_plus);
  using MinusFn = void (*)(const Scalar* y, const Scalar* x, Scalar* delta);
  Scalar* values = nullptr;
  int ambient = 0;
  int tangent = 0;
  PlusFn plus = nullptr;
  MinusFn minus = nullptr;
  bool constant = false;
  bool eliminated = false;
};

// Where each block's tangent lives in the linear system, filled by the solver before linearising.
// The rows x 3 block at W of a point's W (column-major with leading dimension w_ld, solver.hpp); rows = T when
// T is fixed. Eigen stores a 1 x 3 matrix row-major, so for T = 1 w_ld is the inner stride.
template <int T, typename Scalar>
auto point_w_block(Scalar* W, int w_ld, int rows = T) {
  using Plain = std::remove_const_t<Scalar>;
  if constexpr (T == 1) {
    using Block = std::conditional_t<std::is_const_v<Scalar>, const Eigen::Matrix<Plain, 1, 3>, Eigen::Matrix<Plain, 1, 3>>;
    return Eigen::Map<Block, 0, Eigen::InnerStride<>>(W, Eigen::InnerStride<>(w_ld));
  } else {
    using Block = std::conditional_t<std::is_const_v<Scalar>, const Eigen::Matrix<Plain, T, 3>, Eigen::Matrix<Plain, T, 3>>;
    return Eigen::Map<Block, 0, Eigen::OuterStride<>>(W, rows, 3, Eigen::OuterStride<>(w_ld));
  }
}

struct SystemLayout {
  std::vector<int> pose_offset;  // per block: offset in the reduced system, -1 if constant or eliminated
  std::vector<int> point_index;  // per block: index among eliminated points, -1 otherwise
  int reduced_size = 0;
};

template <typename Scalar>
class ResidualGroupBase {
 public:
  virtual ~ResidualGroupBase() = default;
  virtual int size() const = 0;
  virtual int num_blocks() const = 0;
  virtual int num_residuals() const = 0;
  // The block ids of all residuals, residual l's num_blocks() at l * num_blocks(): loops over the structure
  // make one virtual call per group, not per residual.
  virtual const int* block_table() const = 0;
  // The slots of the pose-point coupling W, laid out as block_table() (-1 where unused).
  virtual int* w_slot_table() = 0;
  const int* block_ids(int l) const { return block_table() + std::size_t(l) * std::size_t(num_blocks()); }
  // Scalars of workspace for the group's residuals and Jacobians; the caller (the solver) owns it, so a
  // solver kept across problems reuses it.
  virtual std::size_t storage_size() const = 0;

  // The residuals' shared work at `values` (residual.hpp, prepared blocks) into `storage`: called once before
  // evaluate() at the same values, which reads it. None by default.
  virtual void prepare(const Scalar* const* values, Scalar* storage) const {
    (void)values;
    (void)storage;
  }
  // Evaluates residuals [begin, end) at the block values `values` (indexed by block id) into `storage`
  // (storage_size() scalars; one buffer: once the solver has accumulated them, a rejected trial's residuals
  // are never read), with tangent Jacobians when `jacobians`, applying the robust correction. Returns the
  // cost 0.5 sum rho(|r|^2), or NaN when a residual fails or is not finite. The other calls read `storage`.
  virtual Scalar evaluate(int begin, int end, const Scalar* const* values, const SystemLayout& layout,
                          bool jacobians, Scalar* storage) const = 0;
  // H(row block of block k, lower part) += J_k^T J_m for the residual's free blocks m at or before k;
  // g(k) += J_k^T r. H is column-major with leading dimension ld.
  virtual void add_pose_row(int l, int k, const SystemLayout& layout, const Scalar* storage,
                            Scalar* H, int ld, Scalar* g) const = 0;
  // Called by the solver once the layout is known, before any add_pose_rows at it. None by default.
  virtual void prepare_accumulation(const SystemLayout& layout) { (void)layout; }
  // add_pose_row for every residual l (in index order) and each of its blocks k with offset in [lo, hi).
  virtual void add_pose_rows(int lo, int hi, const SystemLayout& layout, const Scalar* storage,
                             Scalar* H, int ld, Scalar* g) const {
    for (int l = 0; l < size(); ++l) {
      const int* ids = block_ids(l);
      for (int k = 0; k < num_blocks(); ++k) {
        const int off = layout.pose_offset[ids[k]];
        if (off >= lo && off < hi) add_pose_row(l, k, layout, storage, H, ld, g);
      }
    }
  }
  // For residual l's eliminated block k: V += J_k^T J_k, gp += J_k^T r, W(slot of m) += J_m^T J_k, W
  // column-major with leading dimension w_ld (the point's W, solver.hpp).
  virtual void add_point(int l, int k, const SystemLayout& layout, const Scalar* storage, Scalar* V, Scalar* gp,
                         Scalar* W, int w_ld) const = 0;
  // add_point for the residuals residuals[0..count) (in order) of one point, each with the point at block k.
  virtual void add_points(const int* residuals, int count, int k, const SystemLayout& layout, const Scalar* storage,
                          Scalar* V, Scalar* gp, Scalar* W, int w_ld) const {
    for (int i = 0; i < count; ++i) add_point(residuals[i], k, layout, storage, V, gp, W, w_ld);
  }
  // Raw access for marginalisation: whitened, corrected residual and row-major Jacobian of block k.
  virtual const Scalar* residual(int l, const Scalar* storage) const = 0;
  virtual const Scalar* jacobian(int l, int k, const Scalar* storage) const = 0;
  virtual int tangent_size(int k) const = 0;
};

template <typename R>
class ResidualGroup final : public ResidualGroupBase<typename R::Scalar> {
 public:
  using Scalar = typename R::Scalar;
  static constexpr int M = R::kNumResiduals;
  static constexpr int K = int(R::kTangentSizes.size());

  void add(const R& residual, const std::array<int, K>& blocks, const Loss<Scalar>& loss) {
    if constexpr (kHasPreparedBlocks<R>) prepared_slot_.push_back(prepared_slot(residual, blocks));
    residuals_.push_back(residual);
    blocks_.push_back(blocks);
    losses_.push_back(loss);
    std::array<int, K> none;
    none.fill(-1);
    slots_.push_back(none);
  }

  int size() const override { return int(residuals_.size()); }
  int num_blocks() const override { return K; }
  int num_residuals() const override { return M; }
  int tangent_size(int k) const override { return R::kTangentSizes[k]; }
  // std::array<int, K> has no padding (asserted below): the vectors' elements are K ints each, back to back.
  const int* block_table() const override { return reinterpret_cast<const int*>(blocks_.data()); }
  int* w_slot_table() override { return reinterpret_cast<int*>(slots_.data()); }

  std::size_t storage_size() const override { return std::size_t(size()) * kStride + prepared_size(); }

  void prepare(const Scalar* const* values, Scalar* storage) const override {
    if constexpr (kHasPreparedBlocks<R>) {
      Scalar* prepared = storage + std::size_t(size()) * kStride;
      for (std::size_t slot = 0; slot < slot_owner_.size(); ++slot) {
        const int l = slot_owner_[slot];
        const Scalar* block_values[K];
        for (int k = 0; k < K; ++k) block_values[k] = values[blocks_[std::size_t(l)][std::size_t(k)]];
        residuals_[std::size_t(l)].prepare(block_values, prepared + slot * std::size_t(R::kPreparedSize));
      }
    } else {
      (void)values;
      (void)storage;
    }
  }

  Scalar evaluate(int begin, int end, const Scalar* const* values, const SystemLayout& layout,
                  bool want_jacobians, Scalar* storage) const override {
    Scalar cost(0);
    for (int l = begin; l < end; ++l) {
      Scalar* out = storage + std::size_t(l) * kStride;
      const Scalar* block_values[K];
      Scalar* jacobians[K];
      for (int k = 0; k < K; ++k) {
        const int b = blocks_[l][k];
        block_values[k] = values[b];
        const bool free = layout.pose_offset[b] >= 0 || layout.point_index[b] >= 0;
        jacobians[k] = (want_jacobians && free) ? out + M + kJacobianOffset[k] : nullptr;
      }
      if (!evaluate_one(l, block_values, storage, out, want_jacobians ? jacobians : nullptr)) {
        return std::numeric_limits<Scalar>::quiet_NaN();
      }
      Eigen::Map<Eigen::Matrix<Scalar, M, 1>> r(out);
      if (!r.allFinite()) return std::numeric_limits<Scalar>::quiet_NaN();
      const Scalar s = r.squaredNorm();
      Scalar rho(0), rho1(0), rho2(0);
      losses_[l].evaluate(s, &rho, &rho1, &rho2);
      cost += Scalar(0.5) * rho;
      if (losses_[l].kind == LossKind::kTrivial) {
        if (want_jacobians && !jacobians_finite(out, jacobians)) return std::numeric_limits<Scalar>::quiet_NaN();
        continue;
      }
      const auto c = losses_[l].correction(s, rho1, rho2);
      if (want_jacobians) {
        for (int k = 0; k < K; ++k) {
          if (!jacobians[k]) continue;
          Eigen::Map<Eigen::Matrix<Scalar, M, Eigen::Dynamic, Eigen::RowMajor>> J(jacobians[k], M, R::kTangentSizes[k]);
          if (c.alpha_over_s != Scalar(0)) J -= c.alpha_over_s * r * (r.transpose() * J);
          J *= c.jacobian_scale;
        }
        if (!jacobians_finite(out, jacobians)) return std::numeric_limits<Scalar>::quiet_NaN();
      }
      r *= c.residual_scale;
    }
    return cost;
  }

  void add_pose_row(int l, int k, const SystemLayout& layout, const Scalar* storage,
                    Scalar* H, int ld, Scalar* g) const override {
    dispatch_run_row(&l, 1, k, layout, storage, H, ld, g, std::make_integer_sequence<int, K>());
  }

  // Runs: the residuals on the same free pose blocks (a camera's reprojections, an object's features in one
  // frame) add to the same blocks of H and g, so each run sums its products locally and adds them once.
  // Residuals are sorted by their blocks' offsets (a least-significant-first radix sort: linear, and stable,
  // so a run's residuals stay in index order); a run is a stretch of equal offsets.
  void prepare_accumulation(const SystemLayout& layout) override {
    const std::size_t n = std::size_t(size());
    const std::size_t buckets = std::size_t(layout.reduced_size) + 1;  // offset + 1: not free is 0
    auto digit = [&](int l, int k) { return std::size_t(layout.pose_offset[blocks_[std::size_t(l)][std::size_t(k)]] + 1); };
    order_.resize(n);
    sorted_.resize(n);
    for (std::size_t l = 0; l < n; ++l) order_[l] = int(l);
    for (int k = K - 1; k >= 0; --k) {
      bucket_begin_.assign(buckets + 1, 0);
      for (int l : order_) ++bucket_begin_[digit(l, k) + 1];
      for (std::size_t b = 0; b < buckets; ++b) bucket_begin_[b + 1] += bucket_begin_[b];
      for (int l : order_) sorted_[std::size_t(bucket_begin_[digit(l, k)]++)] = l;
      order_.swap(sorted_);
    }
    run_begin_.clear();
    run_residuals_.clear();
    auto same_blocks = [&](int a, int b) {
      for (int k = 0; k < K; ++k) {
        if (digit(a, k) != digit(b, k)) return false;
      }
      return true;
    };
    auto any_free = [&](int l) {
      for (int k = 0; k < K; ++k) {
        if (digit(l, k) > 0) return true;
      }
      return false;
    };
    for (std::size_t i = 0; i < n; ++i) {
      const int l = order_[i];
      if (!any_free(l)) continue;  // adds nothing to H or g (a prior on a point, say)
      if (run_residuals_.empty() || !same_blocks(run_residuals_.back(), l)) run_begin_.push_back(int(run_residuals_.size()));
      run_residuals_.push_back(l);
    }
    run_begin_.push_back(int(run_residuals_.size()));
  }

  // Each run's sums for its blocks k with offset in [lo, hi).
  void add_pose_rows(int lo, int hi, const SystemLayout& layout, const Scalar* storage,
                     Scalar* H, int ld, Scalar* g) const override {
    for (std::size_t r = 0; r + 1 < run_begin_.size(); ++r) {
      const int* run = run_residuals_.data() + run_begin_[r];
      const int count = run_begin_[r + 1] - run_begin_[r];
      for (int k = 0; k < K; ++k) {
        const int off = layout.pose_offset[blocks_[std::size_t(run[0])][std::size_t(k)]];
        if (off >= lo && off < hi) dispatch_run_row(run, count, k, layout, storage, H, ld, g, std::make_integer_sequence<int, K>());
      }
    }
  }

  void add_point(int l, int k, const SystemLayout& layout, const Scalar* storage, Scalar* V, Scalar* gp,
                 Scalar* W, int w_ld) const override {
    add_points(&l, 1, k, layout, storage, V, gp, W, w_ld);
  }
  // V and g_p summed over the residuals locally and added once; each residual's W blocks as they come.
  void add_points(const int* residuals, int count, int k, const SystemLayout& layout, const Scalar* storage,
                  Scalar* V, Scalar* gp, Scalar* W, int w_ld) const override {
    dispatch_points(residuals, count, k, layout, storage, V, gp, W, w_ld, std::make_integer_sequence<int, K>());
  }

  const Scalar* residual(int l, const Scalar* storage) const override {
    return storage + std::size_t(l) * kStride;
  }
  const Scalar* jacobian(int l, int k, const Scalar* storage) const override {
    return storage + std::size_t(l) * kStride + M + kJacobianOffset[k];
  }

 private:
  bool evaluate_one(int l, const Scalar* const* block_values, const Scalar* storage, Scalar* out, Scalar* const* jacobians) const {
    if constexpr (kHasPreparedBlocks<R>) {
      const Scalar* prepared = storage + std::size_t(size()) * kStride + std::size_t(prepared_slot_[std::size_t(l)]) * R::kPreparedSize;
      return residuals_[std::size_t(l)].evaluate(block_values, prepared, out, jacobians);
    } else {
      (void)storage;
      return residuals_[std::size_t(l)].evaluate(block_values, out, jacobians);
    }
  }

  std::size_t prepared_size() const {
    if constexpr (kHasPreparedBlocks<R>) return slot_owner_.size() * std::size_t(R::kPreparedSize);
    return 0;
  }

  // The slot of the residual's prepared work: one per distinct set of prepared blocks and sharing class.
  int prepared_slot(const R& residual, const std::array<int, K>& blocks) {
    std::array<int, K> key;  // the prepared blocks' ids, then -1 (no allocation per residual)
    key.fill(-1);
    for (std::size_t i = 0; i < R::kPreparedBlocks.size(); ++i) key[i] = blocks[std::size_t(R::kPreparedBlocks[i])];
    std::vector<int>& candidates = slots_by_blocks_[key];
    for (int slot : candidates) {
      if (residuals_[std::size_t(slot_owner_[std::size_t(slot)])].shares_prepared(residual)) return slot;
    }
    const int slot = int(slot_owner_.size());
    slot_owner_.push_back(size());
    candidates.push_back(slot);
    return slot;
  }

  static constexpr std::array<int, K> jacobian_offsets() {
    std::array<int, K> offsets{};
    int total = 0;
    for (int k = 0; k < K; ++k) {
      offsets[k] = total;
      total += M * R::kTangentSizes[k];
    }
    return offsets;
  }
  static constexpr int stride() {
    int total = M;
    for (int k = 0; k < K; ++k) total += M * R::kTangentSizes[k];
    return total;
  }
  static constexpr std::array<int, K> kJacobianOffset = jacobian_offsets();
  static constexpr int kStride = stride();

  template <int k>
  using JacobianMap = Eigen::Map<const Eigen::Matrix<Scalar, M, R::kTangentSizes[k],
                                                     (R::kTangentSizes[k] == 1 && M != 1) ? Eigen::ColMajor : Eigen::RowMajor>>;

  static bool jacobians_finite(const Scalar* out, Scalar* const* jacobians) {
    (void)out;
    return jacobians_finite_from<0>(jacobians);
  }
  // Fixed sizes per block (unrolled), not one runtime-sized loop per block.
  template <int k>
  static bool jacobians_finite_from(Scalar* const* jacobians) {
    if constexpr (k == K) {
      return true;
    } else {
      if (jacobians[k] && !Eigen::Map<const Eigen::Matrix<Scalar, M * R::kTangentSizes[k], 1>>(jacobians[k]).allFinite()) return false;
      return jacobians_finite_from<k + 1>(jacobians);
    }
  }

  // For the residuals run[0..count) (all on the same blocks): g(k) += sum J_k^T r and the H block (row block
  // of k, column block of m) += sum J_k^T J_m for each free m with offset <= offset of k, each sum formed
  // locally and added to g and H once.
  template <int... ms>
  void dispatch_run_row(const int* run, int count, int k, const SystemLayout& layout, const Scalar* storage, Scalar* H,
                        int ld, Scalar* g, std::integer_sequence<int, ms...>) const {
    // Select the compile-time k, then loop over the compile-time m's.
    (void)std::initializer_list<int>{(ms == k ? (add_run_row<ms>(run, count, layout, storage, H, ld, g), 0) : 0)...};
  }

  template <int k>
  void add_run_row(const int* run, int count, const SystemLayout& layout, const Scalar* storage, Scalar* H, int ld,
                   Scalar* g) const {
    constexpr int Tk = R::kTangentSizes[k];
    Eigen::Matrix<Scalar, Tk, 1> gk = Eigen::Matrix<Scalar, Tk, 1>::Zero();
    if constexpr (M > 3) {
      run_sum_rows<Tk, 1, false>(run, count, storage, M + kJacobianOffset[k], 0, gk);
    } else if (!run_sum_wide<Tk, 1>(run, count, storage, M + kJacobianOffset[k], 0, gk)) {
      for (int i = 0; i < count; ++i) {
        const Scalar* base = storage + std::size_t(run[i]) * kStride;
        gk.noalias() += JacobianMap<k>(base + M + kJacobianOffset[k]).transpose() * Eigen::Map<const Eigen::Matrix<Scalar, M, 1>>(base);
      }
    }
    const int row = layout.pose_offset[blocks_[std::size_t(run[0])][std::size_t(k)]];
    Eigen::Map<Eigen::Matrix<Scalar, Tk, 1>>(g + row) += gk;
    add_run_blocks<k>(run, count, layout, storage, H, ld, row, std::make_integer_sequence<int, K>());
  }

  template <int k, int... ms>
  void add_run_blocks(const int* run, int count, const SystemLayout& layout, const Scalar* storage, Scalar* H, int ld,
                      int row, std::integer_sequence<int, ms...>) const {
    (void)std::initializer_list<int>{(add_run_block<k, ms>(run, count, layout, storage, H, ld, row), 0)...};
  }

  template <int k, int m>
  void add_run_block(const int* run, int count, const SystemLayout& layout, const Scalar* storage, Scalar* H, int ld,
                     int row) const {
    const int col = layout.pose_offset[blocks_[std::size_t(run[0])][std::size_t(m)]];
    if (col < 0 || col > row) return;
    constexpr int Tk = R::kTangentSizes[k];
    constexpr int Tm = R::kTangentSizes[m];
    Eigen::Matrix<Scalar, Tk, Tm> sum = Eigen::Matrix<Scalar, Tk, Tm>::Zero();
    if constexpr (M > 3) {
      // The upper part of a diagonal block's sum may be left zero (H is read through its lower triangle).
      if (col == row) {
        run_sum_rows<Tk, Tm, Tk == Tm>(run, count, storage, M + kJacobianOffset[k], M + kJacobianOffset[m], sum);
      } else {
        run_sum_rows<Tk, Tm, false>(run, count, storage, M + kJacobianOffset[k], M + kJacobianOffset[m], sum);
      }
    } else if (!run_sum_wide<Tk, Tm>(run, count, storage, M + kJacobianOffset[k], M + kJacobianOffset[m], sum)) {
      // Few residual rows (reprojections: 2): the whole block as one coefficient-wise product, the upper part
      // of a diagonal block included.
      for (int i = 0; i < count; ++i) {
        const Scalar* base = storage + std::size_t(run[i]) * kStride;
        const Eigen::Matrix<Scalar, Tk, M> JkT = JacobianMap<k>(base + M + kJacobianOffset[k]).transpose();
        sum.noalias() += JkT.lazyProduct(JacobianMap<m>(base + M + kJacobianOffset[m]));
      }
    }
    // A fixed-size block of the column-major H: a Map of a 1 x n matrix would be row-major and walk the
    // wrong way through memory.
    Eigen::Map<Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic>> H_map(H, ld, ld);
    H_map.template block<Tk, Tm>(row, col) += sum;
  }

  // sum = the run's sum of A^T B (A: M x Ta at a_offset, B: M x Tb at b_offset in each residual's storage, both
  // row-major) on AVX-512F where the CPU has it (simd.hpp), for two-row residuals in double: column j in one
  // vector, per residual a_0 b_0j + a_1 b_1j (a_i row i of A) added to it. These are the portable lazy product's
  // operations per entry in its order (two terms have one order), without FMA (the explicit rounding, as in the
  // Schur pass, solver.hpp), so the sums are bit-identical to it. False (nothing done) where it does not apply.
  template <int Ta, int Tb>
  static bool run_sum_wide(const int* run, int count, const Scalar* storage, int a_offset, int b_offset,
                           Eigen::Matrix<Scalar, Ta, Tb>& sum) {
#if DYNAVIG_SOLVER_AVX2_DISPATCH
    if constexpr (std::is_same_v<Scalar, double> && M == 2 && Ta <= 8 && Tb <= 8) {
      if (detail::simd_level() < detail::kSimdAvx512) return false;
      alignas(64) double columns[8 * Tb];  // whole vectors, then by entry into sum (whatever its storage order)
      run_sum_avx512<Ta, Tb>(run, count, storage, a_offset, b_offset, columns);
      for (int j = 0; j < Tb; ++j) {
        for (int i = 0; i < Ta; ++i) sum(i, j) = columns[8 * j + i];
      }
      return true;
    }
#endif
    (void)run, (void)count, (void)storage, (void)a_offset, (void)b_offset, (void)sum;
    return false;
  }
  // sum = the run's sum of A^T B (A: M x Ta at a_offset, B: M x Tb at b_offset in each residual's storage, both
  // row-major) for residuals of more than three rows: per residual and entry, the rows' products added in row
  // order, the total then added to the entry's sum; kLower: the entries on and below the diagonal only (the
  // other ones stay zero). On AVX-512F (double, Ta <= 16) a column of A^T B is one or two vectors, computed
  // with the same operations in the same order without FMA (as run_sum_wide): bit-identical.
  template <int Ta, int Tb, bool kLower>
  static void run_sum_rows(const int* run, int count, const Scalar* storage, int a_offset, int b_offset,
                           Eigen::Matrix<Scalar, Ta, Tb>& sum) {
#if DYNAVIG_SOLVER_AVX2_DISPATCH
    if constexpr (std::is_same_v<Scalar, double> && Ta <= 16) {
      if (detail::simd_level() >= detail::kSimdAvx512) {
        alignas(64) double columns[16 * Tb];
        run_sum_rows_avx512<Ta, Tb>(run, count, storage, a_offset, b_offset, columns);
        for (int j = 0; j < Tb; ++j) {
          for (int i = kLower ? j : 0; i < Ta; ++i) sum(i, j) = columns[16 * j + i];
        }
        return;
      }
    }
#endif
    for (int i = 0; i < count; ++i) {
      const Scalar* A = storage + std::size_t(run[i]) * kStride + a_offset;
      const Scalar* B = storage + std::size_t(run[i]) * kStride + b_offset;
      for (int j = 0; j < Tb; ++j) {
        Scalar t[Ta];  // the entries of column j, each summed over the rows in order
        for (int a = kLower ? j : 0; a < Ta; ++a) t[a] = A[a] * B[j];
        for (int c = 1; c < M; ++c) {
          for (int a = kLower ? j : 0; a < Ta; ++a) t[a] += A[c * Ta + a] * B[c * Tb + j];
        }
        for (int a = kLower ? j : 0; a < Ta; ++a) sum(a, j) += t[a];
      }
    }
  }
#if DYNAVIG_SOLVER_AVX2_DISPATCH
#if defined(__GNUC__) && !defined(__clang__)  // GCC bug 105593, as in solver.hpp
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wuninitialized"
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif
  template <int Ta, int Tb>
  __attribute__((target("avx512f"))) static void run_sum_avx512(const int* run, int count, const double* storage,
                                                                int a_offset, int b_offset, double* columns) {
    constexpr int kRound = _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC;
    const __mmask8 lanes = __mmask8((1u << Ta) - 1u);
    __m512d acc[Tb];
    for (int j = 0; j < Tb; ++j) acc[j] = _mm512_setzero_pd();
    for (int i = 0; i < count; ++i) {
      const double* base = storage + std::size_t(run[i]) * kStride;
      const double* A = base + a_offset;
      const double* B = base + b_offset;
      const __m512d a0 = _mm512_maskz_loadu_pd(lanes, A), a1 = _mm512_maskz_loadu_pd(lanes, A + Ta);
      for (int j = 0; j < Tb; ++j) {
        const __m512d term = _mm512_add_round_pd(_mm512_mul_round_pd(a0, _mm512_set1_pd(B[j]), kRound),
                                                 _mm512_mul_round_pd(a1, _mm512_set1_pd(B[Tb + j]), kRound), kRound);
        acc[j] = _mm512_add_round_pd(acc[j], term, kRound);
      }
    }
    for (int j = 0; j < Tb; ++j) _mm512_store_pd(columns + 8 * j, acc[j]);
  }
  // run_sum_rows on AVX-512F: column j of A^T B in columns[16 j .. 16 j + Ta) (the run's sums kept there, a
  // residual's in registers).
  template <int Ta, int Tb>
  __attribute__((target("avx512f"))) static void run_sum_rows_avx512(const int* run, int count, const double* storage,
                                                                     int a_offset, int b_offset, double* columns) {
    constexpr int kRound = _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC;
    constexpr int kHalves = Ta > 8 ? 2 : 1;
    const __mmask8 lanes[2] = {__mmask8(Ta >= 8 ? 0xffu : (1u << Ta) - 1u), __mmask8(Ta > 8 ? (1u << (Ta - 8)) - 1u : 0u)};
    for (int j = 0; j < Tb; ++j) {
      for (int h = 0; h < kHalves; ++h) _mm512_store_pd(columns + 16 * j + 8 * h, _mm512_setzero_pd());
    }
    for (int i = 0; i < count; ++i) {
      const double* A = storage + std::size_t(run[i]) * kStride + a_offset;
      const double* B = storage + std::size_t(run[i]) * kStride + b_offset;
      __m512d t[Tb][kHalves];
      for (int c = 0; c < M; ++c) {
        for (int h = 0; h < kHalves; ++h) {
          const __m512d a = _mm512_maskz_loadu_pd(lanes[h], A + c * Ta + 8 * h);
          for (int j = 0; j < Tb; ++j) {
            const __m512d product = _mm512_mul_round_pd(a, _mm512_set1_pd(B[c * Tb + j]), kRound);
            t[j][h] = c == 0 ? product : _mm512_add_round_pd(t[j][h], product, kRound);
          }
        }
      }
      for (int j = 0; j < Tb; ++j) {
        for (int h = 0; h < kHalves; ++h) {
          double* column = columns + 16 * j + 8 * h;
          _mm512_store_pd(column, _mm512_add_round_pd(_mm512_load_pd(column), t[j][h], kRound));
        }
      }
    }
  }
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic pop
#endif
#endif

  template <int... ms>
  void dispatch_points(const int* residuals, int count, int k, const SystemLayout& layout, const Scalar* storage,
                       Scalar* V, Scalar* gp, Scalar* W, int w_ld, std::integer_sequence<int, ms...>) const {
    (void)std::initializer_list<int>{(ms == k ? (add_points_for<ms>(residuals, count, layout, storage, V, gp, W, w_ld), 0) : 0)...};
  }

  template <int k>
  void add_points_for(const int* residuals, int count, const SystemLayout& layout, const Scalar* storage, Scalar* V,
                      Scalar* gp, Scalar* W, int w_ld) const {
    if constexpr (R::kTangentSizes[k] == 3) {
      Eigen::Matrix<Scalar, 3, 3> V_sum = Eigen::Matrix<Scalar, 3, 3>::Zero();
      Eigen::Matrix<Scalar, 3, 1> gp_sum = Eigen::Matrix<Scalar, 3, 1>::Zero();
      const bool wide = run_sum_wide<3, 3>(residuals, count, storage, M + kJacobianOffset[k], M + kJacobianOffset[k], V_sum) &&
                        run_sum_wide<3, 1>(residuals, count, storage, M + kJacobianOffset[k], 0, gp_sum);
      for (int i = 0; i < count; ++i) {
        const int l = residuals[i];
        const Scalar* base = storage + std::size_t(l) * kStride;
        Eigen::Map<const Eigen::Matrix<Scalar, M, 1>> r(base);
        // A local copy in the layout of the maps: stores into W could alias the storage they read.
        const Eigen::Matrix<Scalar, 3, M> JpT = JacobianMap<k>(base + M + kJacobianOffset[k]).transpose();
        if (!wide) {
          V_sum.noalias() += JpT * JpT.transpose();
          gp_sum.noalias() += JpT * r;
        }
        add_couplings<k>(l, layout, base, JpT, W, w_ld, std::make_integer_sequence<int, K>());
      }
      Eigen::Map<Eigen::Matrix<Scalar, 3, 3>>(V) += V_sum;
      Eigen::Map<Eigen::Matrix<Scalar, 3, 1>>(gp) += gp_sum;
    }
  }

  template <int k, int... ms>
  void add_couplings(int l, const SystemLayout& layout, const Scalar* base, const Eigen::Matrix<Scalar, 3, M>& JpT,
                     Scalar* W, int w_ld, std::integer_sequence<int, ms...>) const {
    (void)std::initializer_list<int>{(add_coupling<k, ms>(l, layout, base, JpT, W, w_ld), 0)...};
  }

  template <int k, int m>
  void add_coupling(int l, const SystemLayout& layout, const Scalar* base, const Eigen::Matrix<Scalar, 3, M>& JpT,
                    Scalar* W, int w_ld) const {
    if (m == k || layout.pose_offset[blocks_[l][m]] < 0) return;
    constexpr int Tm = R::kTangentSizes[m];
    const Eigen::Matrix<Scalar, Tm, M> JmT = JacobianMap<m>(base + M + kJacobianOffset[m]).transpose();
    point_w_block<Tm>(W + slots_[l][m], w_ld).noalias() += JmT * JpT.transpose();
  }

  std::vector<R> residuals_;
  std::vector<std::array<int, K>> blocks_;
  std::vector<std::array<int, K>> slots_;
  static_assert(sizeof(std::array<int, K>) == K * sizeof(int), "block_table() reads the ids as one int array");
  std::vector<Loss<Scalar>> losses_;
  // Prepared blocks (residual.hpp): per residual its slot; per slot the residual whose prepare fills it.
  std::vector<int> prepared_slot_, slot_owner_;
  std::map<std::array<int, K>, std::vector<int>> slots_by_blocks_;
  // Accumulation runs (prepare_accumulation): run r is run_residuals_[run_begin_[r] .. run_begin_[r + 1]).
  std::vector<int> run_begin_, run_residuals_;
  std::vector<int> order_, sorted_, bucket_begin_;  // prepare_accumulation's workspace, kept for its memory
};

template <typename Scalar>
class Problem {
 public:
  using Block = ParameterBlock<Scalar>;

  // Adds (or finds) the block at `values` with manifold Manifold (manifold.hpp). Returns its id.
  template <typename Manifold>
  int add_parameter_block(Scalar* values) {
    return add_parameter_block(values, Manifold::kAmbient, Manifold::kTangent, &Manifold::template plus<Scalar>,
                               &Manifold::template minus<Scalar>);
  }
  int add_parameter_block(Scalar* values, int ambient, int tangent, typename Block::PlusFn plus,
                          typename Block::MinusFn minus) {
    const auto found = index_.find(values);
    if (found != index_.end()) return found->second;
    Block block;
    block.values = values;
    block.ambient = ambient;
    block.tangent = tangent;
    block.plus = plus;
    block.minus = minus;
    blocks_.push_back(block);
    index_.emplace(values, int(blocks_.size()) - 1);
    return int(blocks_.size()) - 1;
  }

  int block_id(const Scalar* values) const {
    const auto found = index_.find(const_cast<Scalar*>(values));
    return found == index_.end() ? -1 : found->second;
  }
  void set_constant(int id, bool constant = true) { blocks_[id].constant = constant; }
  // Marks a 3-D point block for elimination by the Schur complement; false if its tangent is not 3.
  bool set_eliminated(int id, bool eliminated = true) {
    if (blocks_[id].tangent != 3) return false;
    blocks_[id].eliminated = eliminated;
    return true;
  }

  // Adds a residual on the blocks `blocks` (ids, in the residual's block order).
  template <typename R>
  void add_residual(const R& residual, const std::array<int, int(R::kTangentSizes.size())>& blocks,
                    const Loss<Scalar>& loss = Loss<Scalar>::trivial()) {
    group<R>().add(residual, blocks, loss);
    ++num_residual_blocks_;
  }

  // Adds a residual group of the caller's making (e.g. a marginalisation prior, marginalization.hpp).
  void add_group(std::unique_ptr<ResidualGroupBase<Scalar>> group) {
    num_residual_blocks_ += group->size();
    groups_.push_back(std::move(group));
    group_tags_.push_back(nullptr);
  }

  int num_blocks() const { return int(blocks_.size()); }
  const Block& block(int id) const { return blocks_[id]; }
  Block& block(int id) { return blocks_[id]; }
  int num_groups() const { return int(groups_.size()); }
  ResidualGroupBase<Scalar>& group(int g) { return *groups_[g]; }
  const ResidualGroupBase<Scalar>& group(int g) const { return *groups_[g]; }
  int num_residual_blocks() const { return num_residual_blocks_; }

 private:
  // One group per residual type; the type's tag is the address of a function-local static (no RTTI).
  template <typename R>
  static const void* type_tag() {
    static const char tag = 0;
    return &tag;
  }
  template <typename R>
  ResidualGroup<R>& group() {
    const void* tag = type_tag<R>();
    for (std::size_t g = 0; g < group_tags_.size(); ++g) {
      if (group_tags_[g] == tag) return static_cast<ResidualGroup<R>&>(*groups_[g]);
    }
    groups_.push_back(std::make_unique<ResidualGroup<R>>());
    group_tags_.push_back(tag);
    return static_cast<ResidualGroup<R>&>(*groups_.back());
  }

  std::vector<Block> blocks_;
  std::unordered_map<Scalar*, int> index_;
  std::vector<std::unique_ptr<ResidualGroupBase<Scalar>>> groups_;
  std::vector<const void*> group_tags_;
  int num_residual_blocks_ = 0;
};

}  // namespace dynavig::solver
