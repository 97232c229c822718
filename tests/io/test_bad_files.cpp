// Crafted bad input for the KITTI readers and the IMU repair: each gives its documented error (naming file
// and line) or its documented repair (docs/imu_gnss.md).
#include <doctest/doctest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>

#include "dynavig/io/imu_repair.hpp"
#include "dynavig/io/kitti_calib.hpp"
#include "dynavig/io/kitti_oxts.hpp"
#include "dynavig/io/kitti_timestamps.hpp"
#include "support/scratch_dir.hpp"

namespace fs = std::filesystem;
using namespace dynavig::io;

namespace {

fs::path scratch() {
  static const dynavig::test::ScratchDir dir("io_test");  // removed at exit
  return dir.dir;
}
std::string write(const std::string& name, const std::string& content) {
  const fs::path p = scratch() / name;
  fs::create_directories(p.parent_path());
  std::ofstream(p) << content;
  return p.string();
}
bool contains(const std::string& s, const std::string& what) { return s.find(what) != std::string::npos; }

// A valid 30-column record (trailing space, as KITTI writes them).
std::string record(double lat = 49.0, const std::string& extra = "") {
  std::string s = std::to_string(lat) + " 8.4 112.8 0.02 0.001 -1.2 -3.3 1.1 3.5 0.03 -0.03 -0.29 0.03 9.99 -0.3 -0.19 9.99 "
                  "-0.017 0.024 0.145 -0.017 0.021 0.145 0.49 0.068 4 10 4 4 0" + extra + " ";
  return s;
}

// KITTI-style time stamp of t seconds after 2011-09-26 13:00:00.
std::string stamp(double t) {
  const int whole = int(std::floor(t));
  const long nanos = std::lround((t - whole) * 1e9);
  char buf[64];
  std::snprintf(buf, sizeof buf, "2011-09-26 13:%02d:%02d.%09ld", whole / 60, whole % 60, nanos);
  return buf;
}

std::vector<TimedImuRecord> stream(const std::vector<double>& times) {
  std::vector<TimedImuRecord> r;
  for (std::size_t k = 0; k < times.size(); ++k) {
    TimedImuRecord x;
    x.t = times[k];
    x.gyro = Eigen::Vector3d(0.1 * times[k], 0, 0);
    x.acc = Eigen::Vector3d(0, 0, 9.81 + times[k]);
    x.line = k + 1;
    r.push_back(x);
  }
  return r;
}
std::vector<double> regular(int n, double t0 = 10.0, double dt = 0.01) {
  std::vector<double> t;
  for (int k = 0; k < n; ++k) t.push_back(t0 + k * dt);
  return t;
}

}  // namespace

TEST_CASE("oxts tracking file: wrong column count, NaN, unparsable number, empty file, blank line") {
  const std::string good = write("good.txt", record() + "\n" + record(49.1) + "\n");
  const auto ok = read_oxts_tracking(good);
  REQUIRE(ok.ok());
  CHECK(ok.value.size() == 2);
  CHECK(ok.value[1].t == doctest::Approx(0.1));  // frame / 10 without time stamps

  const std::string cols = write("cols.txt", record() + "\n" + "49.0 8.4 112.8\n");
  auto r = read_oxts_tracking(cols);
  CHECK_FALSE(r.ok());
  MESSAGE(r.error);
  CHECK(contains(r.error, cols + ":2: expected 30 columns, found 3"));

  const std::string extra = write("extra.txt", record(49.0, " 7") + "\n");
  r = read_oxts_tracking(extra);
  CHECK(contains(r.error, extra + ":1: expected 30 columns, found 31"));

  std::string nan_line = record();
  nan_line.replace(nan_line.find("112.8"), 5, "nan");
  const std::string nan = write("nan.txt", record() + "\n" + record() + "\n" + nan_line + "\n");
  r = read_oxts_tracking(nan);
  MESSAGE(r.error);
  CHECK(contains(r.error, nan + ":3: column 3: non-finite value 'nan'"));

  std::string bad_line = record();
  bad_line.replace(bad_line.find("8.4"), 3, "8,4");
  const std::string bad = write("bad.txt", bad_line + "\n");
  r = read_oxts_tracking(bad);
  CHECK(contains(r.error, bad + ":1: column 2: not a number: '8,4'"));

  const std::string empty = write("empty.txt", "");
  r = read_oxts_tracking(empty);
  CHECK(contains(r.error, empty + ":0: empty file"));

  const std::string blank = write("blank.txt", record() + "\n\n" + record() + "\n");
  r = read_oxts_tracking(blank);
  CHECK(contains(r.error, blank + ":2: blank line inside the records"));

  r = read_oxts_tracking((scratch() / "missing.txt").string());
  CHECK(contains(r.error, "missing.txt:0: cannot open file"));

  // Times given but not one per record.
  const std::vector<double> one_time = {0.0};
  r = read_oxts_tracking(good, &one_time);
  CHECK(contains(r.error, good + ":0: 2 records but 1 time stamps"));
}

