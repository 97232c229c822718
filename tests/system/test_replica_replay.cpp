// The replay on a KITTI replica (issue 8's short replica run): dynavig-sim --from-kitti renders the first 80
// frames of tracking 0003 (the real trajectory, frame times, calibration and object tracks of KITTI, with
// rendered images and an IMU synthesised from the trajectory), replayed with the label boxes and with the
// real RRC detector's boxes (misses, false positives, loose boxes). tools/kitti_replicas.sh runs every sequence.
//
// Bounds: GNSS RTK-like, 0.05 m horizontal / 0.10 m vertical, so one fix alone is 0.122 m off in 3-D RMS
// and a camera ATE below the 0.10 m says the fusion beats its fixes; RPE_t below 0.03 m and RPE_R
// below 0.05 deg a frame (the bounds for the simulated default, which this drive at 11 m/s also
// meets: measured 0.045 m, 0.0063 m/f, 0.038 deg/f with labels). The VIO run (GNSS only initialises) drifts
// (measured 0.20 m), so the fused ATE must be lower. The detector's boxes only change which features are
// taken for static, so the camera must meet the same bounds with them.

#include <doctest/doctest.h>

#include <nlohmann/json.hpp>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>

#include "../support/scratch_dir.hpp"
#include "dynavig/io/trajectory.hpp"
#include "dynavig/sim/replica.hpp"
#include "dynavig/system/replay.hpp"

// A namespace per file: the system tests build as one translation unit (tests/system/CMakeLists.txt).
namespace test_replica_replay {

namespace {

using namespace dynavig;

const std::string kTracking = std::string(DYNAVIG_SHARED_DATA) + "/kitti/tracking";

system::ReplayResult replay(const std::string& data, const std::string& out, system::ReplayMode mode, const std::string& detections) {
  system::ReplayOptions o;
  o.data_dir = data;
  o.seq = "0003";
  o.raw_dir = data + "/raw/0003";
  o.out_dir = out;
  o.mode = mode;
  o.gnss_sigma = 0.05;
  o.detections = detections;
  const auto in = system::load_replay_input(o);
  REQUIRE_MESSAGE(in.ok(), in.error);
  const auto r = system::run_replay(o, in.value);
  REQUIRE_MESSAGE(r.ok(), r.error);
  MESSAGE(std::string(system::to_string(mode)) << " with " << detections << ": ATE " << r.value.ate_rmse_m << " m, RPE_t " << r.value.rpe_t_m_per_frame
                                  << " m/f, RPE_R " << r.value.rpe_r_deg_per_frame << " deg/f, " << r.value.objects.size() << " objects");
  // The output contract: one pose line a frame, every frame estimated or listed with its reason.
  const auto tum = io::read_tum(out + "/camera.tum");
  REQUIRE_MESSAGE(tum.ok(), tum.error);
  CHECK(tum.value.T_WC.size() == 80);
  CHECK(r.value.frames.size() == 80);
  for (const auto& f : r.value.frames) CHECK_MESSAGE((f.estimated || !f.reason.empty()), "frame " << f.frame);
  for (const auto& ob : r.value.objects) {
    for (const auto& e : ob.estimates) CHECK_MESSAGE((e.T_NO.translation().allFinite() && std::isfinite(e.T_NO.yaw()) && std::isfinite(e.scale)), ob.name);
  }
  return r.value;
}

}  // namespace

TEST_CASE("replay of a KITTI replica: tracking 0003, 80 frames, label and RRC boxes") {
  if (!std::filesystem::exists(kTracking + "/oxts/0003.txt")) {
    MESSAGE("SKIPPED: " << kTracking << " not found (real KITTI data lives in ../shared/data beside the clone)");
    WARN_MESSAGE(false, "SKIPPED: real-data test, " << kTracking << " not found");
    return;
  }
  test::ScratchDir dir("replica_replay");
  sim::ReplicaOptions ro;
  ro.kitti_dir = kTracking;
  ro.out_dir = dir.path("sim");
  ro.seq = "0003";
  ro.frames = 80;
  sim::ReplicaSummary summary;
  std::string error;
  REQUIRE_MESSAGE(sim::generate_replica(ro, &summary, &error), error);

  const auto labels = replay(ro.out_dir, dir.path("labels"), system::ReplayMode::kFull, "labels");
  CHECK(labels.ate_rmse_m < 0.10);
  CHECK(labels.rpe_t_m_per_frame < 0.03);
  CHECK(labels.rpe_r_deg_per_frame < 0.05);
  CHECK(labels.objects.size() > 0);

  const auto rrc = replay(ro.out_dir, dir.path("rrc"), system::ReplayMode::kFull, "rrc:" + kTracking + "/detections/rrc");
  CHECK(rrc.ate_rmse_m < 0.10);
  CHECK(rrc.rpe_t_m_per_frame < 0.03);
  CHECK(rrc.rpe_r_deg_per_frame < 0.05);

  const auto vio = replay(ro.out_dir, dir.path("vio"), system::ReplayMode::kVio, "labels");
  CHECK(labels.ate_rmse_m < vio.ate_rmse_m);
}

TEST_CASE("replay: an RRC folder without the sequence's files names the folder") {
  test::ScratchDir dir("replica_rrc_missing");
  std::filesystem::create_directories(dir.path("rrc/Car"));
  system::ReplayOptions o;
  o.data_dir = kTracking;
  o.seq = "0003";
  o.detections = "rrc:" + dir.path("rrc");
  if (!std::filesystem::exists(kTracking + "/oxts/0003.txt")) {
    MESSAGE("SKIPPED: " << kTracking << " not found");
    return;
  }
  const auto in = system::load_replay_input(o);
  REQUIRE_FALSE(in.ok());
  CHECK(in.error.find(dir.path("rrc")) != std::string::npos);
  CHECK(in.error.find("0003.txt") != std::string::npos);
}

}  // namespace test_replica_replay
