// The estimator in INS/GNSS mode (no vision) on KITTI raw drive 2011_10_03_drive_0042 (odometry 01, highway):
// the real 100 Hz IMU of the oxts unit, GNSS simulated at 1 Hz from the ground truth as the DynaVIG paper
// does, the whole drive (121 s, 12194 IMU samples, 1170 frames). Skips loudly when the data are absent.
#include <doctest/doctest.h>

#include <Eigen/Geometry>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <string>
#include <vector>

#include "dynavig/io/gnss_simulation.hpp"
#include "dynavig/io/imu_repair.hpp"
#include "dynavig/io/kitti_timestamps.hpp"
#include "dynavig/system/estimator.hpp"

// A namespace per file: the system tests build as one translation unit (tests/system/CMakeLists.txt).
namespace test_ins_gnss_kitti {

using namespace dynavig;

namespace {

const std::string kDrive = std::string(DYNAVIG_SHARED_DATA) + "/kitti/raw/2011_10_03_drive_0042";

struct Row {
  double t = 0;  // s, regularised IMU time of this csv row
  SE3d T_NB;
};

// oxts_pose_100hz_euroc.csv: t_ns, p, q (w, x, y, z) of the oxts unit in W = its own frame at the first sync
// frame; one row per row of imu_100hz_euroc.csv.
std::vector<SE3d> read_poses(const std::string& path) {
  std::vector<std::string> lines;
  std::string err;
  REQUIRE_MESSAGE(io::text::read_lines(path, &lines, &err), err);
  std::vector<SE3d> out;
  for (std::size_t i = 0; i < lines.size(); ++i) {
    if (io::text::blank(lines[i]) || lines[i][0] == '#') continue;
    const auto tok = io::text::split(lines[i], ',');
    REQUIRE_MESSAGE(tok.size() == 8, path << ":" << i + 1 << ": expected 8 columns");
    double v[8];
    std::string problem;
    for (int k = 0; k < 8; ++k) REQUIRE_MESSAGE(io::text::to_double(tok[std::size_t(k)], &v[k], &problem), path << ":" << i + 1 << ": " << problem);
    out.emplace_back(SO3d(Eigen::Quaterniond(v[4], v[5], v[6], v[7]).normalized()), Eigen::Vector3d(v[1], v[2], v[3]));
  }
  return out;
}

double rms(const std::vector<double>& e) {
  double s = 0;
  for (double x : e) s += x * x;
  return std::sqrt(s / double(e.size()));
}
double max_of(const std::vector<double>& e) { return *std::max_element(e.begin(), e.end()); }

}  // namespace

TEST_CASE("INS/GNSS on KITTI drive 0042: real IMU, 1 Hz simulated GNSS, the whole drive") {
  if (!std::filesystem::exists(kDrive)) {
    MESSAGE("SKIPPED: " << kDrive << " not found (real KITTI data lives in ../shared/data beside the clone)");
    WARN_MESSAGE(false, "SKIPPED: real-data test, " << kDrive << " not found");
    return;
  }
  // IMU: repaired (the one glitch: a record stamped 0.06 s late, dropped and its slot interpolated, so row k
  // is sample k again) and put on the device's uniform clock (the extract stamps are receive times with
  // 0.26 ms jitter, 8 mm a sample at 30 m/s; docs/imu_gnss.md).
  const auto raw = io::read_euroc_imu(kDrive + "/imu_100hz_euroc.csv");
  REQUIRE_MESSAGE(raw.ok(), raw.error);
  auto repaired = io::repair_imu(raw.value, kDrive + "/imu_100hz_euroc.csv");
  REQUIRE_MESSAGE(repaired.ok(), repaired.error);
  MESSAGE(repaired.value.report.summary());
  std::vector<imu::ImuSample<double>>& imu = repaired.value.samples;
  REQUIRE(imu.size() == raw.value.size());
  const io::TimeRegularisation reg = io::regularise_times(&imu);
  REQUIRE(reg.applied);

  // Truth: the oxts poses, row k at imu[k].t. A row whose raw stamp is off the uniform clock by more than half
  // a period is the glitched record (its pose belongs to another time): replaced by its neighbours' mean.
  std::vector<SE3d> T_WB = read_poses(kDrive + "/oxts_pose_100hz_euroc.csv");
  REQUIRE(T_WB.size() == imu.size());
  int glitched = 0;
  for (std::size_t k = 1; k + 1 < imu.size(); ++k) {
    if (std::abs(raw.value[k].t - imu[k].t) < 0.5 * reg.period) continue;
    ++glitched;
    const SE3d d = T_WB[k - 1].inverse() * T_WB[k + 1];
    T_WB[k] = T_WB[k - 1] * SE3d::exp(0.5 * d.log());
  }
  CHECK(glitched == 1);

  // N: W is the oxts frame at the first sync frame, tilted 3 deg from level (that frame's roll and pitch are not
  // in the files). Level it with gravity in W measured over the drive, g_W = (v_end - v_begin - sum R_WB f dt) / T
  // (velocities by central differences over +-5 rows, 0.1 s); the horizontal accelerometer bias (mm/s^2, turning
  // with the heading) leaves < 0.02 deg of tilt. Yaw of N is W's (the direction of the first frame), not east:
  // nothing here needs north. Gravity's magnitude is left at the estimator's 9.81 (the accelerometer bias takes
  // the difference, as it would with a real receiver's ENU).
  const std::size_t n = imu.size();
  auto velocity_W = [&](std::size_t k) {
    return Eigen::Vector3d((T_WB[k + 5].translation() - T_WB[k - 5].translation()) / (imu[k + 5].t - imu[k - 5].t));
  };
  const std::size_t k0 = 10, k1 = n - 11;
  Eigen::Vector3d sum_f = Eigen::Vector3d::Zero();
  for (std::size_t k = k0; k < k1; ++k) {
    sum_f += 0.5 * (T_WB[k].so3() * imu[k].acc + T_WB[k + 1].so3() * imu[k + 1].acc) * (imu[k + 1].t - imu[k].t);
  }
  const Eigen::Vector3d g_W = (velocity_W(k1) - velocity_W(k0) - sum_f) / (imu[k1].t - imu[k0].t);
  const SO3d R_NW(Eigen::Quaterniond::FromTwoVectors(-g_W, Eigen::Vector3d::UnitZ()));
  MESSAGE("gravity in W " << g_W.transpose() << " (|g| " << g_W.norm() << ", W tilted "
                          << std::acos(-g_W.z() / g_W.norm()) * 180 / M_PI << " deg)");
  std::vector<Row> truth(n);
  for (std::size_t k = 0; k < n; ++k) truth[k] = {imu[k].t, SE3d(R_NW, Eigen::Vector3d::Zero()) * T_WB[k]};

  // Frames at the sync stamps (10 Hz nominal, 0.0995-0.1103 s apart): each is an extract record, so a row.
  const auto sync = io::read_kitti_timestamps(kDrive + "/timestamps_sync.txt");
  REQUIRE_MESSAGE(sync.ok(), sync.error);
  std::vector<std::size_t> frame_row;
  for (std::size_t i = 0, k = 0; i < sync.value.size(); ++i) {
    const double t = sync.value[i] - sync.value[0];  // the csv's time origin
    // Rows are searched in order (the glitched row's stamp is out of order, so no bisection).
    while (k < n && std::abs(raw.value[k].t - t) > 1e-5) ++k;
    REQUIRE_MESSAGE(k < n, "sync frame " << i << " is no extract record");
    frame_row.push_back(k);
  }
  const std::size_t frames = frame_row.size();

  // GNSS: 1 Hz from the truth with the default sigmas (0.5 m east/north, 1.0 m up) and seed, starting at the
  // first frame; each fix goes to the nearest frame (at most 0.055 s away), which the estimator corrects
  // with its velocity. Antenna = IMU (T_BG = identity, DESIGN §3): the fixes are simulated from the IMU's
  // truth, so no lever arm exists to model (the real RT3003 reports its IMU position too).
  std::vector<double> t_truth(n);
  std::vector<Eigen::Vector3d> p_truth(n);
  for (std::size_t k = 0; k < n; ++k) t_truth[k] = truth[k].t, p_truth[k] = truth[k].T_NB.translation();
  io::GnssSimOptions gopt;
  gopt.t_first = truth[frame_row.front()].t;
  const auto fixes = io::simulate_gnss(t_truth, p_truth, gopt);
  REQUIRE_MESSAGE(fixes.ok(), fixes.error);
  std::vector<system::FrameMeasurement> input(frames);
  for (std::size_t i = 0; i < frames; ++i) {
    input[i].frame = int(i);
    input[i].t = truth[frame_row[i]].t;
    input[i].keyframe = false;  // no vision: only the frames with a fix are keyframes (add_frame makes them so)
  }
  for (const auto& fix : fixes.value) {
    std::size_t best = 0;
    for (std::size_t i = 1; i < frames; ++i)
      if (std::abs(input[i].t - fix.t) < std::abs(input[best].t - fix.t)) best = i;
    if (std::abs(input[best].t - fix.t) > 0.06) continue;  // beyond the last frame
    REQUIRE(!input[best].gnss);
    input[best].gnss = system::GnssMeasurement{fix.t, fix.p, fix.sigma};
  }

  system::EstimatorOptions o;
  o.use_vision = false;
  // OXTS RT3003-class densities (include/dynavig/sim/imu.hpp, docs/sim.md): ARW 0.2 deg/sqrt(h), VRW
  // 0.03 m/s/sqrt(h), bias instabilities 2 deg/h and 50 ug reached after ~1000 s.
  o.imu_noise.gyro_noise = 5.8e-5;
  o.imu_noise.accel_noise = 5.0e-4;
  o.imu_noise.gyro_bias_walk = 3.1e-7;
  o.imu_noise.accel_bias_walk = 1.5e-5;

  // The drive through an estimator with the given options: every frame's errors against the truth, and its stats.
  struct Run {
    std::vector<double> e_h, e_v, e_yaw, e_tilt;
    int estimated = 0;
    double seconds = 0;
    system::EstimatorStats stats;
  };
  const auto drive = [&](const system::EstimatorOptions& options) {
    Run run;
    const auto t_start = std::chrono::steady_clock::now();
    system::Estimator est(options);
    std::vector<system::FrameEstimate> out;
    std::size_t next = 0;
    for (const auto& f : input) {
      while (next < n && imu[next].t <= f.t + 1e-9) est.add_imu(imu[next++]);
      if (next < n) est.add_imu(imu[next++]);  // one sample beyond the frame
      est.add_frame(f);
      for (auto& e : est.take_finished()) out.push_back(e);
    }
    est.finish();
    for (auto& e : est.take_finished()) out.push_back(e);
    run.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
    run.stats = est.stats();
    REQUIRE(out.size() == frames);
    for (std::size_t i = 0; i < frames; ++i) {
      const auto& e = out[i];
      CHECK(e.frame == int(i));
      REQUIRE(e.T_NB.translation().allFinite());
      REQUIRE(e.T_NB.so3().quaternion().coeffs().allFinite());
      run.estimated += e.estimated;
      const SE3d& T = truth[frame_row[i]].T_NB;
      const Eigen::Vector3d dp = e.T_NB.translation() - T.translation();
      run.e_h.push_back(dp.head<2>().norm());
      run.e_v.push_back(std::abs(dp.z()));
      const Eigen::Matrix3d R_est = e.T_NB.so3().matrix(), R_true = T.so3().matrix();
      run.e_yaw.push_back(std::abs(std::remainder(std::atan2(R_est(1, 0), R_est(0, 0)) - std::atan2(R_true(1, 0), R_true(0, 0)), 2 * M_PI)) * 180 / M_PI);
      run.e_tilt.push_back(std::acos(std::min(1.0, R_est.row(2).dot(R_true.row(2)))) * 180 / M_PI);
    }
    return run;
  };
  const Run base = drive(o);
  const auto& [e_h, e_v, e_yaw, e_tilt, estimated, seconds, stats] = base;
  MESSAGE("drive 0042 INS/GNSS: " << frames << " frames (" << estimated << " estimated), " << fixes.value.size() << " fixes, "
                                  << stats.keyframes << " keyframes, " << stats.solves << " solves (" << stats.failed_solves
                                  << " failed), " << seconds << " s; horizontal error RMS " << rms(e_h) << " m, max " << max_of(e_h)
                                  << " m; vertical RMS " << rms(e_v) << " m, max " << max_of(e_v) << " m; yaw RMS " << rms(e_yaw)
                                  << " deg, max " << max_of(e_yaw) << " deg; roll/pitch RMS " << rms(e_tilt) << " deg, max "
                                  << max_of(e_tilt) << " deg; fixes rejected by the gate " << stats.gnss_rejected);
  CHECK(estimated == int(frames));
  CHECK(stats.failed_solves == 0);
  // The fixes are good (the truth plus their stated noise): the gate at p = 0.001 a fix, ~0.12 expected
  // rejections over 121 fixes; more than 2 (Poisson probability 3e-4) means its predicted covariance is wrong.
  CHECK(stats.gnss_rejected <= 2);
  CHECK(stats.keyframes == int(std::count_if(input.begin(), input.end(), [](const auto& f) { return bool(f.gnss); })));

  // Bounds from the GNSS noise and the window's averaging. A frame's estimate is final when its keyframe leaves
  // the window, after the solve with W + 1 = 11 keyframes, one fix each: the oldest of 11 fixes 1 s apart
  // (at the drive's end, finish() releases the newest ones from the last solve: the other end, the same bound).
  // Worst case that a working window must meet: no credit for the marginalisation prior's memory, and the IMU
  // known only up to a constant acceleration error per axis over the 10 s (tilt, accelerometer bias, and the
  // yaw error times the vehicle's acceleration, all left free), so the window is a least-squares quadratic in
  // time through the 11 fixes. Its variance at the end point is the leverage h of t = 0 among t = 0..10:
  //   h = x0^T (X^T X)^-1 x0, x0 = (1, 0, 0), rows (1, t, t^2)  ->  h = 83/143 = 0.580, sqrt(h) = 0.762,
  // against h = 1/11 for a constant and 1 for one fix alone. Frames between fixes are the IMU's propagation
  // from the keyframe (RT3003 drift over 1 s: ~1 mm) and lie inside the span, where a quadratic fit's variance
  // is below its end points'. Hence per axis sd <= 0.762 sigma:
  //   horizontal RMS <= sqrt(2) 0.762 * 0.5 = 0.54 m, vertical RMS <= 0.762 * 1.0 = 0.76 m,
  // and for the maxima 4 sd (a 2-D norm exceeds 4 per-axis sd with probability exp(-8) = 3e-4, a 1-D one with
  // 6e-5; the error is correlated over at least the 10 s window, so the drive holds <= 12 independent draws):
  //   horizontal max <= 4 * 0.762 * 0.5 = 1.52 m, vertical max <= 4 * 0.762 * 1.0 = 3.05 m.
  // What a working prior should reach beyond this: a per-axis fixed-lag smoother (lag 10 fixes) of position,
  // velocity and acceleration driven by this IMU model (accelerometer white noise; gravity times the gyro
  // noise as an acceleration random walk; gyro bias walk) predicts 0.19 m horizontal and 0.23 m vertical RMS;
  // that model leaves the yaw out, which on a highway is observed only through the vehicle's small
  // accelerations (docs/imu_gnss.md has the measured figures and the comparison).
  const double leverage = 83.0 / 143.0;
  const double sd_h = std::sqrt(leverage) * gopt.sigma_horizontal, sd_v = std::sqrt(leverage) * gopt.sigma_vertical;
  CHECK(rms(e_h) < std::sqrt(2.0) * sd_h);
  CHECK(rms(e_v) < sd_v);
  CHECK(max_of(e_h) < 4 * sd_h);
  CHECK(max_of(e_v) < 4 * sd_v);

  // With the non-holonomic constraint (no side slip, 0.1 m/s: imu/non_holonomic.hpp) the velocity's direction
  // in B shows the yaw at every keyframe (0.1 m/s at 24 m/s: 0.24 deg), which the fixes alone tell only through
  // the vehicle's small accelerations. Seeds 1-3 gave yaw RMS 0.36-0.48 deg against 1.26-3.40 deg without it,
  // horizontal RMS 0.25-0.26 m against 0.29-0.33 m (docs/imu_gnss.md); the same GNSS bounds hold.
  system::EstimatorOptions with_nhc = o;
  with_nhc.nhc_sigma_lateral = 0.1;
  const Run nhc = drive(with_nhc);
  MESSAGE("drive 0042 INS/GNSS with the non-holonomic constraint: horizontal error RMS " << rms(nhc.e_h) << " m, max "
          << max_of(nhc.e_h) << " m; vertical RMS " << rms(nhc.e_v) << " m; yaw RMS " << rms(nhc.e_yaw) << " deg, max "
          << max_of(nhc.e_yaw) << " deg; roll/pitch RMS " << rms(nhc.e_tilt) << " deg");
  CHECK(nhc.estimated == int(frames));
  CHECK(nhc.stats.failed_solves == 0);
  CHECK(rms(nhc.e_yaw) < 0.5 * rms(e_yaw));
  CHECK(rms(nhc.e_h) < rms(e_h));
  CHECK(rms(nhc.e_h) < std::sqrt(2.0) * sd_h);
  CHECK(rms(nhc.e_v) < sd_v);
  CHECK(max_of(nhc.e_h) < 4 * sd_h);
  CHECK(max_of(nhc.e_v) < 4 * sd_v);
}

}  // namespace test_ins_gnss_kitti
