#pragma once
// A synthetic DynaVIG-shaped sliding window with exact ground truth, for the solver's window test and
// benchmark (issue 4): K keyframes at 10 Hz of a vehicle on a 100 m-radius curve at 10 m/s, navigation
// states split into pose + speed-bias blocks, IMU factors from exact 100 Hz samples, GNSS fixes on the
// first and last keyframes, a prior on the first state, static points with tracks of 2-10 keyframes
// (about `points_per_frame` observed per keyframe), and objects (two moving, one parked) with 4-DoF
// poses, velocities, one scale and ~30 points each, tied by kinematic and dynamics factors.
//
// emit() hands every block and factor to a sink, so the same problem goes to DynaVIG's solver and to
// Ceres (bench/) without any difference in residuals or Jacobians.

#include <array>
#include <cmath>
#include <random>
#include <vector>

#include "dynavig/camera/reprojection_factor.hpp"
#include "dynavig/gnss/gnss_factor.hpp"
#include "dynavig/imu/imu_factor.hpp"
#include "dynavig/imu/split_nav_state.hpp"
#include "dynavig/lie/pose4.hpp"
#include "dynavig/object/motion_factors.hpp"
#include "dynavig/object/object_feature_factor.hpp"
#include "dynavig/object/scale_prior_factor.hpp"
#include "dynavig/solver/manifold.hpp"
#include "dynavig/solver/residual.hpp"

namespace dynavig::test {

// Prior on a split navigation state: r = diag(1/sigma) [p - p0; Log(R0^T R); sb - sb0].
// J_pose = diag(1/sigma) [[I, 0], [0, Jr^-1(Log(R0^T R))]], J_sb = diag(1/sigma).
struct StatePrior : solver::SizedResidualOf<double, 15, solver::BlockSize<7, 6>, solver::BlockSize<9, 9>> {
  std::array<double, 7> pose0;
  std::array<double, 9> sb0;
  Eigen::Matrix<double, 15, 1> inv_sigma;
  bool evaluate(const double* const* blocks, double* residual, double* const* jacobians) const {
    const SO3d R(Eigen::Quaterniond(blocks[0][6], blocks[0][3], blocks[0][4], blocks[0][5]));
    const SO3d R0(Eigen::Quaterniond(pose0[6], pose0[3], pose0[4], pose0[5]));
    Eigen::Matrix3d J_phi_R;
    const Eigen::Vector3d phi = R.minus(R0, &J_phi_R);
    for (int i = 0; i < 3; ++i) residual[i] = inv_sigma(i) * (blocks[0][i] - pose0[i]);
    for (int i = 0; i < 3; ++i) residual[3 + i] = inv_sigma(3 + i) * phi(i);
    for (int i = 0; i < 9; ++i) residual[6 + i] = inv_sigma(6 + i) * (blocks[1][i] - sb0[i]);
    if (!jacobians) return true;
    if (jacobians[0]) {
      Eigen::Map<Eigen::Matrix<double, 15, 6, Eigen::RowMajor>> J(jacobians[0]);
      J.setZero();
      for (int i = 0; i < 3; ++i) J(i, i) = inv_sigma(i);
      J.block<3, 3>(3, 3) = inv_sigma.segment<3>(3).asDiagonal() * J_phi_R;
    }
    if (jacobians[1]) {
      Eigen::Map<Eigen::Matrix<double, 15, 9, Eigen::RowMajor>> J(jacobians[1]);
      J.setZero();
      for (int i = 0; i < 9; ++i) J(6 + i, i) = inv_sigma(6 + i);
    }
    return true;
  }
};

// Prior r = (x - x0) / sigma on a Euclidean<4> object pose [p_NO, yaw]: the object frame's origin and
// yaw relative to its points are a gauge (P_N = Rz(yaw) s P_O + p_NO is unchanged by moving both), which
// the initialisation's estimate of the first pose fixes.
struct ObjectPosePrior : solver::SizedResidualOf<double, 4, solver::BlockSize<4, 4>> {
  Eigen::Vector4d x0, inv_sigma;
  bool evaluate(const double* const* blocks, double* residual, double* const* jacobians) const {
    for (int i = 0; i < 4; ++i) residual[i] = inv_sigma(i) * (blocks[0][i] - x0(i));
    if (jacobians && jacobians[0]) {
      Eigen::Map<Eigen::Matrix<double, 4, 4, Eigen::RowMajor>> J(jacobians[0]);
      J = inv_sigma.asDiagonal();
    }
    return true;
  }
};

struct WindowSpec {
  int keyframes = 10;
  int points_per_frame = 150;
  int objects = 3;
  int points_per_object = 30;
  double pixel_sigma = 1.0;
  unsigned seed = 1;
};

class WindowProblem {
 public:
  using ImuResidual = imu::SplitNavState<imu::ImuFactor<double>>;
  using GnssResidual = imu::SplitNavState<gnss::GnssFactor<double>>;

