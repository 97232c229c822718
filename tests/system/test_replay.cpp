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
#include <filesystem>
#include <fstream>
#include <string>

#include "../support/scratch_dir.hpp"
#include "dynavig/io/trajectory.hpp"
#include "dynavig/sim/sequence.hpp"
#include "dynavig/system/replay.hpp"

// A namespace per file: the system tests build as one translation unit (tests/system/CMakeLists.txt).
namespace test_replay {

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

const Run& vio_run() {
  static const Run run = replay(urban(), system::ReplayMode::kVio, "vio");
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
    for (const auto& item : m["objects"].items()) {
      // Named copies, not a structured binding: doctest's CHECK_MESSAGE captures in a lambda, which C++17
      // forbids for structured bindings (GCC accepts it, clang does not).
      const std::string name = item.key();
      const auto& ob = item.value();
      CHECK_MESSAGE(std::ifstream(full.out + "/objects/" + name + ".tum").good(), name);
      for (const char* key : {"ate_rmse_m", "ate_se3_aligned_rmse_m", "ate_sim3_aligned_rmse_m", "rpe_t_m_per_m", "rpe_r_deg_per_m", "scale_error"}) CHECK_MESSAGE(ob.contains(key), name << "." << key);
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
    const Run& vio = vio_run();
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

TEST_CASE("replay: GNSS outage, missing images, frame times matched from the raw records") {
  const Sequence& s = urban();
  namespace fs = std::filesystem;

  SUBCASE("a 5 s GNSS outage degrades towards VIO and recovers") {
    // Half the run without fixes: the error may grow like the VIO run's, but not beyond it (the VIO run of
    // the test above: 0.047 m since max_iterations 20, 0.104 m with 8, 0.200 m before the VIO gauge), and every
    // frame is still estimated.
    system::ReplayOptions o;
    o.data_dir = s.data, o.raw_dir = s.data + "/raw/0000", o.out_dir = s.dir.path("outage"), o.gnss_sigma = 0.05;
    o.gnss_outages = {{3.0, 8.0}};
    const auto in = system::load_replay_input(o);
    REQUIRE_MESSAGE(in.ok(), in.error);
    const auto r = system::run_replay(o, in.value);
    REQUIRE_MESSAGE(r.ok(), r.error);
    MESSAGE("outage 3-8 s: ATE " << r.value.ate_rmse_m << " m, " << in.value.gnss.size() << " fixes");
    for (const auto& f : in.value.gnss) {
      const double t = f.t - in.value.frame_times.front();
      CHECK_MESSAGE((t < 3.0 || t >= 8.0), "a fix at " << t << " s, inside the outage");
    }
    CHECK(r.value.estimated == 100);
    CHECK(r.value.ate_rmse_m < vio_run().result.ate_rmse_m);
  }

  SUBCASE("missing and corrupt images give frames without features, not a stop") {
    const std::string data = s.dir.path("holes");
    fs::copy(s.data, data, fs::copy_options::recursive);
    for (int k = 40; k < 45; ++k) fs::remove(data + "/image_02/0000/0000" + std::to_string(k) + ".png");
    std::ofstream(data + "/image_02/0000/000050.png") << "not a png";
    system::ReplayOptions o;
    o.data_dir = data, o.raw_dir = data + "/raw/0000", o.out_dir = s.dir.path("holes_out"), o.gnss_sigma = 0.05;
    const auto in = system::load_replay_input(o);
    REQUIRE_MESSAGE(in.ok(), in.error);
    const auto r = system::run_replay(o, in.value);
    REQUIRE_MESSAGE(r.ok(), r.error);
    MESSAGE("6 bad images: ATE " << r.value.ate_rmse_m << " m");
    REQUIRE(r.value.frames.size() == 100);
    bool warned = false;
    for (const auto& w : r.value.warnings) warned = warned || w.find("6 frame(s): missing or unreadable image") != std::string::npos;
    CHECK(warned);
    // IMU and GNSS carry the frames without vision (the INS/GNSS run's ATE is 0.043 m): the bound stays 0.10 m.
    CHECK(r.value.ate_rmse_m < 0.10);
  }

  SUBCASE("without image timestamps, frame times come from the raw oxts records") {
    const std::string data = s.dir.path("untimed");
    fs::create_directories(data + "/raw");
    fs::copy(s.data + "/calib", data + "/calib", fs::copy_options::recursive);
    fs::copy(s.data + "/oxts", data + "/oxts", fs::copy_options::recursive);
    fs::copy(s.data + "/raw/0000/oxts", data + "/raw/oxts", fs::copy_options::recursive);
    system::ReplayOptions timed, untimed;
    timed.data_dir = s.data, timed.raw_dir = s.data + "/raw/0000", timed.detections = "none";
    untimed.data_dir = data, untimed.raw_dir = data + "/raw", untimed.detections = "none";
    const auto a = system::load_replay_input(timed);
    const auto b = system::load_replay_input(untimed);
    REQUIRE_MESSAGE(a.ok(), a.error);
    REQUIRE_MESSAGE(b.ok(), b.error);
    REQUIRE(a.value.frame_times.size() == b.value.frame_times.size());
    // Raw records are 0.01 s apart: the matched record is the nearest, within half a period.
    for (std::size_t k = 0; k < a.value.frame_times.size(); ++k)
      CHECK(std::abs(a.value.frame_times[k] - b.value.frame_times[k]) <= 0.005 + 1e-6);
    CHECK(b.value.raw_times);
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

}  // namespace test_replay
