#pragma once
// Levenberg-Marquardt / Gauss-Newton with the Schur complement on 3-D points (DESIGN §5).
//
// Each iteration linearises every residual (whitened, robust-corrected), forms per point
// V = sum J_p^T J_p, g_p, and the couplings W_ip = sum J_i^T J_p, eliminates the points,
//   S = H_pp + lambda D - sum_p W_p (V_p + lambda D_p)^-1 W_p^T,   b = g - sum_p W_p (V_p + lambda D_p)^-1 g_p,
// solves S dx = -b on a dense or sparse Cholesky back end, and back-substitutes
//   dx_p = -(V_p + lambda D_p)^-1 (g_p + W_p^T dx).
// Damping follows Ceres' Levenberg-Marquardt strategy (Madsen, Nielsen, Tingleff, "Methods for non-linear
// least squares problems", 2004, §3.2): D = diag(J^T J) clamped to [1e-6, 1e32], lambda = 1 / radius,
// gain ratio rho = actual / predicted decrease; on success radius /= max(1/3, 1 - (2 rho - 1)^3), on failure
// radius /= nu, nu *= 2. Every stage is parallel over points or over rows of S, each output owned by one
// task, so the result is bit-identical for any thread count.

#include <Eigen/Cholesky>
#include <Eigen/Core>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <memory>
#include <type_traits>
#include <vector>

#include "dynavig/solver/cholmod_backend.hpp"
#include "dynavig/solver/linear_solvers.hpp"
#include "dynavig/solver/parallel.hpp"
#include "dynavig/solver/problem.hpp"
#include "dynavig/solver/simd.hpp"
#include "dynavig/solver/supernodal.hpp"

namespace dynavig::solver {

enum class Algorithm { kLevenbergMarquardt, kGaussNewton };

enum class Termination {
  kFunctionTolerance,   // converged: relative cost decrease below function_tolerance
  kGradientTolerance,   // converged: max |gradient| below gradient_tolerance
  kParameterTolerance,  // converged: step below parameter_tolerance (|x| + parameter_tolerance)
  kMaxIterations,       // stopped: iteration limit
  kNoProgress,          // stopped: LM could not find a decreasing step (radius collapsed, or invalid steps)
  kInvalidInitialValues,  // failed: a residual or Jacobian is not finite, or a residual failed, at the start
  kLinearSolverFailure,   // failed: Gauss-Newton met a rank-deficient or non-positive-definite system
  kInvalidProblem,        // failed: a residual touches two eliminated blocks
};

inline const char* to_string(Termination t) {
  switch (t) {
    case Termination::kFunctionTolerance: return "function tolerance reached";
    case Termination::kGradientTolerance: return "gradient tolerance reached";
    case Termination::kParameterTolerance: return "parameter tolerance reached";
    case Termination::kMaxIterations: return "maximum number of iterations reached";
    case Termination::kNoProgress: return "no decreasing step found (rank-deficient or non-finite system)";
    case Termination::kInvalidInitialValues: return "residual or Jacobian not finite at the initial values";
    case Termination::kLinearSolverFailure: return "linear system not positive definite (rank deficiency?)";
    case Termination::kInvalidProblem: return "a residual touches two eliminated blocks";
  }
  return "?";
}

inline bool converged(Termination t) {
  return t == Termination::kFunctionTolerance || t == Termination::kGradientTolerance ||
         t == Termination::kParameterTolerance;
}

struct SolverOptions {
  Algorithm algorithm = Algorithm::kLevenbergMarquardt;
  LinearSolverType linear_solver = LinearSolverType::kAuto;
  // kAuto picks dense Cholesky when the reduced system is small or nearly dense (sparse factorisation
  // gains little there: BAL's reduced camera systems are full), else a sparse one: the project's supernodal
  // Cholesky on the block pattern up to cholmod_min_size, CHOLMOD's beyond (where CHOLMOD is built; else the
  // supernodal one). On the Window10 benchmark's 393-dim system it factorises 3x faster than Eigen's
  // simplicial LLT and CHOLMOD (bench/RESULTS.md).
  int dense_max_size = 100;
  double dense_min_density = 0.3;  // fraction of the lower triangle that is structurally non-zero
  int cholmod_min_size = 1000;
  int max_iterations = 50;   // linear solves, successful or not (as Ceres' max_num_iterations)
  double function_tolerance = 1e-6;
  double gradient_tolerance = 1e-10;
  double parameter_tolerance = 1e-8;
  double initial_trust_region_radius = 1e4;
  double max_trust_region_radius = 1e16;
  double min_trust_region_radius = 1e-32;
  double min_relative_decrease = 1e-3;
  double min_lm_diagonal = 1e-6;
  double max_lm_diagonal = 1e32;
  int max_consecutive_invalid_steps = 5;
  int num_threads = 1;
};

struct SolverSummary {
  Termination termination = Termination::kMaxIterations;
  LinearSolverType linear_solver = LinearSolverType::kDense;
  int iterations = 0;
  int successful_steps = 0;
  int reduced_size = 0;
  int num_points = 0;
  int num_residual_blocks = 0;
  double initial_cost = 0;
  double final_cost = 0;
  // Seconds per stage.
  double time_analyze = 0;     // structure of the system and the back end's symbolic analysis
  double time_linearize = 0;   // residuals and Jacobians, H_pp, V, W
  double time_schur = 0;       // point elimination and the reduced system
  double time_factorize = 0;   // reduced-system Cholesky and solve
  double time_backsubstitute = 0;
  double time_evaluate = 0;    // trial costs and model decrease
  double time_total = 0;
  const char* message() const { return to_string(termination); }
  bool converged() const { return solver::converged(termination); }
};

template <typename Scalar>
class Solver {
 public:
  using MatrixX = Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic>;
  using VectorX = Eigen::Matrix<Scalar, Eigen::Dynamic, 1>;
  using Matrix3 = Eigen::Matrix<Scalar, 3, 3>;
  using Vector3 = Eigen::Matrix<Scalar, 3, 1>;

  // Minimises the problem in place (blocks' memory holds the solution).
  SolverSummary solve(Problem<Scalar>& problem, const SolverOptions& options) {
    using Clock = std::chrono::steady_clock;
    const auto t_start = Clock::now();
    SolverSummary summary;
    summary.num_residual_blocks = problem.num_residual_blocks();
    auto seconds_since = [](Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); };
    if (!build_structure(problem, options, summary)) {
      summary.termination = Termination::kInvalidProblem;
      return summary;
    }
    summary.time_analyze = seconds_since(t_start);
    problem_ = &problem;
    options_ = options;

    auto t0 = Clock::now();
    Scalar cost = evaluate(current_values_, true);
    summary.time_linearize += seconds_since(t0);
    summary.initial_cost = summary.final_cost = double(cost);
    if (!std::isfinite(double(cost))) {
      summary.termination = Termination::kInvalidInitialValues;
      summary.time_total = seconds_since(t_start);
      return summary;
    }

    const bool lm = options.algorithm == Algorithm::kLevenbergMarquardt;
    double radius = options.initial_trust_region_radius;
    double nu = 2.0;
    int invalid_steps = 0;
    bool need_accumulate = true;
    summary.termination = Termination::kMaxIterations;

    while (summary.iterations < options.max_iterations) {
      if (need_accumulate) {
        t0 = Clock::now();
        accumulate();
        summary.time_linearize += seconds_since(t0);
        need_accumulate = false;
        if (max_gradient() <= options.gradient_tolerance) {
          summary.termination = Termination::kGradientTolerance;
          break;
        }
      }
      ++summary.iterations;
      const Scalar lambda = lm ? Scalar(1.0 / radius) : Scalar(0);

      t0 = Clock::now();
      const bool points_ok = eliminate_points(lambda);
      summary.time_schur += seconds_since(t0);
      t0 = Clock::now();
      const bool solved = points_ok && solve_reduced();
      summary.time_factorize += seconds_since(t0);
      if (!solved) {
        if (!lm) {
          summary.termination = Termination::kLinearSolverFailure;
          break;
        }
        if (++invalid_steps >= options.max_consecutive_invalid_steps) {
          summary.termination = Termination::kNoProgress;
          break;
        }
        radius /= nu;
        nu *= 2.0;
        continue;
      }
      t0 = Clock::now();
      back_substitute();
      summary.time_backsubstitute += seconds_since(t0);

      if (step_norm() <= options.parameter_tolerance * (state_norm() + options.parameter_tolerance)) {
        summary.termination = Termination::kParameterTolerance;
        break;
      }

      t0 = Clock::now();
      const Scalar predicted = model_decrease(lambda);
      apply_step();
      // The trial's Jacobians serve the next linearisation; after the last allowed iteration there is none.
      const Scalar trial_cost = evaluate(trial_values_, summary.iterations < options.max_iterations);
      summary.time_evaluate += seconds_since(t0);

      const bool finite = std::isfinite(double(trial_cost)) && std::isfinite(double(predicted));
      const double actual = double(cost) - double(trial_cost);
      const double ratio = finite && predicted > Scalar(0) ? actual / double(predicted) : -1.0;
      // Gauss-Newton takes every step that does not increase the cost, and stops at the first that does.
      const bool accept = lm ? (finite && ratio > options.min_relative_decrease) : (finite && actual >= 0.0);
      if (!finite) ++invalid_steps;
      if (accept) {
        invalid_steps = 0;
        ++summary.successful_steps;
        commit_trial();
        const double relative_decrease = actual / std::max(double(cost), std::numeric_limits<double>::min());
        cost = trial_cost;
        summary.final_cost = double(cost);
        need_accumulate = true;
        if (lm) {
          radius = std::min(options.max_trust_region_radius,
                            radius / std::max(1.0 / 3.0, 1.0 - std::pow(2.0 * ratio - 1.0, 3)));
          nu = 2.0;
        }
        if (std::abs(relative_decrease) <= options.function_tolerance) {
          summary.termination = Termination::kFunctionTolerance;
          break;
        }
      } else if (lm) {
        if (invalid_steps >= options.max_consecutive_invalid_steps) {
          summary.termination = Termination::kNoProgress;
          break;
        }
        radius /= nu;
        nu *= 2.0;
        if (radius < options.min_trust_region_radius) {
          summary.termination = Termination::kNoProgress;
          break;
        }
      } else {
        summary.termination = Termination::kNoProgress;
        break;
      }
    }
    summary.time_total = seconds_since(t_start);
    return summary;
  }

