// Round trip: a simulated sequence read back with the project's KITTI readers (include/dynavig/io/) and its
// bad IMU stretches found by the project's IMU repair.
#include <doctest/doctest.h>

#include "dynavig/io/imu_repair.hpp"
#include "dynavig/io/kitti_calib.hpp"
#include "dynavig/io/kitti_oxts.hpp"
#include "dynavig/io/kitti_timestamps.hpp"
#include "dynavig/sim/sequence.hpp"

#include <unistd.h>

#include <filesystem>
#include <string>
#include <vector>

namespace fs = std::filesystem;
using namespace dynavig;

TEST_CASE("round trip: the project's readers load a simulated sequence and repair its bad IMU stretches") {
  const fs::path dir = fs::temp_directory_path() / ("dynavig-test-sim-io-" + std::to_string(::getpid()));
  sim::SimOptions o;
  o.out_dir = dir.string();
  o.frames = 160;
  o.scenario = "stop-and-go";
  o.seed = 9;
  o.bad_imu = true;
  o.bad_stretches = 3;
  o.render = false;  // trajectory, oxts, IMU and time stamps only: the readers under test do not read images
  sim::SimSummary sum;
  std::string err;
  REQUIRE_MESSAGE(sim::generate_sequence(o, &sum, &err), err);

  // calibration: the reader's T_C2_B is the simulator's (P2[2,3] = 0 makes DESIGN's t2 exact)
  const auto calib = io::read_tracking_calib((dir / "calib" / "0000.txt").string());
  REQUIRE_MESSAGE(calib.ok(), calib.error);
  CHECK((calib.value.T_C2_B() - sum.calib.T_C2_B()).cwiseAbs().maxCoeff() < 1e-12);
  CHECK((calib.value.P2 - sum.calib.P[2]).cwiseAbs().maxCoeff() == 0.0);

  // frame times and the 10 Hz oxts: poses, velocities and times are the trajectory's
  const auto times = io::read_kitti_timestamps((dir / "raw" / "0000" / "image_02" / "timestamps.txt").string());
  REQUIRE_MESSAGE(times.ok(), times.error);
  REQUIRE(times.value.size() == sum.frame_times.size());
  const auto oxts = io::read_oxts_tracking((dir / "oxts" / "0000.txt").string(), &times.value);
  REQUIRE_MESSAGE(oxts.ok(), oxts.error);
  REQUIRE(oxts.value.size() == sum.frame_times.size());
  const gnss::LocalTangentPlane ltp(o.origin);
  double dp = 0, dR = 0, dv = 0, dt = 0;
  for (std::size_t k = 0; k < oxts.value.size(); ++k) {
    const auto nav = oxts.value[k].nav_state(ltp);
    const sim::EgoState e = sum.scenario.ego.state(sum.frame_times[k]);
    dp = std::max(dp, (nav.p + sum.p_origin_N - e.T_NB.translation()).norm());
    dR = std::max(dR, (nav.R.matrix() - e.T_NB.so3().matrix()).cwiseAbs().maxCoeff());
    dv = std::max(dv, (nav.v - e.v_N).norm());
    dt = std::max(dt, std::abs((oxts.value[k].t - oxts.value[0].t) - (sum.frame_times[k] - sum.frame_times[0])));
  }
  CHECK(dp < 3e-7);  // 14 significant digits of latitude
  CHECK(dR < 1e-12);
  CHECK(dv < 1e-12);
  CHECK(dt < 1e-6);  // the reader's epoch seconds (~1.3e9 s) keep ~2e-7 s
  MESSAGE("tracking oxts via io::read_oxts_tracking: " << dp << " m, " << dR << " (rotation entries), " << dv << " m/s, " << dt
                                                        << " s");

  // the raw 100 Hz records and their repair
  const auto raw = io::read_oxts_raw((dir / "raw" / "0000" / "oxts").string());
  REQUIRE_MESSAGE(raw.ok(), raw.error);
  CHECK(static_cast<int>(raw.value.size()) == sum.imu_records_written);
  std::vector<io::TimedImuRecord> rec;
  for (std::size_t k = 0; k < raw.value.size(); ++k) {
    io::TimedImuRecord r;
    r.t = raw.value[k].t, r.gyro = raw.value[k].gyro(), r.acc = raw.value[k].acc(), r.line = k + 1;
    rec.push_back(r);
  }
  const auto repaired = io::repair_imu(rec, (dir / "raw" / "0000" / "oxts").string());
  REQUIRE_MESSAGE(repaired.ok(), repaired.error);
  MESSAGE(repaired.value.report.summary());
  for (const auto& b : sum.bad_stretches)
    MESSAGE("injected: " << std::string(sim::bad_stretch_name(b.kind)) << " at clean record " << b.first << ", " << b.count << " record(s)"
                         << (b.kind == sim::BadStretch::TimeStep ? ", time error " + std::to_string(b.time_error) + " s" : ""));
  // one repaired range per injected stretch, and a uniform 100 Hz stream out
  CHECK(repaired.value.report.ranges.size() == sum.bad_stretches.size());
  const auto& s = repaired.value.samples;
  double worst_spacing = 0.0;
  for (std::size_t k = 1; k < s.size(); ++k) worst_spacing = std::max(worst_spacing, std::abs(s[k].t - s[k - 1].t - 0.01));
  CHECK(worst_spacing < 1e-6);
  CHECK(static_cast<int>(s.size()) == sum.imu_records_clean);

  std::error_code ec;
  fs::remove_all(dir, ec);
}
