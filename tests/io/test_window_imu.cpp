// The peer-solved window (../shared/data/windows/window10.viw, README §3.4-3.5): the IMU factor with the
// sample-hold scheme and integration_sigma reproduces the peers' IMU + bias-walk cost at the truth.
// Ceres (README §5): Imu 29.825356360558526, BiasWalk 27.874857376754356 over 9 intervals.
#include <doctest/doctest.h>

#include <filesystem>
#include <iomanip>
#include <map>
#include <string>
#include <vector>

#include "dynavig/imu/imu_factor.hpp"
#include "dynavig/io/result.hpp"

using namespace dynavig;
using namespace dynavig::imu;

TEST_CASE("real data: IMU factor cost at the window's truth equals the peers' IMU + bias-walk cost") {
  const std::string path = std::string(DYNAVIG_SHARED_DATA) + "/windows/window10.viw";
  if (!std::filesystem::exists(path)) {
    MESSAGE("SKIPPED: " << path << " not found");
    WARN_MESSAGE(false, "SKIPPED: " << path << " not found");
    return;
  }
  std::vector<std::string> lines;
  std::string err;
  REQUIRE(io::text::read_lines(path, &lines, &err));
  std::map<std::string, std::vector<std::vector<double>>> sec;
  for (std::size_t i = 1; i < lines.size();) {
    const auto head = io::text::split(lines[i]);
    REQUIRE(head.size() == 2);
    const std::size_t n = std::stoul(head[1]);
    auto& rows = sec[head[0]];
    for (std::size_t k = 0; k < n; ++k) {
      std::vector<double> row;
      for (const auto& tok : io::text::split(lines[i + 1 + k])) {
        double v = 0;
        std::string problem;
        if (io::text::to_double(tok, &v, &problem)) row.push_back(v);
      }
      rows.push_back(row);
    }
    i += 1 + n;
  }
  const auto& nz = sec["IMU_NOISE"][0];
  const auto& integ = sec["IMU_INTEGRATION"][0];
  const Eigen::Vector3d g(sec["GRAVITY"][0][0], sec["GRAVITY"][0][1], sec["GRAVITY"][0][2]);
  ImuNoise<double> noise{nz[0], nz[1], nz[2], nz[3]};
  PreintegrationOptions<double> opt;
  opt.scheme = IntegrationScheme::kSampleHold;
  opt.sample_period = integ[0];
  opt.integration_sigma = integ[1];
  std::vector<ImuSample<double>> samples;
  for (const auto& r : sec["IMU"]) samples.push_back({r[0], Eigen::Vector3d(r[1], r[2], r[3]), Eigen::Vector3d(r[4], r[5], r[6])});
  const auto& kf = sec["KEYFRAMES"];
  const auto& truth = sec["TRUTH"];
  REQUIRE(kf.size() == 10);
  double cost_total = 0, cost_bias = 0;
  for (std::size_t k = 0; k + 1 < kf.size(); ++k) {
    Preintegration<double> pim(Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(), noise, opt);
    REQUIRE(pim.integrate_interval(samples, kf[k][1], kf[k + 1][1]));
    CHECK(pim.delta_t() == doctest::Approx(0.1).epsilon(1e-12));  // 10 samples x h
    const ImuFactor<double> f(pim, g);
    const NavState<double> si = NavState<double>::from_ambient(truth[k].data());
    const NavState<double> sj = NavState<double>::from_ambient(truth[k + 1].data());
    Eigen::Matrix<double, 15, 1> r = Eigen::Matrix<double, 15, 1>::Zero();
    REQUIRE(f.evaluate(si, sj, &r));
    cost_total += 0.5 * r.squaredNorm();
    const double T = pim.delta_t();
    cost_bias += 0.5 * ((sj.bg - si.bg).squaredNorm() / (noise.gyro_bias_walk * noise.gyro_bias_walk * T) +
                        (sj.ba - si.ba).squaredNorm() / (noise.accel_bias_walk * noise.accel_bias_walk * T));
  }
  const double ceres_imu = 29.825356360558526, ceres_bias = 27.874857376754356;
  MESSAGE(std::setprecision(12) << "window10 at truth: IMU " << cost_total - cost_bias << " (Ceres " << ceres_imu << "), bias walk " << cost_bias
                                    << " (Ceres " << ceres_bias << "); relative differences "
                                    << std::abs(cost_total - cost_bias - ceres_imu) / ceres_imu << ", "
                                    << std::abs(cost_bias - ceres_bias) / ceres_bias);
  // Same formulas as the README's (Forster discrete form) on %.17g inputs: the only differences are rounding
  // orders in 90 steps and a 9 x 9 Cholesky of condition ~1e8, i.e. ~1e-16 * 1e8 = 1e-8 relative; 1e-6 leaves
  // margin, and is far inside the README's 1e-3 for independent implementations.
  CHECK(std::abs(cost_total - cost_bias - ceres_imu) < 1e-6 * ceres_imu);
  CHECK(std::abs(cost_bias - ceres_bias) < 1e-6 * ceres_bias);
}