  // Linearises at the current values and returns the reduced system with the points eliminated:
  // S = H_pp - W V^-1 W^T (full symmetric) and b = g - W V^-1 g_p, the gradient of the cost in the
  // reduced coordinates (ordered by layout().pose_offset). False if a residual fails or a point's V is
  // singular. S is the information (inverse covariance) of the free non-eliminated blocks.
  bool reduced_system(Problem<Scalar>& problem, const SolverOptions& options, MatrixX* S, VectorX* b) {
    if (!linearize_at_current(problem, options) || !eliminate_points(Scalar(0))) return false;
    if (sparse_pattern()) {
      MatrixX lower = MatrixX::Zero(S_.rows(), S_.cols());
      for (const PatternBlock& b : pattern_) lower.block(b.row, b.col, b.rows, b.cols) = S_.block(b.row, b.col, b.rows, b.cols);
      *S = lower.template selfadjointView<Eigen::Lower>();
    } else {
      *S = S_.template selfadjointView<Eigen::Lower>();
    }
    *b = -rhs_;
    return true;
  }

  // One step at the current values, without applying it: solves the damped system with damping lambda
  // (0: Gauss-Newton) and returns dx for the free blocks (reduced order) and the points (3 per point).
  bool step(Problem<Scalar>& problem, const SolverOptions& options, Scalar lambda, VectorX* dx_pose,
            VectorX* dx_points) {
    if (!linearize_at_current(problem, options) || !eliminate_points(lambda)) return false;
    if (!solve_reduced()) return false;
    back_substitute();
    *dx_pose = dx_pose_;
    *dx_points = Eigen::Map<const VectorX>(dx_points_.data(), Eigen::Index(dx_points_.size()));
    return true;
  }

  // The layout of the last solve / linearisation: where each block sits in the reduced system.
  const SystemLayout& layout() const { return layout_; }
  // Group g's residuals and Jacobians at the values last evaluated (ResidualGroupBase::residual, jacobian).
  const Scalar* group_storage(int g) const { return storage_.data() + storage_begin_[std::size_t(g)]; }

 private:
  struct ResidualRef {
    int group;
    int index;
    int slot;  // block position within the residual
  };
  struct PointRun {
    int group;
    int slot;   // the point's block position in the residuals
    int begin;  // first residual in point_run_residuals_
    int count;
  };
  struct PointLink {
    int point;
    int position;  // index of this pose in the point's pose list
  };
  // One pose of a point's pose list (point_entries_, begin at point_entry_begin_[p]).
  struct PointEntry {
    int offset;   // the pose's offset in the reduced system
    int tangent;  // its tangent size
    int row;      // its first row in the point's W
    int rank;     // its index among the blocks coupled to points (coupled_offsets_)
    int col;      // its first column in a packed row (the sizes of the ranks before it, summed)
    int run_end;  // one past the last entry of its run: the following entries of consecutive ranks
    std::size_t packed_row;  // where its own packed row begins in packed_
  };

  // Lists of items per key in one array, key i's at [begin[i], begin[i + 1]): filled by count(key) for every
  // item, start(), then push(key, item) in the same order; or by appending key i's items and then setting
  // begin[i + 1]. One allocation reused across solves, where a vector per key meant thousands.
  template <typename T>
  struct CompressedLists {
    struct List {
      const T* first;
      const T* last;
      const T* begin() const { return first; }
      const T* end() const { return last; }
      std::size_t size() const { return std::size_t(last - first); }
      const T& operator[](std::size_t i) const { return first[i]; }
    };
    std::vector<int> begin;
    std::vector<T> items;
    std::vector<int> cursor;

    void reset(int keys) { begin.assign(std::size_t(keys) + 1, 0); }
    void count(int key) { ++begin[std::size_t(key) + 1]; }
    void start() {
      for (std::size_t i = 1; i < begin.size(); ++i) begin[i] += begin[i - 1];
      items.resize(std::size_t(begin.back()));
      cursor.assign(begin.begin(), begin.end() - 1);
    }
    void push(int key, const T& item) { items[std::size_t(cursor[std::size_t(key)]++)] = item; }
    List list(int key) const {
      const T* data = items.data();
      return {data + begin[std::size_t(key)], data + begin[std::size_t(key) + 1]};
    }
  };

  static constexpr int kChunk = 64;

  bool linearize_at_current(Problem<Scalar>& problem, const SolverOptions& options) {
    SolverSummary unused;
    if (!build_structure(problem, options, unused)) return false;
    problem_ = &problem;
    options_ = options;
    if (!std::isfinite(double(evaluate(current_values_, true)))) return false;
    accumulate();
    return true;
  }

