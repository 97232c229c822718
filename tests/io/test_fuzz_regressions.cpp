// Inputs found by the fuzzers (tests/fuzz/, tools/fuzz.sh), or written by hand against a fuzz target's
// property when the bounded runs had not reached it, each reduced to what triggers the finding, with the
// reader's documented answer. Without the fix named in each case, the case crashes or fails here.
#include <doctest/doctest.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>

#include <sys/resource.h>

#include "dynavig/io/bal.hpp"
#include "dynavig/io/imu_repair.hpp"
#include "dynavig/io/kitti_calib.hpp"
#include "dynavig/io/kitti_labels.hpp"
#include "dynavig/io/kitti_timestamps.hpp"
#include "dynavig/io/trajectory.hpp"
#include "support/scratch_dir.hpp"

namespace fs = std::filesystem;
using namespace dynavig::io;

namespace {

bool starts_with(const std::string& s, const std::string& prefix) { return s.compare(0, prefix.size(), prefix) == 0; }

// Peak resident memory of this process so far, MiB (Linux: ru_maxrss in KiB).
double peak_rss_mib() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return double(usage.ru_maxrss) / 1024.0;
}

std::string write_scratch(const std::string& name, const std::string& content) {
  static const dynavig::test::ScratchDir dir("fuzz_regressions");  // removed at exit
  const fs::path p = dir.dir / name;
  std::ofstream(p, std::ios::binary) << content;
  return p.string();
}

}  // namespace

// fuzz_kitti_calib: a line of only form feeds (or vertical tabs) was not blank for text::blank (" \t") but
// had no tokens for text::split (isspace), so the calibration reader read tok[0] of an empty vector
// (UBSan: reference binding to null pointer; a segfault without sanitizers). Fix: text::blank uses the
// same white space as text::split.
TEST_CASE("fuzz regression: a line of form feeds in a calibration or TUM file is blank") {
  CHECK(text::blank("\f\f\v \t\r"));
  CHECK(text::split("\f\f\v \t\r").empty());

  const auto calib = parse_tracking_calib("calib.txt", {"P2: 1 2 3", "\f\f"});
  REQUIRE_FALSE(calib.ok());
  CHECK(starts_with(calib.error, "calib.txt:1: key 'P2': expected 12 values, found 3"));

  RawCalibText raw;
  raw.cam_to_cam_path = "cam_to_cam.txt";
  raw.cam_to_cam = {"calib_time: 09-Jan-2012 14:00:00", "\v"};
  const auto from_raw = parse_raw_calib(raw);
  REQUIRE_FALSE(from_raw.ok());
  CHECK(starts_with(from_raw.error, "cam_to_cam.txt:0: empty calibration file"));

  const std::string tum = write_scratch("ff.tum", "\f\n1 0 0 0 0 0 0 1\n");
  const auto traj = read_tum(tum);
  REQUIRE(traj.ok());
  CHECK(traj.value.size() == 1);
  std::remove(tum.c_str());
}

// fuzz_bal (-malloc_limit_mb=1024): the header's counts sized the arrays before any data was read, so a
// 20-byte file announcing 1e8 observations (or cameras) allocated and zeroed 2.4 GB (7.2 GB) before
// failing as truncated. Fix: space grows with the data read. Bound: the parse may add at most 64 MiB to
// the peak (the data here is a few bytes; the old code added >= 2.4 GB).
TEST_CASE("fuzz regression: BAL header counts do not size memory before the data is read") {
  const double before = peak_rss_mib();
  const auto observations = parse_bal("big.txt", {"1 1 100000000", "0 0 1 2"});
  REQUIRE_FALSE(observations.ok());
  CHECK(starts_with(observations.error, "big.txt:2: truncated: the header announces 100000000 observations"));
  const auto cameras = parse_bal("big.txt", {"100000000 1 1", "0 0 1 2"});
  REQUIRE_FALSE(cameras.ok());
  CHECK(starts_with(cameras.error, "big.txt:2: truncated: expected 900000003 parameter values"));
  CHECK(peak_rss_mib() - before < 64.0);
}

// fuzz_kitti_timestamps property "time of day in range" (a hand-written input: %2d reads "-1"): negative
// hours, minutes and seconds were accepted and moved the time before the line's date. Fix: range checks
// on both ends.
TEST_CASE("fuzz regression: KITTI time stamps with negative clock fields are rejected") {
  for (const char* bad : {"2011-09-26 -1:00:00.5", "2011-09-26 13:-5:00.5", "2011-09-26 13:02:-9.5"}) {
    const auto r = parse_kitti_timestamps("t.txt", {bad});
    REQUIRE_FALSE(r.ok());
    CHECK(starts_with(r.error, "t.txt:1: time stamp out of range"));
  }
  const auto good = parse_kitti_timestamps("t.txt", {"2011-09-26 00:00:00.000000000", "2011-09-26 23:59:60.5"});
  REQUIRE(good.ok());
  CHECK(good.value[1] - good.value[0] == doctest::Approx(86400.5).epsilon(1e-12));
}

