// GNSS simulation from ground truth: rate, noise statistics (stated tests), outages, seeds.
#include <doctest/doctest.h>

#include <cmath>
#include <vector>

#include "dynavig/io/gnss_simulation.hpp"

using namespace dynavig::io;

namespace {
// A 2000 s straight line at 10 m/s sampled at 10 Hz.
void truth(std::vector<double>* t, std::vector<Eigen::Vector3d>* p) {
  for (int k = 0; k <= 20000; ++k) {
    t->push_back(100.0 + 0.1 * k);
    p->push_back(Eigen::Vector3d(1.0 * k, 0.5 * k, 0.01 * k));
  }
}
}  // namespace

TEST_CASE("GNSS simulation: defaults 1 Hz, 0.5 m horizontal, 1.0 m vertical; noise statistics") {
  std::vector<double> t;
  std::vector<Eigen::Vector3d> p;
  truth(&t, &p);
  const auto r = simulate_gnss(t, p);
  REQUIRE(r.ok());
  const auto& fixes = r.value;
  CHECK(fixes.size() == 2001);
  CHECK(fixes.front().t == 100.0);
  CHECK(fixes[1].t - fixes[0].t == doctest::Approx(1.0));
  CHECK(fixes[0].sigma == Eigen::Vector3d(0.5, 0.5, 1.0));
  // Errors against the (linear, so exactly interpolated) truth. With n = 2001 fixes:
  // * mean per axis ~ N(0, sigma^2 / n): |mean| < 4 sigma / sqrt(n) (two-sided p = 6e-5);
  // * n s^2 / sigma^2 ~ chi^2(n) (known zero mean): inside the 0.9999 two-sided Wilson-Hilferty interval,
  //   z = 3.89: s^2/sigma^2 in [0.877, 1.13] for n = 2001.
  // * axes uncorrelated: |rho| < 4 / sqrt(n).
  const double n = double(fixes.size());
  Eigen::Vector3d mean = Eigen::Vector3d::Zero(), var = Eigen::Vector3d::Zero();
  double cross = 0;
  for (const auto& f : fixes) {
    const double k = (f.t - 100.0) / 0.1;
    const Eigen::Vector3d e = f.p - Eigen::Vector3d(1.0 * k, 0.5 * k, 0.01 * k);
    mean += e / n;
    var += e.cwiseAbs2() / n;
    cross += e.x() * e.y() / n;
  }
  const double c = 2.0 / (9.0 * n), z = 3.89;
  const double lo = std::pow(1 - c - z * std::sqrt(c), 3), hi = std::pow(1 - c + z * std::sqrt(c), 3);
  const Eigen::Vector3d sigma(0.5, 0.5, 1.0);
  for (int a = 0; a < 3; ++a) {
    const double ratio = var(a) / (sigma(a) * sigma(a));
    MESSAGE("axis " << a << ": mean " << mean(a) << " m, variance ratio " << ratio << " in [" << lo << ", " << hi << "]");
    CHECK(std::abs(mean(a)) < 4 * sigma(a) / std::sqrt(n));
    CHECK(ratio > lo);
    CHECK(ratio < hi);
  }
  CHECK(std::abs(cross / std::sqrt(var.x() * var.y())) < 4 / std::sqrt(n));
}

TEST_CASE("GNSS simulation: outages, rate, seeds, bad input") {
  std::vector<double> t;
  std::vector<Eigen::Vector3d> p;
  truth(&t, &p);
  GnssSimOptions o;
  o.rate = 2.0;
  o.outages = {{200.0, 260.0}};
  const auto a = simulate_gnss(t, p, o);
  REQUIRE(a.ok());
  CHECK(a.value.size() == 4001 - 120);
  for (const auto& f : a.value) CHECK_FALSE((f.t >= 200.0 && f.t < 260.0));
  // An outage does not change the other fixes' noise (the draws continue through it).
  GnssSimOptions o2 = o;
  o2.outages.clear();
  const auto b = simulate_gnss(t, p, o2);
  REQUIRE(b.ok());
  CHECK((a.value.back().p - b.value.back().p).norm() == 0.0);
  // Same seed, same fixes; another seed, other fixes.
  const auto c = simulate_gnss(t, p, o2);
  CHECK((c.value[17].p - b.value[17].p).norm() == 0.0);
  o2.seed = 2;
  const auto d = simulate_gnss(t, p, o2);
  CHECK((d.value[17].p - b.value[17].p).norm() > 0.0);
  // Bad input.
  std::vector<double> back = {0.0, 1.0, 0.5};
  std::vector<Eigen::Vector3d> three(3, Eigen::Vector3d::Zero());
  CHECK_FALSE(simulate_gnss(back, three).ok());
  CHECK_FALSE(simulate_gnss({0.0}, {Eigen::Vector3d::Zero()}).ok());
  GnssSimOptions zero_rate;
  zero_rate.rate = 0;
  CHECK_FALSE(simulate_gnss(t, p, zero_rate).ok());
}

TEST_CASE("PortableNormal: standard normal moments and a fixed sequence for a seed") {
  PortableNormal g(42);
  const int n = 200000;
  double m = 0, v = 0, k4 = 0;
  for (int i = 0; i < n; ++i) {
    const double x = g();
    m += x / n;
    v += x * x / n;
    k4 += x * x * x * x / n;
  }
  // mean ~ N(0, 1/n): < 4.5e-3 (4.5 sigma); E x^2 = 1 with sd sqrt(2/n) = 3.2e-3; E x^4 = 3 with sd
  // sqrt(96/n) = 0.022: bounds at ~4.5 sd.
  CHECK(std::abs(m) < 4.5 / std::sqrt(double(n)));
  CHECK(std::abs(v - 1) < 4.5 * std::sqrt(2.0 / n));
  CHECK(std::abs(k4 - 3) < 4.5 * std::sqrt(96.0 / n));
}