  bool build_structure(Problem<Scalar>& problem, const SolverOptions& options, SolverSummary& summary) {
    const int nb = problem.num_blocks();
    layout_.pose_offset.assign(nb, -1);
    layout_.point_index.assign(nb, -1);
    pose_blocks_.clear();
    // Blocks no residual touches carry no information: they stay out of the system, as if constant.
    std::vector<char> touched(nb, 0);
    for (int g = 0; g < problem.num_groups(); ++g) {
      const auto& group = problem.group(g);
      const int* ids = group.block_table();
      const std::size_t count = std::size_t(group.size()) * std::size_t(group.num_blocks());
      for (std::size_t i = 0; i < count; ++i) touched[ids[i]] = 1;
    }
    int offset = 0, points = 0, ambient_total = 0;
    ambient_offset_.assign(nb, 0);
    for (int b = 0; b < nb; ++b) {
      const auto& block = problem.block(b);
      ambient_offset_[b] = ambient_total;
      ambient_total += block.ambient;
      if (block.constant || !touched[b]) continue;
      if (block.eliminated) {
        layout_.point_index[b] = points++;
      } else {
        layout_.pose_offset[b] = offset;
        offset += block.tangent;
        pose_blocks_.push_back(b);
      }
    }
    layout_.reduced_size = offset;
    num_points_ = points;
    summary.reduced_size = offset;
    summary.num_points = points;

    // The groups' residuals and Jacobians live in the solver's workspace (reused across solves).
    storage_begin_.assign(std::size_t(problem.num_groups()) + 1, 0);
    for (int g = 0; g < problem.num_groups(); ++g) {
      storage_begin_[std::size_t(g) + 1] = storage_begin_[std::size_t(g)] + problem.group(g).storage_size();
    }
    storage_.resize(storage_begin_.back());
    // Each free block's residuals and each point's, counted in one pass over the residuals and filled in a
    // second (in (group, index) order); a residual with two eliminated blocks is not a problem's.
    pose_residuals_.reset(nb);
    point_residuals_.reset(points);
    for (int pass = 0; pass < 2; ++pass) {
      for (int g = 0; g < problem.num_groups(); ++g) {
        auto& group = problem.group(g);
        if (pass == 0) group.prepare_accumulation(layout_);
        const int K = group.num_blocks();
        const int* ids = group.block_table();
        for (int l = 0; l < group.size(); ++l, ids += K) {
          int point_slot = -1;
          for (int k = 0; k < K; ++k) {
            if (layout_.point_index[ids[k]] >= 0) {
              if (point_slot >= 0) return false;
              point_slot = k;
            }
            if (layout_.pose_offset[ids[k]] < 0) continue;
            if (pass == 0) pose_residuals_.count(ids[k]);
            if (pass == 1) pose_residuals_.push(ids[k], {g, l, k});
          }
          if (point_slot < 0) continue;
          const int p = layout_.point_index[ids[point_slot]];
          if (pass == 0) point_residuals_.count(p);
          if (pass == 1) point_residuals_.push(p, {g, l, point_slot});
        }
      }
      if (pass == 0) {
        pose_residuals_.start();
        point_residuals_.start();
      }
    }
    // Each point's poses, sorted by offset and unique, with the W slots of its residuals. A point's W is one
    // column-major matrix, its poses' blocks (tangent x 3) stacked in pose order: rows = the tangents' sum.
    w_begin_.assign(points + 1, 0);
    same_poses_as_previous_.assign(std::size_t(points), 0);
    point_entry_begin_.assign(points + 1, 0);
    point_entries_.clear();
    point_run_begin_.assign(points + 1, 0);
    point_runs_.clear();
    point_run_residuals_.clear();
    point_poses_.begin.assign(std::size_t(points) + 1, 0);
    point_poses_.items.clear();
    pose_points_.reset(nb);
    int w_total = 0;
    std::vector<int> w_row_of_block(std::size_t(nb), 0);  // per block: its first row in the current point's W
    for (int p = 0; p < points; ++p) {
      point_run_begin_[p] = int(point_runs_.size());
      const std::size_t poses_begin = point_poses_.items.size();
      for (const ResidualRef& ref : point_residuals_.list(p)) {
        if (int(point_runs_.size()) == point_run_begin_[p] || point_runs_.back().group != ref.group || point_runs_.back().slot != ref.slot) {
          point_runs_.push_back({ref.group, ref.slot, int(point_run_residuals_.size()), 0});
        }
        ++point_runs_.back().count;
        point_run_residuals_.push_back(ref.index);
        const auto& group = problem.group(ref.group);
        const int K = group.num_blocks();
        const int* ids = group.block_table() + std::size_t(ref.index) * std::size_t(K);
        for (int k = 0; k < K; ++k) {
          if (layout_.pose_offset[ids[k]] >= 0) point_poses_.items.push_back(ids[k]);
        }
      }
      const auto poses_first = point_poses_.items.begin() + std::ptrdiff_t(poses_begin);
      std::sort(poses_first, point_poses_.items.end(),
                [&](int a, int b) { return layout_.pose_offset[a] < layout_.pose_offset[b]; });
      point_poses_.items.erase(std::unique(poses_first, point_poses_.items.end()), point_poses_.items.end());
      point_poses_.begin[std::size_t(p) + 1] = int(point_poses_.items.size());
      const auto poses = point_poses_.list(p);
      if (p > 0) {
        const auto previous = point_poses_.list(p - 1);
        same_poses_as_previous_[std::size_t(p)] = std::equal(poses.begin(), poses.end(), previous.begin(), previous.end());
      }
      w_begin_[p] = w_total;
      const std::size_t entry_begin = point_entries_.size();
      point_entry_begin_[p] = int(entry_begin);
      int w_rows = 0;
      for (int b : poses) {
        const int t = problem.block(b).tangent;
        pose_points_.count(b);
        w_row_of_block[std::size_t(b)] = w_rows;
        point_entries_.push_back({layout_.pose_offset[b], t, w_rows, -1, -1, -1, 0});
        w_rows += t;
      }
      w_total += 3 * w_rows;
      for (const ResidualRef& ref : point_residuals_.list(p)) {
        auto& group = problem.group(ref.group);
        const int K = group.num_blocks();
        const int* ids = group.block_table() + std::size_t(ref.index) * std::size_t(K);
        int* slots = group.w_slot_table() + std::size_t(ref.index) * std::size_t(K);
        for (int k = 0; k < K; ++k) {
          if (layout_.pose_offset[ids[k]] >= 0) slots[k] = w_begin_[p] + w_row_of_block[std::size_t(ids[k])];
        }
      }
    }
    // pose_points_ in point order, as the Schur pass and the pattern read it.
    pose_points_.start();
    for (int p = 0; p < points; ++p) {
      int position = 0;
      for (int b : point_poses_.list(p)) pose_points_.push(b, {p, position++});
    }
    w_begin_[points] = w_total;
    point_run_begin_[points] = int(point_runs_.size());
    point_entry_begin_[points] = int(point_entries_.size());
    // The common tangent size of the blocks that points couple to (the only blocks the Schur kernels see),
    // 0 if they differ; other free blocks (e.g. a navigation state's speed-bias block) may have any size.
    uniform_tangent_ = -1;
    for (const PointEntry& entry : point_entries_) {
      uniform_tangent_ = uniform_tangent_ < 0 || uniform_tangent_ == entry.tangent ? entry.tangent : 0;
    }
    // Blocks coupled to points, in offset order. The Schur pass accumulates their blocks of S in packed_, the
    // lower block triangle by row blocks: row block a is the t_a x (t_0 + ... + t_a) matrix of its blocks
    // S_ac (c <= a), row-major, so that the blocks of consecutive ranks lie side by side along its rows and
    // the pass's working set is the coupled part of S only.
    std::vector<int> coupled_rank(std::size_t(nb), -1);  // per block
    for (int p = 0; p < points; ++p) {
      for (int b : point_poses_.list(p)) coupled_rank[std::size_t(b)] = 0;
    }
    coupled_offsets_.clear();
    for (int b : pose_blocks_) {  // in offset order
      if (coupled_rank[std::size_t(b)] < 0) continue;
      coupled_rank[std::size_t(b)] = int(coupled_offsets_.size());
      coupled_offsets_.push_back(layout_.pose_offset[std::size_t(b)]);
    }
    for (int p = 0; p < points; ++p) {
      const auto poses = point_poses_.list(p);
      PointEntry* entries = point_entries_.data() + point_entry_begin_[p];
      const int count = int(poses.size());
      for (int a = 0; a < count; ++a) entries[a].rank = coupled_rank[std::size_t(poses[std::size_t(a)])];
      for (int a = count - 1; a >= 0; --a) {
        entries[a].run_end = a + 1 < count && entries[a + 1].rank == entries[a].rank + 1 ? entries[a + 1].run_end : a + 1;
      }
    }
    const std::size_t num_coupled = coupled_offsets_.size();
    coupled_sizes_.assign(num_coupled, 0);
    for (const PointEntry& entry : point_entries_) coupled_sizes_[std::size_t(entry.rank)] = entry.tangent;
    coupled_prefix_.assign(num_coupled + 1, 0);
    packed_row_begin_.assign(num_coupled + 1, 0);
    for (std::size_t r = 0; r < num_coupled; ++r) {
      coupled_prefix_[r + 1] = coupled_prefix_[r] + coupled_sizes_[r];
      packed_row_begin_[r + 1] = packed_row_begin_[r] + std::size_t(coupled_sizes_[r]) * std::size_t(coupled_prefix_[r + 1]);
    }
    packed_.resize(packed_row_begin_[num_coupled]);  // every block the pass reads is copied in first
    for (PointEntry& entry : point_entries_) {
      entry.col = coupled_prefix_[std::size_t(entry.rank)];
      entry.packed_row = packed_row_begin_[std::size_t(entry.rank)];
    }
    row_work_.assign(pose_blocks_.size(), 0.0);
    for (std::size_t r = 0; r < pose_blocks_.size(); ++r) {
      row_work_[r] = 1.0 + double(pose_residuals_.list(pose_blocks_[r]).size());
      for (const PointLink& link : pose_points_.list(pose_blocks_[r])) row_work_[r] += double(link.position + 1);
    }

    const int n = offset;
    // No stage reads what an earlier solve of the same size left in H_ and S_: the dense back end's stages
    // rewrite their whole lower triangles, the sparse ones' every block of the pattern they read (of H_, the
    // blocks a residual couples: PatternBlock::in_h).
    if (H_.rows() != n) {
      H_.setZero(n, n);
      S_.setZero(n, n);
    }
    g_pose_.setZero(n);
    rhs_.setZero(n);
    dx_pose_.setZero(n);
    diag_pose_.setZero(n);
    jacobi_.setOnes(n);
    rhs_scaled_.setZero(n);
    // Resized, not cleared: each stage writes its part for every point before any reads it.
    V_.resize(std::size_t(points) * 9);
    Vinv_.resize(std::size_t(points) * 9);
    g_points_.resize(std::size_t(points) * 3);
    dx_points_.resize(std::size_t(points) * 3);
    W_.resize(std::size_t(w_total));

    // Values: the caller's memory, and a trial copy.
    current_values_.resize(nb);
    trial_values_.resize(nb);
    trial_storage_.assign(std::size_t(ambient_total), Scalar(0));
    for (int b = 0; b < nb; ++b) {
      current_values_[b] = problem.block(b).values;
      const bool free = layout_.pose_offset[b] >= 0 || layout_.point_index[b] >= 0;
      trial_values_[b] = free ? trial_storage_.data() + ambient_offset_[b] : problem.block(b).values;
    }
    // Workers for the parallel stages, kept across solves with the same thread count.
    if (options.num_threads <= 1) {
      pool_.reset();
    } else if (!pool_ || pool_->num_threads() != options.num_threads) {
      pool_ = std::make_unique<ThreadPool>(options.num_threads);
    }

    summary.linear_solver = make_linear_solver(problem, options);
    return true;
  }

  // The dense back end, factorising the free blocks that no point couples first (in offset order), then the
  // point-coupled ones: S is dense among the latter, often banded among the former (DenseSolver).
  std::unique_ptr<DenseSolver<Scalar>> make_dense_solver(const Problem<Scalar>& problem, const SolverOptions& options) {
    analysed_type_ = LinearSolverType::kDense;  // no sparse analysis to reuse
    auto dense = std::make_unique<DenseSolver<Scalar>>(layout_.reduced_size, pool_.get(), options.num_threads);
    std::vector<int> order;
    for (int pass = 0; pass < 2; ++pass) {
      for (int b : pose_blocks_) {
        const int off = layout_.pose_offset[b];
        const bool coupled = std::binary_search(coupled_offsets_.begin(), coupled_offsets_.end(), off);
        if (coupled != (pass == 1)) continue;
        for (int i = 0; i < problem.block(b).tangent; ++i) order.push_back(off + i);
      }
    }
    bool identity = true;
    for (std::size_t i = 0; i < order.size(); ++i) identity = identity && order[i] == int(i);
    if (!identity) dense->set_ordering(std::move(order));
    return dense;
  }

