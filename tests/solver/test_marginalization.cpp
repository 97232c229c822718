// Marginalisation: exact on a linear-Gaussian problem (mean and covariance of the kept states equal the
// full problem's), and consistent with the batch optimum on a non-linear window.
#include <doctest/doctest.h>

#include <random>

#include "dynavig/solver/autodiff.hpp"
#include "dynavig/solver/marginalization.hpp"
#include "solver/ba_fixture.hpp"

using namespace dynavig;
using namespace dynavig::test;
using MatrixX = Eigen::MatrixXd;
using VectorX = Eigen::VectorXd;

namespace {

// r = A_0 x_0 + A_1 x_1 - z on two Euclidean blocks of sizes N0, N1 (unit noise).
template <int N0, int N1>
struct LinearResidual : solver::SizedResidualOf<double, 3, solver::BlockSize<N0, N0>, solver::BlockSize<N1, N1>> {
  Eigen::Matrix<double, 3, N0, Eigen::RowMajor> A0;
  Eigen::Matrix<double, 3, N1, Eigen::RowMajor> A1;
  Eigen::Vector3d z;
  bool evaluate(const double* const* blocks, double* residual, double* const* jacobians) const {
    Eigen::Map<Eigen::Vector3d> r(residual);
    r = A0 * Eigen::Map<const Eigen::Matrix<double, N0, 1>>(blocks[0]) + A1 * Eigen::Map<const Eigen::Matrix<double, N1, 1>>(blocks[1]) - z;
    if (jacobians && jacobians[0]) Eigen::Map<Eigen::Matrix<double, 3, N0, Eigen::RowMajor>>{jacobians[0]} = A0;
    if (jacobians && jacobians[1]) Eigen::Map<Eigen::Matrix<double, 3, N1, Eigen::RowMajor>>{jacobians[1]} = A1;
    return true;
  }
};

// Chain of 5 Euclidean "keyframes" x_k (dimension 4) with 6 "points" each seen by two consecutive keyframes.
struct LinearChain {
  std::vector<std::array<double, 4>> frames = std::vector<std::array<double, 4>>(5);
  std::vector<std::array<double, 3>> points = std::vector<std::array<double, 3>>(12);
  std::vector<LinearResidual<4, 4>> between;
  std::vector<LinearResidual<4, 3>> observations;
  std::vector<std::pair<int, int>> observation_index;
  LinearResidual<4, 4> anchor;  // a prior-like residual on frame 0 (through frames 0 and 1)

  explicit LinearChain(unsigned seed) {
    std::mt19937 rng(seed);
    std::normal_distribution<double> n01;
    auto random = [&](auto& m) {
      for (int i = 0; i < m.rows(); ++i)
        for (int j = 0; j < m.cols(); ++j) m(i, j) = n01(rng);
    };
    for (int k = 0; k + 1 < 5; ++k) {
      for (int rep = 0; rep < 2; ++rep) {
        LinearResidual<4, 4> r;
        random(r.A0), random(r.A1), random(r.z);
        between.push_back(r);
      }
    }
    for (int p = 0; p < 12; ++p) {
      for (int k : {p / 3, std::min(4, p / 3 + 1)}) {
        for (int rep = 0; rep < 2; ++rep) {
          LinearResidual<4, 3> r;
          random(r.A0), random(r.A1), random(r.z);
          observations.push_back(r);
          observation_index.emplace_back(k, p);
        }
      }
    }
    random(anchor.A0), random(anchor.A1), random(anchor.z);
    for (auto& f : frames) f.fill(0.0);
    for (auto& p : points) p.fill(0.0);
  }

