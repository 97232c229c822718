#pragma once
// A VIW window (io/viw.hpp) as a solver problem built from the project's own factors, with the file's
// conventions (../shared/data/windows/README.md §3) expressed as options of those factors:
//   reprojection (§3.1)  camera::ReprojectionFactor on [pose, landmark], pixel units, sigma_px;
//   GNSS (§3.2)          gnss::GnssFactor, isotropic sigma, no lever arm;
//   prior (§3.3)         imu::NavStatePrior (the decoupled "Ceres" form; GTSAM's SE(3)-log form as an option);
//   IMU (§3.4) + bias random walk (§3.5)   imu::ImuFactor, whose 15 x 15 covariance is block-diagonal
//                        between the preintegrated [R, v, p] part and the random walk, so its cost is
//                        exactly the sum of the two terms; the preintegration uses
//                        IntegrationScheme::kSampleHold with the file's sample_period (each sample held
//                        for exactly h, the samples with t_k < t < t_k+1) and integration_sigma, linearised
//                        at the INITIAL bias of keyframe k.
// Every factor on navigation states is wrapped in SplitNavState, so each keyframe is a pose block (7/6,
// PoseManifold) and a speed-bias block (9/9), and landmarks (3/3) are eliminated by the Schur complement.
//
// The builder owns the parameter memory (states as 16-value [p, q, v, bg, ba] arrays whose first 7 values
// are the pose block and last 9 the speed-bias block; landmarks as 3) and keeps its own copies of the
// factors to split the cost by term.

#include <array>
#include <cmath>
#include <vector>

#include "dynavig/camera/reprojection_factor.hpp"
#include "dynavig/gnss/gnss_factor.hpp"
#include "dynavig/imu/imu_factor.hpp"
#include "dynavig/imu/nav_state_prior.hpp"
#include "dynavig/imu/preintegration.hpp"
#include "dynavig/imu/split_nav_state.hpp"
#include "dynavig/io/viw.hpp"
#include "dynavig/solver/problem.hpp"

namespace dynavig::system {

// The cost 0.5 |r|^2 split by the file's terms (names as in its `term_truth Ceres` records).
struct ViwCostTerms {
  double reprojection = 0;  // Reprojection
  double gnss = 0;          // Gnss
  double imu = 0;           // Imu (§3.4)
  double bias_walk = 0;     // BiasWalk (§3.5)
  double prior = 0;         // Prior
  bool ok = true;           // false if a residual could not be evaluated (e.g. a point behind a camera)
  double total() const { return reprojection + gnss + imu + bias_walk + prior; }
};

struct ViwProblemOptions {
  bool eliminate_landmarks = true;  // Schur complement on the landmarks
  double min_depth = 1e-3;          // reprojection: depth below which evaluate fails
  // The prior's form: the file's "Ceres" costs use kDecoupled; kSe3Log is GTSAM's PriorFactor<Pose3>.
  imu::PriorForm prior_form = imu::PriorForm::kDecoupled;
};

class ViwProblem {
 public:
  using Reprojection = camera::ReprojectionFactor<double>;
  using Gnss = imu::SplitNavState<gnss::GnssFactor<double>>;
  using Imu = imu::SplitNavState<imu::ImuFactor<double>>;
  using Prior = imu::SplitNavState<imu::NavStatePrior<double>>;
  using Vector3 = Eigen::Vector3d;

  explicit ViwProblem(const io::ViwWindow& window, const ViwProblemOptions& options = ViwProblemOptions())
      : window_(window), options_(options) {
    states_ = window.initial;
    landmarks_ = window.landmarks_initial;
    make_factors();
    build();
  }
  ViwProblem(const ViwProblem&) = delete;
  ViwProblem& operator=(const ViwProblem&) = delete;

  // Parameter values: INITIAL or TRUTH (the factors do not depend on them: the preintegration is always
  // linearised at the INITIAL biases, as the file specifies).
  void set_initial() { states_assign(window_.initial, window_.landmarks_initial); }
  void set_truth() { states_assign(window_.truth, window_.landmarks_truth); }