  // Builds the back end; kAuto decides by size and by the density of S's block pattern.
  LinearSolverType make_linear_solver(const Problem<Scalar>& problem, const SolverOptions& options) {
    const int n = layout_.reduced_size;
    LinearSolverType type = options.linear_solver;
    pattern_.clear();
    pattern_row_begin_.assign(1, 0);
    if (type == LinearSolverType::kDense || (type == LinearSolverType::kAuto && n <= options.dense_max_size)) {
      linear_solver_ = make_dense_solver(problem, options);
      return LinearSolverType::kDense;
    }
    // Block pattern of S: pairs coupled by a residual or by a shared point.
    const int num_pose = int(pose_blocks_.size());
    std::vector<int> block_rank(problem.num_blocks(), -1), offsets(num_pose), sizes(num_pose);
    for (int r = 0; r < num_pose; ++r) {
      block_rank[pose_blocks_[r]] = r;
      offsets[r] = layout_.pose_offset[pose_blocks_[r]];
      sizes[r] = problem.block(pose_blocks_[r]).tangent;
    }
    // lower[c]: the row blocks r >= c coupled to column block c by a residual or a shared point, found
    // with a per-column stamp (no sort of the pairs with their repeats); by_residual[c]: per entry, whether a
    // residual couples them (H has terms there).
    std::vector<std::vector<int>> lower(num_pose);
    std::vector<std::vector<char>> by_residual(num_pose);
    std::vector<int> stamp(num_pose, -1), residual_stamp(num_pose, -1);
    std::vector<const int*> tables(std::size_t(problem.num_groups()));  // the groups' block_table(), num_blocks()
    std::vector<int> widths(std::size_t(problem.num_groups()));
    for (int g = 0; g < problem.num_groups(); ++g) {
      tables[std::size_t(g)] = problem.group(g).block_table();
      widths[std::size_t(g)] = problem.group(g).num_blocks();
    }
    double lower_entries = 0;  // scalar entries of S's lower triangle in the pattern
    for (int c = 0; c < num_pose; ++c) {
      auto mark = [&](int b) {
        const int r = block_rank[b];
        if (r < c || stamp[r] == c) return;
        stamp[r] = c;
        lower[c].push_back(r);
      };
      const int bc = pose_blocks_[c];
      for (const ResidualRef& ref : pose_residuals_.list(bc)) {
        const int* ids = tables[std::size_t(ref.group)] + std::size_t(ref.index) * std::size_t(widths[std::size_t(ref.group)]);
        for (int k = 0; k < widths[std::size_t(ref.group)]; ++k) {
          if (layout_.pose_offset[ids[k]] >= 0) mark(ids[k]);
        }
      }
      for (int r : lower[c]) residual_stamp[r] = c;
      int previous = -2;
      for (const PointLink& link : pose_points_.list(bc)) {  // in point order
        // A point with the pose list of the one before it (an object's points) marks nothing new.
        const bool repeat = link.point == previous + 1 && same_poses_as_previous_[std::size_t(link.point)];
        previous = link.point;
        if (repeat) continue;
        for (int b : point_poses_.list(link.point)) mark(b);
      }
      std::sort(lower[c].begin(), lower[c].end());  // rank order is offset order
      for (int r : lower[c]) by_residual[c].push_back(residual_stamp[r] == c);
      for (int r : lower[c]) lower_entries += double(sizes[r]) * sizes[c];
      lower_entries -= 0.5 * sizes[c] * (sizes[c] - 1);  // the diagonal block's upper part
    }
    if (type == LinearSolverType::kAuto) {
      const double density = lower_entries / (0.5 * double(n) * double(n + 1));
      if (density >= options.dense_min_density) {
        linear_solver_ = make_dense_solver(problem, options);
        return LinearSolverType::kDense;
      }
#ifdef DYNAVIG_HAVE_CHOLMOD
      type = n >= options.cholmod_min_size ? LinearSolverType::kCholmod : LinearSolverType::kSupernodal;
#else
      type = LinearSolverType::kSupernodal;
#endif
    }
    record_pattern(offsets, sizes, lower, by_residual);
#ifndef DYNAVIG_HAVE_CHOLMOD
    if (type == LinearSolverType::kCholmod) type = LinearSolverType::kSimplicial;
#endif
    // The symbolic analysis (ordering, structure of L) depends on S's block pattern only, which holds from
    // one solve of a sliding window to the next unless its set of states changes: reused while it holds.
    if (analysed_type_ == type && analysed_offsets_ == offsets && analysed_sizes_ == sizes && analysed_lower_ == lower) {
      return type;
    }
    if (type == LinearSolverType::kSupernodal) {
      linear_solver_ = std::make_unique<SupernodalSolver<Scalar>>(n, offsets, sizes, lower);
    } else {
      const LowerPattern pattern = make_lower_pattern(n, offsets, sizes, lower);
#ifdef DYNAVIG_HAVE_CHOLMOD
      if (type == LinearSolverType::kCholmod) linear_solver_ = std::make_unique<CholmodSolver<Scalar>>(pattern);
#endif
      if (type == LinearSolverType::kSimplicial) linear_solver_ = std::make_unique<SimplicialSolver<Scalar>>(pattern);
    }
    analysed_type_ = type;
    analysed_offsets_ = std::move(offsets);
    analysed_sizes_ = std::move(sizes);
    analysed_lower_ = std::move(lower);
    return type;
  }

  // pattern_ by row blocks from the per-column lists of make_linear_solver.
  void record_pattern(const std::vector<int>& offsets, const std::vector<int>& sizes, const std::vector<std::vector<int>>& lower,
                      const std::vector<std::vector<char>>& by_residual) {
    const std::size_t num_pose = offsets.size();
    // Per row block: its column blocks, increasing, and whether a residual couples them.
    std::vector<std::vector<std::pair<int, bool>>> columns(num_pose);
    for (std::size_t c = 0; c < num_pose; ++c) {
      for (std::size_t e = 0; e < lower[c].size(); ++e) columns[std::size_t(lower[c][e])].push_back({int(c), bool(by_residual[c][e])});
    }
    pattern_row_begin_.assign(num_pose + 1, 0);
    for (std::size_t r = 0; r < num_pose; ++r) {
      const auto ra = std::lower_bound(coupled_offsets_.begin(), coupled_offsets_.end(), offsets[r]);
      const bool row_coupled = ra != coupled_offsets_.end() && *ra == offsets[r];
      for (const auto& [c, in_h] : columns[r]) {
        PatternBlock b{offsets[r], offsets[std::size_t(c)], sizes[r], sizes[std::size_t(c)], in_h, kNotPacked, 0};
        const auto rc = std::lower_bound(coupled_offsets_.begin(), coupled_offsets_.end(), b.col);
        if (row_coupled && rc != coupled_offsets_.end() && *rc == b.col) {
          const std::size_t rank = std::size_t(ra - coupled_offsets_.begin());
          b.packed = packed_row_begin_[rank] + std::size_t(coupled_prefix_[std::size_t(rc - coupled_offsets_.begin())]);
          b.packed_ld = coupled_prefix_[rank + 1];
        }
        pattern_.push_back(b);
      }
      pattern_row_begin_[r + 1] = int(pattern_.size());
    }
  }
  // Calls fn(block) for the pattern blocks whose row offset lies in [lo, hi) (row-block boundaries).
  template <typename Fn>
  void for_each_pattern_block_in(int lo, int hi, const Fn& fn) const {
    for (std::size_t r = 0; r + 1 < pattern_row_begin_.size(); ++r) {
      const int first = pattern_row_begin_[r], last = pattern_row_begin_[r + 1];
      if (first == last || pattern_[std::size_t(first)].row < lo) continue;
      if (pattern_[std::size_t(first)].row >= hi) break;
      for (int e = first; e < last; ++e) fn(pattern_[std::size_t(e)]);
    }
  }
  bool sparse_pattern() const { return !pattern_.empty(); }

  // Cost at `values`, storing the residuals (and Jacobians) in the workspace.
  Scalar evaluate(const std::vector<Scalar*>& values, bool jacobians) {
    Scalar total(0);
    for (int g = 0; g < problem_->num_groups(); ++g) {
      const auto& group = problem_->group(g);
      Scalar* storage = group_storage(g);
      group.prepare(values.data(), storage);
      total += parallel_sum<Scalar>(
          pool_.get(), options_.num_threads, group.size(), kChunk,
          [&](int begin, int end) { return group.evaluate(begin, end, values.data(), layout_, jacobians, storage); },
          partials_);
    }
    return total;
  }

  // Calls fn(offset, tangent size) for each free non-eliminated block whose offset lies in [lo, hi).
  template <typename Fn>
  void for_each_pose_block_in(int lo, int hi, const Fn& fn) const {
    for (int b : pose_blocks_) {
      const int off = layout_.pose_offset[b];
      if (off >= lo && off < hi) fn(off, problem_->block(b).tangent);
    }
  }

