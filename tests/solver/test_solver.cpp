// The solver against problems with known answers: synthetic bundle adjustment (statistical bounds from
// the chi-square distribution), the Schur step against the full normal equations, the three linear
// back ends against each other, robust losses with gross outliers, determinism across thread counts,
// and every failure path.
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <initializer_list>
#include <limits>
#include <random>
#include <type_traits>
#include <vector>

#include "dynavig/camera/reprojection_factor.hpp"
#include "dynavig/solver/autodiff.hpp"
#include "dynavig/solver/solver.hpp"
#include "solver/ba_fixture.hpp"
#include "support/window_fixture.hpp"

using namespace dynavig;
using namespace dynavig::test;
using solver::LinearSolverType;
using solver::Termination;
using MatrixX = Eigen::MatrixXd;
using VectorX = Eigen::VectorXd;

namespace {

// Chi-square(k) is within k +- z sqrt(2k) with overwhelming probability for z = 5 (k >= 100: the
// distribution is near normal; P(|Z| > 5) < 6e-7).
bool within_chi2(double value, double dof, double z = 5.0) { return std::abs(value - dof) <= z * std::sqrt(2.0 * dof); }

// The full (non-reduced) damped normal equations, built from the stored Jacobians.
VectorX full_normal_equation_step(solver::Problem<double>& problem, const solver::Solver<double>& solver, double lambda,
                                  const solver::SolverOptions& options) {
  const solver::SystemLayout& layout = solver.layout();
  const int n = layout.reduced_size;
  int num_points = 0;
  for (int b = 0; b < problem.num_blocks(); ++b) num_points += layout.point_index[b] >= 0 ? 1 : 0;
  const int dim = n + 3 * num_points;
  auto column = [&](int b) { return layout.pose_offset[b] >= 0 ? layout.pose_offset[b] : n + 3 * layout.point_index[b]; };
  int rows = 0;
  for (int g = 0; g < problem.num_groups(); ++g) rows += problem.group(g).size() * problem.group(g).num_residuals();
  MatrixX J = MatrixX::Zero(rows, dim);
  VectorX r(rows);
  int row = 0;
  for (int g = 0; g < problem.num_groups(); ++g) {
    const auto& group = problem.group(g);
    const int m = group.num_residuals();
    for (int l = 0; l < group.size(); ++l, row += m) {
      r.segment(row, m) = Eigen::Map<const VectorX>(group.residual(l, solver.group_storage(g)), m);
      for (int k = 0; k < group.num_blocks(); ++k) {
        const int b = group.block_ids(l)[k];
        if (layout.pose_offset[b] < 0 && layout.point_index[b] < 0) continue;
        const int t = group.tangent_size(k);
        J.block(row, column(b), m, t) =
            Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(group.jacobian(l, k, solver.group_storage(g)), m, t);
      }
    }
  }
  MatrixX H = J.transpose() * J;
  for (int i = 0; i < dim; ++i) H(i, i) += lambda * std::clamp(H(i, i), options.min_lm_diagonal, options.max_lm_diagonal);
  return H.ldlt().solve(-J.transpose() * r);
}

// The Schur-complement step against the full normal equations' at each damping, to 1e-9 relative; and the
// number of unknowns, when given.
void check_schur_step(solver::Problem<double>& problem, std::initializer_list<double> lambdas, int unknowns = -1) {
  for (double lambda : lambdas) {
    solver::Solver<double> s;
    VectorX dx_pose, dx_points;
    REQUIRE(s.step(problem, solver::SolverOptions(), lambda, &dx_pose, &dx_points));
    VectorX schur(dx_pose.size() + dx_points.size());
    schur << dx_pose, dx_points;
    const VectorX full = full_normal_equation_step(problem, s, lambda, solver::SolverOptions());
    CAPTURE(lambda);
    if (unknowns >= 0) CHECK(schur.size() == unknowns);
    CHECK((schur - full).norm() <= 1e-9 * full.norm());
  }
}

// Points seen through blocks of tangent sizes without fixed Schur kernels (2, 5) beside fixed ones (4, 6, 9):
// r = P + 0.1 sin(P) + B x - z for each (point, block) pair, B fixed per pair; a prior on every block.
template <int N>
struct OffsetObservation {
  Eigen::Matrix<double, 3, N> B;
  Eigen::Vector3d z;
  template <typename T>
  bool operator()(const T* const* blocks, T* r) const {
    using std::sin;
    for (int i = 0; i < 3; ++i) {
      r[i] = blocks[0][i] + 0.1 * sin(blocks[0][(i + 1) % 3]) - z(i);
      for (int j = 0; j < N; ++j) r[i] += B(i, j) * blocks[1][j];
    }
    return true;
  }
};
template <int N>
struct BlockPrior {
  template <typename T>
  bool operator()(const T* const* blocks, T* r) const {
    for (int j = 0; j < N; ++j) r[j] = blocks[0][j];
    return true;
  }
};
// r = A x + B y (four rows) on two free blocks: added twice per pair, so that the accumulation's runs
// (problem.hpp) sum residuals of more than three rows, on and off the diagonal.
template <int N1, int N2>
struct LinearPair {
  Eigen::Matrix<double, 4, N1> A;
  Eigen::Matrix<double, 4, N2> B;
  template <typename T>
  bool operator()(const T* const* blocks, T* r) const {
    for (int i = 0; i < 4; ++i) {
      r[i] = T(0);
      for (int j = 0; j < N1; ++j) r[i] += A(i, j) * blocks[0][j];
      for (int j = 0; j < N2; ++j) r[i] += B(i, j) * blocks[1][j];
    }
    return true;
  }
};
struct OddSizedScene {
  std::vector<Eigen::Vector3d> points;
  std::vector<Eigen::Vector2d> twos;
  std::vector<Eigen::Vector4d> fours;
  std::vector<Eigen::Matrix<double, 5, 1>> fives;
  std::vector<Eigen::Matrix<double, 6, 1>> sixes;
  std::vector<Eigen::Matrix<double, 9, 1>> nines;
};
template <int N, typename Vec>
void observe(solver::Problem<double>& problem, int point, Vec& x, std::mt19937& rng) {
  std::normal_distribution<double> n01;
  const int b = problem.add_parameter_block<solver::Euclidean<N>>(x.data());
  OffsetObservation<N> f;
  for (int i = 0; i < 3; ++i) {
    f.z(i) = n01(rng);
    for (int j = 0; j < N; ++j) f.B(i, j) = n01(rng);
  }
  problem.add_residual(solver::AutoDiffResidual<double, OffsetObservation<N>, 3, solver::Euclidean<3>, solver::Euclidean<N>>(f),
                       {point, b});
}
void build_odd_sized_problem(OddSizedScene& scene, solver::Problem<double>& problem) {
  std::mt19937 rng(7);
  std::normal_distribution<double> n01;
  scene.points.resize(30);
  scene.twos.assign(3, Eigen::Vector2d::Zero());
  scene.fours.assign(3, Eigen::Vector4d::Zero());
  scene.fives.assign(3, Eigen::Matrix<double, 5, 1>::Zero());
  scene.sixes.assign(3, Eigen::Matrix<double, 6, 1>::Zero());
  scene.nines.assign(3, Eigen::Matrix<double, 9, 1>::Zero());
  for (auto& p : scene.points) {
    p = Eigen::Vector3d(n01(rng), n01(rng), n01(rng));
    const int id = problem.add_parameter_block<solver::Euclidean<3>>(p.data());
    REQUIRE(problem.set_eliminated(id));
    const int k = int(&p - scene.points.data());
    observe<2>(problem, id, scene.twos[std::size_t(k % 3)], rng);
    observe<9>(problem, id, scene.nines[std::size_t((k + 1) % 3)], rng);  // before the 4- and 6-dim blocks: 9 columns left of their rows
    observe<4>(problem, id, scene.fours[std::size_t((k + 1) % 3)], rng);
    observe<5>(problem, id, scene.fives[std::size_t(k % 3)], rng);
    observe<2>(problem, id, scene.twos[std::size_t((k + 2) % 3)], rng);
    observe<6>(problem, id, scene.sixes[std::size_t(k % 3)], rng);
  }
  auto prior = [&](auto& blocks, auto size) {
    constexpr int N = decltype(size)::value;
    for (auto& x : blocks) {
      problem.add_residual(solver::AutoDiffResidual<double, BlockPrior<N>, N, solver::Euclidean<N>>(BlockPrior<N>{}),
                           {problem.add_parameter_block<solver::Euclidean<N>>(x.data())});
    }
  };
  prior(scene.twos, std::integral_constant<int, 2>());
  prior(scene.fours, std::integral_constant<int, 4>());
  prior(scene.fives, std::integral_constant<int, 5>());
  prior(scene.sixes, std::integral_constant<int, 6>());
  prior(scene.nines, std::integral_constant<int, 9>());
  auto pairs = [&](auto& xs, auto& ys) {
    constexpr int N1 = int(std::decay_t<decltype(xs[0])>::RowsAtCompileTime);
    constexpr int N2 = int(std::decay_t<decltype(ys[0])>::RowsAtCompileTime);
    for (std::size_t i = 0; i < xs.size(); ++i) {
      const int x = problem.add_parameter_block<solver::Euclidean<N1>>(xs[i].data());
      const int y = problem.add_parameter_block<solver::Euclidean<N2>>(ys[i].data());
      for (int twice = 0; twice < 2; ++twice) {
        LinearPair<N1, N2> f;
        for (int r = 0; r < 4; ++r) {
          for (int j = 0; j < N1; ++j) f.A(r, j) = n01(rng);
          for (int j = 0; j < N2; ++j) f.B(r, j) = n01(rng);
        }
        problem.add_residual(solver::AutoDiffResidual<double, LinearPair<N1, N2>, 4, solver::Euclidean<N1>, solver::Euclidean<N2>>(f), {x, y});
      }
    }
  };
  pairs(scene.nines, scene.fours);
  pairs(scene.fives, scene.sixes);
}

}  // namespace