  solver::Problem<double>& problem() { return problem_; }
  const std::vector<io::ViwState>& states() const { return states_; }
  const std::vector<std::array<double, 3>>& landmarks() const { return landmarks_; }
  const io::ViwWindow& window() const { return window_; }

  // The cost at the current values, term by term.
  ViwCostTerms cost_terms() const {
    ViwCostTerms terms;
    for (std::size_t i = 0; i < reprojection_.size(); ++i) {
      const io::ViwObservation& o = window_.observations[i];
      const double* blocks[2] = {states_[o.keyframe].data(), landmarks_[o.landmark].data()};
      Eigen::Vector2d r = Eigen::Vector2d::Zero();
      terms.ok = reprojection_[i].evaluate(blocks, r.data(), nullptr) && terms.ok;
      terms.reprojection += 0.5 * r.squaredNorm();
    }
    for (std::size_t i = 0; i < gnss_.size(); ++i) {
      const int k = window_.gnss[i].keyframe;
      const double* blocks[2] = {states_[k].data(), states_[k].data() + 7};
      Vector3 r = Vector3::Zero();
      terms.ok = gnss_[i].evaluate(blocks, r.data(), nullptr) && terms.ok;
      terms.gnss += 0.5 * r.squaredNorm();
    }
    for (std::size_t k = 0; k < imu_.size(); ++k) {
      const double* blocks[4] = {states_[k].data(), states_[k].data() + 7, states_[k + 1].data(),
                                 states_[k + 1].data() + 7};
      Eigen::Matrix<double, 15, 1> r = Eigen::Matrix<double, 15, 1>::Zero();
      terms.ok = imu_[k].evaluate(blocks, r.data(), nullptr) && terms.ok;
      // The whitening L^-1 is block-diagonal like the covariance: rows [p, R, v] and [bg, ba] separate.
      terms.imu += 0.5 * r.head<9>().squaredNorm();
      terms.bias_walk += 0.5 * r.tail<6>().squaredNorm();
    }
    {
      const int k = window_.prior_keyframe;
      const double* blocks[2] = {states_[k].data(), states_[k].data() + 7};
      Eigen::Matrix<double, 15, 1> r = Eigen::Matrix<double, 15, 1>::Zero();
      terms.ok = prior_.front().evaluate(blocks, r.data(), nullptr) && terms.ok;
      terms.prior += 0.5 * r.squaredNorm();
    }
    return terms;
  }

 private:
  void states_assign(const std::vector<io::ViwState>& s, const std::vector<std::array<double, 3>>& l) {
    // In place: the problem holds pointers into this memory.
    for (std::size_t k = 0; k < s.size(); ++k) states_[k] = s[k];
    for (std::size_t j = 0; j < l.size(); ++j) landmarks_[j] = l[j];
  }

