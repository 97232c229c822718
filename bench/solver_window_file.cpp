// WindowFile: the peer-solved VIW window (../shared/data/windows/window10.viw, issue 11) solved from
// INITIAL with at most 10 iterations on one thread, by the project's solver and by Ceres (DENSE_SCHUR and
// SPARSE_SCHUR) on the same residuals: the project's factors (system/viw_problem.hpp), which Ceres sees
// through a generic ceres::CostFunction adapter with their analytic Jacobians (the ambient Jacobian is
// [tangent Jacobian, 0] and the pose manifold's PlusJacobian is [I; 0], so Ceres' tangent Jacobian is
// exactly the factor's). Each sample is the wall clock of one solve, with the problem built beforehand
// (Ceres, as its API has it, sets up its program and linear solver inside each Solve);
// google-benchmark reports the median over the repetitions. Counters: final_cost, iterations.
//
//   build/bin/dynavig-bench-solver --benchmark_filter=WindowFile
#include <benchmark/benchmark.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "dynavig/solver/solver.hpp"
#include "dynavig/system/viw_problem.hpp"
#include "ceres_adapter.hpp"

#ifdef DYNAVIG_HAVE_CERES
#include <ceres/ceres.h>
#endif

namespace {

using dynavig::system::ViwProblem;

constexpr int kMaxIterations = 10;
constexpr int kRepetitions = 11;

const std::string& window_path() {
  static const std::string path = std::string(DYNAVIG_SHARED_DATA) + "/windows/window10.viw";
  return path;
}

const dynavig::io::ViwWindow* window() {
  static const dynavig::io::Result<dynavig::io::ViwWindow> loaded = [] {
    if (!std::filesystem::exists(window_path())) {
      return dynavig::io::Result<dynavig::io::ViwWindow>::failure(window_path() + ": missing");
    }
    return dynavig::io::read_viw(window_path());
  }();
  if (!loaded.ok()) {
    std::fprintf(stderr, "dynavig-bench-solver: WindowFile SKIPPED (%s)\n", loaded.error.c_str());
    return nullptr;
  }
  return &loaded.value;
}

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// warm: one Solver kept across the samples, as the estimator keeps one across its windows (its buffers are
// reused; the structure is still analysed in every solve); cold: a new Solver per sample, which also pays
// for allocating its buffers and the first touch of their pages.
void bench_dynavig(benchmark::State& state, bool warm) {
  const dynavig::io::ViwWindow* w = window();
  if (!w) {
    state.SkipWithError("window10.viw missing or unreadable");
    return;
  }
  ViwProblem vp(*w);
  dynavig::solver::SolverOptions options;
  options.max_iterations = kMaxIterations;
  options.num_threads = 1;
  dynavig::solver::SolverSummary summary;
  static dynavig::solver::Solver<double> kept;
  for (auto _ : state) {
    vp.set_initial();
    dynavig::solver::Solver<double> fresh;
    dynavig::solver::Solver<double>& solver = warm ? kept : fresh;
    const auto t0 = std::chrono::steady_clock::now();
    summary = solver.solve(vp.problem(), options);
    state.SetIterationTime(seconds_since(t0));
  }
  state.counters["final_cost"] = summary.final_cost;
  state.counters["iterations"] = summary.iterations;
  state.counters["ms_linearize"] = 1e3 * summary.time_linearize;
  state.counters["ms_schur"] = 1e3 * summary.time_schur;
  state.counters["ms_factorize"] = 1e3 * summary.time_factorize;
  state.counters["ms_evaluate"] = 1e3 * summary.time_evaluate;
}

#ifdef DYNAVIG_HAVE_CERES

using dynavig::bench::CeresAdapter;
using dynavig::bench::PoseTangentManifold;

// The same problem as ViwProblem::build, in Ceres, on the ViwProblem's parameter memory.
struct CeresWindow {
  explicit CeresWindow(ViwProblem& vp) {
    const dynavig::io::ViwWindow& w = vp.window();
    auto* states = const_cast<dynavig::io::ViwState*>(vp.states().data());
    auto* landmarks = const_cast<std::array<double, 3>*>(vp.landmarks().data());
    ordering = std::make_shared<ceres::ParameterBlockOrdering>();
    for (int k = 0; k < w.num_keyframes(); ++k) {
      problem.AddParameterBlock(states[k].data(), 7, new PoseTangentManifold);
      problem.AddParameterBlock(states[k].data() + 7, 9);
      ordering->AddElementToGroup(states[k].data(), 1);
      ordering->AddElementToGroup(states[k].data() + 7, 1);
    }
    for (int j = 0; j < w.num_landmarks(); ++j) {
      problem.AddParameterBlock(landmarks[j].data(), 3);
      ordering->AddElementToGroup(landmarks[j].data(), 0);
    }
    for (std::size_t i = 0; i < w.observations.size(); ++i) {
      const auto& o = w.observations[i];
      problem.AddResidualBlock(new CeresAdapter<ViwProblem::Reprojection>(vp.reprojection_factors()[i]), nullptr,
                               states[o.keyframe].data(), landmarks[o.landmark].data());
    }
    for (std::size_t i = 0; i < w.gnss.size(); ++i) {
      const int k = w.gnss[i].keyframe;
      problem.AddResidualBlock(new CeresAdapter<ViwProblem::Gnss>(vp.gnss_factors()[i]), nullptr, states[k].data(),
                               states[k].data() + 7);
    }
    for (std::size_t k = 0; k < vp.imu_factors().size(); ++k) {
      problem.AddResidualBlock(new CeresAdapter<ViwProblem::Imu>(vp.imu_factors()[k]), nullptr, states[k].data(),
                               states[k].data() + 7, states[k + 1].data(), states[k + 1].data() + 7);
    }
    const int k = w.prior_keyframe;
    problem.AddResidualBlock(new CeresAdapter<ViwProblem::Prior>(vp.prior_factor()), nullptr, states[k].data(),
                             states[k].data() + 7);
  }
  ceres::Problem problem;
  std::shared_ptr<ceres::ParameterBlockOrdering> ordering;
};

void bench_ceres(benchmark::State& state, ceres::LinearSolverType type) {
  const dynavig::io::ViwWindow* w = window();
  if (!w) {
    state.SkipWithError("window10.viw missing or unreadable");
    return;
  }
  ViwProblem vp(*w);
  CeresWindow cw(vp);
  ceres::Solver::Options options;
  options.linear_solver_type = type;
  options.sparse_linear_algebra_library_type = ceres::SUITE_SPARSE;
  options.linear_solver_ordering = cw.ordering;
  options.max_num_iterations = kMaxIterations;
  options.num_threads = 1;
  options.logging_type = ceres::SILENT;
  options.minimizer_progress_to_stdout = false;
  ceres::Solver::Summary summary;
  for (auto _ : state) {
    vp.set_initial();
    const auto t0 = std::chrono::steady_clock::now();
    ceres::Solve(options, &cw.problem, &summary);
    state.SetIterationTime(seconds_since(t0));
  }
  state.counters["final_cost"] = summary.final_cost;
  // Linear solves, as the project's count: Ceres' summary lists iteration 0 (the initial evaluation) too.
  state.counters["iterations"] = double(summary.iterations.size()) - 1;
}

#endif

void register_all() {
  const auto configure = [](benchmark::internal::Benchmark* b) {
    b->Iterations(1)->Repetitions(kRepetitions)->ReportAggregatesOnly(true)->UseManualTime()->Unit(
        benchmark::kMillisecond);
  };
  configure(benchmark::RegisterBenchmark("WindowFile/dynavig", [](benchmark::State& s) { bench_dynavig(s, true); }));
  configure(
      benchmark::RegisterBenchmark("WindowFile/dynavig_cold", [](benchmark::State& s) { bench_dynavig(s, false); }));
#ifdef DYNAVIG_HAVE_CERES
  configure(benchmark::RegisterBenchmark("WindowFile/ceres_dense_schur",
                                         [](benchmark::State& s) { bench_ceres(s, ceres::DENSE_SCHUR); }));
  configure(benchmark::RegisterBenchmark("WindowFile/ceres_sparse_schur",
                                         [](benchmark::State& s) { bench_ceres(s, ceres::SPARSE_SCHUR); }));
#endif
}

const int registered = (register_all(), 0);

}  // namespace