TEST_CASE("bundle adjustment converges to the optimum the noise allows") {
  const BAScene scene = make_ba_scene(20, 300, 1.0, 1);
  const BAState truth = state_from(scene.cameras_true, scene.points_true);
  BAState state = perturbed_state(scene, 0.02, 0.2, 0.2, 2);
  solver::Problem<double> problem;
  build_ba_problem(scene, state, problem);
  solver::Solver<double> s;
  const auto summary = s.solve(problem, solver::SolverOptions());
  REQUIRE(summary.converged());
  const double m = 2.0 * double(scene.observations.size());
  const double n = double(summary.reduced_size + 3 * summary.num_points);
  MESSAGE("BA 20 cameras / 300 points: ", std::string(summary.message()), ", ", summary.iterations, " iterations, cost ",
          summary.initial_cost, " -> ", summary.final_cost, ", expected 0.5 chi2(", m - n, ")");
  // At the optimum 2 * cost ~ chi2(m - n) (linearised model, unit-sigma noise).
  CHECK(within_chi2(2.0 * summary.final_cost, m - n));
  // The truth is a feasible point: the optimum beside it cannot cost more.
  solver::Problem<double> truth_problem;
  BAState truth_copy = truth;
  build_ba_problem(scene, truth_copy, truth_problem);
  solver::SolverOptions zero_iterations;
  zero_iterations.max_iterations = 0;
  CHECK(summary.final_cost <= solver::Solver<double>().solve(truth_problem, zero_iterations).initial_cost);
  // The camera error is consistent with the estimator's own covariance: NEES e^T S e ~ chi2(dim).
  MatrixX S;
  VectorX b;
  REQUIRE(s.reduced_system(problem, solver::SolverOptions(), &S, &b));
  const VectorX e = camera_error(state, truth, problem, s.layout());
  const double nees = e.dot(S * e);
  MESSAGE("camera NEES ", nees, " for ", e.size(), " dof");
  CHECK(within_chi2(nees, double(e.size())));
}

TEST_CASE("the Schur-complement step equals the step of the full normal equations") {
  const BAScene scene = make_ba_scene(6, 40, 1.0, 3);
  BAState state = perturbed_state(scene, 0.01, 0.1, 0.1, 4);
  solver::Problem<double> problem;
  build_ba_problem(scene, state, problem);
  check_schur_step(problem, {0.0, 1e-3, 1.0});
  // Blocks of different sizes coupled to the points (6-dim camera poses, 4-dim object poses, 1-dim object
  // scales), 9-dim speed-bias blocks beside them: the Schur kernels chosen per block pair at run time. Damped
  // only: the window's object scale is fixed by its prior alone, which leaves the undamped system ill-conditioned.
  test::WindowSpec spec;
  spec.points_per_frame = 40;
  spec.points_per_object = 12;
  const test::WindowProblem window(spec);
  test::WindowProblem::State window_state = window.initial();
  solver::Problem<double> window_problem;
  test::SolverSink sink{window_problem};
  window.emit(window_state, sink);
  check_schur_step(window_problem, {1e-4, 1e-2});
}

