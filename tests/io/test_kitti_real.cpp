// Real KITTI data (../shared/data/kitti, see its README): every tracking oxts file, the raw sync drive in its
// original layout, drive 0042's real 100 Hz IMU with its time-stamp glitch (repair, then preintegration
// against the ground-truth relative motion), and the calibration in its three spellings.
// Skips loudly when the data folder is absent.
#include <doctest/doctest.h>

#include <Eigen/Dense>

#include <cmath>
#include <filesystem>
#include <string>
#include <vector>

#include "dynavig/imu/preintegration.hpp"
#include "dynavig/io/imu_repair.hpp"
#include "dynavig/io/kitti_calib.hpp"
#include "dynavig/io/kitti_oxts.hpp"
#include "dynavig/io/kitti_timestamps.hpp"

namespace fs = std::filesystem;
using namespace dynavig;
using namespace dynavig::io;

namespace {

const std::string kKitti = std::string(DYNAVIG_SHARED_DATA) + "/kitti";

bool have(const std::string& path) {
  if (fs::exists(path)) return true;
  MESSAGE("SKIPPED: " << path << " not found (real KITTI data lives in ../shared/data beside the clone)");
  WARN_MESSAGE(false, "SKIPPED: real-data test, " << path << " not found");
  return false;
}

const std::vector<std::string> kTrackingSeqs = {"0000", "0001", "0002", "0003", "0004", "0005", "0006", "0007", "0008",
                                                "0009", "0011", "0012", "0013", "0014", "0015", "0016", "0017", "0018"};

// RMS over moving records of |v_EN(central difference of ENU positions over the real times) - (ve, vn)|.
// KITTI README: 0.08 m/s north RMS on 0003 with the real spacing.
double velocity_consistency(const std::vector<OxtsRecord>& recs, int* moving) {
  const gnss::LocalTangentPlane ltp(recs.front().geodetic());
  double sum = 0;
  *moving = 0;
  for (std::size_t k = 1; k + 1 < recs.size(); ++k) {
    const Eigen::Vector3d a = ltp.enu_from_geodetic(recs[k - 1].geodetic());
    const Eigen::Vector3d b = ltp.enu_from_geodetic(recs[k + 1].geodetic());
    const Eigen::Vector2d v_fd = (b - a).head<2>() / (recs[k + 1].t - recs[k - 1].t);
    const Eigen::Vector2d v_ox(recs[k].ve(), recs[k].vn());
    if (v_ox.norm() < 1.0) continue;
    sum += (v_fd - v_ox).squaredNorm();
    ++*moving;
  }
  return *moving ? std::sqrt(sum / *moving) : 0.0;
}

}  // namespace

TEST_CASE("real data: every tracking oxts file reads, with its frame times, and is physically consistent") {
  if (!have(kKitti + "/tracking/oxts")) return;
  int total = 0;
  for (const auto& seq : kTrackingSeqs) {
    const auto times = read_kitti_timestamps(kKitti + "/tracking/timestamps/" + seq + ".txt");
    REQUIRE_MESSAGE(times.ok(), times.error);
    const auto recs = read_oxts_tracking(kKitti + "/tracking/oxts/" + seq + ".txt", &times.value);
    REQUIRE_MESSAGE(recs.ok(), recs.error);
    total += int(recs.value.size());
    for (std::size_t k = 1; k < recs.value.size(); ++k) {
      const double dt = recs.value[k].t - recs.value[k - 1].t;
      // README: 0.0998-0.1103 s in 0003; other sequences have single spacings of 0.08 and 0.13 s. This only
      // checks that the frame times are attached and monotonic at ~10 Hz.
      CHECK(dt > 0.05);
      CHECK(dt < 0.2);
    }
    int moving = 0;
    const double rms = velocity_consistency(recs.value, &moving);
    MESSAGE("tracking " << seq << ": " << recs.value.size() << " records, " << moving
                        << " moving; |v(ENU differences) - (ve, vn)| RMS " << rms << " m/s");
    // Central differences over 2 x 0.1 s of a car accelerating at <= ~3 m/s^2 with jerk <= ~5 m/s^3 err by
    // h^2/6 |jerk| <= 0.01 m/s; what remains is the frame times' receive-time jitter times the speed and the
    // oxts position solution's own jitter: 0.05-0.29 m/s RMS observed (0000 worst, 0003 0.19; the README's
    // 0.08 m/s is the north axis alone). 0.5 m/s is a gross-error guard: swapped ve/vn, a wrong sign or
    // frame/10 instead of the real times give metres per second.
    if (moving > 10) CHECK(rms < 0.5);
  }
  CHECK(total == 5818);  // wc -l of the 18 files
  // 0000 is byte-identical to the original oxts file.
  const auto a = read_oxts_tracking(kKitti + "/tracking/oxts/0000.txt");
  const auto b = read_oxts_tracking(kKitti + "/tracking/oxts-original-0000.txt");
  REQUIRE(a.ok());
  REQUIRE(b.ok());
  REQUIRE(a.value.size() == b.value.size());
  for (std::size_t k = 0; k < a.value.size(); ++k) CHECK(a.value[k].v == b.value[k].v);
}

