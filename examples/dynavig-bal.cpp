// dynavig-bal: solves a "Bundle Adjustment in the Large" problem (io/bal.hpp) with the project's
// Levenberg-Marquardt solver, from the file's initial values: cameras are free 9-parameter Snavely blocks
// (camera/snavely.hpp), points are eliminated by the Schur complement, nothing is held constant (as in
// Ceres' BAL example: the LM damping takes care of the gauge). Prints initial and final cost (Ceres'
// convention, 0.5 sum of squared pixel residuals), the RMS reprojection error, iterations, why it
// stopped and the time per stage; --json prints the same as one JSON object; --output writes the solved
// problem back in BAL format.
//
//   dynavig-bal FILE [--linear auto|dense|cholmod|simplicial] [--iterations N] [--threads N] [--json]
//               [--output FILE] [--function-tolerance T]
#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <map>
#include <string>

#include "dynavig/camera/snavely.hpp"
#include "dynavig/io/bal.hpp"
#include "dynavig/solver/solver.hpp"

namespace {

using dynavig::solver::LinearSolverType;

void build_problem(dynavig::io::BalProblem& bal, dynavig::solver::Problem<double>& problem) {
  for (int c = 0; c < bal.num_cameras; ++c) problem.add_parameter_block<dynavig::solver::Euclidean<9>>(bal.camera(c));
  for (int p = 0; p < bal.num_points; ++p) {
    problem.set_eliminated(problem.add_parameter_block<dynavig::solver::Euclidean<3>>(bal.point(p)));
  }
  for (const auto& o : bal.observations) {
    problem.add_residual(dynavig::camera::SnavelyReprojection<double>(o.x, o.y), {o.camera, bal.num_cameras + o.point});
  }
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Solve a BAL bundle-adjustment problem with dynavig's Levenberg-Marquardt (Schur complement on points)"};
  std::string file, output, linear = "auto";
  int iterations = 50, threads = 1;
  double function_tolerance = 1e-6;
  bool json = false;
  app.add_option("FILE", file, "BAL problem file")->required();
  const std::map<std::string, LinearSolverType> linear_names = {{"auto", LinearSolverType::kAuto},
                                                                {"dense", LinearSolverType::kDense},
                                                                {"cholmod", LinearSolverType::kCholmod},
                                                                {"simplicial", LinearSolverType::kSimplicial},
                                                                {"supernodal", LinearSolverType::kSupernodal}};
  app.add_option("--linear", linear, "reduced camera system back end")
      ->check(CLI::IsMember({"auto", "dense", "cholmod", "simplicial", "supernodal"}));
  app.add_option("--iterations", iterations, "maximum number of LM iterations (linear solves)")->check(CLI::PositiveNumber);
  app.add_option("--threads", threads, "threads")->check(CLI::PositiveNumber);
  app.add_option("--function-tolerance", function_tolerance, "stop when |cost change| / cost falls below this");
  app.add_option("--output", output, "write the solved problem to this BAL file");
  app.add_flag("--json", json, "print the summary as JSON");
  CLI11_PARSE(app, argc, argv);

  auto read = dynavig::io::read_bal(file);
  if (!read) {
    std::fprintf(stderr, "dynavig-bal: %s\n", read.error.c_str());
    return 1;
  }
  dynavig::io::BalProblem& bal = read.value;
  dynavig::solver::Problem<double> problem;
  build_problem(bal, problem);

  dynavig::solver::SolverOptions options;
  options.linear_solver = linear_names.at(linear);
  options.max_iterations = iterations;
  options.num_threads = threads;
  options.function_tolerance = function_tolerance;
  dynavig::solver::Solver<double> solver;
  const auto summary = solver.solve(problem, options);
  const auto num_obs = double(bal.observations.size());
  const double rms_initial = std::sqrt(2.0 * summary.initial_cost / num_obs);
  const double rms_final = std::sqrt(2.0 * summary.final_cost / num_obs);

  if (json) {
    nlohmann::json j;
    j["file"] = file;
    j["cameras"] = bal.num_cameras;
    j["points"] = bal.num_points;
    j["observations"] = bal.observations.size();
    j["linear_solver"] = dynavig::solver::to_string(summary.linear_solver);
    j["threads"] = threads;
    j["initial_cost"] = summary.initial_cost;
    j["final_cost"] = summary.final_cost;
    j["initial_rms_px"] = rms_initial;
    j["final_rms_px"] = rms_final;
    j["iterations"] = summary.iterations;
    j["successful_steps"] = summary.successful_steps;
    j["termination"] = summary.message();
    j["converged"] = summary.converged();
    j["time_s"] = {{"linearize", summary.time_linearize},     {"schur", summary.time_schur},
                   {"factorize", summary.time_factorize},     {"backsubstitute", summary.time_backsubstitute},
                   {"evaluate", summary.time_evaluate},       {"total", summary.time_total}};
    std::printf("%s\n", j.dump(2).c_str());
  } else {
    std::printf("%s: %d cameras, %d points, %zu observations; reduced system %d, back end %s, %d thread(s)\n",
                file.c_str(), bal.num_cameras, bal.num_points, bal.observations.size(), summary.reduced_size,
                dynavig::solver::to_string(summary.linear_solver), threads);
    std::printf("initial cost %.6e (RMS %.4f px)\nfinal cost   %.6e (RMS %.4f px)\n", summary.initial_cost, rms_initial,
                summary.final_cost, rms_final);
    std::printf("iterations %d (%d successful): %s\n", summary.iterations, summary.successful_steps, summary.message());
    std::printf("time: linearize %.3f s, schur %.3f s, factorize %.3f s, back-substitute %.3f s, evaluate %.3f s, "
                "total %.3f s (%.1f ms an iteration)\n",
                summary.time_linearize, summary.time_schur, summary.time_factorize, summary.time_backsubstitute,
                summary.time_evaluate, summary.time_total,
                1e3 * summary.time_total / std::max(1, summary.iterations));
  }
  if (!output.empty()) {
    const auto written = dynavig::io::write_bal(output, bal);
    if (!written) {
      std::fprintf(stderr, "dynavig-bal: %s\n", written.error.c_str());
      return 1;
    }
  }
  return summary.termination == dynavig::solver::Termination::kInvalidInitialValues ||
                 summary.termination == dynavig::solver::Termination::kInvalidProblem
             ? 2
             : 0;
}