TEST_CASE("the Schur step equals the full normal equations' for blocks without fixed-size kernels") {
  OddSizedScene scene;
  solver::Problem<double> problem;
  build_odd_sized_problem(scene, problem);
  check_schur_step(problem, {0.0, 1e-2}, 2 * 3 + 4 * 3 + 5 * 3 + 6 * 3 + 9 * 3 + 3 * 30);
}

TEST_CASE("dense, CHOLMOD, simplicial and supernodal back ends give the same step") {
  const BAScene scene = make_ba_scene(12, 120, 1.0, 5);
  BAState state = perturbed_state(scene, 0.01, 0.1, 0.1, 6);
  solver::Problem<double> problem;
  build_ba_problem(scene, state, problem);
  VectorX reference;
  for (auto type : {LinearSolverType::kDense, LinearSolverType::kCholmod, LinearSolverType::kSimplicial,
                    LinearSolverType::kSupernodal}) {
    solver::SolverOptions options;
    options.linear_solver = type;
    solver::Solver<double> s;
    VectorX dx_pose, dx_points;
    REQUIRE(s.step(problem, options, 1e-4, &dx_pose, &dx_points));
    if (reference.size() == 0) {
      reference = dx_pose;
      continue;
    }
    CAPTURE(solver::to_string(type));
    CHECK((dx_pose - reference).norm() <= 1e-9 * reference.norm());
  }
#ifndef DYNAVIG_HAVE_CHOLMOD
  WARN_MESSAGE(false, "built without CHOLMOD: kCholmod fell back to the simplicial back end");
#endif
}

TEST_CASE("the dense back end's envelope and blocked Cholesky solve S x = b, with and without an ordering") {
  // A banded block (bandwidth 4) followed by dense rows coupled to everything: the envelope path; and a full
  // random SPD matrix: the blocked path. Reference: Eigen's LDLT on the full symmetric matrix; 1e-10 relative
  // leaves ~1e5 eps for the condition numbers (< 1e3) of these diagonally dominant matrices.
  const int n = 60, band = 4, dense_rows = 12;
  std::srand(3);
  auto uniform = [] { return double(std::rand()) / RAND_MAX - 0.5; };
  for (bool banded : {true, false}) {
    MatrixX S = MatrixX::Zero(n, n);
    for (int i = 0; i < n; ++i) {
      for (int j = 0; j < i; ++j) {
        if (!banded || i - j <= band || i >= n - dense_rows) S(i, j) = S(j, i) = uniform();
      }
      S(i, i) = double(n);
    }
    const VectorX b = VectorX::NullaryExpr(n, [&](Eigen::Index) { return uniform(); });
    const VectorX expected = S.ldlt().solve(b);
    // The ordering puts the dense rows first: the solver must undo it (and then sees no envelope to use).
    std::vector<int> identity(n), dense_first(n);
    for (int i = 0; i < n; ++i) identity[i] = i, dense_first[i] = (i + n - dense_rows) % n;
    for (const auto& order : {std::vector<int>(), identity, dense_first}) {
      solver::DenseSolver<double> dense(n);
      dense.set_ordering(order);
      MatrixX S_lower = S;
      VectorX x;
      REQUIRE(dense.solve(S_lower, b, x));
      CAPTURE(banded);
      CAPTURE(order.size());
      CHECK((x - expected).norm() <= 1e-10 * expected.norm());
    }
    MatrixX indefinite = S;
    indefinite(n / 2, n / 2) = -1.0;
    VectorX x;
    CHECK_FALSE(solver::DenseSolver<double>(n).solve(indefinite, b, x));
  }
}

namespace {

// An SPD matrix on a block pattern: blocks of sizes drawn from `choices` (1, 4, 6, 9: scales, object states,
// poses, speed-bias blocks), a chain, a few random couplings and the last two blocks coupled to all (as camera
// poses to objects): fill, and supernodes of several blocks. S = J^T J + I from one random residual block per
// coupled pair, so S is SPD with exactly this pattern (condition < 1e3 for these sizes).
struct BlockPatternMatrix {
  std::vector<int> sizes, offsets;
  std::vector<std::vector<int>> lower;  // lower[c]: the blocks r >= c coupled to block c
  MatrixX S;
};

BlockPatternMatrix random_block_pattern_matrix(int nb, const std::vector<int>& choices, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> n01;
  BlockPatternMatrix m;
  m.sizes.resize(std::size_t(nb));
  m.offsets.resize(std::size_t(nb));
  int n = 0;
  for (std::size_t b = 0; b < std::size_t(nb); ++b) {
    m.sizes[b] = choices[rng() % choices.size()];
    m.offsets[b] = n;
    n += m.sizes[b];
  }
  m.lower.resize(std::size_t(nb));
  for (int c = 0; c < nb; ++c) {
    for (int r = c; r < nb; ++r) {
      if (r == c || r == c + 1 || r >= nb - 2 || rng() % 10 == 0) m.lower[std::size_t(c)].push_back(r);
    }
  }
  m.S = MatrixX::Identity(n, n);
  for (int c = 0; c < nb; ++c) {
    for (int r : m.lower[std::size_t(c)]) {
      const int rs = m.sizes[std::size_t(r)], cs = m.sizes[std::size_t(c)];
      const int ro = m.offsets[std::size_t(r)], co = m.offsets[std::size_t(c)];
      MatrixX J = MatrixX::NullaryExpr(3, rs, [&](Eigen::Index, Eigen::Index) { return n01(rng); });
      MatrixX K = MatrixX::NullaryExpr(3, cs, [&](Eigen::Index, Eigen::Index) { return n01(rng); });
      m.S.block(ro, ro, rs, rs) += J.transpose() * J;
      m.S.block(co, co, cs, cs) += K.transpose() * K;
      if (r != c) {
        m.S.block(ro, co, rs, cs) += J.transpose() * K;
        m.S.block(co, ro, cs, rs) += K.transpose() * J;
      }
    }
  }
  return m;
}

}  // namespace