  // Adds the factors; `only_touching` = frame k: just those touching frame k and its points (for
  // marginalisation), -1: all, `skip_touching` = frame k: all but those.
  void build(solver::Problem<double>& problem, int only_touching, int skip_touching) {
    for (auto& f : frames) problem.add_parameter_block<solver::Euclidean<4>>(f.data());
    for (auto& p : points) problem.set_eliminated(problem.add_parameter_block<solver::Euclidean<3>>(p.data()));
    auto wanted = [&](bool touches) { return only_touching >= 0 ? touches : !(skip_touching >= 0 && touches); };
    const auto marginalized_points = points_seen_by(std::max(only_touching, skip_touching));
    for (int k = 0; k + 1 < 5; ++k) {
      for (int rep = 0; rep < 2; ++rep) {
        const int target = std::max(only_touching, skip_touching);
        if (!wanted(k == target || k + 1 == target)) continue;
        problem.add_residual(between[2 * k + rep], {problem.block_id(frames[k].data()), problem.block_id(frames[k + 1].data())});
      }
    }
    for (std::size_t i = 0; i < observations.size(); ++i) {
      const auto [k, p] = observation_index[i];
      if (!wanted(marginalized_points[p])) continue;
      problem.add_residual(observations[i], {problem.block_id(frames[k].data()), problem.block_id(points[p].data())});
    }
    if (wanted(std::max(only_touching, skip_touching) == 0)) {
      problem.add_residual(anchor, {problem.block_id(frames[0].data()), problem.block_id(frames[1].data())});
    }
  }
  std::vector<char> points_seen_by(int frame) const {
    std::vector<char> seen(points.size(), 0);
    for (const auto& [k, p] : observation_index) seen[p] |= (k == frame);
    return seen;
  }
};

}  // namespace

TEST_CASE("marginalisation is exact on a linear-Gaussian problem") {
  LinearChain full(21);
  solver::Problem<double> full_problem;
  full.build(full_problem, -1, -1);
  solver::Solver<double> full_solver;
  solver::SolverOptions options;
  options.function_tolerance = 1e-15;
  options.parameter_tolerance = 1e-15;
  options.gradient_tolerance = 1e-14;
  full_solver.solve(full_problem, options);
  MatrixX S_full;
  VectorX b_full;
  REQUIRE(full_solver.reduced_system(full_problem, options, &S_full, &b_full));
  const MatrixX cov_full = S_full.inverse().bottomRightCorner(16, 16);  // frames 1..4

  // Marginalise frame 0 and the points it sees, at a linearisation point that is not the optimum.
  LinearChain window(21);
  solver::Problem<double> marginal_problem;
  window.build(marginal_problem, 0, -1);
  std::vector<double*> to_marginalize = {window.frames[0].data()};
  const auto seen = window.points_seen_by(0);
  for (std::size_t p = 0; p < seen.size(); ++p) {
    if (seen[p]) to_marginalize.push_back(window.points[p].data());
  }
  for (auto& f : window.frames) f.fill(0.3);
  solver::LinearPrior<double> prior;
  solver::MarginalizationSummary msum;
  REQUIRE(solver::marginalize(marginal_problem, to_marginalize, &prior, &msum));
  CHECK(msum.kept_dims == 4);  // frame 0's factors reach frame 1 only
  CHECK(msum.prior_rank == 4);

  solver::Problem<double> rest;
  window.build(rest, -1, 0);
  solver::add_linear_prior(rest, prior);
  solver::Solver<double> rest_solver;
  rest_solver.solve(rest, options);
  MatrixX S_rest;
  VectorX b_rest;
  REQUIRE(rest_solver.reduced_system(rest, options, &S_rest, &b_rest));
  // Frame 0 is now absent from `rest`: the reduced order there is frames 0..4 minus the unused frame 0.
  const int off1 = rest_solver.layout().pose_offset[rest.block_id(window.frames[1].data())];
  const MatrixX cov_rest = S_rest.inverse().block(off1, off1, 16, 16);
  for (int k = 1; k < 5; ++k) {
    for (int i = 0; i < 4; ++i) CHECK(window.frames[k][i] == doctest::Approx(full.frames[k][i]).epsilon(1e-9));
  }
  CHECK((cov_rest - cov_full).cwiseAbs().maxCoeff() <= 1e-9 * cov_full.cwiseAbs().maxCoeff());
}

namespace {
// A pose prior r = [p - p0; Log(R0^T R)] / sigma on a PoseManifold block, differentiated by jets.
struct PosePriorFunctor {
  Eigen::Vector3d p0;
  Eigen::Quaterniond q0;
  double sigma;
  template <typename T>
  bool operator()(const T* const* blocks, T* residual) const {
    for (int i = 0; i < 3; ++i) residual[i] = (blocks[0][i] - T(p0[i])) / T(sigma);
    const SO3<T> R(Eigen::Quaternion<T>(blocks[0][6], blocks[0][3], blocks[0][4], blocks[0][5]));
    const SO3<T> R0(q0.cast<T>());
    const auto d = R.minus(R0);
    for (int i = 0; i < 3; ++i) residual[3 + i] = d[i] / T(sigma);
    return true;
  }
};
using PosePrior = solver::AutoDiffResidual<double, PosePriorFunctor, 6, solver::PoseManifold>;
}  // namespace

