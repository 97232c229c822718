#pragma once
// Zero-velocity update (ZUPT) for a standing vehicle: the factor and the IMU half of the standstill test.
//
// Factor: r = v_N / sigma on the navigation state (tangent [dp, dphi, dv, dbg, dba], v <- v + dv, DESIGN §3),
//   d r / d dv = I / sigma, zero for the other components.
// No rotation factor goes with it: between two standing keyframes the IMU factor already holds the relative
// rotation to sigma_g sqrt(dt) (1.7e-4 rad over 1 s with the default noise), which a no-rotation prior would
// not tighten.
//
// IMU test (the SHOE detector of Skog et al., "Zero-velocity detection - an algorithm evaluation", IEEE TBME
// 2010, eq. 9), normalised by its degrees of freedom so that it is ~1 at rest under the noise model:
//   T = 1 / (6 N) sum_k ( |a_k - g a_mean / |a_mean||^2 / s_a^2 + |w_k|^2 / s_w^2 ),
// with s_a, s_w the per-sample standard deviations of the white noise (density / sqrt(dt)) and g the
// gravity magnitude. At rest N 6 T is chi-square with ~6N degrees of freedom (standard deviation of T:
// sqrt(2 / (6N)), 0.06 for 1 s at 100 Hz). A vehicle at constant velocity on a straight road gives the same
// samples as a standing one, so this test alone cannot tell them apart: the estimator also asks vision.
// Satisfies the solver's residual concept (one block, ambient 16, tangent 15) without including it.

#include <Eigen/Core>

#include <array>
#include <cmath>
#include <optional>

#include "dynavig/imu/imu_types.hpp"
#include "dynavig/imu/nav_state.hpp"

namespace dynavig::imu {

template <typename Scalar_>
class ZeroVelocityFactor {
 public:
  using Scalar = Scalar_;
  static constexpr int kNumResiduals = 3;
  static constexpr std::array<int, 1> kAmbientSizes = {16};
  static constexpr std::array<int, 1> kTangentSizes = {15};
  using Vector3 = Eigen::Matrix<Scalar, 3, 1>;
  using Matrix3x15 = Eigen::Matrix<Scalar, 3, 15>;
  using State = NavState<Scalar>;

  // sigma: m/s per axis, > 0 (the factor refuses to evaluate otherwise).
  explicit ZeroVelocityFactor(Scalar sigma) : inv_sigma_(sigma > Scalar(0) ? Scalar(1) / sigma : Scalar(0)) {}

  bool valid() const { return inv_sigma_ > Scalar(0) && std::isfinite(inv_sigma_); }

  bool evaluate(const State& x, Vector3* r, Matrix3x15* J = nullptr) const {
    if (!valid()) return false;
    if (r) *r = inv_sigma_ * x.v;
    if (J) {
      J->setZero();
      J->template block<3, 3>(0, State::kV).diagonal().setConstant(inv_sigma_);
    }
    return true;
  }

  bool evaluate(const Scalar* const* blocks, Scalar* residual, Scalar* const* jacobians) const {
    return evaluate_state<kNumResiduals>(*this, blocks, residual, jacobians);
  }

 private:
  Scalar inv_sigma_;
};

// The SHOE statistic T above over the samples with t in (t0, t1]; nullopt with fewer than `min_samples`
// or non-finite samples. `samples` is any range of ImuSample<Scalar> in time order.
template <typename Scalar, typename Samples>
std::optional<Scalar> standstill_statistic(const Samples& samples, double t0, double t1, const ImuNoise<Scalar>& noise,
                                           Scalar gravity_norm, int min_samples = 10) {
  using Vector3 = Eigen::Matrix<Scalar, 3, 1>;
  Vector3 acc_sum = Vector3::Zero();
  double first_t = 0, last_t = 0;  // times are double whatever the Scalar (imu_types.hpp)
  int n = 0;
  for (const auto& s : samples) {
    if (!(s.t > t0) || s.t > t1) continue;
    if (!s.acc.allFinite() || !s.gyro.allFinite()) return std::nullopt;
    if (n == 0) first_t = s.t;
    last_t = s.t;
    acc_sum += s.acc;
    ++n;
  }
  if (n < min_samples || n < 2 || !(last_t > first_t)) return std::nullopt;
  const Scalar dt = Scalar((last_t - first_t) / double(n - 1));
  const Scalar var_a = noise.accel_noise * noise.accel_noise / dt, var_w = noise.gyro_noise * noise.gyro_noise / dt;
  if (!(var_a > Scalar(0)) || !(var_w > Scalar(0)) || !(acc_sum.norm() > Scalar(0))) return std::nullopt;
  const Vector3 g_B = gravity_norm * acc_sum.normalized();
  Scalar sum(0);
  for (const auto& s : samples) {
    if (!(s.t > t0) || s.t > t1) continue;
    sum += (s.acc - g_B).squaredNorm() / var_a + s.gyro.squaredNorm() / var_w;
  }
  return sum / Scalar(6 * n);
}

}  // namespace dynavig::imu
