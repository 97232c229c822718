#pragma once
// Strapdown mechanisation in the local-level frame N (flat, non-rotating Earth, constant gravity: the
// approximations DESIGN §3 makes; Earth rate 7.3e-5 rad/s is below a MEMS gyro's bias and is ignored).
// Midpoint scheme, the same as Preintegration's kMidpoint, applied to the state directly:
//   R1 = R0 Exp(((w0 + w1)/2 - bg) dt),  a_N = 1/2 (R0 (a0 - ba) + R1 (a1 - ba)) + g,
//   p1 = p0 + v0 dt + 1/2 a_N dt^2,  v1 = v0 + a_N dt;  biases are held.
// For a whole inter-frame interval Preintegration::predict gives the same prediction (up to rounding) from
// the preintegrated deltas; this one is for sample-rate propagation (e.g. an output at 100 Hz).

#include <Eigen/Core>

#include <iterator>

#include "dynavig/imu/imu_types.hpp"
#include "dynavig/imu/nav_state.hpp"

namespace dynavig::imu {

template <typename Scalar>
NavState<Scalar> strapdown_step(const NavState<Scalar>& x, const ImuSample<Scalar>& s0, const ImuSample<Scalar>& s1,
                                const Eigen::Matrix<Scalar, 3, 1>& gravity = default_gravity<Scalar>()) {
  const Scalar dt = Scalar(s1.t - s0.t);
  NavState<Scalar> out = x;
  if (!(dt > Scalar(0))) return out;
  const Eigen::Matrix<Scalar, 3, 1> w = Scalar(0.5) * (s0.gyro + s1.gyro) - x.bg;
  out.R = x.R * SO3<Scalar>::exp(w * dt);
  const Eigen::Matrix<Scalar, 3, 1> a_N =
      Scalar(0.5) * (x.R * (s0.acc - x.ba) + out.R * (s1.acc - x.ba)) + gravity;
  out.p = x.p + x.v * dt + Scalar(0.5) * a_N * dt * dt;
  out.v = x.v + a_N * dt;
  return out;
}

// Propagates x (valid at samples.front().t) through every consecutive pair of a time-ordered range.
template <typename Scalar, typename SampleRange>
NavState<Scalar> strapdown(const NavState<Scalar>& x, const SampleRange& samples,
                           const Eigen::Matrix<Scalar, 3, 1>& gravity = default_gravity<Scalar>()) {
  NavState<Scalar> out = x;
  auto it = std::begin(samples);
  const auto end = std::end(samples);
  if (it == end) return out;
  auto prev = it;
  for (++it; it != end; prev = it, ++it) out = strapdown_step(out, *prev, *it, gravity);
  return out;
}

}  // namespace dynavig::imu
