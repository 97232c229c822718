// BAL files (io/bal.hpp) with the Snavely residual (camera/snavely.hpp) and the solver: every malformed
// input gives its error naming file, line and problem; write-then-read gives back the same doubles; the
// real small problems of ../shared/data/bal (dubrovnik-3-7, the 1800-point ladybug shrink) have the
// README's initial cost and converge to the reference cost; dense, simplicial and CHOLMOD give the same
// step; 1 and 2 threads give bit-identical solves.
#include <doctest/doctest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>

#include "dynavig/camera/snavely.hpp"
#include "dynavig/io/bal.hpp"
#include "dynavig/solver/solver.hpp"
#include "support/scratch_dir.hpp"

namespace fs = std::filesystem;
using dynavig::io::BalProblem;
using dynavig::io::read_bal;
using dynavig::io::write_bal;
using dynavig::solver::LinearSolverType;

namespace {

fs::path scratch() {
  static const dynavig::test::ScratchDir dir("bal_test");  // removed at exit
  return dir.dir;
}
std::string write_file(const std::string& name, const std::string& content) {
  const fs::path p = scratch() / name;
  std::ofstream(p) << content;
  return p.string();
}
bool contains(const std::string& s, const std::string& what) { return s.find(what) != std::string::npos; }

// A valid 2-camera, 2-point, 3-observation problem; parameters one a line.
std::string header(const std::string& h = "2 2 3") { return h + "\n"; }
std::string observations() { return "0 0 -1.5 2.25\n1 0 3.0e1 -4\n1 1 0.5 0.5\n"; }
std::string cameras() {
  std::string s;
  for (int c = 0; c < 2; ++c) {
    for (double v : {0.01, -0.02, 0.03, 0.1, 0.2, -3.0, 500.0, -0.1, 0.01}) s += std::to_string(v + c) + "\n";
  }
  return s;
}
std::string points() { return "0.1\n0.2\n0.3\n-0.4\n0.5\n-0.6\n"; }
std::string valid() { return header() + observations() + cameras() + points(); }

std::string shared(const std::string& name) { return std::string(DYNAVIG_SHARED_DATA) + "/bal/" + name; }
bool have_shared(const std::string& name) {
  if (fs::exists(shared(name))) return true;
  const std::string message = "SKIPPED: " + shared(name) + " is missing (../shared/data/bal); the real-data BAL test does not run";
  MESSAGE(message);
  WARN_MESSAGE(false, message);
  return false;
}

void build_problem(BalProblem& bal, dynavig::solver::Problem<double>& problem) {
  for (int c = 0; c < bal.num_cameras; ++c) problem.add_parameter_block<dynavig::solver::Euclidean<9>>(bal.camera(c));
  for (int p = 0; p < bal.num_points; ++p) {
    problem.set_eliminated(problem.add_parameter_block<dynavig::solver::Euclidean<3>>(bal.point(p)));
  }
  for (const auto& o : bal.observations) {
    problem.add_residual(dynavig::camera::SnavelyReprojection<double>(o.x, o.y), {o.camera, bal.num_cameras + o.point});
  }
}

double cost_of(const BalProblem& bal) {
  double cost = 0;
  bool ok = true;
  for (const auto& o : bal.observations) {
    Eigen::Vector2d u = Eigen::Vector2d::Zero();
    ok = dynavig::camera::SnavelyReprojection<double>::project(bal.camera(o.camera), bal.point(o.point), &u) && ok;
    cost += 0.5 * (u - Eigen::Vector2d(o.x, o.y)).squaredNorm();
  }
  REQUIRE(ok);
  return cost;
}

dynavig::solver::SolverSummary solve(BalProblem& bal, LinearSolverType type, int threads) {
  dynavig::solver::Problem<double> problem;
  build_problem(bal, problem);
  dynavig::solver::SolverOptions options;
  options.linear_solver = type;
  options.num_threads = threads;
  dynavig::solver::Solver<double> solver;
  return solver.solve(problem, options);
}

}  // namespace