TEST_CASE("the supernodal back end solves S x = b on a block pattern, reading S's lower triangle only") {
  // Reference: Eigen's LDLT on the full matrix; 1e-10 as for the dense back end (condition < 1e3).
  for (const std::vector<int>& choices : {std::vector<int>{1, 4, 6, 9}, std::vector<int>{1}}) {
    CAPTURE(choices.size());
    const BlockPatternMatrix m = random_block_pattern_matrix(24, choices, 5);
    const int nb = int(m.sizes.size());
    const int n = int(m.S.rows());
    std::mt19937 rng(6);
    std::normal_distribution<double> n01;
    const VectorX b = VectorX::NullaryExpr(n, [&](Eigen::Index) { return n01(rng); });
    const VectorX expected = m.S.ldlt().solve(b);
    solver::SupernodalSolver<double> supernodal(n, m.offsets, m.sizes, m.lower);
    // The last blocks are coupled to all: the elimination ends in one clique, a supernode of several blocks.
    CHECK(supernodal.num_supernodes() <= nb - 2);
    MatrixX S_lower = m.S;
    S_lower.triangularView<Eigen::StrictlyUpper>().setConstant(std::numeric_limits<double>::quiet_NaN());
    for (int pass = 0; pass < 2; ++pass) {  // the analysis is reused: a second factorisation gives the same x
      VectorX x;
      REQUIRE(supernodal.solve(S_lower, b, x));
      CAPTURE(pass);
      CHECK((x - expected).norm() <= 1e-10 * expected.norm());
    }
    VectorX x;
    MatrixX indefinite = S_lower;
    indefinite(n / 2, n / 2) = -1.0;
    CHECK_FALSE(supernodal.solve(indefinite, b, x));
    // A NaN on the diagonal passes a pivot test "<= 0"; it must be refused all the same.
    MatrixX not_finite = S_lower;
    not_finite(n / 2, n / 2) = std::numeric_limits<double>::quiet_NaN();
    CHECK_FALSE(supernodal.solve(not_finite, b, x));
    // A variable that is a combination of others up to rounding: refused as rank deficient.
    MatrixX deficient = m.S;
    const int last = n - 1;
    deficient.row(last) = deficient.row(0);
    deficient.col(last) = deficient.col(0);
    deficient(last, last) = deficient(0, 0);
    CHECK_FALSE(supernodal.solve(deficient, b, x));  // block nb - 1 is coupled to every block, so to block 0
  }
}

TEST_CASE("the supernodal factorisation's AVX-512 and AVX2 kernels give bit-identical solutions to the portable ones") {
  // Panels of up to 35-47 rows (the three seeds): the kernels' chunks (32 and 8 rows on AVX-512, 16 and 4 on
  // AVX2) and their remainders all run, in the panels' columns and in the updates. Each level's solution equals
  // the portable one's bit for bit. A CPU without a level runs the next narrower one for it.
#if DYNAVIG_SOLVER_AVX2_DISPATCH
  MESSAGE("this CPU has AVX-512F: " << bool(__builtin_cpu_supports("avx512f")) << ", AVX2: " << bool(__builtin_cpu_supports("avx2")));
#else
  MESSAGE("portable build: every level runs the portable kernels");
#endif
  for (const unsigned seed : {11u, 12u, 13u}) {
    CAPTURE(seed);
    const BlockPatternMatrix m = random_block_pattern_matrix(20, {1, 4, 5, 6, 9}, seed);
    const int n = int(m.S.rows());
    const VectorX b = VectorX::LinSpaced(n, -1.0, 2.0);
    std::vector<VectorX> solutions;
    for (const int level : {solver::detail::kSimdAvx512, solver::detail::kSimdAvx2, solver::detail::kSimdPortable}) {
      solver::detail::simd_level_limit() = level;
      solver::SupernodalSolver<double> supernodal(n, m.offsets, m.sizes, m.lower);
      MatrixX S_lower = m.S;
      VectorX x = VectorX::Zero(n);
      CHECK(supernodal.solve(S_lower, b, x));  // not REQUIRE: the limit is restored below whatever happens
      solutions.push_back(x);
    }
    solver::detail::simd_level_limit() = solver::detail::kSimdAvx512;
    CHECK((solutions.back() - m.S.ldlt().solve(b)).norm() <= 1e-10 * solutions.back().norm());
    for (std::size_t i = 0; i + 1 < solutions.size(); ++i) {
      CAPTURE(i);
      CHECK(std::memcmp(solutions[i].data(), solutions.back().data(), sizeof(double) * std::size_t(n)) == 0);
    }
  }
}

TEST_CASE("the supernodal back end on one block, and on none") {
  BlockPatternMatrix m = random_block_pattern_matrix(1, {6}, 7);
  const VectorX b = VectorX::LinSpaced(6, 1.0, 6.0);
  const VectorX expected = m.S.ldlt().solve(b);
  solver::SupernodalSolver<double> one(6, m.offsets, m.sizes, m.lower);
  VectorX x;
  REQUIRE(one.solve(m.S, b, x));
  CHECK((x - expected).norm() <= 1e-10 * expected.norm());
  solver::SupernodalSolver<double> none(0, {}, {}, {});
  MatrixX empty(0, 0);
  REQUIRE(none.solve(empty, VectorX(), x));
  CHECK(x.size() == 0);
}