  // H_pp, g (pose rows) and V, g_p, W (points) from the groups' stored Jacobians; parallel, each output owned once.
  void accumulate() {
    const int n = layout_.reduced_size;
    // Residuals in storage order (their Jacobians are read as one stream), rows of H cut into one range per
    // thread; each H block sums its residuals in (group, index) order whatever the cut.
    const int parts = num_parts();
    const std::vector<int> bounds = row_ranges(parts);
    parallel_for_chunks(pool_.get(), options_.num_threads, parts, 1, [&](int begin, int end) {
      for (int part = begin; part < end; ++part) {
        const int lo = bounds[std::size_t(part)], hi = bounds[std::size_t(part) + 1];
        if (sparse_pattern()) {
          for_each_pattern_block_in(lo, hi, [&](const PatternBlock& b) {
            if (!b.in_h) return;
            for (int j = 0; j < b.cols; ++j) std::fill_n(H_.data() + b.row + std::size_t(b.col + j) * std::size_t(n), b.rows, Scalar(0));
          });
          g_pose_.segment(lo, hi - lo).setZero();
        } else {
          for_each_pose_block_in(lo, hi, [&](int off, int size) {
            H_.block(off, 0, size, off + size).setZero();
            g_pose_.segment(off, size).setZero();
          });
        }
        for (int g = 0; g < problem_->num_groups(); ++g) {
          problem_->group(g).add_pose_rows(lo, hi, layout_, group_storage(g), H_.data(), n, g_pose_.data());
        }
      }
    });
    parallel_for_chunks(pool_.get(), options_.num_threads, num_points_, kChunk, [&](int begin, int end) {
      for (int p = begin; p < end; ++p) {
        Scalar* V = V_.data() + 9 * std::size_t(p);
        Scalar* gp = g_points_.data() + 3 * std::size_t(p);
        std::fill(V, V + 9, Scalar(0));
        std::fill(gp, gp + 3, Scalar(0));
        std::fill(W_.begin() + w_begin_[p], W_.begin() + w_begin_[p + 1], Scalar(0));
        const int w_ld = point_w_rows(p);
        for (int run = point_run_begin_[p]; run < point_run_begin_[p + 1]; ++run) {
          const PointRun& r = point_runs_[std::size_t(run)];
          problem_->group(r.group).add_points(point_run_residuals_.data() + r.begin, r.count, r.slot, layout_,
                                              group_storage(r.group), V, gp, W_.data(), w_ld);
        }
      }
    });
    for (int i = 0; i < n; ++i) diag_pose_(i) = clamp_diagonal(H_(i, i));
  }

  Scalar clamp_diagonal(Scalar d) const {
    return std::min(Scalar(options_.max_lm_diagonal), std::max(Scalar(options_.min_lm_diagonal), d));
  }

  Scalar max_gradient() const {
    Scalar m = n_pose() > 0 ? g_pose_.cwiseAbs().maxCoeff() : Scalar(0);
    for (Scalar v : g_points_) m = std::max(m, Scalar(std::abs(v)));
    return m;
  }
  int n_pose() const { return layout_.reduced_size; }

  // Points out: (V + lambda D)^-1, then S and rhs by rows of pose blocks, with Y = W (V + lambda D)^-1 formed
  // in the pass (schur_points).
  bool eliminate_points(Scalar lambda) {
    const int num_chunks = std::max(1, (num_points_ + kChunk - 1) / kChunk);
    point_ok_.assign(std::size_t(num_chunks), 1);
    parallel_for_chunks(pool_.get(), options_.num_threads, num_points_, kChunk, [&](int begin, int end) {
      for (int p = begin; p < end; ++p) {
        Matrix3 V = Eigen::Map<const Matrix3>(V_.data() + 9 * std::size_t(p));
        for (int i = 0; i < 3; ++i) V(i, i) += lambda * clamp_diagonal(V(i, i));
        Eigen::Map<Matrix3> Vinv(Vinv_.data() + 9 * std::size_t(p));
        if (!inverse_spd3(V, Vinv)) {
          point_ok_[std::size_t(begin / kChunk)] = 0;
          Vinv.setZero();
        }
      }
    });
    for (char c : point_ok_) {
      if (!c) return false;
    }

    // S and rhs in point order: each point's W is contiguous, so the pass reads W as one stream.
    // The rows of S are cut into one range per thread (of about equal work); a range owns its rows, and
    // every block S_ac still sums its points in increasing point order, whatever the cut: the result does
    // not depend on the thread count. The coupled blocks of a range's rows move into packed_ for the pass.
    const int ld = int(S_.rows());
    const int parts = num_parts();
    const std::vector<int> bounds = row_ranges(parts);
    parallel_for_chunks(pool_.get(), options_.num_threads, parts, 1, [&](int begin, int end) {
      for (int part = begin; part < end; ++part) {
        const int lo = bounds[std::size_t(part)], hi = bounds[std::size_t(part) + 1];
        rhs_.segment(lo, hi - lo) = -g_pose_.segment(lo, hi - lo);
        if (sparse_pattern()) {
          // H + lambda D of the pattern's blocks in rows [lo, hi), into packed_ for the blocks the pass updates,
          // into S for the others; nothing reads S outside the pattern (reduced_system copies the pattern out).
          // H has no terms on the blocks coupled by points only: accumulate leaves H_ there unwritten (it holds
          // whatever an earlier pattern left), and they start from zero here.
          for_each_pattern_block_in(lo, hi, [&](const PatternBlock& b) {
            const Scalar* src = H_.data() + b.row + std::size_t(b.col) * std::size_t(ld);
            if (b.packed != kNotPacked) {
              if (b.in_h) {
                copy_block(src, 1, ld, b.rows, b.cols, packed_.data() + b.packed, b.packed_ld, 1);
              } else {
                for (int i = 0; i < b.rows; ++i) std::fill_n(packed_.data() + b.packed + std::size_t(i) * std::size_t(b.packed_ld), b.cols, Scalar(0));
              }
            } else {
              copy_block(src, 1, ld, b.rows, b.cols, S_.data() + b.row + std::size_t(b.col) * std::size_t(ld), 1, ld);
            }
            if (b.row == b.col) {
              Scalar* dst = b.packed != kNotPacked ? packed_.data() + b.packed : S_.data() + b.row + std::size_t(b.col) * std::size_t(ld);
              const std::size_t step = b.packed != kNotPacked ? std::size_t(b.packed_ld) + 1 : std::size_t(ld) + 1;
              for (int i = 0; i < b.rows; ++i) dst[std::size_t(i) * step] += lambda * diag_pose_(b.row + i);
            }
          });
          schur_points(lo, hi);
          for_each_pattern_block_in(lo, hi, [&](const PatternBlock& b) {
            if (b.packed == kNotPacked) return;
            copy_block(packed_.data() + b.packed, b.packed_ld, 1, b.rows, b.cols,
                       S_.data() + b.row + std::size_t(b.col) * std::size_t(ld), 1, ld);
          });
        } else {
          // S = H + lambda D on the lower triangle of rows [lo, hi), one contiguous segment per column.
          for (int j = 0; j < hi; ++j) {
            const int first = std::max(lo, j);
            std::copy(H_.data() + first + std::size_t(j) * ld, H_.data() + hi + std::size_t(j) * ld, S_.data() + first + std::size_t(j) * ld);
          }
          for (int i = lo; i < hi; ++i) S_(i, i) += lambda * diag_pose_(i);
          copy_packed(lo, hi, ld, true);
          schur_points(lo, hi);
          copy_packed(lo, hi, ld, false);
        }
      }
    });
    return true;
  }
  // Vinv = V^-1 from V = L L^T (lower triangle of V), V^-1 = M^T M with M = L^-1, written out: Eigen's 3 x 3
  // LLT solve went through its general triangular solver (~800 instructions a point). False unless V is
  // positive definite (a non-positive or NaN pivot).
  static bool inverse_spd3(const Matrix3& V, Eigen::Map<Matrix3>& Vinv) {
    using std::sqrt;
    const Scalar d0 = V(0, 0);
    if (!(d0 > Scalar(0))) return false;
    const Scalar l00 = sqrt(d0);
    const Scalar l10 = V(1, 0) / l00, l20 = V(2, 0) / l00;
    const Scalar d1 = V(1, 1) - l10 * l10;
    if (!(d1 > Scalar(0))) return false;
    const Scalar l11 = sqrt(d1);
    const Scalar l21 = (V(2, 1) - l20 * l10) / l11;
    const Scalar d2 = V(2, 2) - l20 * l20 - l21 * l21;
    if (!(d2 > Scalar(0))) return false;
    const Scalar l22 = sqrt(d2);
    const Scalar m00 = Scalar(1) / l00, m11 = Scalar(1) / l11, m22 = Scalar(1) / l22;
    const Scalar m10 = -l10 * m00 * m11;
    const Scalar m21 = -l21 * m11 * m22;
    const Scalar m20 = -(l20 * m00 + l21 * m10) * m22;
    Vinv(0, 0) = m00 * m00 + m10 * m10 + m20 * m20;
    Vinv(1, 0) = Vinv(0, 1) = m10 * m11 + m20 * m21;
    Vinv(2, 0) = Vinv(0, 2) = m20 * m22;
    Vinv(1, 1) = m11 * m11 + m21 * m21;
    Vinv(2, 1) = Vinv(1, 2) = m21 * m22;
    Vinv(2, 2) = m22 * m22;
    return std::isfinite(double(Vinv(0, 0))) && std::isfinite(double(Vinv(1, 1))) && std::isfinite(double(Vinv(2, 2)));
  }

