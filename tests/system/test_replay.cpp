// The replay end to end (system/replay.hpp, issue 8) on sequences dynavig-sim writes: rendered images,
// 100 Hz IMU with noise and biases, labels as detections, GNSS simulated from the truth.
//
// Bounds. GNSS here is RTK-like, 0.05 m horizontal / 0.10 m vertical (--gnss-sigma 0.05): one fix alone is
// then 0.122 m off in 3-D RMS, so a camera ATE below the 0.10 m says the fusion beats the fixes it
// is given; RPE_t and RPE_R below the 0.03 m and 0.05 deg a frame. The VIO run (GNSS only initialises, from 4 fixes over
// >= 10 m: heading uncertain by ~0.5 deg) drifts, so the fused ATE must be strictly lower. Objects are solved
// after the ego with its poses held, and the map points static objects hand over are the only way they
// reach the ego: their camera ATE may differ from the run without objects only by what those points change,
// bounded here by 5% (two GNSS seeds differ by more than that).

#include <doctest/doctest.h>

#include <nlohmann/json.hpp>

#include <cmath>
#include <fstream>
#include <string>

#include "../support/scratch_dir.hpp"
#include "dynavig/io/trajectory.hpp"
#include "dynavig/sim/sequence.hpp"
#include "dynavig/system/replay.hpp"

namespace {

using namespace dynavig;

struct Sequence {
  test::ScratchDir dir;
  std::string data;
  explicit Sequence(const std::string& scenario, int frames) : dir("replay_" + scenario) {
    sim::SimOptions o;
    o.out_dir = dir.path("sim");
    o.scenario = scenario;
    o.frames = frames;
    sim::SimSummary summary;
    std::string error;
    REQUIRE_MESSAGE(sim::generate_sequence(o, &summary, &error), error);
    data = o.out_dir;
  }
};

const Sequence& urban() {
  static const Sequence s("urban", 100);
  return s;
}

struct Run {
  system::ReplayResult result;
  nlohmann::ordered_json metrics;
  std::string out;
};

Run replay(const Sequence& s, system::ReplayMode mode, const std::string& name, double gnss_sigma = 0.05) {
  system::ReplayOptions o;
  o.data_dir = s.data;
  o.raw_dir = s.data + "/raw/0000";
  o.out_dir = s.dir.path(name);
  o.mode = mode;
  o.gnss_sigma = gnss_sigma;
  const auto in = system::load_replay_input(o);
  REQUIRE_MESSAGE(in.ok(), in.error);
  const auto r = system::run_replay(o, in.value);
  REQUIRE_MESSAGE(r.ok(), r.error);
  Run run{r.value, system::replay_metrics(o, in.value, r.value), o.out_dir};
  MESSAGE(name << ": ATE " << run.result.ate_rmse_m << " m, RPE_t " << run.result.rpe_t_m_per_frame << " m/f, RPE_R "
               << run.result.rpe_r_deg_per_frame << " deg/f, estimated " << run.result.estimated << "/" << run.result.frames.size()
               << ", front-end " << run.result.frontend_ms_median << " ms, back-end " << run.result.backend_ms_median << " ms");
  return run;
}

}  // namespace

const Run& full_run() {
  static const Run run = replay(urban(), system::ReplayMode::kFull, "full");
  return run;
}

TEST_CASE("replay of dynavig-sim urban: outputs, accuracy, ablations") {
  const Sequence& s = urban();
  const Run& full = full_run();

  SUBCASE("output contract") {
    const auto tum = io::read_tum(full.out + "/camera.tum");
    const auto kitti = io::read_kitti_poses(full.out + "/camera.kitti");
    const auto gt = io::read_tum(full.out + "/gt/camera.tum");
    REQUIRE_MESSAGE(tum.ok(), tum.error);
    REQUIRE_MESSAGE(kitti.ok(), kitti.error);
    REQUIRE_MESSAGE(gt.ok(), gt.error);
    // One line per input frame, in frame order, at the frames' raw times.
    REQUIRE(tum.value.size() == 100);
    CHECK(kitti.value.size() == 100);
    REQUIRE(gt.value.size() == 100);
    for (std::size_t k = 0; k < 100; ++k) {
      CHECK(tum.value.t[k] == doctest::Approx(gt.value.t[k]).epsilon(1e-12));
      CHECK(tum.value.T_WC[k].translation().allFinite());
      CHECK((tum.value.T_WC[k].translation() - kitti.value.T_WC[k].translation()).norm() < 1e-6);
    }
    for (std::size_t i = 0; i < full.result.frames.size(); ++i) CHECK(full.result.frames[i].frame == int(i));
    const auto& m = full.metrics;
    for (const char* key : {"ate_rmse_m", "rpe_t_m_per_frame", "rpe_r_deg_per_frame"}) CHECK(m["camera"].contains(key));
    CHECK(m["timing_ms"].contains("frontend"));
    CHECK(m["timing_ms"].contains("backend"));
    CHECK(m.contains("skipped_frames"));
    CHECK(m["estimated_frames"].get<int>() + int(m["skipped_frames"].size()) == 100);
    REQUIRE(!m["objects"].empty());
    for (const auto& [name, ob] : m["objects"].items()) {
      CHECK_MESSAGE(std::ifstream(full.out + "/objects/" + name + ".tum").good(), name);
      for (const char* key : {"ate_rmse_m", "rpe_t_m_per_m", "rpe_r_deg_per_m", "scale_error"}) CHECK_MESSAGE(ob.contains(key), name << "." << key);
    }
    CHECK(std::ifstream(full.out + "/report.png").good());
  }

  SUBCASE("fused accuracy within the issue's bounds") {
    CHECK(full.result.estimated == 100);
    CHECK(full.result.ate_rmse_m < 0.10);
    CHECK(full.result.rpe_t_m_per_frame < 0.03);
    CHECK(full.result.rpe_r_deg_per_frame < 0.05);
    CHECK(full.result.ate_rmse_m > 0);
  }

  SUBCASE("fused strictly better than VIO; objects do not make the camera worse") {
    const Run vio = replay(s, system::ReplayMode::kVio, "vio");
    const Run no_objects = replay(s, system::ReplayMode::kNoObjects, "no_objects");
    CHECK(full.result.ate_rmse_m < vio.result.ate_rmse_m);
    CHECK(full.result.ate_rmse_m <= 1.05 * no_objects.result.ate_rmse_m);
    CHECK(no_objects.result.objects.empty());
  }

  SUBCASE("INS/GNSS (no vision) runs through with every frame") {
    const Run ins = replay(s, system::ReplayMode::kInsGnss, "ins_gnss");
    CHECK(ins.result.estimated == 100);
    // Without vision the fixes alone hold the position: the ATE stays below one fix's 3-D error.
    CHECK(ins.result.ate_rmse_m < 0.122);
  }
}

TEST_CASE("replay: a missing input names the file") {
  const Sequence& s = urban();
  system::ReplayOptions o;
  o.data_dir = s.data;
  o.seq = "0007";
  const auto in = system::load_replay_input(o);
  REQUIRE(!in.ok());
  CHECK(in.error.find("calib/0007.txt") != std::string::npos);
}