TEST_CASE("a non-linear window with its oldest camera marginalised keeps the batch optimum") {
  const BAScene scene = make_ba_scene(8, 120, 1.0, 31);
  BAState batch = perturbed_state(scene, 0.01, 0.1, 0.1, 32, 0);
  auto build = [&](BAState& state, solver::Problem<double>& problem, bool with_camera0, bool only_camera0) {
    for (auto& c : state.cameras) problem.add_parameter_block<solver::PoseManifold>(c.data());
    for (auto& X : state.points) problem.set_eliminated(problem.add_parameter_block<solver::Euclidean<3>>(X.data()));
    std::vector<char> seen0(state.points.size(), 0);
    for (const auto& o : scene.observations) seen0[o.point] |= (o.camera == 0);
    // Gauge: priors on cameras 0 and 1 (fix translation, rotation and scale).
    for (int c : {0, 1}) {
      const bool wanted = only_camera0 ? c == 0 : (with_camera0 || c != 0);
      if (!wanted) continue;
      PosePriorFunctor f{scene.cameras_true[c].translation(), scene.cameras_true[c].so3().quaternion(), 0.01};
      problem.add_residual(PosePrior(f), {problem.block_id(state.cameras[c].data())});
    }
    for (const auto& o : scene.observations) {
      const bool touches = seen0[o.point];
      if (only_camera0 ? !touches : (!with_camera0 && touches)) continue;
      PixelReprojection<double> r;
      r.observed = o.pixel, r.focal = scene.focal, r.sigma = scene.sigma;
      problem.add_residual(r, {problem.block_id(state.cameras[o.camera].data()), problem.block_id(state.points[o.point].data())});
    }
    return seen0;
  };
  solver::SolverOptions tight;
  tight.function_tolerance = 1e-14;
  tight.parameter_tolerance = 1e-14;
  tight.gradient_tolerance = 1e-12;
  tight.max_iterations = 100;
  solver::Problem<double> batch_problem;
  build(batch, batch_problem, true, false);
  solver::Solver<double> batch_solver;
  REQUIRE(batch_solver.solve(batch_problem, tight).converged());
  MatrixX S_batch;
  VectorX b_batch;
  REQUIRE(batch_solver.reduced_system(batch_problem, tight, &S_batch, &b_batch));

  // Marginalise camera 0 and every point it sees at the batch optimum.
  BAState window = batch;
  solver::Problem<double> marginal_problem;
  const auto seen0 = build(window, marginal_problem, true, true);
  std::vector<double*> to_marginalize = {window.cameras[0].data()};
  for (std::size_t j = 0; j < seen0.size(); ++j) {
    if (seen0[j]) to_marginalize.push_back(window.points[j].data());
  }
  solver::LinearPrior<double> prior;
  REQUIRE(solver::marginalize(marginal_problem, to_marginalize, &prior));

  // Start the remaining window away from the optimum; it must come back to the batch solution.
  BAState start = perturbed_state(scene, 0.002, 0.02, 0.02, 33, 0);
  for (std::size_t c = 1; c < window.cameras.size(); ++c) window.cameras[c] = start.cameras[c];
  solver::Problem<double> rest;
  build(window, rest, false, false);
  solver::add_linear_prior(rest, prior);
  solver::Solver<double> rest_solver;
  REQUIRE(rest_solver.solve(rest, tight).converged());
  // Distance to the batch optimum in units of the batch uncertainty (Mahalanobis, cameras 1..7).
  VectorX e(S_batch.rows());
  e.setZero();
  for (std::size_t c = 1; c < window.cameras.size(); ++c) {
    const int off = batch_solver.layout().pose_offset[batch_problem.block_id(batch.cameras[c].data())];
    solver::PoseManifold::minus(window.cameras[c].data(), batch.cameras[c].data(), e.data() + off);
  }
  const double mahalanobis = std::sqrt(e.dot(S_batch * e));
  MESSAGE("distance of the marginalised window's optimum to the batch optimum: ", mahalanobis, " sigma");
  CHECK(mahalanobis <= 1e-4);
}