  // Solves S dx = rhs after Jacobi scaling, S~ = D S D with D = diag(S)^-1/2 (as Ceres' jacobi_scaling):
  // the factorisation then sees a unit diagonal, so the back ends' pivot test (linear_solvers.hpp) judges
  // rank by each variable's own scale, not by the spread of scales between a stiff IMU and a weak prior.
  bool solve_reduced() {
    const int n = layout_.reduced_size;
    for (int i = 0; i < n; ++i) {
      const Scalar d = S_(i, i);
      jacobi_(i) = d > Scalar(0) && std::isfinite(double(d)) ? Scalar(1) / std::sqrt(d) : Scalar(1);
    }
    if (sparse_pattern()) {
      for (const PatternBlock& b : pattern_) {
        for (int j = 0; j < b.cols; ++j) {
          for (int i = 0; i < b.rows; ++i) S_(b.row + i, b.col + j) *= jacobi_(b.row + i) * jacobi_(b.col + j);
        }
      }
    } else {
      for (int j = 0; j < n; ++j) {
        for (int i = j; i < n; ++i) S_(i, j) *= jacobi_(i) * jacobi_(j);
      }
    }
    rhs_scaled_ = jacobi_.cwiseProduct(rhs_);
    if (!linear_solver_->solve(S_, rhs_scaled_, dx_pose_)) return false;
    dx_pose_ = dx_pose_.cwiseProduct(jacobi_);
    return true;
  }

  void back_substitute() {
    switch (uniform_tangent_) {
      case 6: back_substitute_sized<6>(); return;
      case 9: back_substitute_sized<9>(); return;
      default: back_substitute_sized<Eigen::Dynamic>(); return;
    }
  }

  // The Schur pass over every point for the rows [lo, hi) of S, into packed_. For each of a point's poses a
  // (a row block of R rows) it forms Y_a = W_a (V + lambda D)^-1, adds Y_a g_p to rhs_a and subtracts Y_a W_c^T
  // from S_ac for the point's poses c <= a. Poses of consecutive ranks form a run: their blocks of S_a. lie
  // side by side in the row-major packed row, and their rows of W one after the other in the point's W
  // (build_structure), so a run is one R x len update S(i, j) -= (y_i0 w_j0 + y_i1 w_j1) + y_i2 w_j2 in vectors
  // along the row, whatever the sizes of its blocks (an object point's 10 camera poses: one run of 60 columns).
  // In double, on x86 CPUs with AVX2 or AVX-512F (checked at run time; the binary stays portable), the rows
  // take 4- or 8-wide kernels: per entry the same operations in the same order, no FMA, so the result is
  // bit-identical to the portable path's. The diagonal block is updated whole (S is read through its lower
  // triangle only).
  void schur_points(int lo, int hi) {
    int simd = 0;
#if DYNAVIG_SOLVER_AVX2_DISPATCH
    if constexpr (std::is_same_v<Scalar, double>) simd = detail::simd_level();
#endif
    for (int p = 0; p < num_points_; ++p) {
      const PointEntry* entries = point_entries_.data() + point_entry_begin_[p];
      const int count = point_entry_begin_[p + 1] - point_entry_begin_[p];
      for (int a = 0; a < count; ++a) {
        const int offset = entries[a].offset;
        if (offset < lo) continue;
        if (offset >= hi) break;
        switch (entries[a].tangent) {  // fixed row counts for the project's blocks
          case 1: schur_point_row<1>(simd, p, entries, a); break;
          case 4: schur_point_row<4>(simd, p, entries, a); break;
          case 6: schur_point_row<6>(simd, p, entries, a); break;
          case 9: schur_point_row<9>(simd, p, entries, a); break;
          default: schur_point_row<Eigen::Dynamic>(0, p, entries, a); break;
        }
      }
    }
  }

  // What the pass reads of point p for its row block a.
  struct SchurRowInput {
    const Scalar* W;     // the point's W (column-major)
    int w_ld;            // its rows
    const Scalar* Vinv;  // (V + lambda D)^-1, column-major
    const Scalar* gp;
    Scalar* rhs;         // rhs_a
    Scalar* row;         // the packed row of a (row-major)
    int ld;              // its leading dimension
  };
  SchurRowInput schur_row_input(int p, const PointEntry& ea) {
    return {W_.data() + w_begin_[p], point_w_rows(p), Vinv_.data() + 9 * std::size_t(p), g_points_.data() + 3 * std::size_t(p),
            rhs_.data() + ea.offset, packed_.data() + ea.packed_row, ea.col + ea.tangent};
  }

  // Point p's contributions to row block a: R rows, or entries[a].tangent when Eigen::Dynamic (no such block
  // in the project; portable only, its Y on the heap).
  template <int R>
  void schur_point_row(int simd, int p, const PointEntry* entries, int a) {
    const SchurRowInput in = schur_row_input(p, entries[a]);
#if DYNAVIG_SOLVER_AVX2_DISPATCH
    if constexpr (std::is_same_v<Scalar, double> && R != Eigen::Dynamic) {
      if (simd >= detail::kSimdAvx512) return schur_point_row_avx512<R>(in, entries, a);
      if (simd >= detail::kSimdAvx2) return schur_point_row_avx2<R>(in, entries, a);
    }
#endif
    (void)simd;
    schur_point_row_body<R, false>(in, entries, a);
  }

  // Y_a, rhs_a and the runs in plain code: portable, or compiled for AVX2 (kWide: its 4-wide run kernel). AVX2
  // has no FMA, so the compiler cannot contract anything there.
  template <int R, bool kWide>
  EIGEN_ALWAYS_INLINE void schur_point_row_body(const SchurRowInput& in, const PointEntry* entries, int a) {
    const PointEntry& ea = entries[a];
    const int rows = R != Eigen::Dynamic ? R : ea.tangent;
    std::conditional_t<R != Eigen::Dynamic, std::array<Scalar, 3 * std::max(R, 1)>, std::vector<Scalar>> Y;
    if constexpr (R == Eigen::Dynamic) Y.resize(3 * std::size_t(rows));
    const Scalar* Wa = in.W + ea.row;
    for (int k = 0; k < 3; ++k) {
      const Scalar v0 = in.Vinv[3 * k], v1 = in.Vinv[3 * k + 1], v2 = in.Vinv[3 * k + 2];
      for (int i = 0; i < rows; ++i) Y[std::size_t(i + rows * k)] = (Wa[i] * v0 + Wa[in.w_ld + i] * v1) + Wa[2 * in.w_ld + i] * v2;
    }
    for (int i = 0; i < rows; ++i) {
      in.rhs[i] += (Y[std::size_t(i)] * in.gp[0] + Y[std::size_t(rows + i)] * in.gp[1]) + Y[std::size_t(2 * rows + i)] * in.gp[2];
    }
    for (int c = 0; c <= a;) {
      const int end = std::min(entries[c].run_end, a + 1);
      const int len = entries[end - 1].col + entries[end - 1].tangent - entries[c].col;
      Scalar* S = in.row + entries[c].col;
      const Scalar* W = in.W + entries[c].row;
#if DYNAVIG_SOLVER_AVX2_DISPATCH
      if constexpr (kWide) {
        schur_run_avx2(rows, S, in.ld, Y.data(), W, in.w_ld, len);
        c = end;
        continue;
      }
#endif
      for (int i = 0; i < rows; ++i) {
        const Scalar y0 = Y[std::size_t(i)], y1 = Y[std::size_t(rows + i)], y2 = Y[std::size_t(2 * rows + i)];
        Scalar* s = S + std::size_t(i) * std::size_t(in.ld);
        for (int j = 0; j < len; ++j) s[j] -= (y0 * W[j] + y1 * W[in.w_ld + j]) + y2 * W[2 * in.w_ld + j];
      }
      c = end;
    }
  }

#if DYNAVIG_SOLVER_AVX2_DISPATCH
  template <int R>
  __attribute__((target("avx2"))) void schur_point_row_avx2(const SchurRowInput& in, const PointEntry* entries, int a) {
    schur_point_row_body<R, true>(in, entries, a);
  }

