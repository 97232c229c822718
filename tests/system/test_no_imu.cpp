// The estimator without an IMU (issue 8's "no IMU" ablation, EstimatorOptions::use_imu = false, replay mode
// no-imu) on dynavig-sim urban: vision + GNSS + objects, a constant-velocity model between keyframes,
// initialisation from the GNSS fixes alone.
//
// Bounds. GNSS is RTK-like, 0.05 m horizontal / 0.10 m vertical, as in test_replay.cpp: one fix alone is
// 0.122 m off in 3-D RMS (sqrt(0.05^2 + 0.05^2 + 0.10^2)), so a camera ATE below 0.122 m says vision adds
// to the fixes it is given even without the IMU. Every frame must be estimated, with finite poses (no NaN
// anywhere in the outputs), and the metrics must name the mode.

#include <doctest/doctest.h>

#include <nlohmann/json.hpp>

#include <cmath>
#include <string>

#include "../support/scratch_dir.hpp"
#include "dynavig/io/trajectory.hpp"
#include "dynavig/sim/sequence.hpp"
#include "dynavig/system/replay.hpp"

// A namespace per file: the system tests build as one translation unit (tests/system/CMakeLists.txt).
namespace test_no_imu {

using namespace dynavig;

TEST_CASE("no-IMU mode on dynavig-sim urban: every frame, finite, camera ATE below the fixes' own error") {
  system::ReplayMode mode = system::ReplayMode::kFull;
  REQUIRE(system::parse_replay_mode("no-imu", &mode));
  CHECK(mode == system::ReplayMode::kNoImu);
  CHECK(std::string(system::to_string(mode)) == "no-imu");

  test::ScratchDir dir("no_imu_urban");
  sim::SimOptions so;
  so.out_dir = dir.path("sim");
  so.scenario = "urban";
  so.frames = 100;
  sim::SimSummary summary;
  std::string error;
  REQUIRE_MESSAGE(sim::generate_sequence(so, &summary, &error), error);

  system::ReplayOptions o;
  o.data_dir = so.out_dir;
  o.raw_dir = so.out_dir + "/raw/0000";
  o.out_dir = dir.path("no_imu");
  o.mode = system::ReplayMode::kNoImu;
  o.gnss_sigma = 0.05;
  const auto in = system::load_replay_input(o);
  REQUIRE_MESSAGE(in.ok(), in.error);
  const auto r = system::run_replay(o, in.value);
  REQUIRE_MESSAGE(r.ok(), r.error);
  const auto& res = r.value;
  MESSAGE("no-imu: ATE " << res.ate_rmse_m << " m, RPE_t " << res.rpe_t_m_per_frame << " m/f, RPE_R " << res.rpe_r_deg_per_frame
                         << " deg/f, estimated " << res.estimated << "/" << res.frames.size() << ", keyframes " << res.stats.keyframes
                         << ", failed solves " << res.stats.failed_solves);

  CHECK(res.estimated == 100);
  REQUIRE(res.frames.size() == 100);
  for (const auto& f : res.frames) {
    CHECK_MESSAGE(f.T_NB.translation().allFinite(), "frame " << f.frame);
    CHECK_MESSAGE(f.T_NB.so3().quaternion().coeffs().allFinite(), "frame " << f.frame);
    CHECK_MESSAGE(f.v_N.allFinite(), "frame " << f.frame);
  }
  const auto tum = io::read_tum(o.out_dir + "/camera.tum");
  REQUIRE_MESSAGE(tum.ok(), tum.error);
  CHECK(tum.value.size() == 100);

  CHECK(std::isfinite(res.rpe_t_m_per_frame));
  CHECK(std::isfinite(res.rpe_r_deg_per_frame));
  CHECK(res.ate_rmse_m > 0);
  CHECK(res.ate_rmse_m < 0.122);

  const auto metrics = system::replay_metrics(o, in.value, res);
  CHECK(metrics["mode"].get<std::string>() == "no-imu");
}

}  // namespace test_no_imu
