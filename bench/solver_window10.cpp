// DynaVIG-shaped windows (issue 4): 10 keyframes with split navigation states, IMU, GNSS, a prior,
// ~150 static points per keyframe with tracks of 2-10, and 3 objects with ~30 points each
// (tests/support/window_fixture.hpp), solved from the same start by DynaVIG and by Ceres with the same
// residuals and analytic Jacobians, at most 10 iterations, one thread. Scaling runs vary keyframes and
// points per keyframe. Each benchmark reports the `final_cost` it reached.
#include <benchmark/benchmark.h>

#include <map>
#include <memory>

#include "ceres_adapter.hpp"
#include "dynavig/solver/solver.hpp"
#include "support/window_fixture.hpp"

namespace {

using dynavig::test::WindowProblem;
using dynavig::test::WindowSpec;

const WindowProblem& window(int keyframes, int points_per_frame) {
  static std::map<std::pair<int, int>, std::unique_ptr<WindowProblem>> cache;
  auto& entry = cache[{keyframes, points_per_frame}];
  if (!entry) {
    WindowSpec spec;
    spec.keyframes = keyframes;
    spec.points_per_frame = points_per_frame;
    entry = std::make_unique<WindowProblem>(spec);
  }
  return *entry;
}

constexpr int kIterations = 10;

// warm: one Solver for all the samples, as a sliding-window caller keeps it (its buffers are reused; the
// structure is analysed in every solve); cold: a new Solver per solve, allocating and first touching them.
// simd_limit: the widest kernels the solver may take (simd.hpp), to time a CPU without AVX-512 or AVX2 on this one.
void run_dynavig(benchmark::State& state, int keyframes, int points_per_frame,
                 dynavig::solver::LinearSolverType linear_solver = dynavig::solver::LinearSolverType::kAuto,
                 bool warm = true, int simd_limit = dynavig::solver::detail::kSimdAvx512) {
  const WindowProblem& w = window(keyframes, points_per_frame);
  dynavig::solver::detail::simd_level_limit() = simd_limit;
  dynavig::solver::SolverSummary summary;
  dynavig::solver::Solver<double> kept;
  for (auto _ : state) {
    state.PauseTiming();
    WindowProblem::State values = w.initial();
    state.ResumeTiming();
    dynavig::solver::Problem<double> problem;
    dynavig::test::SolverSink sink{problem};
    w.emit(values, sink);
    dynavig::solver::SolverOptions options;
    options.max_iterations = kIterations;
    options.num_threads = 1;
    options.linear_solver = linear_solver;
    summary = warm ? kept.solve(problem, options) : dynavig::solver::Solver<double>().solve(problem, options);
  }
  dynavig::solver::detail::simd_level_limit() = dynavig::solver::detail::kSimdAvx512;
  state.counters["final_cost"] = summary.final_cost;
  state.counters["iterations"] = summary.iterations;
  state.counters["successful_steps"] = summary.successful_steps;
  state.counters["reduced_size"] = summary.reduced_size;
  state.counters["ms_analyze"] = 1e3 * summary.time_analyze;
  state.counters["ms_linearize"] = 1e3 * summary.time_linearize;
  state.counters["ms_schur"] = 1e3 * summary.time_schur;
  state.counters["ms_factorize"] = 1e3 * summary.time_factorize;
  state.counters["ms_backsubstitute"] = 1e3 * summary.time_backsubstitute;
  state.counters["ms_evaluate"] = 1e3 * summary.time_evaluate;
  state.counters["ms_solve"] = 1e3 * summary.time_total;
}

#ifdef DYNAVIG_HAVE_CERES
struct CeresSink {
  ceres::Problem& problem;
  ceres::ParameterBlockOrdering& ordering;
  template <typename Manifold>
  void block(double* values) {
    if constexpr (Manifold::kAmbient != Manifold::kTangent) {
      problem.AddParameterBlock(values, Manifold::kAmbient, new dynavig::bench::PoseTangentManifold);
    } else {
      problem.AddParameterBlock(values, Manifold::kAmbient);
    }
    ordering.AddElementToGroup(values, 1);
  }
  void eliminate(double* values) { ordering.AddElementToGroup(values, 0); }
  template <typename R, std::size_t K>
  void residual(const R& r, const std::array<double*, K>& blocks) {
    std::vector<double*> ptrs(blocks.begin(), blocks.end());
    problem.AddResidualBlock(new dynavig::bench::CeresAdapter<R>(r), nullptr, ptrs);
  }
};

void run_ceres(benchmark::State& state, int keyframes, int points_per_frame, ceres::LinearSolverType type) {
  const WindowProblem& w = window(keyframes, points_per_frame);
  ceres::Solver::Summary summary;
  for (auto _ : state) {
    state.PauseTiming();
    WindowProblem::State values = w.initial();
    state.ResumeTiming();
    ceres::Problem problem;
    auto ordering = std::make_shared<ceres::ParameterBlockOrdering>();
    CeresSink sink{problem, *ordering};
    w.emit(values, sink);
    ceres::Solver::Options options;
    options.linear_solver_type = type;
    options.linear_solver_ordering = ordering;
    options.max_num_iterations = kIterations;
    options.num_threads = 1;
    options.function_tolerance = 1e-6;
    options.gradient_tolerance = 1e-10;
    options.parameter_tolerance = 1e-8;
    options.logging_type = ceres::SILENT;
    ceres::Solve(options, &problem, &summary);
  }
  state.counters["final_cost"] = summary.final_cost;
  state.counters["iterations"] = double(summary.iterations.size() - 1);
}
#endif

}  // namespace

