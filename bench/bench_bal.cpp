// dynavig-bench-bal: the solver on the real bundle-adjustment problems of ../shared/data/bal (issue 10),
// against Ceres (Debian's libceres-dev, when found) in the same binary, same model, same stopping rule.
//
// Model: the Snavely camera (camera/snavely.hpp), 9 free parameters a camera, points eliminated, nothing
// held constant, no robust loss. Stopping rule on both sides: Levenberg-Marquardt from the file's initial
// values, function tolerance 1e-6, gradient tolerance 1e-10, parameter tolerance 1e-8, at most 50
// iterations (linear solves), initial trust region radius 1e4. Ceres: DENSE_SCHUR, SPARSE_SCHUR
// (SuiteSparse), ITERATIVE_SCHUR (SCHUR_JACOBI), points in elimination group 0, with analytic Jacobians
// (a SizedCostFunction<2, 9, 3> around the same residual) and with autodiff (the Snavely functor of
// Ceres' examples), the faster of which is its best.
//
// Each benchmark run is one solve from the file's values (Iterations(1)); the time is the solver's own
// total (Ceres: Summary::total_time_in_seconds; dynavig: SolverSummary::time_total), which includes the
// solvers' preprocessing but not building the problem. Counters: final_cost, iterations (linear solves),
// ms_per_iteration, converged. Take medians over repetitions:
//   build/bin/dynavig-bench-bal --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
// Name: BAL/<file>/<engine>:<linear solver>/threads:<n>.
#include <benchmark/benchmark.h>

#include <cstdio>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include "dynavig/camera/snavely.hpp"
#include "dynavig/io/bal.hpp"
#include "dynavig/solver/solver.hpp"

#ifdef DYNAVIG_HAVE_CERES
#include <ceres/ceres.h>
#include <ceres/rotation.h>
#endif

namespace {

const char* const kFiles[] = {"dubrovnik-3-7-pre.txt", "bal-ladybug-problem-49-7776-pre-shrink-1800.txt",
                              "ladybug-problem-49-7776-pre.txt", "trafalgar-problem-21-11315-pre.txt"};
constexpr int kMaxIterations = 50;
constexpr double kFunctionTolerance = 1e-6;
constexpr double kGradientTolerance = 1e-10;
constexpr double kParameterTolerance = 1e-8;

std::string data_path(const std::string& name) { return std::string(DYNAVIG_SHARED_DATA) + "/bal/" + name; }

const dynavig::io::BalProblem* load(const std::string& name) {
  static std::map<std::string, dynavig::io::BalProblem> cache;
  const auto found = cache.find(name);
  if (found != cache.end()) return &found->second;
  auto r = dynavig::io::read_bal(data_path(name));
  if (!r) {
    std::fprintf(stderr, "dynavig-bench-bal: %s\n", r.error.c_str());
    return nullptr;
  }
  return &cache.emplace(name, std::move(r.value)).first->second;
}

void report(benchmark::State& state, double seconds, double cost, int iterations, bool converged) {
  state.SetIterationTime(seconds);
  state.counters["final_cost"] = cost;
  state.counters["iterations"] = iterations;
  state.counters["ms_per_iteration"] = 1e3 * seconds / std::max(1, iterations);
  state.counters["converged"] = converged ? 1 : 0;
}

void bench_dynavig(benchmark::State& state, std::string file, dynavig::solver::LinearSolverType type, int threads) {
  const dynavig::io::BalProblem* original = load(file);
  if (!original) {
    state.SkipWithError("data file missing or unreadable");
    return;
  }
  for (auto _ : state) {
    dynavig::io::BalProblem bal = *original;
    dynavig::solver::Problem<double> problem;
    for (int c = 0; c < bal.num_cameras; ++c) problem.add_parameter_block<dynavig::solver::Euclidean<9>>(bal.camera(c));
    for (int p = 0; p < bal.num_points; ++p) {
      problem.set_eliminated(problem.add_parameter_block<dynavig::solver::Euclidean<3>>(bal.point(p)));
    }
    for (const auto& o : bal.observations) {
      problem.add_residual(dynavig::camera::SnavelyReprojection<double>(o.x, o.y), {o.camera, bal.num_cameras + o.point});
    }
    dynavig::solver::SolverOptions options;
    options.linear_solver = type;
    options.num_threads = threads;
    options.max_iterations = kMaxIterations;
    options.function_tolerance = kFunctionTolerance;
    options.gradient_tolerance = kGradientTolerance;
    options.parameter_tolerance = kParameterTolerance;
    dynavig::solver::Solver<double> solver;
    const auto summary = solver.solve(problem, options);
    report(state, summary.time_total, summary.final_cost, summary.iterations, summary.converged());
  }
}

#ifdef DYNAVIG_HAVE_CERES
// The project's residual with its analytic Jacobians, as a Ceres cost function (Ceres wants row-major
// Jacobians w.r.t. the ambient parameters: here the same, the blocks are Euclidean).
class SnavelyAnalytic final : public ceres::SizedCostFunction<2, 9, 3> {
 public:
  SnavelyAnalytic(double x, double y) : residual_(x, y) {}
  bool Evaluate(double const* const* parameters, double* residuals, double** jacobians) const override {
    return residual_.evaluate(parameters, residuals, jacobians);
  }