  // A run on 4-wide AVX2 vectors (GCC vector extensions): chunks of 4 columns, W's three columns loaded once
  // per chunk for all rows, then a pair, then one column.
  using Packet4 = double __attribute__((vector_size(32)));
  using Packet2 = double __attribute__((vector_size(16)));
  template <typename P>
  __attribute__((target("avx2"))) static inline void schur_run_chunk(int rows, double* S, int ld, const double* Y,
                                                                     const double* W, int w_ld, int j) {
    P w0, w1, w2;
    __builtin_memcpy(&w0, W + j, sizeof(P));
    __builtin_memcpy(&w1, W + w_ld + j, sizeof(P));
    __builtin_memcpy(&w2, W + 2 * w_ld + j, sizeof(P));
    for (int i = 0; i < rows; ++i) {
      double* s = S + std::size_t(i) * std::size_t(ld) + j;
      P v;
      __builtin_memcpy(&v, s, sizeof(P));
      v -= (Y[i] * w0 + Y[rows + i] * w1) + Y[2 * rows + i] * w2;
      __builtin_memcpy(s, &v, sizeof(P));
    }
  }
  __attribute__((target("avx2"))) static inline void schur_run_avx2(int rows, double* S, int ld, const double* Y,
                                                                    const double* W, int w_ld, int len) {
    int j = 0;
    for (; j + 4 <= len; j += 4) schur_run_chunk<Packet4>(rows, S, ld, Y, W, w_ld, j);
    if (j + 2 <= len) {
      schur_run_chunk<Packet2>(rows, S, ld, Y, W, w_ld, j);
      j += 2;
    }
    if (j < len) {
      for (int i = 0; i < rows; ++i) {
        S[std::size_t(i) * std::size_t(ld) + j] -= (Y[i] * W[j] + Y[rows + i] * W[w_ld + j]) + Y[2 * rows + i] * W[2 * w_ld + j];
      }
    }
  }

// GCC 12's AVX-512 header fills unused lanes from a self-initialised value, which its warnings flag in every
// intrinsic inlined here (GCC bug 105593).
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wuninitialized"
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif
  // The row on 8-wide AVX-512 vectors. Y_a by columns, rows in the lanes (masked loads of W: the pass does
  // not write W, so they hold nothing up), each entry then spread over a vector of its own once per row
  // block; a run in chunks of 8 columns, then one of 4, 2 and 1 as its length needs, each loaded zero-extended
  // into a full vector (no masked loads or stores of S: a masked store holds up every later load within its
  // 64 bytes, masked lanes too; an earlier pass ran 4 times slower for it, bench/RESULTS.md). The multiplies,
  // adds and subtracts carry an explicit round-to-nearest (the default mode) so that the compiler, which may
  // contract plain vector arithmetic into AVX-512F's FMA, cannot: a fused sum differs in the last bit.
  static constexpr int kRoundNearest = _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC;
  // (a0 b0 + a1 b1) + a2 b2, the portable path's order.
  __attribute__((target("avx512f"))) static inline __m512d sum3(__m512d a0, __m512d b0, __m512d a1, __m512d b1,
                                                               __m512d a2, __m512d b2) {
    return _mm512_add_round_pd(_mm512_add_round_pd(_mm512_mul_round_pd(a0, b0, kRoundNearest),
                                                   _mm512_mul_round_pd(a1, b1, kRoundNearest), kRoundNearest),
                               _mm512_mul_round_pd(a2, b2, kRoundNearest), kRoundNearest);
  }
  template <int kWidth>
  __attribute__((target("avx512f"))) static inline __m512d load_chunk(const double* x) {
    if constexpr (kWidth == 8) return _mm512_loadu_pd(x);
    if constexpr (kWidth == 4) return _mm512_zextpd256_pd512(_mm256_loadu_pd(x));
    if constexpr (kWidth == 2) return _mm512_zextpd128_pd512(_mm_loadu_pd(x));
    if constexpr (kWidth == 1) return _mm512_zextpd128_pd512(_mm_load_sd(x));
  }
  template <int kWidth>
  __attribute__((target("avx512f"))) static inline void store_chunk(double* x, __m512d v) {
    if constexpr (kWidth == 8) _mm512_storeu_pd(x, v);
    if constexpr (kWidth == 4) _mm256_storeu_pd(x, _mm512_castpd512_pd256(v));
    if constexpr (kWidth == 2) _mm_storeu_pd(x, _mm512_castpd512_pd128(v));
    if constexpr (kWidth == 1) _mm_store_sd(x, _mm512_castpd512_pd128(v));
  }
  // The R rows of one chunk at column j; y: each row's three entries of Y, spread.
  template <int R, int kWidth>
  __attribute__((target("avx512f"))) static inline void schur_chunk_avx512(const __m512d* y, double* S, int ld,
                                                                          const double* W, int w_ld, int j) {
    const __m512d w0 = load_chunk<kWidth>(W + j), w1 = load_chunk<kWidth>(W + w_ld + j),
                  w2 = load_chunk<kWidth>(W + 2 * w_ld + j);
    for (int i = 0; i < R; ++i) {
      double* s = S + std::size_t(i) * std::size_t(ld) + j;
      const __m512d sum = sum3(y[3 * i], w0, y[3 * i + 1], w1, y[3 * i + 2], w2);
      store_chunk<kWidth>(s, _mm512_sub_round_pd(load_chunk<kWidth>(s), sum, kRoundNearest));
    }
  }
  template <int R>
  __attribute__((target("avx512f"))) void schur_point_row_avx512(const SchurRowInput& in, const PointEntry* entries, int a) {
    constexpr int kVectors = (R + 7) / 8;
    alignas(64) double Y[3][8 * kVectors];  // Y_a by columns
    alignas(64) double update[8 * kVectors];
    const double* Wa = in.W + entries[a].row;
    const __m512d g0 = _mm512_set1_pd(in.gp[0]), g1 = _mm512_set1_pd(in.gp[1]), g2 = _mm512_set1_pd(in.gp[2]);
    for (int v = 0; v < kVectors; ++v) {
      const __mmask8 lanes = __mmask8(R - 8 * v >= 8 ? 0xffu : (1u << (R - 8 * v)) - 1u);
      const __m512d w0 = _mm512_maskz_loadu_pd(lanes, Wa + 8 * v), w1 = _mm512_maskz_loadu_pd(lanes, Wa + in.w_ld + 8 * v),
                    w2 = _mm512_maskz_loadu_pd(lanes, Wa + 2 * in.w_ld + 8 * v);
      __m512d y[3];
      for (int k = 0; k < 3; ++k) {
        y[k] = sum3(w0, _mm512_set1_pd(in.Vinv[3 * k]), w1, _mm512_set1_pd(in.Vinv[3 * k + 1]), w2,
                    _mm512_set1_pd(in.Vinv[3 * k + 2]));
        _mm512_store_pd(Y[k] + 8 * v, y[k]);
      }
      _mm512_store_pd(update + 8 * v, sum3(y[0], g0, y[1], g1, y[2], g2));
    }
    for (int i = 0; i < R; ++i) in.rhs[i] += update[i];
    __m512d y[3 * R];
    for (int i = 0; i < R; ++i) {
      for (int k = 0; k < 3; ++k) y[3 * i + k] = _mm512_set1_pd(Y[k][i]);
    }
    for (int c = 0; c <= a;) {
      const int end = std::min(entries[c].run_end, a + 1);
      const int len = entries[end - 1].col + entries[end - 1].tangent - entries[c].col;
      double* S = in.row + entries[c].col;
      const double* W = in.W + entries[c].row;
      int j = 0;
      for (; j + 8 <= len; j += 8) schur_chunk_avx512<R, 8>(y, S, in.ld, W, in.w_ld, j);
      if (j + 4 <= len) {
        schur_chunk_avx512<R, 4>(y, S, in.ld, W, in.w_ld, j);
        j += 4;
      }
      if (j + 2 <= len) {
        schur_chunk_avx512<R, 2>(y, S, in.ld, W, in.w_ld, j);
        j += 2;
      }
      if (j < len) schur_chunk_avx512<R, 1>(y, S, in.ld, W, in.w_ld, j);
      c = end;
    }
  }
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic pop
#endif
#endif

  // The number of rows of point p's W (the tangent sizes of its poses, summed): W's leading dimension.
  int point_w_rows(int p) const { return (w_begin_[p + 1] - w_begin_[p]) / 3; }

  // Row ranges for the passes over residuals and points: four per thread, taken dynamically, so a thread
  // the OS deschedules on a busy machine leaves its share to the others instead of holding up the stage;
  // none below ~4096 pose pairs or residuals each (a range costs more than it saves there). The cut never
  // changes results.
  int num_parts() const {
    if (options_.num_threads <= 1) return 1;
    double total = 0;
    for (double w : row_work_) total += w;
    return std::max(1, std::min({4 * options_.num_threads, int(pose_blocks_.size()), int(total / 4096.0)}));
  }

  // Moves the lower blocks of the coupled rows with offsets in [lo, hi) between S_ and packed_.
  void copy_packed(int lo, int hi, int ld, bool into_packed) {
    for (std::size_t ra = 0; ra < coupled_offsets_.size(); ++ra) {
      const int oa = coupled_offsets_[ra];
      if (oa < lo || oa >= hi) continue;
      const int ta = coupled_sizes_[ra];
      Scalar* packed = packed_.data() + packed_row_begin_[ra];
      const int packed_ld = coupled_prefix_[ra + 1];
      for (std::size_t rc = 0; rc <= ra; ++rc) {
        Scalar* block = S_.data() + oa + std::size_t(coupled_offsets_[rc]) * std::size_t(ld);
        Scalar* run = packed + coupled_prefix_[rc];
        if (into_packed) copy_block(block, 1, ld, ta, coupled_sizes_[rc], run, packed_ld, 1);
        else copy_block(run, packed_ld, 1, ta, coupled_sizes_[rc], block, 1, ld);
      }
    }
  }
  // dst(i, j) = src(i, j) for a rows x cols block, each with its row and column strides.
  static void copy_block(const Scalar* src, std::size_t src_row, std::size_t src_col, int rows, int cols, Scalar* dst,
                         std::size_t dst_row, std::size_t dst_col) {
    for (int j = 0; j < cols; ++j) {
      for (int i = 0; i < rows; ++i) dst[std::size_t(i) * dst_row + std::size_t(j) * dst_col] = src[std::size_t(i) * src_row + std::size_t(j) * src_col];
    }
  }

  // Offsets cutting the reduced system's rows into `parts` ranges of about equal Schur work (pairs of
  // poses sharing a point, counted per row block in build_structure), on row-block boundaries.
  std::vector<int> row_ranges(int parts) const {
    std::vector<int> bounds(std::size_t(parts) + 1, layout_.reduced_size);
    bounds[0] = 0;
    double total = 0;
    for (double w : row_work_) total += w;
    double done = 0;
    int part = 1;
    for (std::size_t r = 0; r < pose_blocks_.size() && part < parts; ++r) {
      done += row_work_[r];
      if (done >= total * part / parts) {
        bounds[std::size_t(part++)] = layout_.pose_offset[pose_blocks_[r]] + problem_->block(pose_blocks_[r]).tangent;
      }
    }
    return bounds;
  }