  explicit WindowProblem(const WindowSpec& spec) : spec_(spec) { generate(); }

  // The initial values (a perturbed truth) and the truth, both in block layout.
  struct State {
    std::vector<std::array<double, 7>> poses;
    std::vector<std::array<double, 9>> speed_biases;
    std::vector<std::array<double, 3>> points;
    std::vector<std::array<double, 4>> object_poses;  // object o, keyframe k at o * K + k
    std::vector<std::array<double, 4>> object_velocities;
    std::vector<std::array<double, 1>> scales;
    std::vector<std::array<double, 3>> object_points;  // object o, point j at o * points_per_object + j
  };
  const State& initial() const { return initial_; }
  const State& truth() const { return truth_; }
  int num_observations() const { return int(static_obs_.size() + object_obs_.size()); }

  // sink.block<Manifold>(double*), sink.eliminate(double*), sink.residual(R, std::array<double*, K>).
  template <typename Sink>
  void emit(State& state, Sink& sink) const {
    const int K = spec_.keyframes;
    for (int k = 0; k < K; ++k) {
      sink.template block<solver::PoseManifold>(state.poses[k].data());
      sink.template block<solver::Euclidean<9>>(state.speed_biases[k].data());
    }
    for (auto& p : state.object_poses) sink.template block<solver::Euclidean<4>>(p.data());
    for (auto& v : state.object_velocities) sink.template block<solver::Euclidean<4>>(v.data());
    for (auto& s : state.scales) sink.template block<solver::Euclidean<1>>(s.data());
    for (auto& X : state.points) {
      sink.template block<solver::Euclidean<3>>(X.data());
      sink.eliminate(X.data());
    }
    for (auto& X : state.object_points) {
      sink.template block<solver::Euclidean<3>>(X.data());
      sink.eliminate(X.data());
    }
    sink.residual(prior_, std::array<double*, 2>{state.poses[0].data(), state.speed_biases[0].data()});
    for (int k = 0; k + 1 < K; ++k) {
      sink.residual(imu_[k], std::array<double*, 4>{state.poses[k].data(), state.speed_biases[k].data(),
                                                    state.poses[k + 1].data(), state.speed_biases[k + 1].data()});
    }
    for (const auto& [k, factor] : gnss_) {
      sink.residual(factor, std::array<double*, 2>{state.poses[k].data(), state.speed_biases[k].data()});
    }
    for (const auto& obs : static_obs_) {
      sink.residual(obs.factor, std::array<double*, 2>{state.poses[obs.frame].data(), state.points[obs.point].data()});
    }
    for (const auto& obs : object_obs_) {
      const int o = obs.object;
      sink.residual(obs.factor, std::array<double*, 4>{state.poses[obs.frame].data(), state.object_poses[o * K + obs.frame].data(),
                                                       state.scales[o].data(),
                                                       state.object_points[o * spec_.points_per_object + obs.point].data()});
    }
    for (int o = 0; o < spec_.objects; ++o) {
      sink.residual(scale_prior_, std::array<double*, 1>{state.scales[o].data()});
      sink.residual(object_priors_[o], std::array<double*, 1>{state.object_poses[o * K].data()});
      for (int k = 0; k + 1 < K; ++k) {
        sink.residual(kinematic_, std::array<double*, 3>{state.object_poses[o * K + k].data(), state.object_poses[o * K + k + 1].data(),
                                                         state.object_velocities[o * K + k].data()});
        sink.residual(dynamics_, std::array<double*, 2>{state.object_velocities[o * K + k].data(),
                                                        state.object_velocities[o * K + k + 1].data()});
      }
    }
  }