// fuzz_kitti_calib property "T_BC finite" (hand-written inputs): a calibration with P2 = 0 or a zero /
// non-rotation block was accepted and T_BC() came out inf / NaN. Fix: calib_detail::usable rejects
// non-positive focal lengths and rotation blocks off SO(3) by more than kRotationTolerance.
TEST_CASE("fuzz regression: calibrations that give a non-finite T_BC are rejected") {
  const std::string I12 = " 1 0 0 0 0 1 0 0 0 0 1 0";
  const std::string P2 = "P2: 721.5 0 609.6 44.9 0 721.5 172.9 0.2 0 0 1 0.003";
  auto calib = [&](const std::string& p2, const std::string& rect, const std::string& velo_cam) {
    return parse_tracking_calib("c.txt", {p2, "R_rect " + rect, "Tr_velo_cam" + velo_cam, "Tr_imu_velo" + I12});
  };
  const auto good = calib(P2, "1 0 0 0 1 0 0 0 1", I12);
  REQUIRE(good.ok());
  CHECK(good.value.T_BC().allFinite());

  const auto zero_p2 = calib("P2: 0 0 0 0 0 0 0 0 0 0 0 0", "1 0 0 0 1 0 0 0 1", I12);
  REQUIRE_FALSE(zero_p2.ok());
  CHECK(starts_with(zero_p2.error, "c.txt:1: key 'P2': focal lengths fx = 0.000000, fy = 0.000000 must be positive"));

  const auto zero_rect = calib(P2, "0 0 0 0 0 0 0 0 0", I12);
  REQUIRE_FALSE(zero_rect.ok());
  CHECK(starts_with(zero_rect.error, "c.txt:2: key 'R_rect': not a rotation"));

  const auto scaled = calib(P2, "1 0 0 0 1 0 0 0 1", " 2 0 0 0 0 2 0 0 0 0 2 0");
  REQUIRE_FALSE(scaled.ok());
  CHECK(starts_with(scaled.error, "c.txt:3: key 'Tr_velo_cam': not a rotation"));

  const auto reflection = calib(P2, "1 0 0 0 1 0 0 0 -1", I12);
  REQUIRE_FALSE(reflection.ok());
  CHECK(starts_with(reflection.error, "c.txt:2: key 'R_rect': not a rotation"));

  const std::string T_huge = " 1 0 0 1e308 0 1 0 1e308 0 0 1 1e308";  // finite, but their sum is not
  const auto huge = parse_tracking_calib("c.txt", {P2, "R_rect 1 0 0 0 1 0 0 0 1", "Tr_velo_cam" + T_huge, "Tr_imu_velo" + T_huge});
  REQUIRE_FALSE(huge.ok());
  CHECK(starts_with(huge.error, "c.txt:1: key 'P2': T_BC is not finite"));
}

// fuzz_detections (ASan: allocator out of memory, 48 GB): a 23-byte RRC line with frame 2000000000 was
// accepted, and frontend::detections_from_labels sized its per-frame table by it. Fix: the object readers
// accept frames up to kMaxLabelFrame (10^6; the table is then at most 24 MB).
TEST_CASE("fuzz regression: object files with a wild frame number are rejected") {
  const auto rrc = parse_rrc_detections("d.txt", {"0,1,2,3,4,0.5", "2000000000,0,0,1,1,0.5"}, "Car");
  REQUIRE_FALSE(rrc.ok());
  CHECK(starts_with(rrc.error, "d.txt:2: frame 2000000000 beyond the largest accepted, 1000000"));
  const std::string rest = " 0 Car 0 0 -1 100 100 200 200 1.5 1.6 3.9 1 1.7 20 0";
  const auto labels = parse_kitti_labels("l.txt", {"1000001" + rest});
  REQUIRE_FALSE(labels.ok());
  CHECK(starts_with(labels.error, "l.txt:1: frame 1000001 beyond the largest accepted"));
  const auto last = parse_kitti_labels("l.txt", {std::to_string(kMaxLabelFrame) + rest});
  REQUIRE(last.ok());
  CHECK(last.value[0].frame == kMaxLabelFrame);
}

// fuzz_euroc_imu (-malloc_limit_mb=1024: malloc(1879048192) after 2 minutes): 1500 lines stamped 2 us
// apart with a 0.1 s gap every third record gave a 2 us nominal period, and each gap was filled with
// 49999 samples. Fix: repair_imu refuses nominal periods below min_nominal_period (1e-4 s). Here 300
// records (without the fix: 5 million samples inserted and a success).
TEST_CASE("fuzz regression: IMU repair refuses a nominal period no IMU has") {
  std::vector<TimedImuRecord> records;
  double t = 0;
  for (int i = 0; i < 300; ++i) {
    TimedImuRecord r;
    r.t = t;
    r.line = std::size_t(i + 1);
    records.push_back(r);
    t += i % 3 == 2 ? 0.1 : 2e-6;
  }
  const auto r = repair_imu(records, "imu.csv");
  REQUIRE_FALSE(r.ok());
  CHECK(starts_with(r.error, "imu.csv:0: nominal period 2e-06 s (median spacing) is below 0.0001 s"));

  for (std::size_t k = 0; k < records.size(); ++k) records[k].t = 0.01 * double(k) + (k % 3 == 2 ? 0.05 : 0.0);
  CHECK(repair_imu(records, "imu.csv").ok());  // 100 Hz with late stamps: repaired as before
}
