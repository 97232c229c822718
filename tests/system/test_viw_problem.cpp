// The VIW window (../shared/data/windows/window10.viw) built from the project's factors
// (system/viw_problem.hpp): the cost at TRUTH and at INITIAL against the file's Ceres-form costs (1e-3
// relative demanded by the issue; the README's independent reader reached 4e-15), term by term against
// `term_truth Ceres`, and a solve from INITIAL that reaches the file's optimum (4498.9366) within 1e-4
// relative; the 10-iteration solve is no worse than Ceres' recorded 10-iteration cost and bit-identical on
// 1 and 2 threads.
#include <doctest/doctest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <string>

#include "dynavig/solver/solver.hpp"
#include "dynavig/system/viw_problem.hpp"

using namespace dynavig;

namespace {

const std::string kWindow = std::string(DYNAVIG_SHARED_DATA) + "/windows/window10.viw";

// Loads the window once; null (after a loud SKIPPED warning) when the shared data is missing.
const io::ViwWindow* window() {
  static const io::Result<io::ViwWindow> loaded = [] {
    if (!std::filesystem::exists(kWindow)) return io::Result<io::ViwWindow>::failure("missing");
    return io::read_viw(kWindow);
  }();
  if (!loaded.ok()) {
    WARN_MESSAGE(false, "SKIPPED: " << kWindow << " is not readable (" << loaded.error
                                    << "); the VIW window tests did not run");
    return nullptr;
  }
  return &loaded.value;
}

double relative(double a, double b) { return std::abs(a - b) / std::abs(b); }

std::string describe(const char* what, double value, double file) {
  char text[200];
  std::snprintf(text, sizeof text, "%s: %.10f vs file %.10f (relative %.3g)", what, value, file, relative(value, file));
  return text;
}

void check_terms(const system::ViwCostTerms& t, const io::ViwWindow& w, double tolerance) {
  struct Term {
    const char* name;
    double value;
  };
  const Term terms[] = {{"Reprojection", t.reprojection}, {"Gnss", t.gnss}, {"Imu", t.imu},
                        {"BiasWalk", t.bias_walk},        {"Prior", t.prior}};
  for (const Term& term : terms) {
    const double expected = w.reference_value("term_truth", {"Ceres", term.name});
    REQUIRE(std::isfinite(expected));
    MESSAGE(describe(term.name, term.value, expected));
    CHECK(relative(term.value, expected) < tolerance);
  }
}

}  // namespace

TEST_CASE("VIW window: cost at TRUTH and INITIAL, term by term, against the file's Ceres form") {
  const io::ViwWindow* w = window();
  if (!w) return;
  system::ViwProblem vp(*w);
  for (bool integrated : vp.imu_integrated()) CHECK(integrated);

  vp.set_truth();
  const system::ViwCostTerms truth = vp.cost_terms();
  REQUIRE(truth.ok);
  const double truth_file = w->reference_value("cost_truth", {"Ceres"});
  MESSAGE(describe("cost at TRUTH", truth.total(), truth_file));
  CHECK(relative(truth.total(), truth_file) < 1e-3);
  // The issue demands 1e-3; the terms are the file's formulas, so they agree to rounding.
  CHECK(relative(truth.total(), truth_file) < 1e-10);
  check_terms(truth, *w, 1e-9);

  vp.set_initial();
  const system::ViwCostTerms initial = vp.cost_terms();
  REQUIRE(initial.ok);
  const double initial_file = w->reference_value("cost_initial", {"Ceres"});
  MESSAGE(describe("cost at INITIAL", initial.total(), initial_file));
  CHECK(relative(initial.total(), initial_file) < 1e-3);
  CHECK(relative(initial.total(), initial_file) < 1e-10);
  // README §4: the IMU and bias-walk terms vanish at INITIAL (dead-reckoned with the same preintegration).
  CHECK(initial.imu < 1e-12);
  CHECK(initial.bias_walk < 1e-20);
  CHECK(std::abs(initial.gnss - 18.76) < 0.01);
  CHECK(std::abs(initial.prior - 69.47) < 0.01);

  // GTSAM's prior form (an option): the sum of the file's three GTSAM prior records (README: 15.952191).
  {
    system::ViwProblemOptions gtsam_prior;
    gtsam_prior.prior_form = imu::PriorForm::kSe3Log;
    system::ViwProblem vp_gtsam(*w, gtsam_prior);
    vp_gtsam.set_truth();
    const double file = w->reference_value("term_truth", {"GTSAM", "PriorPose3"}) +
                        w->reference_value("term_truth", {"GTSAM", "PriorVelocity"}) +
                        w->reference_value("term_truth", {"GTSAM", "PriorBias"});
    const system::ViwCostTerms t = vp_gtsam.cost_terms();
    MESSAGE(describe("prior at TRUTH, SE(3)-log form", t.prior, file));
    CHECK(relative(t.prior, file) < 1e-9);
    CHECK(std::abs(t.prior - truth.prior) > 1e-6);  // the forms differ at second order (README: 2.7e-5)
  }

  // The solver's own evaluation of the problem agrees with the term sum.
  solver::SolverOptions options;
  options.max_iterations = 0;
  solver::Solver<double> solver;
  const solver::SolverSummary summary = solver.solve(vp.problem(), options);
  CHECK(relative(summary.initial_cost, initial.total()) < 1e-12);
  CHECK(summary.reduced_size == 150);
  CHECK(summary.num_points == 1500);
}