 private:
  struct StaticObservation {
    int frame, point;
    camera::ReprojectionFactor<double> factor;
  };
  struct ObjectObservation {
    int frame, object, point;
    object::ObjectFeatureFactor<double> factor;
  };

  static constexpr double kRadius = 100.0, kSpeed = 10.0, kDt = 0.1;

  // Vehicle: on a circle of radius 100 m at 10 m/s, heading along it, gently bobbing in z.
  static SE3d body_pose(double t) {
    const double w = kSpeed / kRadius;
    const Eigen::Vector3d p(kRadius * std::sin(w * t), kRadius * (1 - std::cos(w * t)), 0.1 * std::sin(3.0 * t));
    return SE3d(SO3d::rot_z(w * t), p);
  }
  static Eigen::Vector3d body_velocity(double t) {
    const double w = kSpeed / kRadius;
    return Eigen::Vector3d(kSpeed * std::cos(w * t), kSpeed * std::sin(w * t), 0.3 * std::cos(3.0 * t));
  }
  static Eigen::Vector3d body_acceleration(double t) {
    const double w = kSpeed / kRadius;
    return Eigen::Vector3d(-kSpeed * w * std::sin(w * t), kSpeed * w * std::cos(w * t), -0.9 * std::sin(3.0 * t));
  }
  static SE3d T_BC() {
    Eigen::Matrix3d R_BC;
    R_BC << 0, 0, 1, -1, 0, 0, 0, -1, 0;
    return SE3d(SO3d(R_BC), Eigen::Vector3d(0.3, 0.0, 1.5));
  }
  static camera::Pinhole<double> intrinsics() {
    camera::Pinhole<double> K;
    K.fx = K.fy = 721.5377, K.cx = 609.5593, K.cy = 172.854;
    return K;
  }
  static bool visible(const Eigen::Vector3d& P_C, Eigen::Vector2d* pixel) {
    if (P_C.z() < 2.0) return false;
    *pixel = intrinsics().project(P_C);
    return pixel->x() > 5 && pixel->x() < 1237 && pixel->y() > 5 && pixel->y() < 370;
  }