TEST_CASE("real data: ground-truth attitude agrees with the IMU and the velocity heading") {
  if (!have(kKitti + "/tracking/oxts/0003.txt")) return;
  const auto times = read_kitti_timestamps(kKitti + "/tracking/timestamps/0003.txt");
  const auto recs = read_oxts_tracking(kKitti + "/tracking/oxts/0003.txt", &times.value);
  REQUIRE(recs.ok());
  const gnss::LocalTangentPlane ltp(recs.value.front().geodetic());
  double worst_heading = 0, sum_f = 0;
  int n = 0;
  for (std::size_t k = 0; k < recs.value.size(); ++k) {
    const auto s = recs.value[k].nav_state(ltp);
    // Specific force in B vs gravity from the attitude: f_B = R^T (a_N - g); with |a_N| a few m/s^2 the
    // vertical component must be ~ +9.81 * cos(tilt).
    sum_f += (s.R.matrix() * recs.value[k].acc()).z();
    ++n;
    if (s.v.head<2>().norm() > 3.0) {
      const double heading = std::atan2(s.v.y(), s.v.x());
      const double d = std::remainder(heading - recs.value[k].yaw(), 2 * M_PI);
      worst_heading = std::max(worst_heading, std::abs(d));
    }
  }
  const double mean_up = sum_f / n;
  MESSAGE("0003: mean upward specific force in N " << mean_up << " m/s^2; worst |heading - yaw| " << worst_heading << " rad");
  CHECK(std::abs(mean_up - 9.81) < 0.3);  // rotated into N: gravity appears on +z (a_N averages ~0 vertically)
  CHECK(worst_heading < 0.1);             // side slip of a car < ~5 deg
}

TEST_CASE("real data: the raw sync drive in its original layout") {
  const std::string dir = kKitti + "/raw/2011_09_26_drive_0001_sync/oxts";
  if (!have(dir)) return;
  const auto recs = read_oxts_raw(dir);
  REQUIRE_MESSAGE(recs.ok(), recs.error);
  CHECK(recs.value.size() == 108);
  for (std::size_t k = 1; k < recs.value.size(); ++k) {
    CHECK(recs.value[k].t - recs.value[k - 1].t > 0.09);
    CHECK(recs.value[k].t - recs.value[k - 1].t < 0.12);
  }
  int moving = 0;
  const double rms = velocity_consistency(recs.value, &moving);
  MESSAGE("raw 2011_09_26_drive_0001_sync: " << recs.value.size() << " records, velocity consistency RMS " << rms << " m/s");
  CHECK(rms < 0.5);  // the same guard
  // Same record content as the first tracking-style line: first file is a 30-column record.
  CHECK(recs.value[0].imu_sample().acc.z() > 9.0);
}

