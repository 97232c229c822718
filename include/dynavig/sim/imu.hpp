#pragma once
// IMU synthesis from the analytic ego trajectory, with white noise, bias random walks and, where asked,
// KITTI-like bad stretches.
//
// Measurement model (continuous-time densities, discretised at dt as in Kalibr's IMU noise model and
// Forster et al. 2017 sec. IV): gyro = omega_B + b_g + n_g, accel = f_B + b_a + n_a,
//   n ~ N(0, sigma^2 / dt) per axis (sigma: noise density), b_{k+1} = b_k + sigma_b sqrt(dt) w_k.
//
// Default densities: typical tactical-grade figures of the class of KITTI's OXTS RT3003 (a MEMS unit with
// GNSS aiding), not a datasheet of that unit:
//   gyro angular random walk 0.2 deg/sqrt(h)  -> 0.2 * pi/180 / 60 = 5.8e-5 rad/s/sqrt(Hz),
//   accel velocity random walk 0.03 m/s/sqrt(h) -> 0.03 / 60         = 5.0e-4 m/s^2/sqrt(Hz),
//   gyro bias instability 2 deg/h (9.7e-6 rad/s), accel bias instability 50 ug (4.9e-4 m/s^2);
//   the bias random walks are set so that they reach these instabilities after ~1000 s:
//   sigma_bg = 9.7e-6 / sqrt(1000) = 3.1e-7 rad/s^2/sqrt(Hz), sigma_ba = 4.9e-4 / sqrt(1000) = 1.5e-5
//   m/s^3/sqrt(Hz); turn-on biases are drawn with the instabilities as standard deviations.
//
// Bad stretches (DESIGN §6, issue 5): KITTI raw extracts hold short glitches within ~0.1 s: duplicated
// records, time-stamp errors (drive 0042 of 2011_10_03 has a step of -0.050 s) and gaps (0.070 s there).
// inject_bad_stretches() makes them, one of each kind in turn, at random places away from the ends:
//   Duplicate: records k+1 .. k+n (n = 2..5) are replaced by copies of record k, time stamp included;
//   TimeStep:  record k's time stamp is moved back by 0.02..0.05 s (its data are the true ones);
//   Gap:       records k .. k+n-1 (n = 3..7) are missing.

#include "dynavig/sim/trajectory.hpp"

#include <Eigen/Core>

#include <cmath>
#include <cstdint>
#include <random>
#include <vector>

namespace dynavig::sim {

struct ImuNoise {
  double gyro_noise_density = 5.8e-5;    // rad/s/sqrt(Hz)
  double accel_noise_density = 5.0e-4;   // m/s^2/sqrt(Hz)
  double gyro_bias_random_walk = 3.1e-7;   // rad/s^2/sqrt(Hz)
  double accel_bias_random_walk = 1.5e-5;  // m/s^3/sqrt(Hz)
  double gyro_bias_initial = 9.7e-6;     // rad/s, standard deviation of the turn-on bias
  double accel_bias_initial = 4.9e-4;    // m/s^2

  static ImuNoise none() { return ImuNoise{0, 0, 0, 0, 0, 0}; }
};

struct ImuRecord {
  double t = 0.0;          // time stamp as written
  EgoState truth;          // ground-truth state at the true sample time
  Eigen::Vector3d gyro;    // measured angular rate, body frame
  Eigen::Vector3d accel;   // measured specific force, body frame
  Eigen::Vector3d bg, ba;  // true biases
};

// Standard normal deviates from a 64-bit Mersenne twister by Box-Muller: the same on every platform
// (std::normal_distribution is implementation-defined).
class Gaussian {
 public:
  explicit Gaussian(std::uint64_t seed) : rng_(seed) {}
  double operator()() {
    if (have_) {
      have_ = false;
      return spare_;
    }
    double u1 = 0.0;
    do u1 = static_cast<double>(rng_() >> 11) * 0x1.0p-53; while (u1 <= 0.0);
    const double u2 = static_cast<double>(rng_() >> 11) * 0x1.0p-53;
    const double r = std::sqrt(-2.0 * std::log(u1));
    spare_ = r * std::sin(2.0 * kPi * u2);
    have_ = true;
    return r * std::cos(2.0 * kPi * u2);
  }
  Eigen::Vector3d vec3() {
    const double a = (*this)(), b = (*this)(), c = (*this)();
    return Eigen::Vector3d(a, b, c);
  }
  std::mt19937_64& engine() { return rng_; }

