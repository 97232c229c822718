#pragma once
// GNSS fixes simulated from a ground-truth antenna trajectory (DESIGN §1, §4: the paper simulates 1 Hz GNSS
// with Gaussian noise from ground truth). Defaults and why (docs/imu_gnss.md):
// * rate 1 Hz, as in the paper;
// * sigma 0.5 m east/north and 1.0 m up: a code-phase receiver with SBAS/DGNSS-level corrections, whose
//   vertical error is typically 1.5-2x the horizontal (VDOP > HDOP, since all satellites are above the
//   horizon); the window files (windows/README.md §3.2) use 0.5 m isotropic, which the options reproduce;
// * independent noise per fix (no multipath correlation), fixed seed 1, no outages unless configured.
// The noise is Box-Muller on std::mt19937_64 (fully specified by the standard), not
// std::normal_distribution (implementation-defined), so a seed gives the same fixes with every library.

#include <Eigen/Core>

#include <cmath>
#include <cstdint>
#include <random>
#include <string>
#include <utility>
#include <vector>

#include "dynavig/io/result.hpp"

namespace dynavig::io {

struct GnssSimOptions {
  double rate = 1.0;               // Hz
  double sigma_horizontal = 0.5;   // m, east and north
  double sigma_vertical = 1.0;     // m, up
  std::uint64_t seed = 1;
  std::vector<std::pair<double, double>> outages;  // [begin, end) intervals without fixes, s
  double t_first = NAN;            // time of the first fix; NaN = the first truth time
};

struct GnssFix {
  double t = 0.0;
  Eigen::Vector3d p = Eigen::Vector3d::Zero();      // antenna position in N (ENU), m
  Eigen::Vector3d sigma = Eigen::Vector3d::Zero();  // 1-sigma per axis, m
};

// Portable standard normal from a mt19937_64 (Box-Muller; both outputs used).
class PortableNormal {
 public:
  explicit PortableNormal(std::uint64_t seed) : rng_(seed) {}
  double operator()() {
    if (has_spare_) {
      has_spare_ = false;
      return spare_;
    }
    // u1 in (0, 1], u2 in [0, 1) from 53-bit integers.
    const double u1 = (double(rng_() >> 11) + 1.0) * (1.0 / 9007199254740992.0);
    const double u2 = double(rng_() >> 11) * (1.0 / 9007199254740992.0);
    const double r = std::sqrt(-2.0 * std::log(u1));
    spare_ = r * std::sin(2.0 * M_PI * u2);
    has_spare_ = true;
    return r * std::cos(2.0 * M_PI * u2);
  }

 private:
  std::mt19937_64 rng_;
  double spare_ = 0.0;
  bool has_spare_ = false;
};

// times (strictly increasing, s) and antenna positions in N; fixes at t_first + k / rate inside the
// trajectory, truth linearly interpolated, none inside an outage.
inline Result<std::vector<GnssFix>> simulate_gnss(const std::vector<double>& times, const std::vector<Eigen::Vector3d>& p_N,
                                                  const GnssSimOptions& opt = GnssSimOptions()) {
  using R = Result<std::vector<GnssFix>>;
  if (times.size() != p_N.size() || times.size() < 2) return R::failure("gnss simulation: need >= 2 truth samples, one time each");
  for (std::size_t k = 1; k < times.size(); ++k)
    if (!(times[k] > times[k - 1]))
      return R::failure("gnss simulation: truth times not strictly increasing at sample " + std::to_string(k));
  if (!(opt.rate > 0) || !(opt.sigma_horizontal >= 0) || !(opt.sigma_vertical >= 0))
    return R::failure("gnss simulation: rate must be > 0 and sigmas >= 0");
  PortableNormal normal(opt.seed);
  const double t0 = std::isnan(opt.t_first) ? times.front() : opt.t_first;
  const Eigen::Vector3d sigma(opt.sigma_horizontal, opt.sigma_horizontal, opt.sigma_vertical);
  std::vector<GnssFix> out;
  std::size_t seg = 0;
  for (long k = 0;; ++k) {
    const double t = t0 + double(k) / opt.rate;
    if (t > times.back()) break;
    if (t < times.front()) continue;
    // Draw the noise for every epoch, outage or not, so an outage does not shift the later fixes' noise.
    const Eigen::Vector3d n(normal(), normal(), normal());
    bool out_of_service = false;
    for (const auto& o : opt.outages) out_of_service = out_of_service || (t >= o.first && t < o.second);
    if (out_of_service) continue;
    while (seg + 2 < times.size() && times[seg + 1] < t) ++seg;
    const double u = (t - times[seg]) / (times[seg + 1] - times[seg]);
    GnssFix f;
    f.t = t;
    f.p = p_N[seg] + u * (p_N[seg + 1] - p_N[seg]) + sigma.cwiseProduct(n);
    f.sigma = sigma;
    out.push_back(f);
  }
  return R::success(std::move(out));
}

}  // namespace dynavig::io