TEST_CASE("BAL reader: a valid file, and write-then-read gives back the same doubles") {
  const std::string path = write_file("valid.txt", valid());
  const auto r = read_bal(path);
  REQUIRE_MESSAGE(r.ok(), r.error);
  CHECK(r.value.num_cameras == 2);
  CHECK(r.value.num_points == 2);
  REQUIRE(r.value.observations.size() == 3);
  CHECK(r.value.observations[1].camera == 1);
  CHECK(r.value.observations[1].x == 30.0);
  CHECK(r.value.observations[1].y == -4.0);
  CHECK(r.value.camera(1)[6] == 501.0);
  CHECK(r.value.point(1)[2] == -0.6);

  // Parameters need not be one a line.
  const auto packed = read_bal(write_file("packed.txt", header() + observations() + "0.01 -0.02 0.03 0.1 0.2 -3 500 -0.1 0.01\n"
                                                        "1 1 1 1 1 1 1 1 1\n\n0.1 0.2 0.3 -0.4 0.5 -0.6\n"));
  REQUIRE_MESSAGE(packed.ok(), packed.error);
  CHECK(packed.value.point(1)[0] == -0.4);

  BalProblem modified = r.value;
  modified.cameras[0] = 0.1 + 1e-16;  // not representable in few digits
  modified.points[4] = 1.0 / 3.0;
  const std::string out = (scratch() / "written.txt").string();
  REQUIRE(write_bal(out, modified).ok());
  const auto back = read_bal(out);
  REQUIRE_MESSAGE(back.ok(), back.error);
  CHECK(back.value.cameras == modified.cameras);
  CHECK(back.value.points == modified.points);
  CHECK(back.value.observations.size() == modified.observations.size());
  CHECK(back.value.observations[0].x == modified.observations[0].x);
  CHECK_FALSE(write_bal("/nonexistent_dir/x.txt", modified).ok());
}

TEST_CASE("BAL reader: every malformed input names file, line and problem") {
  struct Case {
    const char* name;
    std::string content;
    std::string line;   // ":N:" expected in the message
    std::string words;  // expected in the message
  };
  const std::string obs = observations();
  const std::string cams = cameras();
  const Case cases[] = {
      {"empty", "", ":0:", "truncated: empty file"},
      {"header_fields", "2 2\n" + obs + cams + points(), ":1:", "malformed header"},
      {"header_not_int", "2 two 3\n" + obs + cams + points(), ":1:", "not an integer: 'two'"},
      {"header_zero", "0 2 3\n" + obs + cams + points(), ":1:", "num_cameras = 0"},
      {"header_negative", "2 2 -3\n" + obs + cams + points(), ":1:", "num_observations = -3"},
      {"obs_truncated", header("2 2 3") + "0 0 1 2\n", ":2:", "truncated: the header announces 3 observations, the file ends after 1"},
      {"obs_fields", header() + "0 0 1 2\n1 0 3\n1 1 0.5 0.5\n" + cams + points(), ":3:", "expected 4 fields"},
      {"obs_fewer_than_header", header("2 2 4") + obs + cams + points(), ":5:", "fewer observations than the header"},
      {"obs_camera_range", header() + "0 0 1 2\n2 0 3 4\n1 1 0.5 0.5\n" + cams + points(), ":3:", "camera index 2 out of range [0, 2)"},
      {"obs_point_range", header() + "0 0 1 2\n1 0 3 4\n1 7 0.5 0.5\n" + cams + points(), ":4:", "point index 7 out of range [0, 2)"},
      {"obs_negative_index", header() + "0 -1 1 2\n1 0 3 4\n1 1 0.5 0.5\n" + cams + points(), ":2:", "point index -1 out of range"},
      {"obs_nan", header() + "0 0 nan 2\n1 0 3 4\n1 1 0.5 0.5\n" + cams + points(), ":2:", "non-finite value 'nan'"},
      {"obs_not_number", header() + "0 0 1 2\n1 0 3 4x\n1 1 0.5 0.5\n" + cams + points(), ":3:", "not a number: '4x'"},
      {"obs_index_not_int", header() + "0 0.5 1 2\n1 0 3 4\n1 1 0.5 0.5\n" + cams + points(), ":2:", "not an integer: '0.5'"},
      {"camera_inf", header() + obs + "0.01\n-0.02\ninf\n" + cams.substr(cams.find('\n', cams.find('\n', cams.find('\n') + 1) + 1) + 1) + points(),
       ":7:", "camera 0 parameter 2: non-finite value 'inf'"},
      {"point_bad", header() + obs + cams + "0.1\n0.2\n0.3\n-0.4\nabc\n-0.6\n", ":27:", "point 1 coordinate 1: not a number: 'abc'"},
      {"params_truncated", header() + obs + cams + "0.1\n0.2\n", ":24:", "truncated: expected 24 parameter values"},
      {"params_trailing", valid() + "1.0\n", ":29:", "more data than the header announces"},
      {"params_too_many_on_line", header() + obs + cams + "0.1 0.2 0.3 -0.4 0.5 -0.6 7\n", ":23:", "more data than the header announces"},
  };
  for (const Case& c : cases) {
    CAPTURE(c.name);
    const std::string path = write_file(std::string(c.name) + ".txt", c.content);
    const auto r = read_bal(path);
    REQUIRE_FALSE(r.ok());
    CAPTURE(r.error);
    CHECK(contains(r.error, path + c.line));
    CHECK(contains(r.error, c.words));
  }
  const auto missing = read_bal("/nonexistent/problem.txt");
  REQUIRE_FALSE(missing.ok());
  CHECK(contains(missing.error, "/nonexistent/problem.txt:0: cannot open file"));
}