 private:
  std::mt19937_64 rng_;
  bool have_ = false;
  double spare_ = 0.0;
};

// Samples at t_k = t0 + k dt, k = 0 .. n-1, of any trajectory with `EgoState state(double t)`.
template <typename Trajectory>
std::vector<ImuRecord> synthesize_imu(const Trajectory& ego, double t0, int n, double dt,
                                             const ImuNoise& noise, std::uint64_t seed) {
  Gaussian g(seed);
  std::vector<ImuRecord> out(static_cast<std::size_t>(n));
  Eigen::Vector3d bg = noise.gyro_bias_initial * g.vec3(), ba = noise.accel_bias_initial * g.vec3();
  const double sq = std::sqrt(dt);
  for (int k = 0; k < n; ++k) {
    ImuRecord& r = out[static_cast<std::size_t>(k)];
    r.t = t0 + k * dt;
    r.truth = ego.state(r.t);
    r.bg = bg, r.ba = ba;
    r.gyro = r.truth.omega_B + bg + (noise.gyro_noise_density / sq) * g.vec3();
    r.accel = r.truth.f_B + ba + (noise.accel_noise_density / sq) * g.vec3();
    bg += noise.gyro_bias_random_walk * sq * g.vec3();
    ba += noise.accel_bias_random_walk * sq * g.vec3();
  }
  return out;
}

struct BadStretch {
  enum Kind { Duplicate, TimeStep, Gap } kind = Duplicate;
  int first = 0;  // index of the first affected record in the clean stream
  int count = 0;  // records affected
  double time_error = 0.0;  // TimeStep: seconds added to the time stamp (negative)
};

inline const char* bad_stretch_name(BadStretch::Kind k) {
  switch (k) {
    case BadStretch::Duplicate: return "duplicate";
    case BadStretch::TimeStep: return "time-step";
    case BadStretch::Gap: return "gap";
  }
  return "?";
}

// Plans `how_many` stretches, non-overlapping and at least 1 s from the ends and from each other.
inline std::vector<BadStretch> plan_bad_stretches(int records, int how_many, std::uint64_t seed) {
  std::vector<BadStretch> out;
  if (records < 400 || how_many <= 0) return out;
  std::mt19937_64 rng(seed ^ 0xBAD5EEDull);
  const int slot = (records - 200) / how_many;
  if (slot < 110) return out;
  for (int i = 0; i < how_many; ++i) {
    BadStretch b;
    b.kind = static_cast<BadStretch::Kind>(i % 3);
    b.first = 100 + i * slot + static_cast<int>(rng() % static_cast<std::uint64_t>(slot - 100));
    switch (b.kind) {
      case BadStretch::Duplicate: b.count = 2 + static_cast<int>(rng() % 4); break;
      case BadStretch::TimeStep:
        b.count = 1;
        b.time_error = -0.02 - 0.03 * static_cast<double>(rng() % 1000) / 999.0;
        break;
      case BadStretch::Gap: b.count = 3 + static_cast<int>(rng() % 5); break;
    }
    out.push_back(b);
  }
  return out;
}

// Applies the stretches to a clean stream: the records as a raw extract would hold them.
inline std::vector<ImuRecord> apply_bad_stretches(const std::vector<ImuRecord>& clean,
                                                  const std::vector<BadStretch>& stretches) {
  std::vector<ImuRecord> rec = clean;
  std::vector<bool> drop(rec.size(), false);
  for (const BadStretch& b : stretches) {
    switch (b.kind) {
      case BadStretch::Duplicate:
        for (int k = 1; k <= b.count; ++k) rec[static_cast<std::size_t>(b.first + k)] = clean[static_cast<std::size_t>(b.first)];
        break;
      case BadStretch::TimeStep: rec[static_cast<std::size_t>(b.first)].t += b.time_error; break;
      case BadStretch::Gap:
        for (int k = 0; k < b.count; ++k) drop[static_cast<std::size_t>(b.first + k)] = true;
        break;
    }
  }
  std::vector<ImuRecord> out;
  out.reserve(rec.size());
  for (std::size_t i = 0; i < rec.size(); ++i)
    if (!drop[i]) out.push_back(rec[i]);
  return out;
}

}  // namespace dynavig::sim