TEST_CASE("the AVX-512 and AVX2 Schur passes and accumulation give bit-identical solutions to the portable ones") {
  // Each run is limited to one kernel level; a CPU without a level runs the next narrower one for it. The
  // accumulation's AVX-512 run sums (problem.hpp) take the two-row residuals (reprojections, object features)
  // and those of more than three rows (the window's IMU and object dynamics factors, the odd scene's pairs).
  const std::vector<int> levels = {solver::detail::kSimdAvx512, solver::detail::kSimdAvx2, solver::detail::kSimdPortable};
#if DYNAVIG_SOLVER_AVX2_DISPATCH
  MESSAGE("this CPU has AVX-512F: " << bool(__builtin_cpu_supports("avx512f")) << ", AVX2: " << bool(__builtin_cpu_supports("avx2")));
#else
  MESSAGE("portable build: every level runs the portable kernels");
#endif
  // The states solve() leaves at each level, the solver limited to it.
  auto at_each_level = [&](auto solve) {
    std::vector<decltype(solve())> states;
    for (int level : levels) {
      solver::detail::simd_level_limit() = level;
      states.push_back(solve());
    }
    solver::detail::simd_level_limit() = solver::detail::kSimdAvx512;
    return states;
  };
  auto run = [](solver::Problem<double>& problem, int iterations) {
    solver::SolverOptions options;
    options.max_iterations = iterations;
    solver::Solver<double>().solve(problem, options);
  };
  const BAScene scene = make_ba_scene(10, 300, 1.0, 9);
  const auto ba_results = at_each_level([&] {
    BAState state = perturbed_state(scene, 0.02, 0.2, 0.2, 10);
    solver::Problem<double> problem;
    build_ba_problem(scene, state, problem);
    run(problem, 8);
    return state;
  });
  // Blocks of 1, 4 and 6 coupled to the points (a window with objects): the kernels chosen per block pair.
  const test::WindowProblem window(test::WindowSpec{});
  const auto window_results = at_each_level([&] {
    test::WindowProblem::State state = window.initial();
    solver::Problem<double> problem;
    test::SolverSink sink{problem};
    window.emit(state, sink);
    run(problem, 5);
    return state;
  });
  // Rows of 2, 4, 5, 6 and 9 beside columns of all five sizes (the 8-wide kernel's runtime column counts).
  const auto odd_results = at_each_level([&] {
    OddSizedScene odd;
    solver::Problem<double> problem;
    build_odd_sized_problem(odd, problem);
    run(problem, 5);
    return odd;
  });
  // Each level's fields equal the portable run's (the last) bit for bit.
  auto same_as_portable = [&](const auto& states, auto... fields) {
    const std::size_t portable = levels.size() - 1;
    for (std::size_t i = 0; i < portable; ++i) {
      CAPTURE(levels[i]);
      auto same = [&](auto field) {
        const auto& a = states[i].*field;
        const auto& b = states[portable].*field;
        return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(a[0])) == 0;
      };
      const bool equal[] = {same(fields)...};
      for (std::size_t f = 0; f < sizeof...(fields); ++f) {
        CAPTURE(f);
        CHECK(equal[f]);
      }
    }
  };
  same_as_portable(ba_results, &BAState::cameras, &BAState::points);
  using WindowState = test::WindowProblem::State;
  same_as_portable(window_results, &WindowState::poses, &WindowState::speed_biases, &WindowState::object_poses, &WindowState::scales,
                   &WindowState::object_points, &WindowState::points);
  same_as_portable(odd_results, &OddSizedScene::points, &OddSizedScene::twos, &OddSizedScene::fours, &OddSizedScene::fives,
                   &OddSizedScene::sixes, &OddSizedScene::nines);
}

TEST_CASE("a solver kept across problems gives the solutions of a new one") {
  // The kept solver reuses its workspace (Jacobian storage, H, S, W) sized by a larger, different problem
  // first: nothing of it may leak into the next solve.
  solver::Solver<double> kept;
  solver::SolverOptions options;
  options.max_iterations = 8;
  {
    const BAScene larger = make_ba_scene(12, 200, 1.0, 11);
    BAState state = perturbed_state(larger, 0.02, 0.2, 0.2, 12);
    solver::Problem<double> problem;
    build_ba_problem(larger, state, problem);
    kept.solve(problem, options);
  }
  const BAScene scene = make_ba_scene(8, 100, 1.0, 13);
  std::vector<BAState> results;
  std::vector<double> costs;
  for (bool reuse : {true, false}) {
    BAState state = perturbed_state(scene, 0.02, 0.2, 0.2, 14);
    solver::Problem<double> problem;
    build_ba_problem(scene, state, problem);
    solver::Solver<double> fresh;
    costs.push_back((reuse ? kept : fresh).solve(problem, options).final_cost);
    results.push_back(state);
  }
  CHECK(costs[0] == costs[1]);
  CHECK(std::memcmp(results[1].cameras.data(), results[0].cameras.data(), results[0].cameras.size() * 7 * sizeof(double)) == 0);
  CHECK(std::memcmp(results[1].points.data(), results[0].points.data(), results[0].points.size() * 3 * sizeof(double)) == 0);
}

namespace {
// Forwards a window to a SolverSink without its first dynamics factor (object 0's v_0 - v_1): the same blocks
// (the kinematic factors still touch both velocities), a block pattern of S without the pair (v_0, v_1).
struct WithoutFirstDynamicsSink {
  test::SolverSink inner;
  int dynamics_seen = 0;
  template <typename Manifold>
  void block(double* values) { inner.block<Manifold>(values); }
  void eliminate(double* values) { inner.eliminate(values); }
  template <typename R, std::size_t K>
  void residual(const R& r, const std::array<double*, K>& blocks) {
    if constexpr (std::is_same_v<R, object::DynamicsFactor<double>>) {
      if (dynamics_seen++ == 0) return;
    }
    inner.residual(r, blocks);
  }
};
}  // namespace

TEST_CASE("a solver kept across windows gives a new one's solutions, with its sparse analysis reused or redone") {
  // A sliding-window caller keeps one solver: the sparse back end's analysis is reused while S's block
  // pattern holds, and H and S are not cleared between solves of the same size. Each solve below must equal
  // a new solver's, bit for bit: after one of the same pattern (reuse), of the same blocks but another
  // pattern (same sizes and offsets: the analysis must be redone), and after the dense back end (which leaves
  // its factor in S). The windows are 393-dim, so kAuto takes the supernodal back end.
  const test::WindowProblem window{test::WindowSpec()};
  test::WindowSpec other_spec;
  other_spec.seed = 2;
  const test::WindowProblem other{other_spec};
  enum class Shape { kFull, kWithoutFirstDynamics };
  struct Solve {
    const test::WindowProblem* window;
    Shape shape;
    solver::LinearSolverType back_end;
  };
  const std::vector<Solve> sequence = {
      {&window, Shape::kFull, solver::LinearSolverType::kAuto},
      {&window, Shape::kFull, solver::LinearSolverType::kAuto},                  // same pattern: analysis reused
      {&other, Shape::kFull, solver::LinearSolverType::kAuto},                   // other values and tracks, same pattern
      {&window, Shape::kFull, solver::LinearSolverType::kDense},
      {&window, Shape::kWithoutFirstDynamics, solver::LinearSolverType::kAuto},
      {&window, Shape::kFull, solver::LinearSolverType::kAuto},  // same blocks, another pattern: analysis redone
      {&window, Shape::kFull, solver::LinearSolverType::kSimplicial},
      {&window, Shape::kFull, solver::LinearSolverType::kSupernodal},
  };

  auto same = [](const auto& a, const auto& b) {
    return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(a[0])) == 0;
  };
  solver::Solver<double> kept;
  for (std::size_t i = 0; i < sequence.size(); ++i) {
    CAPTURE(i);
    const Solve& solve = sequence[i];
    solver::SolverOptions options;
    options.max_iterations = 5;
    options.linear_solver = solve.back_end;
    std::vector<test::WindowProblem::State> results;
    std::vector<double> costs;
    for (bool reuse : {true, false}) {
      test::WindowProblem::State state = solve.window->initial();
      solver::Problem<double> problem;
      if (solve.shape == Shape::kFull) {
        test::SolverSink sink{problem};
        solve.window->emit(state, sink);
      } else {
        WithoutFirstDynamicsSink sink{test::SolverSink{problem}};
        solve.window->emit(state, sink);
      }
      solver::Solver<double> fresh;
      const solver::SolverSummary summary = (reuse ? kept : fresh).solve(problem, options);
      CHECK(summary.reduced_size == 393);
      CHECK(summary.iterations == options.max_iterations);
      costs.push_back(summary.final_cost);
      results.push_back(state);
    }
    CHECK(costs[0] == costs[1]);
    CHECK(same(results[0].poses, results[1].poses));
    CHECK(same(results[0].speed_biases, results[1].speed_biases));
    CHECK(same(results[0].points, results[1].points));
    CHECK(same(results[0].object_poses, results[1].object_poses));
    CHECK(same(results[0].object_velocities, results[1].object_velocities));
    CHECK(same(results[0].scales, results[1].scales));
    CHECK(same(results[0].object_points, results[1].object_points));
  }
}