TEST_CASE("BAL dubrovnik-3-7: counts, the README's initial cost, a converging solve") {
  if (!have_shared("dubrovnik-3-7-pre.txt")) return;
  auto r = read_bal(shared("dubrovnik-3-7-pre.txt"));
  REQUIRE_MESSAGE(r.ok(), r.error);
  CHECK(r.value.num_cameras == 3);
  CHECK(r.value.num_points == 7);
  CHECK(r.value.observations.size() == 19);
  CHECK(std::abs(cost_of(r.value) / 2.764220e+03 - 1.0) < 1e-6);
  const auto summary = solve(r.value, LinearSolverType::kDense, 1);
  CHECK(summary.initial_cost == doctest::Approx(2.764220e+03).epsilon(1e-6));
  // 38 residuals, 48 unknowns (no gauge fixed): the cost can go to zero, and neither solver converges in
  // 50 iterations. Reference: Ceres 2.1 DENSE_SCHUR with the same model, stopping rule and 50 iterations
  // (bench/bench_bal.cpp, bench/RESULTS.md) ends at 1.349025e-02.
  CHECK(summary.iterations == 50);
  CHECK(std::abs(summary.final_cost / 1.349025e-02 - 1.0) <= 1e-4);
  CHECK(cost_of(r.value) == doctest::Approx(summary.final_cost).epsilon(1e-9));
}

TEST_CASE("BAL ladybug shrink-1800: reference cost, same steps on every back end, same solve on 1 and 2 threads") {
  if (!have_shared("bal-ladybug-problem-49-7776-pre-shrink-1800.txt")) return;
  const auto r = read_bal(shared("bal-ladybug-problem-49-7776-pre-shrink-1800.txt"));
  REQUIRE_MESSAGE(r.ok(), r.error);
  CHECK(r.value.num_cameras == 49);
  CHECK(r.value.num_points == 1800);
  CHECK(r.value.observations.size() == 10863);
  CHECK(std::abs(cost_of(r.value) / 2.345198e+05 - 1.0) < 1e-6);

  // The step at the initial values with damping lambda, on each back end, against the dense one.
  BalProblem bal = r.value;
  dynavig::solver::Problem<double> problem;
  build_problem(bal, problem);
  Eigen::VectorXd dense_pose, dense_points;
  for (LinearSolverType type : {LinearSolverType::kDense, LinearSolverType::kSimplicial, LinearSolverType::kCholmod,
                                LinearSolverType::kSupernodal}) {
    CAPTURE(dynavig::solver::to_string(type));
    dynavig::solver::SolverOptions options;
    options.linear_solver = type;
    dynavig::solver::Solver<double> solver;
    Eigen::VectorXd dx_pose, dx_points;
    REQUIRE(solver.step(problem, options, 1e-4, &dx_pose, &dx_points));
    if (type == LinearSolverType::kDense) {
      dense_pose = dx_pose;
      dense_points = dx_points;
      continue;
    }
    CHECK((dx_pose - dense_pose).norm() <= 1e-8 * dense_pose.norm());
    CHECK((dx_points - dense_points).norm() <= 1e-8 * dense_points.norm());
  }

  // Reference: Ceres 2.1 (bench/bench_bal.cpp, same model and stopping rule) reaches 3.001359e+03 on
  // every Schur solver (bench/RESULTS.md); dynavig must agree to 1e-4 relative.
  BalProblem one = r.value, two = r.value;
  const auto s1 = solve(one, LinearSolverType::kCholmod, 1);
  const auto s2 = solve(two, LinearSolverType::kCholmod, 2);
  CHECK(s1.converged());
  CHECK(std::abs(s1.final_cost / 3.001359e+03 - 1.0) <= 1e-4);
  CHECK(s1.final_cost == s2.final_cost);
  CHECK(s1.iterations == s2.iterations);
  CHECK(one.cameras == two.cameras);
  CHECK(one.points == two.points);
  BalProblem dense = r.value;
  const auto sd = solve(dense, LinearSolverType::kDense, 1);
  CHECK(std::abs(sd.final_cost / s1.final_cost - 1.0) <= 1e-6);
}