  void generate() {
    std::mt19937 rng(spec_.seed);
    std::normal_distribution<double> n01(0.0, 1.0);
    const int K = spec_.keyframes;
    const imu::ImuNoise<double> noise;
    // Navigation states.
    for (int k = 0; k < K; ++k) {
      const SE3d T = body_pose(kDt * k);
      const auto& q = T.so3().quaternion();
      truth_.poses.push_back({T.translation().x(), T.translation().y(), T.translation().z(), q.x(), q.y(), q.z(), q.w()});
      const Eigen::Vector3d v = body_velocity(kDt * k);
      truth_.speed_biases.push_back({v.x(), v.y(), v.z(), 0, 0, 0, 0, 0, 0});
    }
    // IMU: exact 100 Hz samples, midpoint preintegration between keyframes.
    std::vector<imu::ImuSample<double>> samples;
    for (int i = 0; i <= 100 * (K - 1); ++i) {
      const double t = 0.01 * i;
      imu::ImuSample<double> s;
      s.t = t;
      s.gyro = Eigen::Vector3d(0, 0, kSpeed / kRadius);
      s.acc = body_pose(t).so3().inverse() * (body_acceleration(t) - imu::default_gravity<double>());
      samples.push_back(s);
    }
    for (int k = 0; k + 1 < K; ++k) {
      imu::Preintegration<double> pim(Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(), noise);
      pim.integrate_interval(samples, kDt * k, kDt * (k + 1));
      imu_.emplace_back(imu::ImuFactor<double>(pim));
    }
    // GNSS on the first and last keyframes (1 Hz), 0.5 m horizontal / 1 m vertical noise.
    for (int k : {0, K - 1}) {
      const Eigen::Vector3d sigma(0.5, 0.5, 1.0);
      const Eigen::Vector3d z = body_pose(kDt * k).translation() + sigma.cwiseProduct(Eigen::Vector3d(n01(rng), n01(rng), n01(rng)));
      gnss_.emplace_back(k, GnssResidual(gnss::GnssFactor<double>::from_sigmas(z, sigma)));
    }
    prior_.pose0 = truth_.poses[0];
    prior_.sb0 = truth_.speed_biases[0];
    prior_.inv_sigma << Eigen::Vector3d::Constant(1 / 0.1), Eigen::Vector3d::Constant(1 / 0.01),
        Eigen::Vector3d::Constant(1 / 0.1), Eigen::Vector3d::Constant(1 / 1e-3), Eigen::Vector3d::Constant(1 / 1e-2);

    // Static points on roadside walls; tracks of 2-10 keyframes, ~points_per_frame seen per keyframe.
    std::uniform_real_distribution<double> ahead(8.0, 40.0), side(6.0, 12.0), height(-1.0, 4.0), unit(0.0, 1.0);
    std::uniform_int_distribution<int> track_length(2, 10);
    std::vector<int> seen(K, 0);
    for (int k = 0; k < K; ++k) {
      int attempts = 0;
      while (seen[k] < spec_.points_per_frame && attempts++ < 100 * spec_.points_per_frame) {
        const Eigen::Vector3d P_B(ahead(rng), (unit(rng) < 0.5 ? -1 : 1) * side(rng), height(rng));
        const Eigen::Vector3d P_N = body_pose(kDt * k) * P_B;
        const int last = std::min(K - 1, k + track_length(rng) - 1);
        std::vector<std::pair<int, Eigen::Vector2d>> track;
        for (int f = k; f <= last; ++f) {
          Eigen::Vector2d pixel;
          if (!visible((body_pose(kDt * f) * T_BC()).inverse() * P_N, &pixel)) break;
          track.emplace_back(f, pixel);
        }
        if (track.size() < 2) continue;
        const int id = int(truth_.points.size());
        truth_.points.push_back({P_N.x(), P_N.y(), P_N.z()});
        for (const auto& [f, pixel] : track) {
          const Eigen::Vector2d z = pixel + spec_.pixel_sigma * Eigen::Vector2d(n01(rng), n01(rng));
          static_obs_.push_back({f, id, camera::ReprojectionFactor<double>(intrinsics(), T_BC(), z, spec_.pixel_sigma)});
          ++seen[f];
        }
      }
    }
    // Objects: a lead car, an oncoming car, a parked van (Pose4 [x, y, z, yaw], velocity [v_yaw, v]).
    struct ObjectMotion {
      Eigen::Vector3d p0, v;
      Eigen::Vector3d half_size;
    };
    const std::vector<ObjectMotion> motions = {{{18, 0.5, 0.8}, {8.5, 0.6, 0}, {2.2, 0.9, 0.8}},
                                               {{34, -3.5, 0.8}, {-9, 0.2, 0}, {2.3, 0.9, 0.75}},
                                               {{14, 5.0, 1.0}, {0, 0, 0}, {2.5, 1.0, 1.0}}};
    const object::KinematicFactor<double> kinematic(kDt, 0.05, 0.01);
    kinematic_ = kinematic;
    for (int o = 0; o < spec_.objects; ++o) {
      const ObjectMotion& m = motions[o % motions.size()];
      const double yaw = m.v.norm() > 0 ? std::atan2(m.v.y(), m.v.x()) : 0.3;
      for (int k = 0; k < K; ++k) {
        const Eigen::Vector3d p = m.p0 + m.v * (kDt * k);
        truth_.object_poses.push_back({p.x(), p.y(), p.z(), yaw});
        truth_.object_velocities.push_back({0.0, m.v.x(), m.v.y(), m.v.z()});
      }
      truth_.scales.push_back({1.0});
      std::uniform_real_distribution<double> box(-1.0, 1.0);
      for (int j = 0; j < spec_.points_per_object; ++j) {
        const Eigen::Vector3d P_O = m.half_size.cwiseProduct(Eigen::Vector3d(box(rng), box(rng), box(rng)));
        truth_.object_points.push_back({P_O.x(), P_O.y(), P_O.z()});
        for (int k = 0; k < K; ++k) {
          const auto& x = truth_.object_poses[o * K + k];
          const Eigen::Vector3d P_N = Pose4d(Eigen::Vector3d(x[0], x[1], x[2]), x[3]) * P_O;
          Eigen::Vector2d pixel;
          if (!visible((body_pose(kDt * k) * T_BC()).inverse() * P_N, &pixel)) continue;
          const Eigen::Vector2d z = pixel + spec_.pixel_sigma * Eigen::Vector2d(n01(rng), n01(rng));
          object_obs_.push_back({k, o, j, object::ObjectFeatureFactor<double>(intrinsics(), T_BC(), z, spec_.pixel_sigma)});
        }
      }
    }
    dynamics_ = object::DynamicsFactor<double>(Eigen::Vector4d(1 / 0.05, 1 / 0.3, 1 / 0.3, 1 / 0.1));

    // Initial values as a window's start has them: the first state perturbed within its prior, the
    // others dead-reckoned from it with the IMU, points and objects perturbed as triangulation leaves them.
    initial_ = truth_;
    {
      auto& pose = initial_.poses[0];
      const Eigen::Matrix<double, 6, 1> d =
          (Eigen::Matrix<double, 6, 1>() << 0.1 * n01(rng), 0.1 * n01(rng), 0.1 * n01(rng), 0.01 * n01(rng),
           0.01 * n01(rng), 0.01 * n01(rng)).finished();
      solver::PoseManifold::plus(truth_.poses[0].data(), d.data(), pose.data());
      for (int i = 0; i < 3; ++i) initial_.speed_biases[0][i] += 0.1 * n01(rng);
    }
    for (int k = 0; k + 1 < K; ++k) {
      std::array<double, 16> ambient;
      std::copy(initial_.poses[k].begin(), initial_.poses[k].end(), ambient.begin());
      std::copy(initial_.speed_biases[k].begin(), initial_.speed_biases[k].end(), ambient.begin() + 7);
      const NavState<double> next = imu_[k].inner().preintegration().predict(NavState<double>::from_ambient(ambient.data()));
      next.to_ambient(ambient.data());
      std::copy(ambient.begin(), ambient.begin() + 7, initial_.poses[k + 1].begin());
      std::copy(ambient.begin() + 7, ambient.end(), initial_.speed_biases[k + 1].begin());
    }
    for (auto& X : initial_.points) {
      for (double& c : X) c += 0.3 * n01(rng);
    }
    for (auto& x : initial_.object_poses) {
      for (int i = 0; i < 3; ++i) x[i] += 0.3 * n01(rng);
      x[3] += 0.05 * n01(rng);
    }
    for (auto& v : initial_.object_velocities) {
      for (int i = 1; i < 4; ++i) v[i] += 0.5 * n01(rng);
    }
    for (auto& s : initial_.scales) s[0] = 1.1;
    for (int o = 0; o < spec_.objects; ++o) {
      ObjectPosePrior prior;
      prior.x0 = Eigen::Map<const Eigen::Vector4d>(initial_.object_poses[o * K].data());
      prior.inv_sigma = Eigen::Vector4d(1 / 0.5, 1 / 0.5, 1 / 0.5, 1 / 0.1);
      object_priors_.push_back(prior);
    }
    for (auto& X : initial_.object_points) {
      for (double& c : X) c += 0.1 * n01(rng);
    }
  }

  WindowSpec spec_;
  State truth_, initial_;
  StatePrior prior_;
  std::vector<ImuResidual> imu_;
  std::vector<std::pair<int, GnssResidual>> gnss_;
  std::vector<StaticObservation> static_obs_;
  std::vector<ObjectObservation> object_obs_;
  object::KinematicFactor<double> kinematic_{0.1, 0.05, 0.01};
  object::DynamicsFactor<double> dynamics_{Eigen::Vector4d::Ones()};
  object::ScalePriorFactor<double> scale_prior_{0.1};
  std::vector<ObjectPosePrior> object_priors_;
};

// Sink that builds a DynaVIG problem.
struct SolverSink {
  solver::Problem<double>& problem;
  template <typename Manifold>
  void block(double* values) {
    problem.add_parameter_block<Manifold>(values);
  }
  void eliminate(double* values) { problem.set_eliminated(problem.block_id(values)); }
  template <typename R, std::size_t K>
  void residual(const R& r, const std::array<double*, K>& blocks) {
    std::array<int, K> ids;
    for (std::size_t k = 0; k < K; ++k) ids[k] = problem.block_id(blocks[k]);
    problem.add_residual(r, ids);
  }
};

}  // namespace dynavig::test