 private:
  dynavig::camera::SnavelyReprojection<double> residual_;
};

// Ceres' examples/snavely_reprojection_error.h (SnavelyReprojectionError), for automatic differentiation.
struct SnavelyAutodiff {
  SnavelyAutodiff(double x, double y) : observed_x(x), observed_y(y) {}
  template <typename T>
  bool operator()(const T* const camera, const T* const point, T* residuals) const {
    T p[3];
    ceres::AngleAxisRotatePoint(camera, point, p);
    p[0] += camera[3];
    p[1] += camera[4];
    p[2] += camera[5];
    const T xp = -p[0] / p[2];
    const T yp = -p[1] / p[2];
    const T r2 = xp * xp + yp * yp;
    const T distortion = 1.0 + r2 * (camera[7] + camera[8] * r2);
    residuals[0] = camera[6] * distortion * xp - observed_x;
    residuals[1] = camera[6] * distortion * yp - observed_y;
    return true;
  }
  double observed_x, observed_y;
};

void bench_ceres(benchmark::State& state, std::string file, ceres::LinearSolverType type, int threads, bool autodiff) {
  const dynavig::io::BalProblem* original = load(file);
  if (!original) {
    state.SkipWithError("data file missing or unreadable");
    return;
  }
  for (auto _ : state) {
    dynavig::io::BalProblem bal = *original;
    ceres::Problem problem;
    for (const auto& o : bal.observations) {
      ceres::CostFunction* cost =
          autodiff ? static_cast<ceres::CostFunction*>(
                         new ceres::AutoDiffCostFunction<SnavelyAutodiff, 2, 9, 3>(new SnavelyAutodiff(o.x, o.y)))
                   : new SnavelyAnalytic(o.x, o.y);
      problem.AddResidualBlock(cost, nullptr, bal.camera(o.camera), bal.point(o.point));
    }
    ceres::Solver::Options options;
    options.linear_solver_type = type;
    options.preconditioner_type = ceres::SCHUR_JACOBI;
    options.sparse_linear_algebra_library_type = ceres::SUITE_SPARSE;
    auto* ordering = new ceres::ParameterBlockOrdering;
    for (int p = 0; p < bal.num_points; ++p) ordering->AddElementToGroup(bal.point(p), 0);
    for (int c = 0; c < bal.num_cameras; ++c) ordering->AddElementToGroup(bal.camera(c), 1);
    options.linear_solver_ordering.reset(ordering);
    options.max_num_iterations = kMaxIterations;
    options.function_tolerance = kFunctionTolerance;
    options.gradient_tolerance = kGradientTolerance;
    options.parameter_tolerance = kParameterTolerance;
    options.num_threads = threads;
    options.logging_type = ceres::SILENT;
    options.minimizer_progress_to_stdout = false;
    ceres::Solver::Summary summary;
    ceres::Solve(options, &problem, &summary);
    report(state, summary.total_time_in_seconds, summary.final_cost,
           summary.num_successful_steps + summary.num_unsuccessful_steps, summary.IsSolutionUsable() &&
                                                                            summary.termination_type == ceres::CONVERGENCE);
  }
}
#endif

void register_all() {
  using dynavig::solver::LinearSolverType;
  for (const char* file : kFiles) {
    if (!std::filesystem::exists(data_path(file))) {
      std::fprintf(stderr, "dynavig-bench-bal: SKIPPED %s (missing: %s)\n", file, data_path(file).c_str());
      continue;
    }
    std::string short_name(file);
    short_name = short_name.substr(0, short_name.size() - 4);
    for (int threads : {1, 2}) {
      for (auto [name, type] : {std::pair{"dense", LinearSolverType::kDense}, std::pair{"cholmod", LinearSolverType::kCholmod}}) {
        benchmark::RegisterBenchmark(
            ("BAL/" + short_name + "/dynavig:" + name + "/threads:" + std::to_string(threads)).c_str(),
            [=](benchmark::State& s) { bench_dynavig(s, file, type, threads); })
            ->Iterations(1)
            ->UseManualTime()
            ->Unit(benchmark::kMillisecond);
      }
#ifdef DYNAVIG_HAVE_CERES
      for (auto [name, type] : {std::pair{"DENSE_SCHUR", ceres::DENSE_SCHUR}, std::pair{"SPARSE_SCHUR", ceres::SPARSE_SCHUR},
                                std::pair{"ITERATIVE_SCHUR", ceres::ITERATIVE_SCHUR}}) {
        for (bool autodiff : {false, true}) {
          if (autodiff && threads != 1) continue;  // autodiff is measured once, to pick Ceres' faster derivatives
          benchmark::RegisterBenchmark(("BAL/" + short_name + "/ceres-" + (autodiff ? "autodiff" : "analytic") + ":" + name +
                                        "/threads:" + std::to_string(threads))
                                           .c_str(),
                                       [=](benchmark::State& s) { bench_ceres(s, file, type, threads, autodiff); })
              ->Iterations(1)
              ->UseManualTime()
              ->Unit(benchmark::kMillisecond);
        }
      }
#endif
    }
  }
}

}  // namespace

int main(int argc, char** argv) {
  register_all();
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