TEST_CASE("solutions are bit-identical for any thread count") {
  const BAScene scene = make_ba_scene(15, 400, 1.0, 7);
  std::vector<BAState> results;
  for (int threads : {1, 2, 3}) {
    BAState state = perturbed_state(scene, 0.02, 0.2, 0.2, 8);
    solver::Problem<double> problem;
    build_ba_problem(scene, state, problem);
    solver::SolverOptions options;
    options.num_threads = threads;
    options.max_iterations = 8;
    solver::Solver<double>().solve(problem, options);
    results.push_back(state);
  }
  for (std::size_t i = 1; i < results.size(); ++i) {
    CHECK(std::memcmp(results[i].cameras.data(), results[0].cameras.data(), results[0].cameras.size() * 7 * sizeof(double)) == 0);
    CHECK(std::memcmp(results[i].points.data(), results[0].points.data(), results[0].points.size() * 3 * sizeof(double)) == 0);
  }
}

TEST_CASE("solutions are bit-identical for any thread count on a window with blocks of four sizes") {
  // The mixed-size Schur pass (1-, 4-, 6- and 9-dim blocks beside the points) cut into one row range per thread.
  std::vector<test::WindowProblem::State> results;
  const test::WindowProblem window{test::WindowSpec()};
  for (int threads : {1, 2, 3}) {
    test::WindowProblem::State state = window.initial();
    solver::Problem<double> problem;
    test::SolverSink sink{problem};
    window.emit(state, sink);
    solver::SolverOptions options;
    options.num_threads = threads;
    options.max_iterations = 5;
    solver::Solver<double>().solve(problem, options);
    results.push_back(state);
  }
  auto same = [](const auto& a, const auto& b) {
    return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(a[0])) == 0;
  };
  for (std::size_t i = 1; i < results.size(); ++i) {
    CAPTURE(i);
    CHECK(same(results[i].poses, results[0].poses));
    CHECK(same(results[i].speed_biases, results[0].speed_biases));
    CHECK(same(results[i].points, results[0].points));
    CHECK(same(results[i].object_poses, results[0].object_poses));
    CHECK(same(results[i].object_velocities, results[0].object_velocities));
    CHECK(same(results[i].scales, results[0].scales));
    CHECK(same(results[i].object_points, results[0].object_points));
  }
}

namespace {

// A residual type without the prepared blocks of its wrapped one (residual.hpp): every residual does all its
// own work, the reference for the shared preparation.
template <typename R>
struct Unprepared {
  using Scalar = typename R::Scalar;
  static constexpr int kNumResiduals = R::kNumResiduals;
  static constexpr auto kAmbientSizes = R::kAmbientSizes;
  static constexpr auto kTangentSizes = R::kTangentSizes;
  R residual;
  bool evaluate(const Scalar* const* blocks, Scalar* r, Scalar* const* jacobians) const {
    return residual.evaluate(blocks, r, jacobians);
  }
};
static_assert(solver::kHasPreparedBlocks<camera::ReprojectionFactor<double>> && !solver::kHasPreparedBlocks<Unprepared<camera::ReprojectionFactor<double>>>);

// The window fixture's sink, each prepared residual type wrapped in Unprepared.
struct UnpreparedSink : test::SolverSink {
  template <typename R, std::size_t K>
  void residual(const R& r, const std::array<double*, K>& blocks) {
    if constexpr (solver::kHasPreparedBlocks<R>) SolverSink::residual(Unprepared<R>{r}, blocks);
    else SolverSink::residual(r, blocks);
  }
};

bool close_states(const std::vector<double>& a, const std::vector<double>& b, double tol) {
  if (a.size() != b.size()) return false;
  for (std::size_t i = 0; i < a.size(); ++i)
    if (!(std::abs(a[i] - b[i]) <= tol * (1.0 + std::abs(b[i])))) return false;
  return true;
}

template <typename Blocks>
std::vector<double> flatten(const Blocks& blocks) {
  std::vector<double> out;
  for (const auto& b : blocks) out.insert(out.end(), b.data(), b.data() + b.size());
  return out;
}

}  // namespace

// The same arithmetic either way (the plain evaluate prepares for itself), so only round-off from the
// compiler's scheduling may differ: 1e-9 relative, far below what a residual prepared for the wrong pose or
// camera would move. (Five unconverged iterations carry that round-off into the cost at ~1e-12: measured
// 1.2e-12 with the model decrease from the step's own equations, 3.6e-13 with the explicit dx^T H dx.)
TEST_CASE("prepared blocks: the window solves to the states of per-residual evaluation") {
  const test::WindowProblem window{test::WindowSpec()};
  test::WindowProblem::State shared = window.initial(), own = window.initial();
  solver::Problem<double> with, without;
  test::SolverSink sink{with};
  UnpreparedSink reference{{without}};
  window.emit(shared, sink);
  window.emit(own, reference);
  solver::SolverOptions options;
  options.max_iterations = 5;
  const solver::SolverSummary a = solver::Solver<double>().solve(with, options);
  const solver::SolverSummary b = solver::Solver<double>().solve(without, options);
  REQUIRE(a.iterations == b.iterations);
  CHECK(a.final_cost == doctest::Approx(b.final_cost).epsilon(1e-9));
  CHECK(a.final_cost < 0.5 * a.initial_cost);
  CHECK(close_states(flatten(shared.poses), flatten(own.poses), 1e-9));
  CHECK(close_states(flatten(shared.points), flatten(own.points), 1e-9));
  CHECK(close_states(flatten(shared.object_poses), flatten(own.object_poses), 1e-9));
  CHECK(close_states(flatten(shared.object_points), flatten(own.object_points), 1e-9));
}