TEST_CASE("time stamps: unparsable, out of range, empty") {
  const std::string f = write("ts.txt", stamp(1.0) + "\n" + stamp(1.01) + "\n2011-09-26 13:00:01,02\n");
  auto r = read_kitti_timestamps(f);
  MESSAGE(r.error);
  CHECK(contains(r.error, f + ":3: unparsable time stamp '2011-09-26 13:00:01,02'"));
  const std::string g = write("ts2.txt", "2011-13-26 13:00:01.000000000\n");
  CHECK(contains(read_kitti_timestamps(g).error, g + ":1: time stamp out of range"));
  const std::string e = write("ts3.txt", "\n\n");
  CHECK(contains(read_kitti_timestamps(e).error, e + ":0: empty file"));
  // Valid: nanosecond digits kept; 2011-09-26 00:00:00 UTC is 1316995200 s after the epoch (calendar.timegm).
  double t;
  std::string problem;
  REQUIRE(parse_kitti_timestamp("2011-09-26 00:00:00.000000000", &t, &problem));
  CHECK(t == 1316995200.0);
  REQUIRE(parse_kitti_timestamp("2011-09-26 13:02:25.964389445", &t, &problem));
  // double resolution at 1.3e9 s is 2.4e-7 s (kitti_timestamps.hpp).
  CHECK(std::abs(t - 1316995200.0 - (13 * 3600 + 2 * 60 + 25.964389445)) < 2.5e-7);
}

TEST_CASE("raw oxts layout: missing record file, bad time stamp, two records in one file") {
  const fs::path dir = scratch() / "raw_drive" / "oxts";
  fs::create_directories(dir / "data");
  std::ofstream(dir / "timestamps.txt") << stamp(1.0) << "\n" << stamp(1.01) << "\n" << stamp(1.02) << "\n";
  std::ofstream(dir / "data" / "0000000000.txt") << record() << "\n";
  std::ofstream(dir / "data" / "0000000001.txt") << record() << "\n";
  auto r = read_oxts_raw(dir.string());
  MESSAGE(r.error);
  CHECK(contains(r.error, "0000000002.txt:0: cannot open file (record for " + (dir / "timestamps.txt").string() + " line 3)"));
  std::ofstream(dir / "data" / "0000000002.txt") << record() << "\n" << record() << "\n";
  r = read_oxts_raw(dir.string());
  CHECK(contains(r.error, "0000000002.txt:2: more than one record in a raw oxts file"));
  std::ofstream(dir / "data" / "0000000002.txt") << record() << "\n";
  r = read_oxts_raw(dir.string());
  REQUIRE(r.ok());
  CHECK(r.value[2].t - r.value[0].t == doctest::Approx(0.02).epsilon(1e-6));
  std::ofstream(dir / "timestamps.txt") << stamp(1.0) << "\nnot a time\n" << stamp(1.02) << "\n";
  r = read_oxts_raw(dir.string());
  CHECK(contains(r.error, (dir / "timestamps.txt").string() + ":2: unparsable time stamp 'not a time'"));
}