TEST_CASE("VIW window: 10 iterations from INITIAL no worse than Ceres' 10, bit-identical on 1 and 2 threads") {
  const io::ViwWindow* w = window();
  if (!w) return;
  // The record's first value is the final cost in Ceres' own objective (README §5), 4501.876873.
  const io::ViwReference* ceres = w->find_reference("solver", {"Ceres_DENSE_SCHUR_analytic-reproj"});
  REQUIRE(ceres);
  const double ceres_10 = ceres->values.front();
  std::vector<io::ViwState> states[2];
  double cost[2] = {0, 0};
  for (int threads = 1; threads <= 2; ++threads) {
    system::ViwProblem vp(*w);
    solver::SolverOptions options;
    options.max_iterations = 10;
    options.num_threads = threads;
    solver::Solver<double> solver;
    const solver::SolverSummary summary = solver.solve(vp.problem(), options);
    MESSAGE(threads << " thread(s), " << summary.iterations << " iterations (" << std::string(summary.message())
                    << "): " << describe("final cost", summary.final_cost, ceres_10) << " [file: Ceres DENSE_SCHUR]");
    CHECK(summary.iterations <= 10);
    CHECK(summary.final_cost <= 4501.877);  // the goal (the file's Ceres 10-iteration cost, rounded up)
    CHECK(std::abs(vp.cost_terms().total() - summary.final_cost) < 1e-9 * summary.final_cost);
    states[threads - 1] = vp.states();
    cost[threads - 1] = summary.final_cost;
  }
  CHECK(cost[0] == cost[1]);
  CHECK(states[0] == states[1]);
}

TEST_CASE("VIW window: a converged solve from INITIAL reaches the file's optimum") {
  const io::ViwWindow* w = window();
  if (!w) return;
  const double optimum = w->reference_value("cost_optimum", {"Ceres"});
  REQUIRE(std::isfinite(optimum));
  system::ViwProblem vp(*w);
  solver::SolverOptions options;
  options.max_iterations = 500;
  options.function_tolerance = 1e-12;
  options.gradient_tolerance = 1e-12;
  options.parameter_tolerance = 1e-12;
  solver::Solver<double> solver;
  const solver::SolverSummary summary = solver.solve(vp.problem(), options);
  MESSAGE("converged solve, " << summary.iterations << " iterations (" << std::string(summary.message())
                               << "): " << describe("final cost", summary.final_cost, optimum) << " [file optimum]");
  CHECK(summary.converged());
  CHECK(relative(summary.final_cost, optimum) < 1e-4);
  CHECK(summary.final_cost >= optimum * (1 - 1e-9));
}