// Two cameras on one body: observations from the same pose prepare different R_CN, so they must not share.
TEST_CASE("prepared blocks: two cameras on one body pose keep their own preparation") {
  const camera::Pinhole<double> K{500.0, 500.0, 320.0, 240.0};
  // Camera axes (x right, y down, z forward) in a body frame with x forward, z up; the second camera 10 deg left.
  const SO3<double> R_BC(Eigen::Matrix3d((Eigen::Matrix3d() << 0, 0, 1, -1, 0, 0, 0, -1, 0).finished()));
  const std::array<SE3<double>, 2> T_BC = {SE3<double>(R_BC, Eigen::Vector3d(0.3, 0.2, 1.5)),
                                           SE3<double>(SO3<double>::rot_z(10.0 * 3.14159265358979 / 180.0) * R_BC, Eigen::Vector3d(0.3, -0.4, 1.4))};
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::vector<Eigen::Matrix<double, 7, 1>> poses;
  for (int k = 0; k < 6; ++k) {
    const Eigen::Quaterniond q(Eigen::AngleAxisd(0.02 * k, Eigen::Vector3d::UnitZ()));
    Eigen::Matrix<double, 7, 1> p;
    p << 2.0 * k, 0.1 * k, 0.0, q.x(), q.y(), q.z(), q.w();
    poses.push_back(p);
  }
  std::vector<Eigen::Vector3d> points;
  for (int i = 0; i < 60; ++i) points.emplace_back(20.0 + 8.0 * u(rng), 6.0 * u(rng), 1.5 + 2.0 * u(rng));
  struct Obs {
    int pose, point, camera;
    Eigen::Vector2d pixel;
  };
  std::vector<Obs> observations;
  for (int k = 0; k < 6; ++k) {
    const SE3<double> T_NB(SO3<double>(Eigen::Quaterniond(poses[k](6), poses[k](3), poses[k](4), poses[k](5))), poses[k].head<3>());
    for (int i = 0; i < 60; ++i)
      for (int c = 0; c < 2; ++c) {
        const Eigen::Vector3d P_C = (T_NB * T_BC[c]).inverse() * points[i];
        if (P_C.z() > 1.0) observations.push_back({k, i, c, K.project(P_C) + Eigen::Vector2d(0.3 * u(rng), 0.3 * u(rng))});
      }
  }
  REQUIRE(observations.size() > 600);
  auto solve = [&](bool prepared, std::vector<Eigen::Matrix<double, 7, 1>>& x, std::vector<Eigen::Vector3d>& X) {
    solver::Problem<double> problem;
    std::vector<int> pose_ids, point_ids;
    for (auto& p : x) pose_ids.push_back(problem.add_parameter_block<solver::PoseManifold>(p.data()));
    for (auto& P : X) {
      point_ids.push_back(problem.add_parameter_block<solver::Euclidean<3>>(P.data()));
      problem.set_eliminated(point_ids.back());
    }
    problem.set_constant(pose_ids[0]);
    problem.set_constant(pose_ids[1]);
    for (const Obs& o : observations) {
      const camera::ReprojectionFactor<double> f(K, T_BC[std::size_t(o.camera)], o.pixel, 0.3);
      const std::array<int, 2> ids = {pose_ids[std::size_t(o.pose)], point_ids[std::size_t(o.point)]};
      if (prepared) problem.add_residual(f, ids);
      else problem.add_residual(Unprepared<camera::ReprojectionFactor<double>>{f}, ids);
    }
    solver::SolverOptions options;
    options.max_iterations = 6;
    return solver::Solver<double>().solve(problem, options);
  };
  std::vector<Eigen::Matrix<double, 7, 1>> x0 = poses;
  std::vector<Eigen::Vector3d> X0 = points;
  for (std::size_t k = 2; k < x0.size(); ++k) x0[k].head<3>() += Eigen::Vector3d(0.2 * u(rng), 0.2 * u(rng), 0.1 * u(rng));
  for (auto& P : X0) P += Eigen::Vector3d(0.5 * u(rng), 0.5 * u(rng), 0.5 * u(rng));
  auto x1 = x0, x2 = x0;
  auto X1 = X0, X2 = X0;
  const solver::SolverSummary a = solve(true, x1, X1);
  const solver::SolverSummary b = solve(false, x2, X2);
  CHECK(a.final_cost == doctest::Approx(b.final_cost).epsilon(1e-12));
  CHECK(a.final_cost < 1e-3 * a.initial_cost);
  CHECK(close_states(flatten(x1), flatten(x2), 1e-9));
  CHECK(close_states(flatten(X1), flatten(X2), 1e-9));
  // And near the truth: a loose check that the solve converged (0.3 px noise on ~1300 observations of points
  // 12-28 m away leaves millimetres).
  for (std::size_t k = 2; k < x1.size(); ++k) CHECK((x1[k].head<3>() - poses[k].head<3>()).norm() < 0.1);
}

TEST_CASE("robust losses reject 20% gross outliers; least squares does not") {
  BAScene scene = make_ba_scene(15, 200, 1.0, 9);
  const BAState truth = state_from(scene.cameras_true, scene.points_true);
  // The information of the outlier-free problem at the truth: the covariance a good estimator attains.
  MatrixX S_clean;
  {
    BAState at_truth = truth;
    solver::Problem<double> clean;
    build_ba_problem(scene, at_truth, clean);
    VectorX b;
    solver::Solver<double> s;
    REQUIRE(s.reduced_system(clean, solver::SolverOptions(), &S_clean, &b));
  }
  std::mt19937 rng(10);
  std::uniform_real_distribution<double> anywhere(-400.0, 400.0);
  std::vector<char> outlier(scene.observations.size(), 0);
  for (std::size_t i = 0; i < scene.observations.size(); ++i) {
    if (i % 5 == 0) {
      scene.observations[i].pixel = Eigen::Vector2d(anywhere(rng), anywhere(rng));
      outlier[i] = 1;
    }
  }
  auto nees_after = [&](const solver::Loss<double>& loss) {
    BAState state = perturbed_state(scene, 0.005, 0.05, 0.05, 11);
    solver::Problem<double> problem;
    build_ba_problem(scene, state, problem, 2, loss);
    solver::Solver<double> s;
    const auto summary = s.solve(problem, solver::SolverOptions());
    const VectorX e = camera_error(state, truth, problem, s.layout());
    return std::make_pair(summary, e.dot(S_clean * e));
  };
  const int dof = 13 * 6;
  const auto [ls_summary, ls_nees] = nees_after(solver::Loss<double>::trivial());
  const auto [huber_summary, huber_nees] = nees_after(solver::Loss<double>::huber(2.0));
  const auto [cauchy_summary, cauchy_nees] = nees_after(solver::Loss<double>::cauchy(2.0));
  MESSAGE("camera NEES against the clean information: least squares ", ls_nees, ", Huber ", huber_nees, ", Cauchy ",
          cauchy_nees, " (dof ", dof, ")");
  // Cauchy redescends: the outliers lose all influence and the estimate uses the 80% inliers, so its
  // NEES against the clean (100%) information is chi2-like with mean dof / 0.8; bound it by 5 sigma.
  const double inlier_dof = dof / 0.8;
  CHECK(cauchy_nees <= inlier_dof + 5.0 * std::sqrt(2.0 * inlier_dof));
  // Huber's influence stays bounded but not zero: each outlier pulls with norm delta towards a pixel
  // spread over the image, which adds variance (gradient noise 0.8 + 0.2 delta^2 / 2 per dof against
  // information 0.8: about 1.9 dof) and a bias towards the image centre. Require the camera errors
  // within 3 sigma on average (NEES <= 9 dof); least squares is off by orders of magnitude.
  CHECK(huber_summary.termination != Termination::kInvalidInitialValues);
  CHECK(huber_nees <= 9.0 * dof);
  CHECK(ls_nees >= 100.0 * dof);
}