TEST_CASE("calibration: missing key, wrong value count, bad number name file and line") {
  const std::string f = write("calib_missing.txt", "P2: 1 0 0 0 0 1 0 0 0 0 1 0\nR0_rect: 1 0 0 0 1 0 0 0 1\n");
  auto r = read_tracking_calib(f);
  CHECK(contains(r.error, f + ":0: missing key Tr_velo_cam or Tr_velo_to_cam"));
  const std::string g = write("calib_count.txt", "P2: 1 0 0 0 0 1 0 0 0 0 1\n");
  r = read_tracking_calib(g);
  CHECK(contains(r.error, g + ":1: key 'P2': expected 12 values, found 11"));
  const std::string h = write("calib_nan.txt", "P0: 1 0 0\nP2: 1 0 0 0 0 x 0 0 0 0 1 0\n");
  r = read_tracking_calib(h);
  CHECK(contains(r.error, h + ":2: key 'P2' value 6: not a number: 'x'"));
}

TEST_CASE("IMU repair: duplicates are dropped and reported with their lines") {
  auto t = regular(50);
  t.insert(t.begin() + 20, t[19]);  // record 21 repeats record 20's time stamp
  const auto r = repair_imu(stream(t), "dup.txt");
  REQUIRE(r.ok());
  MESSAGE(r.value.report.summary());
  REQUIRE(r.value.report.ranges.size() == 1);
  const auto& range = r.value.report.ranges[0];
  CHECK(range.dropped == 1);
  CHECK(range.inserted == 0);
  CHECK(range.line_begin == 20);
  CHECK(range.line_end == 22);
  CHECK(contains(range.reason, "duplicate time stamp"));
  CHECK(r.value.samples.size() == 50);
}

TEST_CASE("IMU repair: a record stamped too late (drive 0042's kind) is dropped and its slot interpolated") {
  auto t = regular(50);
  t[20] += 0.06;  // +0.07 s step then -0.05 s step, as in drive 0042
  const auto r = repair_imu(stream(t), "late.txt");
  REQUIRE(r.ok());
  MESSAGE(r.value.report.summary());
  REQUIRE(r.value.report.ranges.size() == 1);
  const auto& range = r.value.report.ranges[0];
  CHECK(range.dropped == 1);
  CHECK(range.inserted == 1);
  CHECK(range.line_begin == 20);
  CHECK(range.line_end == 22);
  CHECK(range.t_end - range.t_begin == doctest::Approx(0.02));
  CHECK(contains(range.reason, "backward time step"));
  REQUIRE(r.value.samples.size() == 50);
  // The inserted sample is the linear interpolation of its neighbours (the test stream is linear in t).
  const auto& s = r.value.samples[20];
  CHECK(s.t == doctest::Approx(10.20));
  CHECK(s.gyro.x() == doctest::Approx(0.1 * 10.20));
  CHECK(s.acc.z() == doctest::Approx(9.81 + 10.20));
  for (std::size_t k = 1; k < r.value.samples.size(); ++k) CHECK(r.value.samples[k].t > r.value.samples[k - 1].t);
}

TEST_CASE("IMU repair: a backward outlier (stamped too early) is dropped") {
  auto t = regular(50);
  t[30] -= 0.5;
  const auto r = repair_imu(stream(t), "early.txt");
  REQUIRE(r.ok());
  MESSAGE(r.value.report.summary());
  REQUIRE(r.value.report.ranges.size() == 1);
  CHECK(r.value.report.ranges[0].dropped == 1);
  CHECK(r.value.report.ranges[0].inserted == 1);
  CHECK(contains(r.value.report.ranges[0].reason, "stamped too early"));
}