// Drive 0042: 12194 extract samples; README: one -0.050 s step and one 0.070 s gap.
TEST_CASE("real data: drive 0042's 100 Hz IMU is repaired into a strictly increasing ~100 Hz stream") {
  const std::string drive = kKitti + "/raw/2011_10_03_drive_0042";
  if (!have(drive)) return;
  const auto imu = read_euroc_imu(drive + "/imu_100hz_euroc.csv");
  REQUIRE_MESSAGE(imu.ok(), imu.error);
  const auto ts = read_kitti_timestamps(drive + "/timestamps_extract.txt");
  REQUIRE_MESSAGE(ts.ok(), ts.error);
  REQUIRE(imu.value.size() == 12194);
  REQUIRE(ts.value.size() == imu.value.size());
  // The csv's clock is the extract time stamps minus the first sync time stamp.
  const auto sync = read_kitti_timestamps(drive + "/timestamps_sync.txt");
  REQUIRE(sync.ok());
  double worst = 0;
  for (std::size_t k = 0; k < ts.value.size(); ++k)
    worst = std::max(worst, std::abs(ts.value[k] - sync.value[0] - imu.value[k].t));
  MESSAGE("|extract time - sync[0] - csv time| max " << worst << " s");
  // The csv's ns values come from doubles of ~1.3e9 s (resolution 2.4e-7 s); a difference of two such values
  // and our own parse carry a few of those units: 2e-6 s.
  CHECK(worst < 2e-6);

  // Repair with the original time stamps (lines of timestamps_extract.txt) and the csv's samples.
  std::vector<TimedImuRecord> recs = imu.value;
  for (std::size_t k = 0; k < recs.size(); ++k) {
    recs[k].t = ts.value[k];
    recs[k].line = k + 1;
  }
  const auto rep = repair_imu(recs, drive + "/timestamps_extract.txt");
  REQUIRE_MESSAGE(rep.ok(), rep.error);
  MESSAGE(rep.value.report.summary());
  const auto& report = rep.value.report;
  REQUIRE(report.ranges.size() == 1);
  CHECK(report.ranges[0].line_begin == 9991);
  CHECK(report.ranges[0].line_end == 9993);
  CHECK(report.ranges[0].dropped == 1);
  CHECK(report.ranges[0].inserted == 1);
  CHECK(report.ranges[0].t_end - report.ranges[0].t_begin == doctest::Approx(0.02).epsilon(0.01));
  const auto& s = rep.value.samples;
  CHECK(s.size() == 12194);
  double min_dt = 1, max_dt = 0;
  for (std::size_t k = 1; k < s.size(); ++k) {
    min_dt = std::min(min_dt, s[k].t - s[k - 1].t);
    max_dt = std::max(max_dt, s[k].t - s[k - 1].t);
  }
  const double mean_dt = (s.back().t - s.front().t) / double(s.size() - 1);
  MESSAGE("repaired: spacing min " << min_dt << " s, max " << max_dt << " s, mean " << mean_dt << " s");
  CHECK(min_dt > 0.005);  // strictly increasing and no sample closer than half a period
  CHECK(max_dt < 0.015);  // no gap left
  CHECK(std::abs(mean_dt - 0.01) < 1e-4);
}