// A residual that fails (NaN) wherever x > limit, to inject non-finite values mid-solve.
struct FragileResidual : solver::SizedResidualOf<double, 1, solver::BlockSize<1, 1>> {
  double target, limit;
  bool evaluate(const double* const* blocks, double* residual, double* const* jacobians) const {
    const double x = blocks[0][0];
    residual[0] = x > limit ? std::nan("") : x - target;
    if (jacobians && jacobians[0]) jacobians[0][0] = 1.0;
    return true;
  }
};

// A residual on two points at once: not allowed when both are eliminated.
struct PointPairResidual : solver::SizedResidualOf<double, 3, solver::BlockSize<3, 3>, solver::BlockSize<3, 3>> {
  bool evaluate(const double* const* blocks, double* residual, double* const* jacobians) const {
    for (int i = 0; i < 3; ++i) residual[i] = blocks[0][i] - blocks[1][i];
    if (jacobians) {
      for (int k = 0; k < 2; ++k) {
        if (!jacobians[k]) continue;
        Eigen::Map<Eigen::Matrix<double, 3, 3, Eigen::RowMajor>> J(jacobians[k]);
        J = (k == 0 ? 1.0 : -1.0) * Eigen::Matrix3d::Identity();
      }
    }
    return true;
  }
};

TEST_CASE("failures give a status and leave finite states") {
  SUBCASE("an unfixed gauge: Gauss-Newton reports a rank-deficient system, LM still converges") {
    const BAScene scene = make_ba_scene(6, 50, 1.0, 12);
    for (auto algorithm : {solver::Algorithm::kGaussNewton, solver::Algorithm::kLevenbergMarquardt}) {
      for (auto linear : {LinearSolverType::kDense, LinearSolverType::kSupernodal, LinearSolverType::kSimplicial,
                          LinearSolverType::kCholmod}) {
        CAPTURE(std::string(solver::to_string(linear)));
        BAState state = perturbed_state(scene, 0.01, 0.1, 0.1, 13, 0);
        const BAState start = state;
        solver::Problem<double> problem;
        build_ba_problem(scene, state, problem, /*fixed_cameras=*/0);
        solver::SolverOptions options;
        options.algorithm = algorithm;
        options.linear_solver = linear;
        const auto summary = solver::Solver<double>().solve(problem, options);
        for (const auto& c : state.cameras) CHECK(Eigen::Map<const Eigen::Matrix<double, 7, 1>>(c.data()).allFinite());
        if (algorithm == solver::Algorithm::kGaussNewton) {
          CHECK(summary.termination == Termination::kLinearSolverFailure);
          CHECK(std::memcmp(state.cameras.data(), start.cameras.data(), start.cameras.size() * 7 * sizeof(double)) == 0);
        } else {
          CHECK(summary.final_cost < summary.initial_cost);
          // dof: residuals less the unknowns less the 7-dim gauge they do not fix.
          CHECK(within_chi2(2.0 * summary.final_cost, 2.0 * scene.observations.size() - (36 + 150 - 7)));
        }
      }
    }
  }
  SUBCASE("non-finite residuals at the start") {
    double x = 5.0;
    solver::Problem<double> problem;
    FragileResidual r;
    r.target = 0.0;
    r.limit = 1.0;
    problem.add_residual(r, {problem.add_parameter_block<solver::Euclidean<1>>(&x)});
    const auto summary = solver::Solver<double>().solve(problem, solver::SolverOptions());
    CHECK(summary.termination == Termination::kInvalidInitialValues);
    CHECK(x == 5.0);
  }
  SUBCASE("steps into a non-finite region are rejected") {
    double x = 0.0;
    solver::Problem<double> problem;
    FragileResidual r;
    r.target = 3.0;  // the minimum lies beyond the limit: LM must stop at the edge, finite
    r.limit = 1.0;
    problem.add_residual(r, {problem.add_parameter_block<solver::Euclidean<1>>(&x)});
    const auto summary = solver::Solver<double>().solve(problem, solver::SolverOptions());
    CHECK(std::isfinite(x));
    CHECK(x <= 1.0);
    CHECK(std::isfinite(summary.final_cost));
    CHECK(summary.final_cost <= summary.initial_cost);
  }
  SUBCASE("a residual on two eliminated points is refused") {
    std::array<double, 3> a{1, 2, 3}, b{0, 0, 0};
    solver::Problem<double> problem;
    const int ia = problem.add_parameter_block<solver::Euclidean<3>>(a.data());
    const int ib = problem.add_parameter_block<solver::Euclidean<3>>(b.data());
    problem.set_eliminated(ia);
    problem.set_eliminated(ib);
    problem.add_residual(PointPairResidual(), {ia, ib});
    CHECK(solver::Solver<double>().solve(problem, solver::SolverOptions()).termination == Termination::kInvalidProblem);
  }
  SUBCASE("only tangent-3 blocks can be eliminated") {
    std::array<double, 7> pose{0, 0, 0, 0, 0, 0, 1};
    solver::Problem<double> problem;
    CHECK_FALSE(problem.set_eliminated(problem.add_parameter_block<solver::PoseManifold>(pose.data())));
  }
}