TEST_CASE("IMU repair: gaps up to 0.1 s are interpolated, longer ones refused naming file and lines") {
  auto t = regular(40);
  std::vector<double> g(t.begin(), t.begin() + 20);
  for (int k = 0; k < 20; ++k) g.push_back(t[19] + 0.09 + 0.01 * k);  // 0.09 s gap: 8 missing samples
  auto r = repair_imu(stream(g), "gap.txt");
  REQUIRE(r.ok());
  MESSAGE(r.value.report.summary());
  REQUIRE(r.value.report.ranges.size() == 1);
  CHECK(r.value.report.ranges[0].inserted == 8);
  CHECK(r.value.report.ranges[0].line_begin == 20);
  CHECK(r.value.report.ranges[0].line_end == 21);

  std::vector<double> h(t.begin(), t.begin() + 20);
  for (int k = 0; k < 20; ++k) h.push_back(t[19] + 0.15 + 0.01 * k);
  r = repair_imu(stream(h), "longgap.txt");
  CHECK_FALSE(r.ok());
  MESSAGE(r.error);
  CHECK(contains(r.error, "longgap.txt:20-21: gap of 0.15 s"));
  CHECK(contains(r.error, "exceeds the repair limit of 0.1 s"));
  CHECK_FALSE(repair_imu(stream({1.0, 1.01}), "short.txt").ok());
}

TEST_CASE("raw oxts folder with backward time, a duplicate and a long gap: repair names timestamps.txt lines") {
  const fs::path dir = scratch() / "raw_bad" / "oxts";
  fs::create_directories(dir / "data");
  // 30 records at 100 Hz; record 11 (line 11) repeats line 10's stamp; record 21 is stamped 0.06 s late.
  std::vector<double> t = regular(30, 1.0, 0.01);
  t[10] = t[9];
  t[20] += 0.06;
  {
    std::ofstream ts(dir / "timestamps.txt");
    for (std::size_t k = 0; k < t.size(); ++k) {
      ts << stamp(t[k]) << "\n";
      char name[32];
      std::snprintf(name, sizeof name, "%010zu.txt", k);
      std::ofstream(dir / "data" / name) << record() << "\n";
    }
  }
  const auto recs = read_oxts_raw(dir.string());
  REQUIRE_MESSAGE(recs.ok(), recs.error);
  const std::string source = (dir / "timestamps.txt").string();
  const auto r = repair_imu(to_imu_records(recs.value), source);
  REQUIRE_MESSAGE(r.ok(), r.error);
  const std::string summary = r.value.report.summary();
  MESSAGE(summary);
  CHECK(contains(summary, source));
  REQUIRE(r.value.report.ranges.size() == 2);
  CHECK(r.value.report.ranges[0].line_begin == 10);
  CHECK(r.value.report.ranges[0].line_end == 12);
  CHECK(contains(r.value.report.ranges[0].reason, "duplicate time stamp"));
  CHECK(r.value.report.ranges[1].line_begin == 20);
  CHECK(r.value.report.ranges[1].line_end == 22);
  CHECK(contains(r.value.report.ranges[1].reason, "line 21 stamped too late"));
  CHECK(r.value.samples.size() == 30);  // one duplicate dropped (its slot interpolated), one late record likewise

  // A 0.2 s hole (records 15-33 missing from a 50-record stream): refused, naming the two lines around it.
  std::vector<double> u = regular(50, 1.0, 0.01);
  u.erase(u.begin() + 15, u.begin() + 34);
  fs::remove_all(dir);
  fs::create_directories(dir / "data");
  {
    std::ofstream ts(dir / "timestamps.txt");
    for (std::size_t k = 0; k < u.size(); ++k) {
      ts << stamp(u[k]) << "\n";
      char name[32];
      std::snprintf(name, sizeof name, "%010zu.txt", k);
      std::ofstream(dir / "data" / name) << record() << "\n";
    }
  }
  const auto recs2 = read_oxts_raw(dir.string());
  REQUIRE(recs2.ok());
  const auto bad = repair_imu(to_imu_records(recs2.value), source);
  CHECK_FALSE(bad.ok());
  MESSAGE(bad.error);
  CHECK(contains(bad.error, source + ":15-16: gap of 0.2"));
}
