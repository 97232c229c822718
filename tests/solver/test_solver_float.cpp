// The solver in float, as firmware builds run it: bundle adjustment solved with every linear back end reaches
// the double solution within what the stopping rule and float storage allow.
#include <doctest/doctest.h>

#include <array>
#include <cmath>
#include <string>
#include <vector>

#include "dynavig/solver/solver.hpp"
#include "solver/ba_fixture.hpp"

using namespace dynavig;
using namespace dynavig::test;
using solver::LinearSolverType;
using MatrixX = Eigen::MatrixXd;
using VectorX = Eigen::VectorXd;

TEST_CASE("in float, every back end reaches the double solution within a fraction of its uncertainty") {
  // Firmware builds solve in float. Distances in e^T S e (S: the information at the double solution; an error
  // of the size of the noise has e^T S e ~ chi2(48) over the 8 free cameras). The stopping rule (relative cost
  // change <= function_tolerance) leaves each solution within d = 2 * function_tolerance * cost of the optimum
  // (the remaining decrease, for LM's near-quadratic convergence at the end, is below the last one); float
  // storage adds the rounding of the cameras, q; residual rounding (~1e-7 relative: ~4e-5 px against a 1 px
  // noise) is far below both. So (sqrt(d) + sqrt(d) + sqrt(q))^2 bounds the float-double distance.
  const BAScene scene = make_ba_scene(10, 200, 1.0, 21);
  const BAState start = perturbed_state(scene, 0.02, 0.2, 0.2, 22);
  BAState reference = start;
  solver::Problem<double> problem;
  build_ba_problem(scene, reference, problem);
  solver::Solver<double> s;
  const auto reference_summary = s.solve(problem, solver::SolverOptions());
  REQUIRE(reference_summary.converged());
  const double reference_cost = reference_summary.final_cost;
  MatrixX S;
  VectorX b;
  REQUIRE(s.reduced_system(problem, solver::SolverOptions(), &S, &b));
  BAState rounded = reference;
  for (auto& c : rounded.cameras) {
    for (double& v : c) v = double(float(v));
  }
  const VectorX e_rounding = camera_error(reference, rounded, problem, s.layout());
  const double d = 2.0 * solver::SolverOptions().function_tolerance * reference_cost;
  const double q = e_rounding.dot(S * e_rounding);
  const double bound = std::pow(2.0 * std::sqrt(d) + std::sqrt(q), 2);
  MESSAGE("float vs double: bound on e^T S e ", bound, " (stopping ", d, ", rounding ", q, ")");
  for (auto linear : {LinearSolverType::kDense, LinearSolverType::kSupernodal, LinearSolverType::kSimplicial,
                      LinearSolverType::kCholmod}) {
    CAPTURE(std::string(solver::to_string(linear)));
    std::vector<std::array<float, 7>> cameras;
    std::vector<std::array<float, 3>> points;
    for (const auto& c : start.cameras) cameras.push_back({float(c[0]), float(c[1]), float(c[2]), float(c[3]), float(c[4]), float(c[5]), float(c[6])});
    for (const auto& X : start.points) points.push_back({float(X[0]), float(X[1]), float(X[2])});
    solver::Problem<float> problem_f;
    for (std::size_t c = 0; c < cameras.size(); ++c) {
      const int id = problem_f.add_parameter_block<solver::PoseManifold>(cameras[c].data());
      if (c < 2) problem_f.set_constant(id);
    }
    for (auto& X : points) problem_f.set_eliminated(problem_f.add_parameter_block<solver::Euclidean<3>>(X.data()));
    for (const auto& obs : scene.observations) {
      PixelReprojection<float> r;
      r.observed = obs.pixel.cast<float>();
      r.focal = float(scene.focal);
      r.sigma = float(scene.sigma);
      problem_f.add_residual(r, {problem_f.block_id(cameras[std::size_t(obs.camera)].data()),
                                 problem_f.block_id(points[std::size_t(obs.point)].data())});
    }
    solver::SolverOptions options;
    options.linear_solver = linear;
    const auto summary = solver::Solver<float>().solve(problem_f, options);
    CHECK(summary.final_cost < summary.initial_cost);
    BAState solved;
    for (const auto& c : cameras) solved.cameras.push_back({c[0], c[1], c[2], c[3], c[4], c[5], c[6]});
    const VectorX e = camera_error(reference, solved, problem, s.layout());  // blocks looked up by reference's
    MESSAGE("float, ", std::string(solver::to_string(linear)), ": ", std::string(summary.message()), ", ",
            summary.iterations, " iterations, cost ", summary.final_cost, "; e^T S e against double ", e.dot(S * e));
    CHECK(e.allFinite());
    CHECK(e.dot(S * e) <= bound);
  }
}