BENCHMARK_CAPTURE(run_dynavig, dynavig, 10, 150)->Name("Window10/dynavig")->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(run_dynavig, cold, 10, 150, dynavig::solver::LinearSolverType::kAuto, false)
    ->Name("Window10/dynavig_cold")
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(run_dynavig, avx2, 10, 150, dynavig::solver::LinearSolverType::kAuto, true, dynavig::solver::detail::kSimdAvx2)
    ->Name("Window10/dynavig_avx2")
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(run_dynavig, portable, 10, 150, dynavig::solver::LinearSolverType::kAuto, true,
                  dynavig::solver::detail::kSimdPortable)
    ->Name("Window10/dynavig_portable")
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(run_dynavig, dense, 10, 150, dynavig::solver::LinearSolverType::kDense)
    ->Name("Window10/dynavig_dense")->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(run_dynavig, simplicial, 10, 150, dynavig::solver::LinearSolverType::kSimplicial)
    ->Name("Window10/dynavig_simplicial")->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(run_dynavig, cholmod, 10, 150, dynavig::solver::LinearSolverType::kCholmod)
    ->Name("Window10/dynavig_cholmod")->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(run_dynavig, supernodal, 10, 150, dynavig::solver::LinearSolverType::kSupernodal)
    ->Name("Window10/dynavig_supernodal")->Unit(benchmark::kMillisecond);
#ifdef DYNAVIG_HAVE_CERES
BENCHMARK_CAPTURE(run_ceres, dense, 10, 150, ceres::DENSE_SCHUR)->Name("Window10/ceres_dense_schur")->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(run_ceres, sparse, 10, 150, ceres::SPARSE_SCHUR)->Name("Window10/ceres_sparse_schur")->Unit(benchmark::kMillisecond);
#endif

// Scaling: keyframes 5-40 at 150 points per keyframe, and 100-2000 points per keyframe at 10 keyframes.
static void scaling_arguments(benchmark::internal::Benchmark* b) {
  for (int k : {5, 10, 20, 40}) b->Args({k, 150});
  for (int p : {100, 500, 1000, 2000}) b->Args({10, p});
}
static void WindowScaling_dynavig(benchmark::State& state) { run_dynavig(state, int(state.range(0)), int(state.range(1))); }
BENCHMARK(WindowScaling_dynavig)->Apply(scaling_arguments)->Unit(benchmark::kMillisecond);
#ifdef DYNAVIG_HAVE_CERES
static void WindowScaling_ceres_sparse_schur(benchmark::State& state) {
  run_ceres(state, int(state.range(0)), int(state.range(1)), ceres::SPARSE_SCHUR);
}
BENCHMARK(WindowScaling_ceres_sparse_schur)->Apply(scaling_arguments)->Unit(benchmark::kMillisecond);
#endif