  void make_factors() {
    const io::ViwWindow& w = window_;
    camera::Pinhole<double> K;
    K.fx = w.camera.fx, K.fy = w.camera.fy, K.cx = w.camera.cx, K.cy = w.camera.cy;
    const SE3<double> T_BC(SO3<double>(Eigen::Quaterniond(w.T_BC[6], w.T_BC[3], w.T_BC[4], w.T_BC[5])),
                           Vector3(w.T_BC[0], w.T_BC[1], w.T_BC[2]));
    for (const io::ViwObservation& o : w.observations) {
      reprojection_.emplace_back(K, T_BC, Eigen::Vector2d(o.u, o.v), o.sigma, options_.min_depth);
    }
    for (const io::ViwGnss& fix : w.gnss) {
      gnss_.emplace_back(gnss::GnssFactor<double>::from_sigmas(
          Vector3(fix.position[0], fix.position[1], fix.position[2]), Vector3::Constant(fix.sigma)));
    }
    imu::ImuNoise<double> noise;
    noise.gyro_noise = w.gyro_noise;
    noise.accel_noise = w.accel_noise;
    noise.gyro_bias_walk = w.gyro_bias_walk;
    noise.accel_bias_walk = w.accel_bias_walk;
    imu::PreintegrationOptions<double> pim_options;
    pim_options.scheme = imu::IntegrationScheme::kSampleHold;
    pim_options.sample_period = w.sample_period;
    pim_options.integration_sigma = w.integration_sigma;
    std::vector<imu::ImuSample<double>> samples;
    for (const io::ViwImuSample& s : w.imu) {
      samples.push_back({s.t, Vector3(s.gyro[0], s.gyro[1], s.gyro[2]), Vector3(s.acc[0], s.acc[1], s.acc[2])});
    }
    const Vector3 gravity(w.gravity[0], w.gravity[1], w.gravity[2]);
    for (int k = 0; k + 1 < w.num_keyframes(); ++k) {
      const NavState<double> lin = NavState<double>::from_ambient(w.initial[k].data());
      imu::Preintegration<double> pim(lin.bg, lin.ba, noise, pim_options);
      integrated_.push_back(pim.integrate_interval(samples, w.keyframe_times[k], w.keyframe_times[k + 1]));
      imu_.emplace_back(imu::ImuFactor<double>(pim, gravity));
    }
    Eigen::Matrix<double, 15, 1> sigma;
    for (int i = 0; i < 15; ++i) sigma(i) = w.prior_sigma[i];
    prior_.emplace_back(
        imu::NavStatePrior<double>(NavState<double>::from_ambient(w.prior_mean.data()), sigma, options_.prior_form));
  }

  void build() {
    std::vector<int> pose(states_.size()), speed_bias(states_.size()), point(landmarks_.size());
    for (std::size_t k = 0; k < states_.size(); ++k) {
      pose[k] = problem_.add_parameter_block<solver::PoseManifold>(states_[k].data());
      speed_bias[k] = problem_.add_parameter_block<solver::Euclidean<9>>(states_[k].data() + 7);
    }
    for (std::size_t j = 0; j < landmarks_.size(); ++j) {
      point[j] = problem_.add_parameter_block<solver::Euclidean<3>>(landmarks_[j].data());
      if (options_.eliminate_landmarks) problem_.set_eliminated(point[j]);
    }
    for (std::size_t i = 0; i < reprojection_.size(); ++i) {
      const io::ViwObservation& o = window_.observations[i];
      problem_.add_residual(reprojection_[i], {pose[o.keyframe], point[o.landmark]});
    }
    for (std::size_t i = 0; i < gnss_.size(); ++i) {
      const int k = window_.gnss[i].keyframe;
      problem_.add_residual(gnss_[i], {pose[k], speed_bias[k]});
    }
    for (std::size_t k = 0; k < imu_.size(); ++k) {
      problem_.add_residual(imu_[k], {pose[k], speed_bias[k], pose[k + 1], speed_bias[k + 1]});
    }
    const int k = window_.prior_keyframe;
    problem_.add_residual(prior_.front(), {pose[k], speed_bias[k]});
  }

 public:
  // Whether every IMU interval had samples (false: that factor carries no information).
  const std::vector<bool>& imu_integrated() const { return integrated_; }
  const std::vector<Reprojection>& reprojection_factors() const { return reprojection_; }
  const std::vector<Gnss>& gnss_factors() const { return gnss_; }
  const std::vector<Imu>& imu_factors() const { return imu_; }
  const Prior& prior_factor() const { return prior_.front(); }

 private:
  const io::ViwWindow& window_;
  ViwProblemOptions options_;
  std::vector<io::ViwState> states_;
  std::vector<std::array<double, 3>> landmarks_;
  std::vector<Reprojection> reprojection_;
  std::vector<Gnss> gnss_;
  std::vector<Imu> imu_;
  std::vector<Prior> prior_;
  std::vector<bool> integrated_;
  solver::Problem<double> problem_;
};

}  // namespace dynavig::system