// Real IMU preintegrated between 10 Hz ground-truth poses of the oxts unit (oxts_pose_100hz_euroc.csv, one row
// per IMU row, world W = the IMU frame at the first sync frame, so gravity in W is not (0, 0, -g)).
// * Times: the extract stamps are receive times with 0.26 ms jitter; at 30 m/s that is 8 mm per sample, and
//   velocities differenced over 0.02 s would err by 0.4 m/s. So, after repair, the stamps are replaced by the
//   least-squares uniform grid (regularise_times), for the IMU and (same rows) the poses.
// * Gravity in W: the drive-long mean of a_W - R_WB f_B (a_W from the node velocities' end-to-end change).
//   The accelerometer bias along the (nearly constant) vertical is indistinguishable from gravity there; this
//   attributes it to gravity, and |g_W| is then checked against normal gravity.
// * Biases: least squares of the linearised 1 s residuals with g_W fixed (rotation rows J_Rg bg = r_R,
//   velocity rows J_vg bg + J_va ba = R_i^T (v_j - v_i - g_W T) - dv).
// Then every 0.1 s and 1 s interval is evaluated with the bias-corrected deltas.
TEST_CASE("real data: drive 0042's IMU preintegrated between ground-truth poses matches their relative motion") {
  const std::string drive = kKitti + "/raw/2011_10_03_drive_0042";
  if (!have(drive)) return;
  const auto imu = read_euroc_imu(drive + "/imu_100hz_euroc.csv");
  REQUIRE(imu.ok());
  auto rep = repair_imu(imu.value, drive + "/imu_100hz_euroc.csv");
  REQUIRE_MESSAGE(rep.ok(), rep.error);
  REQUIRE(rep.value.report.ranges.size() == 1);
  auto& samples = rep.value.samples;
  REQUIRE(samples.size() == imu.value.size());  // one dropped, one inserted: row k is sample k again
  const TimeRegularisation reg = regularise_times(&samples);
  MESSAGE("time stamps vs uniform grid: period " << reg.period << " s, residual RMS " << reg.rms_residual * 1e3
                                                 << " ms, max " << reg.max_residual * 1e3 << " ms");
  REQUIRE(reg.applied);

  // Ground-truth poses, one per csv row: t (regularised), p, q (w, x, y, z).
  std::vector<std::string> lines;
  std::string err;
  REQUIRE(text::read_lines(drive + "/oxts_pose_100hz_euroc.csv", &lines, &err));
  struct Pose {
    Eigen::Vector3d p;
    SO3d R;
  };
  std::vector<Pose> poses;
  for (const auto& l : lines) {
    if (l.empty() || l[0] == '#') continue;
    const auto tok = text::split(l, ',');
    REQUIRE(tok.size() == 8);
    double v[8];
    std::string problem;
    for (int k = 0; k < 8; ++k) REQUIRE(text::to_double(tok[std::size_t(k)], &v[k], &problem));
    poses.push_back({Eigen::Vector3d(v[1], v[2], v[3]), SO3d(Eigen::Quaterniond(v[4], v[5], v[6], v[7]))});
  }
  REQUIRE(poses.size() == samples.size());
  const std::size_t glitch = rep.value.report.ranges[0].line_begin;  // csv line of the record before it
  // Nodes: every 10th row away from the repaired rows; velocity by central differences over +-1 row.
  struct Node {
    double t;
    NavState<double> x;
  };
  std::vector<Node> nodes;
  for (std::size_t k = 10; k + 1 < poses.size(); k += 10) {
    const std::size_t line = k + 2;  // csv line of row k (one header line)
    if (line + 4 > glitch && line < glitch + 6) continue;
    NavState<double> x;
    x.R = poses[k].R;
    x.p = poses[k].p;
    x.v = (poses[k + 1].p - poses[k - 1].p) / (samples[k + 1].t - samples[k - 1].t);
    nodes.push_back({samples[k].t, x});
  }
  REQUIRE(nodes.size() > 1000);

  imu::ImuNoise<double> noise;
  auto preintegrate = [&](double ti, double tj) {
    imu::Preintegration<double> pim(Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(), noise);
    const bool ok = pim.integrate_interval(samples, ti, tj);
    return std::make_pair(ok, pim);
  };
  auto regular_pair = [&](std::size_t i, std::size_t j, double T) {
    return j < nodes.size() && std::abs(nodes[j].t - nodes[i].t - T) < 0.005;
  };

  // Gravity in W.
  Eigen::Vector3d sum_f = Eigen::Vector3d::Zero();
  for (std::size_t k = 1; k + 1 < poses.size(); ++k) sum_f += poses[k].R * samples[k].acc * (samples[k + 1].t - samples[k].t);
  const double T_all = nodes.back().t - nodes.front().t;
  const Eigen::Vector3d g_W = (nodes.back().x.v - nodes.front().x.v - sum_f) / T_all;
  const double tilt = std::acos(-g_W.z() / g_W.norm());

  // Least squares for [bg, ba] over non-overlapping 1 s intervals.
  Eigen::Matrix<double, 6, 6> H = Eigen::Matrix<double, 6, 6>::Zero();
  Eigen::Matrix<double, 6, 1> rhs = Eigen::Matrix<double, 6, 1>::Zero();
  for (std::size_t i = 0; i + 10 < nodes.size(); i += 10) {
    const std::size_t j = i + 10;
    if (!regular_pair(i, j, 1.0)) continue;
    auto [ok, pim] = preintegrate(nodes[i].t, nodes[j].t);
    if (!ok) continue;
    const auto& a = nodes[i].x;
    const auto& b = nodes[j].x;
    const double T = pim.delta_t();
    const Eigen::Matrix3d RiT = a.R.matrix().transpose();
    Eigen::Matrix<double, 6, 6> A = Eigen::Matrix<double, 6, 6>::Zero();
    Eigen::Matrix<double, 6, 1> y;
    A.block<3, 3>(0, 0) = pim.J_R_bg();
    y.head<3>() = pim.delta_R().inverse().compose(a.R.inverse() * b.R).log();
    A.block<3, 3>(3, 0) = pim.J_v_bg();
    A.block<3, 3>(3, 3) = pim.J_v_ba();
    y.tail<3>() = RiT * (b.v - a.v - g_W * T) - pim.delta_v();
    // Rows weighted by their expected scales: 1e-3 rad and 1e-2 m/s.
    Eigen::Matrix<double, 6, 1> w;
    w << 1e3, 1e3, 1e3, 1e2, 1e2, 1e2;
    A = w.asDiagonal() * A;
    y = w.asDiagonal() * y;
    H += A.transpose() * A;
    rhs += A.transpose() * y;
  }
  const Eigen::Matrix<double, 6, 1> sol = H.ldlt().solve(rhs);
  const Eigen::Vector3d bg = sol.head<3>(), ba = sol.tail<3>();
  MESSAGE("drive 0042 implied biases: bg = " << bg.transpose() << " rad/s, ba = " << ba.transpose()
                                             << " m/s^2; gravity in W = " << g_W.transpose() << " (|g| = " << g_W.norm()
                                             << " m/s^2, tilt of W " << tilt * 180 / M_PI << " deg)");
  // Karlsruhe (49.0 N, ~115 m): normal gravity 9.8097 m/s^2 (Somigliana, minus 0.3086e-5/m * h). The vertical
  // accelerometer bias absorbed here is at most a few 0.01 m/s^2 for this class of unit: 0.05 m/s^2.
  CHECK(std::abs(g_W.norm() - 9.8097) < 0.05);
  CHECK(bg.norm() < 0.01);  // larger would mean a frame or time error, not a bias
  CHECK(ba.norm() < 0.5);

  // Bounds. These are NOT derived from the IMU's noise: the ground truth dominates. The 100 Hz oxts attitude
  // differenced per sample disagrees with the gyro by 0.034 rad/s RMS (its own jitter; the yaw-rate scale
  // agrees to 0.1 %, so it is not a frame or scale error), which gives the ~0.06 deg seen over 0.1 s;
  // velocities differenced over 0.02 s carry the position solution's mm-level jitter (0.05-0.1 m/s).
  // So these are gross-error guards at ~3x the RMS observed when this test was written (0.064 / 0.162 deg,
  // 0.093 / 0.102 m/s, 0.0053 / 0.068 m at 0.1 / 1 s): a gyro sign or axis error, a one-sample time
  // shift or a wrong gravity would exceed them (the rotation over 0.1 s alone is 0.77 deg RMS).
  const auto kBoundR = [](double T) { return (T < 0.5 ? 0.2 : 0.5) * M_PI / 180; };
  const auto kBoundV = [](double) { return 0.3; };
  const auto kBoundP = [](double T) { return T < 0.5 ? 0.02 : 0.2; };
  for (double T : {0.1, 1.0}) {
    const std::size_t step = T < 0.5 ? 1 : 10;
    double sR = 0, sv = 0, sp = 0, mR = 0, mv = 0, mp = 0, sR0 = 0, sv0 = 0, sp0 = 0;
    int n = 0;
    for (std::size_t i = 0; i + step < nodes.size(); i += step) {
      const std::size_t j = i + step;
      if (!regular_pair(i, j, T)) continue;
      auto [ok, pim] = preintegrate(nodes[i].t, nodes[j].t);
      if (!ok) continue;
      const auto& a = nodes[i].x;
      const auto& b = nodes[j].x;
      const double dt = pim.delta_t();
      const Eigen::Matrix3d RiT = a.R.matrix().transpose();
      const Eigen::Vector3d v_rel = RiT * (b.v - a.v - g_W * dt);
      const Eigen::Vector3d p_rel = RiT * (b.p - a.p - a.v * dt - 0.5 * g_W * dt * dt);
      const SO3d R_rel = a.R.inverse() * b.R;
      const double eR = pim.corrected_R(bg).inverse().compose(R_rel).log().norm();
      const double ev = (v_rel - pim.corrected_v(bg, ba)).norm();
      const double ep = (p_rel - pim.corrected_p(bg, ba)).norm();
      sR0 += std::pow(pim.delta_R().inverse().compose(R_rel).log().norm(), 2);
      sv0 += (v_rel - pim.delta_v()).squaredNorm();
      sp0 += (p_rel - pim.delta_p()).squaredNorm();
      sR += eR * eR;
      sv += ev * ev;
      sp += ep * ep;
      mR = std::max(mR, eR);
      mv = std::max(mv, ev);
      mp = std::max(mp, ep);
      ++n;
    }
    REQUIRE(n > 50);
    const double rR = std::sqrt(sR / n), rv = std::sqrt(sv / n), rp = std::sqrt(sp / n);
    MESSAGE("drive 0042, " << n << " intervals of " << T << " s: RMS |e_R| " << rR * 180 / M_PI << " deg (max "
                           << mR * 180 / M_PI << "), RMS |e_v| " << rv << " m/s (max " << mv << "), RMS |e_p| " << rp
                           << " m (max " << mp << "); zero-bias deltas: RMS |e_R| " << std::sqrt(sR0 / n) * 180 / M_PI
                           << " deg, |e_v| " << std::sqrt(sv0 / n) << " m/s, |e_p| " << std::sqrt(sp0 / n) << " m");
    CHECK(rR < kBoundR(T));
    CHECK(rv < kBoundV(T));
    CHECK(rp < kBoundP(T));
  }
}

