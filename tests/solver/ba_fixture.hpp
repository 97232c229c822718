#pragma once
// A synthetic bundle-adjustment problem with exact ground truth for the solver tests: cameras on an arc
// looking at a cloud of points, pixel observations with Gaussian noise.

#include <Eigen/Core>

#include <random>
#include <vector>

#include "dynavig/lie/se3.hpp"
#include "dynavig/solver/manifold.hpp"
#include "dynavig/solver/problem.hpp"
#include "dynavig/solver/residual.hpp"

namespace dynavig::test {

// Pixel reprojection of a world point X into a camera with pose block [p_WC, q_WC] (PoseManifold):
// r = (pi(R^T (X - p)) - z) / sigma. With P = R^T (X - p): dP/ddp = -R^T, dP/ddphi = [P]x, dP/dX = R^T.
template <typename Scalar_>
struct PixelReprojection
    : solver::SizedResidualOf<Scalar_, 2, solver::BlockSize<7, 6>, solver::BlockSize<3, 3>> {
  using Scalar = Scalar_;
  using Vector2 = Eigen::Matrix<Scalar, 2, 1>;
  using Vector3 = Eigen::Matrix<Scalar, 3, 1>;
  Vector2 observed;
  Scalar focal, sigma;

  bool evaluate(const Scalar* const* blocks, Scalar* residual, Scalar* const* jacobians) const {
    const Eigen::Map<const Vector3> p(blocks[0]);
    const Eigen::Quaternion<Scalar> q(blocks[0][6], blocks[0][3], blocks[0][4], blocks[0][5]);
    const Eigen::Map<const Vector3> X(blocks[1]);
    const Eigen::Matrix<Scalar, 3, 3> Rt = q.toRotationMatrix().transpose();
    const Vector3 P = Rt * (X - p);
    if (P.z() <= Scalar(1e-6)) return false;
    const Scalar inv_z = Scalar(1) / P.z();
    Eigen::Map<Vector2> r(residual);
    r = (focal * P.template head<2>() * inv_z - observed) / sigma;
    if (!jacobians) return true;
    Eigen::Matrix<Scalar, 2, 3> d_r_d_P;
    d_r_d_P << inv_z, Scalar(0), -P.x() * inv_z * inv_z, Scalar(0), inv_z, -P.y() * inv_z * inv_z;
    d_r_d_P *= focal / sigma;
    if (jacobians[0]) {
      Eigen::Map<Eigen::Matrix<Scalar, 2, 6, Eigen::RowMajor>> J(jacobians[0]);
      J.template leftCols<3>() = -d_r_d_P * Rt;
      J.template rightCols<3>() = d_r_d_P * SO3<Scalar>::hat(P);
    }
    if (jacobians[1]) {
      Eigen::Map<Eigen::Matrix<Scalar, 2, 3, Eigen::RowMajor>> J(jacobians[1]);
      J = d_r_d_P * Rt;
    }
    return true;
  }
};

struct Observation {
  int camera, point;
  Eigen::Vector2d pixel;
};

struct BAScene {
  std::vector<SE3d> cameras_true;
  std::vector<Eigen::Vector3d> points_true;
  std::vector<Observation> observations;
  double focal = 500.0, sigma = 1.0;
};

// Cameras on an arc of radius 10 m around the origin, looking at points in a 4 m cube at the centre.
inline BAScene make_ba_scene(int num_cameras, int num_points, double pixel_sigma, unsigned seed) {
  BAScene scene;
  scene.sigma = pixel_sigma;
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> cube(-2.0, 2.0);
  std::normal_distribution<double> noise(0.0, pixel_sigma);
  for (int c = 0; c < num_cameras; ++c) {
    const double angle = -0.6 + 1.2 * c / std::max(1, num_cameras - 1);
    const Eigen::Vector3d centre(10.0 * std::sin(angle), 0.5 * std::cos(3.0 * angle), -10.0 * std::cos(angle));
    // Camera z axis towards the origin, x roughly horizontal.
    const Eigen::Vector3d z = (-centre).normalized();
    const Eigen::Vector3d x = Eigen::Vector3d::UnitY().cross(z).normalized();
    Eigen::Matrix3d R;
    R << x, z.cross(x), z;
    scene.cameras_true.emplace_back(SO3d(R), centre);
  }
  for (int j = 0; j < num_points; ++j) scene.points_true.emplace_back(cube(rng), cube(rng), cube(rng));
  for (int c = 0; c < num_cameras; ++c) {
    for (int j = 0; j < num_points; ++j) {
      const Eigen::Vector3d P = scene.cameras_true[c].inverse() * scene.points_true[j];
      const Eigen::Vector2d pixel = scene.focal * P.head<2>() / P.z();
      if (pixel.cwiseAbs().maxCoeff() > 400.0) continue;
      scene.observations.push_back({c, j, pixel + Eigen::Vector2d(noise(rng), noise(rng))});
    }
  }
  return scene;
}

// Parameter storage for a scene: camera blocks [p, q(xyzw)] and point blocks.
struct BAState {
  std::vector<std::array<double, 7>> cameras;
  std::vector<std::array<double, 3>> points;
};

inline BAState state_from(const std::vector<SE3d>& cameras, const std::vector<Eigen::Vector3d>& points) {
  BAState state;
  for (const auto& T : cameras) {
    const auto& q = T.so3().quaternion();
    state.cameras.push_back({T.translation().x(), T.translation().y(), T.translation().z(), q.x(), q.y(), q.z(), q.w()});
  }
  for (const auto& X : points) state.points.push_back({X.x(), X.y(), X.z()});
  return state;
}

// Perturbs cameras (rotation sigma_rot rad, translation sigma_t m) and points (sigma_p m); the first
// `exact_cameras` cameras (the gauge) stay at the truth.
inline BAState perturbed_state(const BAScene& scene, double sigma_rot, double sigma_t, double sigma_p, unsigned seed,
                               int exact_cameras = 2) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> n01(0.0, 1.0);
  std::vector<SE3d> cameras;
  for (const auto& T : scene.cameras_true) {
    const Eigen::Vector3d dphi(n01(rng), n01(rng), n01(rng));
    const Eigen::Vector3d dt(n01(rng), n01(rng), n01(rng));
    const double scale = int(cameras.size()) < exact_cameras ? 0.0 : 1.0;
    cameras.emplace_back(T.so3() * SO3d::exp(scale * sigma_rot * dphi), T.translation() + scale * sigma_t * dt);
  }
  std::vector<Eigen::Vector3d> points;
  for (const auto& X : scene.points_true) points.push_back(X + sigma_p * Eigen::Vector3d(n01(rng), n01(rng), n01(rng)));
  return state_from(cameras, points);
}