  // dx_p = -(V + lambda D)^-1 (g_p + W^T dx); per chunk of points also the model terms of model_decrease,
  // g_p . dx_p and dx_p^T D_p dx_p, summed in point order.
  template <int T>
  void back_substitute_sized() {
    model_points_.assign(std::size_t(std::max(1, (num_points_ + kChunk - 1) / kChunk)), {Scalar(0), Scalar(0)});
    parallel_for_chunks(pool_.get(), options_.num_threads, num_points_, kChunk, [&](int begin, int end) {
      Scalar linear(0), damping(0);
      for (int p = begin; p < end; ++p) {
        const Eigen::Map<const Vector3> gp(g_points_.data() + 3 * std::size_t(p));
        Vector3 coupling = Vector3::Zero();
        const Scalar* Wp = W_.data() + w_begin_[p];
        const int w_ld = point_w_rows(p);
        for (int e = point_entry_begin_[p]; e < point_entry_begin_[p + 1]; ++e) {
          const PointEntry& entry = point_entries_[std::size_t(e)];
          if constexpr (T != Eigen::Dynamic) {
            add_coupling<T>(entry, Wp, w_ld, coupling);
          } else {
            switch (entry.tangent) {  // fixed sizes for the project's blocks, as in the Schur pass
              case 1: add_coupling<1>(entry, Wp, w_ld, coupling); break;
              case 4: add_coupling<4>(entry, Wp, w_ld, coupling); break;
              case 6: add_coupling<6>(entry, Wp, w_ld, coupling); break;
              case 9: add_coupling<9>(entry, Wp, w_ld, coupling); break;
              default: add_coupling<Eigen::Dynamic>(entry, Wp, w_ld, coupling); break;
            }
          }
        }
        Eigen::Map<Vector3> dx(dx_points_.data() + 3 * std::size_t(p));
        dx.noalias() = -Eigen::Map<const Matrix3>(Vinv_.data() + 9 * std::size_t(p)) * (gp + coupling);
        linear += gp.dot(dx);
        const Scalar* V = V_.data() + 9 * std::size_t(p);
        for (int i = 0; i < 3; ++i) damping += clamp_diagonal(V[4 * i]) * dx(i) * dx(i);
      }
      model_points_[std::size_t(begin / kChunk)] = {linear, damping};
    });
  }

  // coupling += W^T dx of one of a point's poses (T rows, or entry.tangent when Eigen::Dynamic).
  template <int T>
  EIGEN_ALWAYS_INLINE void add_coupling(const PointEntry& entry, const Scalar* Wp, int w_ld, Vector3& coupling) const {
    const auto W = point_w_block<T>(Wp + entry.row, w_ld, entry.tangent);
    coupling.noalias() += W.transpose() * Eigen::Map<const Eigen::Matrix<Scalar, T, 1>>(dx_pose_.data() + entry.offset, entry.tangent);
  }

  double step_norm() const {
    double s = n_pose() > 0 ? double(dx_pose_.squaredNorm()) : 0.0;
    for (Scalar v : dx_points_) s += double(v) * double(v);
    return std::sqrt(s);
  }
  double state_norm() const {
    double s = 0;
    for (int b = 0; b < problem_->num_blocks(); ++b) {
      const auto& block = problem_->block(b);
      if (!in_system(b)) continue;
      for (int i = 0; i < block.ambient; ++i) s += double(block.values[i]) * double(block.values[i]);
    }
    return std::sqrt(s);
  }

  // The decrease the linear model predicts, -(g . dx + 0.5 dx^T H dx) for the undamped H (H_pp, V, W) and g
  // the step was solved with. The step solves (H + lambda D) dx = -g directly, so dx^T H dx = -g . dx -
  // lambda dx^T D dx to rounding, and the decrease is -0.5 g . dx + 0.5 lambda dx^T D dx (as g2o's
  // Levenberg-Marquardt): no product with H. The point terms come from back_substitute (model_points_).
  Scalar model_decrease(Scalar lambda) const {
    Scalar linear(0), damping(0);
    if (n_pose() > 0) {
      linear = g_pose_.dot(dx_pose_);
      damping = dx_pose_.dot(diag_pose_.cwiseProduct(dx_pose_));
    }
    for (const auto& chunk : model_points_) {
      linear += chunk[0];
      damping += chunk[1];
    }
    return Scalar(0.5) * (lambda * damping - linear);
  }

  bool in_system(int b) const { return layout_.pose_offset[b] >= 0 || layout_.point_index[b] >= 0; }

  void apply_step() {
    for (int b = 0; b < problem_->num_blocks(); ++b) {
      const auto& block = problem_->block(b);
      if (!in_system(b)) continue;
      const Scalar* delta = layout_.pose_offset[b] >= 0 ? dx_pose_.data() + layout_.pose_offset[b]
                                                          : dx_points_.data() + 3 * layout_.point_index[b];
      block.plus(block.values, delta, trial_values_[b]);
    }
  }

  void commit_trial() {
    for (int b = 0; b < problem_->num_blocks(); ++b) {
      const auto& block = problem_->block(b);
      if (!in_system(b)) continue;
      std::copy(trial_values_[b], trial_values_[b] + block.ambient, block.values);
    }
  }

  Scalar* group_storage(int g) { return storage_.data() + storage_begin_[std::size_t(g)]; }

  Problem<Scalar>* problem_ = nullptr;
  SolverOptions options_;
  SystemLayout layout_;
  std::vector<int> pose_blocks_;
  std::vector<int> ambient_offset_;
  int num_points_ = 0;
  CompressedLists<ResidualRef> point_residuals_;
  // Point p's residuals as runs of one group and point block (ResidualGroupBase::add_points), runs
  // point_run_begin_[p] .. point_run_begin_[p + 1] of point_runs_, their residuals in point_run_residuals_.
  std::vector<PointRun> point_runs_;
  std::vector<int> point_run_begin_, point_run_residuals_;
  CompressedLists<int> point_poses_;  // per point: its free blocks, in offset order
  CompressedLists<ResidualRef> pose_residuals_;  // per block
  CompressedLists<PointLink> pose_points_;       // per block, in point order
  std::vector<int> w_begin_;
  std::vector<char> same_poses_as_previous_;  // per point: its pose list is point p - 1's
  std::vector<int> point_entry_begin_;
  std::vector<PointEntry> point_entries_;
  std::vector<char> point_ok_;
  std::vector<double> row_work_;
  std::vector<int> coupled_offsets_;  // blocks coupled to points, in offset order (a block's rank)
  std::vector<int> coupled_sizes_;    // their tangent sizes
  std::vector<int> coupled_prefix_;   // sums of the sizes before each rank: a block's column in its packed row
  std::vector<std::size_t> packed_row_begin_;
  std::vector<Scalar> packed_;  // the coupled lower blocks of S during the Schur pass (build_structure)
  int uniform_tangent_ = 0;
  // The lower blocks of S's block pattern (couplings by a residual or a shared point; H's pattern is a part
  // of it) by row block, then column, with the row block of rank r at [pattern_row_begin_[r], [r + 1]).
  // With a sparse back end the stages touch these blocks of H_ and S_ only; empty with the dense one, which
  // factorises S_ in place and so works on the whole lower triangle.
  static constexpr std::size_t kNotPacked = std::size_t(-1);
  struct PatternBlock {
    int row, col, rows, cols;  // offsets and sizes
    bool in_h;                 // a residual couples its blocks (else H has no terms there: H_ is neither written nor read)
    std::size_t packed;        // where the Schur pass accumulates it in packed_ (kNotPacked: no point couples it)
    int packed_ld;             // there, row-major: the leading dimension of its packed row
  };
  std::vector<PatternBlock> pattern_;
  std::vector<int> pattern_row_begin_;

  // S_: only its lower triangle is S (every back end and reduced_system read that); the strict upper triangle
  // of its diagonal blocks is scratch (the Schur pass updates diagonal blocks whole, the envelope Cholesky
  // writes L there).
  MatrixX H_, S_;
  VectorX g_pose_, rhs_, dx_pose_, diag_pose_, jacobi_, rhs_scaled_;
  std::vector<Scalar> V_, Vinv_, g_points_, dx_points_, W_;
  std::vector<Scalar*> current_values_, trial_values_;
  std::vector<Scalar> trial_storage_;
  std::vector<Scalar> storage_;  // every group's [r | J_0 | J_1 ...] per residual, group g from storage_begin_[g]
  std::vector<std::size_t> storage_begin_;
  std::vector<Scalar> partials_;
  std::vector<std::array<Scalar, 2>> model_points_;  // per chunk of points: g_p . dx_p and dx_p^T D_p dx_p
  std::unique_ptr<ReducedSystemSolver<Scalar>> linear_solver_;
  // The pattern linear_solver_ was analysed for (analysed_type_ kDense: none).
  LinearSolverType analysed_type_ = LinearSolverType::kDense;
  std::vector<int> analysed_offsets_, analysed_sizes_;
  std::vector<std::vector<int>> analysed_lower_;
  std::unique_ptr<ThreadPool> pool_;
};

}  // namespace dynavig::solver