TEST_CASE("real data: calibration in three spellings; T_BC of 0000 agrees with the raw 2011_09_26 files") {
  if (!have(kKitti + "/tracking/calib/0000.txt")) return;
  for (const auto& seq : kTrackingSeqs) {
    const auto c = read_tracking_calib(kKitti + "/tracking/calib/" + seq + ".txt");
    CHECK_MESSAGE(c.ok(), c.error);
  }
  const auto a = read_tracking_calib(kKitti + "/tracking/calib/0000.txt");
  const auto b = read_tracking_calib(kKitti + "/tracking/calib-original-format/0000.txt");
  const auto r = read_raw_calib(kKitti + "/raw/2011_09_26");
  REQUIRE_MESSAGE(a.ok(), a.error);
  REQUIRE_MESSAGE(b.ok(), b.error);
  REQUIRE_MESSAGE(r.ok(), r.error);
  const Eigen::Matrix4d Ta = a.value.T_BC(), Tb = b.value.T_BC(), Tr = r.value.T_BC();
  CHECK((Ta - Tb).norm() == 0.0);  // the same digits in two spellings
  const double dt = (Ta.topRightCorner<3, 1>() - Tr.topRightCorner<3, 1>()).norm();
  const double dR = SO3d(Eigen::Matrix3d(Ta.topLeftCorner<3, 3>().transpose() * Tr.topLeftCorner<3, 3>())).log().norm();
  MESSAGE("T_BC (0000, tracking):\n" << Ta << "\nraw 2011_09_26 vs tracking 0000: |dt| " << dt << " m, |dR| " << dR << " rad");
  // The raw files print 7 significant digits (rounding <= 5e-7 relative per entry), the tracking ones 10.
  // T_BC chains three rigid transforms with |t| <= 1 m and t2 = P2[.,3]/f: each entry's rounding moves
  // rotation by <= ~3 * 5e-7 rad per transform and translation by <= 5e-7 (1 + |t|) per transform, so
  // |dR| <= 3 * 3 * 5e-7 = 4.5e-6 rad and |dt| <= 3 * 1e-6 + 1 m * 4.5e-6 < 1e-5 m.
  CHECK(dR < 4.5e-6);
  CHECK(dt < 1e-5);
  // Sanity of the frames: the camera's optical axis (z) points along the body's forward x.
  const Eigen::Vector3d z_in_B = Ta.topLeftCorner<3, 3>() * Eigen::Vector3d::UnitZ();
  CHECK(z_in_B.x() > 0.99);
}