// Builds the problem; the first `fixed_cameras` cameras are constant (gauge), points are eliminated.
inline void build_ba_problem(const BAScene& scene, BAState& state, solver::Problem<double>& problem,
                             int fixed_cameras = 2, const solver::Loss<double>& loss = solver::Loss<double>::trivial()) {
  for (std::size_t c = 0; c < state.cameras.size(); ++c) {
    const int id = problem.add_parameter_block<solver::PoseManifold>(state.cameras[c].data());
    if (int(c) < fixed_cameras) problem.set_constant(id);
  }
  for (auto& X : state.points) {
    const int id = problem.add_parameter_block<solver::Euclidean<3>>(X.data());
    problem.set_eliminated(id);
  }
  for (const auto& obs : scene.observations) {
    PixelReprojection<double> r;
    r.observed = obs.pixel;
    r.focal = scene.focal;
    r.sigma = scene.sigma;
    problem.add_residual(r, {problem.block_id(state.cameras[obs.camera].data()), problem.block_id(state.points[obs.point].data())},
                         loss);
  }
}

// Stacked tangent error est (-) truth of the free cameras, in the solver's reduced order.
inline Eigen::VectorXd camera_error(const BAState& est, const BAState& truth, const solver::Problem<double>& problem,
                                    const solver::SystemLayout& layout) {
  Eigen::VectorXd e(layout.reduced_size);
  for (std::size_t c = 0; c < est.cameras.size(); ++c) {
    const int off = layout.pose_offset[problem.block_id(est.cameras[c].data())];
    if (off < 0) continue;
    solver::PoseManifold::minus(est.cameras[c].data(), truth.cameras[c].data(), e.data() + off);
  }
  return e;
}

}  // namespace dynavig::test
