// A DynaVIG-shaped window (navigation states, IMU, GNSS, prior, static and object points) solved from a
// perturbed start: the optimum's cost is chi-square-consistent and the states come back to the truth.
#include <doctest/doctest.h>

#include "dynavig/solver/solver.hpp"
#include "support/window_fixture.hpp"

using namespace dynavig;

TEST_CASE("a 10-keyframe window converges to the truth within the noise") {
  // One object: with the benchmark's three, LM needs ~200 iterations (an open conditioning problem of the
  // object states, see bench/RESULTS.md); one object converges in ~30.
  test::WindowSpec spec;
  spec.objects = 1;
  const test::WindowProblem window(spec);
  test::WindowProblem::State state = window.initial();
  solver::Problem<double> problem;
  test::SolverSink sink{problem};
  window.emit(state, sink);
  solver::SolverOptions options;
  options.max_iterations = 60;
  const auto summary = solver::Solver<double>().solve(problem, options);
  MESSAGE("window: ", std::string(summary.message()), ", ", summary.iterations, " iterations, cost ",
          summary.initial_cost, " -> ", summary.final_cost, ", reduced size ", summary.reduced_size, ", points ",
          summary.num_points, ", residual blocks ", summary.num_residual_blocks, ", linear solver ",
          std::string(solver::to_string(summary.linear_solver)));
  REQUIRE(summary.converged());
  // Residual dimensions less unknowns: 2 per observation + 15 prior + 15 per IMU factor + 3 per GNSS fix +
  // 4 per kinematic and dynamics factor + 1 per scale prior + 4 per object pose prior, less the tangent dimensions of all blocks.
  const double m = 2.0 * window.num_observations() + 15 + 15 * (spec.keyframes - 1) + 3 * 2 +
                   spec.objects * (8.0 * (spec.keyframes - 1) + 1 + 4);
  const double n = summary.reduced_size + 3.0 * summary.num_points;
  CHECK(std::abs(2.0 * summary.final_cost - (m - n)) <= 5.0 * std::sqrt(2.0 * (m - n)));
  // Keyframe positions back to the truth: the first state's prior (0.1 m) and GNSS (0.5 m) fix the frame;
  // vision and IMU make the relative motion precise. 0.3 m is 3 sigma of the prior's anchor.
  for (int k = 0; k < spec.keyframes; ++k) {
    const Eigen::Vector3d p(state.poses[k][0], state.poses[k][1], state.poses[k][2]);
    const Eigen::Vector3d p_true(window.truth().poses[k][0], window.truth().poses[k][1], window.truth().poses[k][2]);
    CHECK((p - p_true).norm() <= 0.3);
  }
  for (int o = 0; o < spec.objects; ++o) CHECK(std::abs(state.scales[o][0] - 1.0) <= 0.05);
}

TEST_CASE("on a window the dense back end (speed-bias blocks first, envelope Cholesky) gives the sparse back ends' step") {
  // No objects: every point-coupled block is a 6-dim pose (the fixed-size Schur kernels), and the 9-dim
  // speed-bias blocks, chained by IMU factors only, go first in the dense factorisation.
  for (int objects : {0, 1}) {
    test::WindowSpec spec;
    spec.objects = objects;
    const test::WindowProblem window(spec);
    test::WindowProblem::State state = window.initial();
    solver::Problem<double> problem;
    test::SolverSink sink{problem};
    window.emit(state, sink);
    Eigen::VectorXd reference;
    for (auto type : {solver::LinearSolverType::kDense, solver::LinearSolverType::kSimplicial, solver::LinearSolverType::kCholmod,
                      solver::LinearSolverType::kSupernodal}) {
      solver::SolverOptions options;
      options.linear_solver = type;
      Eigen::VectorXd dx_pose, dx_points;
      REQUIRE(solver::Solver<double>().step(problem, options, 1e-4, &dx_pose, &dx_points));
      if (reference.size() == 0) {
        reference = dx_pose;
        continue;
      }
      CAPTURE(objects);
      CAPTURE(solver::to_string(type));
      CHECK((dx_pose - reference).norm() <= 1e-9 * reference.norm());
    }
  }
}
