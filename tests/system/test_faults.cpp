// Fault injection through the replay (issue 9), on dynavig-sim sequences: each case injects a fault and
// states what the replay must still do. Common to all (check_contract): every input frame has a finite pose
// line in camera.tum, in frame order, and is either estimated or listed in skipped_frames with its reason.
//
// Bounds. GNSS is RTK-like, 0.05 m horizontal / 0.10 m vertical (as test_replay): one fix alone is 0.122 m
// off in 3-D RMS. The fused camera ATE bound is test_replay's 0.10 m; a single frame's error in N (no
// alignment: GNSS makes the estimate global) is bounded by 3 x 0.122 = 0.37 m, three times one fix's 3-D RMS
// (the window fuses several fixes and the IMU, so a fused frame is closer than that, but one frame's error
// is not averaged over the run as the ATE is).
//
// Cost (the file must stay within ~90 s CPU): rendering is ~70 ms CPU a frame, the replay ~20. Two
// sequences are rendered: urban, 390 frames (40 s: the 30 s outage and 5 s after it), and stop-and-go with a
// 30 s standstill, 400 frames (41 s: 8 s to the stop, 30 s standing, 3 s driving off). The other faults
// replay the first 120 frames (12.4 s: initialisation plus ~9 s fused) of the urban one; the three
// detection faults share one run at separate times.

#include <doctest/doctest.h>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <string>
#include <vector>

#include "../support/scratch_dir.hpp"
#include "dynavig/io/trajectory.hpp"
#include "dynavig/sim/sequence.hpp"
#include "dynavig/system/replay.hpp"

// A namespace per file: the system tests build as one translation unit (tests/system/CMakeLists.txt).
namespace test_faults {

namespace {

using namespace dynavig;
using system::FrameEstimate;
using system::ObjectEstimate;
namespace fs = std::filesystem;

constexpr double kGnssSigma = 0.05;
constexpr double kFusedAte = 0.10;
constexpr double kFrameBound = 3 * 0.122;

// The 30 s outage starts once the estimator has run fused for ~2 s (it initialises after ~3 s, from 4 fixes
// over >= 10 m); the sequence goes on for the recovery (3 s) and 2 s after it.
constexpr double kOutageBegin = 5.0, kOutageEnd = 35.0, kRecovery = 3.0;
constexpr int kUrbanFrames = 390;  // 40.4 s
constexpr int kShortFrames = 120;  // 12.4 s: initialisation plus ~9 s of fused run for the other faults
// Stop-and-go: braking from 4 s, standing for 30 s, then ~3 s of driving off.
constexpr double kStopSeconds = 30.0;
constexpr int kStopGoFrames = 400;  // 41.4 s

struct Sequence {
  test::ScratchDir dir;
  std::string data;
  sim::SimSummary summary;
  Sequence(const std::string& tag, const sim::SimOptions& base) : dir("faults_" + tag) {
    sim::SimOptions o = base;
    o.out_dir = dir.path("sim");
    std::string error;
    REQUIRE_MESSAGE(sim::generate_sequence(o, &summary, &error), error);
    data = o.out_dir;
  }
};

const Sequence& urban() {
  static const Sequence s("urban", [] {
    sim::SimOptions o;
    o.scenario = "urban", o.frames = kUrbanFrames;
    return o;
  }());
  return s;
}

const Sequence& stop_and_go() {
  static const Sequence s("stopgo", [] {
    sim::SimOptions o;
    o.scenario = "stop-and-go", o.frames = kStopGoFrames, o.stop_seconds = kStopSeconds;
    return o;
  }());
  return s;
}

struct Run {
  system::ReplayOptions options;
  system::ReplayInput input;
  system::ReplayResult result;
  nlohmann::ordered_json metrics;
  std::vector<double> t;      // per output frame: seconds since the first frame
  std::vector<double> error;  // camera position error in N (m), unaligned
};

using OptionsEdit = std::function<void(system::ReplayOptions&)>;
using InputEdit = std::function<void(system::ReplayInput&)>;

// The replay of `data` into `out`, GNSS at 0.05 m; `edit` and `edit_input` inject the fault.
Run replay(const std::string& data, const std::string& out, const OptionsEdit& edit = {}, const InputEdit& edit_input = {}) {
  Run run;
  system::ReplayOptions& o = run.options;
  o.data_dir = data, o.raw_dir = data + "/raw/0000", o.out_dir = out, o.gnss_sigma = kGnssSigma;
  if (edit) edit(o);
  auto in = system::load_replay_input(o);
  REQUIRE_MESSAGE(in.ok(), in.error);
  run.input = std::move(in.value);
  if (edit_input) edit_input(run.input);
  auto r = system::run_replay(o, run.input);
  REQUIRE_MESSAGE(r.ok(), r.error);
  run.result = std::move(r.value);
  run.metrics = system::replay_metrics(o, run.input, run.result);
  double worst = 0;
  for (const FrameEstimate& e : run.result.frames) {
    const Eigen::Vector3d p = (e.T_NB * run.input.T_BC).translation();
    const Eigen::Vector3d p_true = (run.input.truth_T_NB[std::size_t(e.frame)] * run.input.T_BC).translation();
    run.t.push_back(run.input.frame_times[std::size_t(e.frame)] - run.input.frame_times.front());
    run.error.push_back((p - p_true).norm());
    if (e.estimated) worst = std::max(worst, run.error.back());
  }
  MESSAGE(fs::path(out).filename().string() << ": ATE " << run.result.ate_rmse_m << " m, worst frame " << worst << " m, estimated "
                                            << run.result.estimated << "/" << run.result.frames.size() << ", wall " << run.result.wall_s << " s");
  return run;
}

// The output contract under any fault: one finite pose line per input frame in frame order, each frame
// estimated or listed as skipped with a reason, and metrics.json saying the same.
void check_contract(const Run& run) {
  const int frames = int(run.input.frame_times.size());
  REQUIRE(int(run.result.frames.size()) == frames);
  for (int k = 0; k < frames; ++k) {
    const FrameEstimate& e = run.result.frames[std::size_t(k)];
    CHECK(e.frame == k);
    CHECK_MESSAGE(e.T_NB.matrix().allFinite(), "frame " << k);
    CHECK_MESSAGE(e.v_N.allFinite(), "frame " << k);
    CHECK_MESSAGE((e.estimated || !e.reason.empty()), "frame " << k << " skipped without a reason");
  }
  const auto tum = io::read_tum(run.options.out_dir + "/camera.tum");
  REQUIRE_MESSAGE(tum.ok(), tum.error);
  REQUIRE(int(tum.value.size()) == frames);
  for (int k = 0; k < frames; ++k) CHECK(tum.value.T_WC[std::size_t(k)].matrix().allFinite());
  CHECK(run.metrics["estimated_frames"].get<int>() + int(run.metrics["skipped_frames"].size()) == frames);
  CHECK(std::isfinite(run.result.ate_rmse_m));
}

double max_error(const Run& run, double t0, double t1) {
  double m = 0;
  for (std::size_t i = 0; i < run.t.size(); ++i)
    if (run.t[i] >= t0 && run.t[i] < t1 && run.result.frames[i].estimated) m = std::max(m, run.error[i]);
  return m;
}

const Run& outage_run() {
  static const Run run = replay(urban().data, urban().dir.path("outage"),
                                [](system::ReplayOptions& o) { o.gnss_outages = {{kOutageBegin, kOutageEnd}}; });
  return run;
}

const Run& stop_and_go_run() {
  static const Run run = replay(stop_and_go().data, stop_and_go().dir.path("replay"));
  return run;
}

// A copy of `from` in which each image is a link to the original (cheap), for faults that change files.
std::string linked_copy(const Sequence& from, const std::string& name) {
  const std::string to = from.dir.path(name);
  fs::create_directories(to);
  for (const char* d : {"calib", "oxts", "label_02"}) fs::copy(from.data + "/" + d, to + "/" + d, fs::copy_options::recursive);
  fs::copy(from.data + "/raw", to + "/raw", fs::copy_options::recursive);  // small text files; bad_imu replaces them
  fs::create_directories(to + "/image_02/0000");
  for (const auto& e : fs::directory_iterator(from.data + "/image_02/0000"))
    fs::create_symlink(fs::absolute(e.path()), to + "/image_02/0000/" + e.path().filename().string());
  return to;
}

}  // namespace

TEST_CASE("faults: a 30 s GNSS outage degrades to VIO and recovers") {
  const Run& outage = outage_run();
  check_contract(outage);
  for (const auto& f : outage.input.gnss) {
    const double t = f.t - outage.input.frame_times.front();
    CHECK_MESSAGE((t < kOutageBegin || t >= kOutageEnd), "a fix at " << t << " s, inside the outage");
  }
  // No frame lost: the estimator coasts on vision and IMU through the outage.
  CHECK(outage.result.estimated == kUrbanFrames);
  double path = 0;  // distance driven during the outage (truth)
  for (std::size_t i = 1; i < outage.t.size(); ++i) {
    if (outage.t[i] < kOutageBegin || outage.t[i] >= kOutageEnd) continue;
    path += (outage.input.truth_T_NB[i].translation() - outage.input.truth_T_NB[i - 1].translation()).norm();
  }
  const double before = max_error(outage, 0, kOutageBegin);
  const double during = max_error(outage, kOutageBegin, kOutageEnd);
  const double after = max_error(outage, kOutageEnd + kRecovery, 1e9);
  MESSAGE("outage " << kOutageBegin << "-" << kOutageEnd << " s over " << path << " m: worst error before " << before << " m, during "
                    << during << " m, from " << kRecovery << " s after it " << after << " m; fixes rejected "
                    << outage.result.stats.gnss_rejected);
  CHECK(before < kFrameBound);
  // During the outage the estimator is monocular VIO started from a fused state: it drifts, gracefully:
  // within 5% of the distance driven (monocular VIO on driving data drifts ~1-3%: 30 s of VIO from the start
  // on this sequence reached 15.1 m, docs/replay.md).
  CHECK(during < 0.05 * path);
  // Within 3 s of the fixes' return the error is back within the fused frame bound: the gate's predicted
  // sigma after 30 s without a taken fix is 6 m, so the returning fixes are taken, not rejected.
  CHECK(after < kFrameBound);
  CHECK(outage.metrics["estimator"]["gnss_rejected"].get<int>() == outage.result.stats.gnss_rejected);
  CHECK(outage.result.stats.gnss_rejected <= 1);  // p = 0.001 per good fix; ~35 fixes
}

TEST_CASE("faults: 20 m GNSS outliers are rejected") {
  // Three isolated fixes, each displaced by 20 m (east; north; up and east), after the initialisation.
  const Run run = replay(urban().data, urban().dir.path("outliers"), [](system::ReplayOptions& o) {
    o.max_frames = kShortFrames;
    o.gnss_outliers = {{5.0, {20.0, 0.0, 0.0}}, {7.0, {0.0, -20.0, 0.0}}, {9.0, {14.1421, 0.0, 14.1421}}};
  });
  check_contract(run);
  CHECK(run.result.estimated == kShortFrames);
  // Each outlier is 20 m from a prediction whose gate sigma is ~0.2 m (1 s after a taken fix): rejected,
  // and counted; the good fixes are taken (at most one of the ~9 lost to the gate's p = 0.001).
  MESSAGE("fixes rejected: " << run.result.stats.gnss_rejected);
  CHECK(run.result.stats.gnss_rejected >= 3);
  CHECK(run.result.stats.gnss_rejected <= 4);
  CHECK(run.metrics["estimator"]["gnss_rejected"].get<int>() == run.result.stats.gnss_rejected);
  // Rejected, they leave the run within the fused bounds (without the gate: ATE 3.20 m, docs/replay.md).
  CHECK(run.result.ate_rmse_m < kFusedAte);
  CHECK(max_error(run, 0, 1e9) < kFrameBound);
}

TEST_CASE("faults: IMU gaps, duplicates and time-stamp errors are repaired") {
  // The same drive's IMU with bad stretches (dynavig-sim --bad-imu: duplicated records, a time-stamp error,
  // a gap, within ~0.1 s each), written without images (render = false) for the same 390 frames: the IMU
  // noise is drawn record by record from the same seed, so the records equal the clean ones outside the
  // stretches; the images and labels are the clean sequence's. 20 stretches over 40 s put ~5 in the 12 s replayed.
  const Sequence& s = urban();
  const std::string data = linked_copy(s, "bad_imu");
  sim::SimOptions o;
  o.scenario = "urban", o.frames = kUrbanFrames, o.render = false, o.bad_imu = true, o.bad_stretches = 20;
  o.out_dir = s.dir.path("bad_imu_sim");
  sim::SimSummary summary;
  std::string error;
  REQUIRE_MESSAGE(sim::generate_sequence(o, &summary, &error), error);
  REQUIRE(summary.bad_stretches.size() == 20);
  fs::remove_all(data + "/raw/0000/oxts");
  fs::copy(o.out_dir + "/raw/0000/oxts", data + "/raw/0000/oxts", fs::copy_options::recursive);

  const Run run = replay(data, s.dir.path("bad_imu_out"), [](system::ReplayOptions& r) { r.max_frames = kShortFrames; });
  check_contract(run);
  MESSAGE(run.input.imu_report);
  CHECK(run.input.imu_report.find("20 repaired range(s)") != std::string::npos);
  // Repaired, no frame lost, and within the fused bounds: a repaired stretch replaces <= 0.1 s of samples by
  // an interpolation, far below what GNSS at 0.05 m resolves.
  CHECK(run.result.estimated == kShortFrames);
  CHECK(run.result.ate_rmse_m < kFusedAte);
  CHECK(max_error(run, 0, 1e9) < kFrameBound);
}

TEST_CASE("faults: lens covered (black images) for 1 s") {
  // Frames 60-69 (6.2-7.2 s) black: no features at all; the estimator coasts on IMU + GNSS (no ZUPT: vision
  // cannot vouch for a standstill) and the front-end starts new tracks when the images return.
  const Sequence& s = urban();
  const std::string data = linked_copy(s, "black");
  const cv::Mat black = cv::Mat::zeros(375, 1242, CV_8UC3);
  for (int k = 60; k < 70; ++k) {
    const std::string path = data + "/image_02/0000/" + system::replay_detail::frame_name(k);
    fs::remove(path);
    REQUIRE(cv::imwrite(path, black));
  }
  const Run run = replay(data, s.dir.path("black_out"), [](system::ReplayOptions& o) { o.max_frames = kShortFrames; });
  check_contract(run);
  CHECK(run.result.estimated == kShortFrames);
  // The INS/GNSS run without any vision holds 0.043 m (test_replay), so 1 s without features keeps the
  // fused bounds.
  CHECK(run.result.ate_rmse_m < kFusedAte);
  CHECK(max_error(run, 0, 1e9) < kFrameBound);
  CHECK(run.result.stats.zupt_keyframes == 0);  // urban never stops
}

TEST_CASE("faults: detections dropped, false positives, a car filling half the image") {
  // One run, the three faults at separate times: all detections dropped for 2 s (frames 30-49, 3.1-5.1 s:
  // the tracks coast and are dropped after max_missed keyframes, then restart); a Car box over the whole left
  // half of the image for 2 s (frames 60-79, as a car 2 m away beside the camera: half of the static
  // features become object features, the ego keeps the right half); two false-positive boxes of random size
  // and class a frame on average (frontend::CorruptionConfig) over frames 85-119 (their features leave the
  // ego's problem, and the objects they make are static ones).
  const Sequence& s = urban();
  const Run run = replay(s.data, s.dir.path("detections"), [](system::ReplayOptions& o) { o.max_frames = kShortFrames; },
                         [](system::ReplayInput& in) {
                           in.detections.resize(kShortFrames);
                           for (std::size_t k = 30; k < 50; ++k) in.detections[k].clear();
                           for (std::size_t k = 60; k < 80; ++k) {
                             frontend::Detection d;
                             d.cls = frontend::ObjectClass::kCar;
                             d.x1 = 0, d.y1 = 0, d.x2 = 620, d.y2 = 374;
                             d.score = 1;
                             in.detections[k].push_back(d);
                           }
                           frontend::CorruptionConfig c;
                           c.false_positives = 2.0;
                           for (int k = 85; k < kShortFrames; ++k)
                             in.detections[std::size_t(k)] = frontend::corrupt_detections(in.detections[std::size_t(k)], k, c);
                         });
  check_contract(run);
  // The camera may not suffer from what the boxes do: object features leave the ego's problem, and objects
  // are solved after the ego with its poses held. The fused bounds hold; every object output is finite.
  CHECK(run.result.estimated == kShortFrames);
  CHECK(run.result.ate_rmse_m < kFusedAte);
  CHECK(max_error(run, 0, 1e9) < kFrameBound);
  for (const auto& ob : run.result.objects) {
    for (const ObjectEstimate& e : ob.estimates) {
      CHECK_MESSAGE(e.T_NO.translation().allFinite(), ob.name);
      CHECK_MESSAGE((std::isfinite(e.scale) && e.scale > 0), ob.name << " scale " << e.scale);
    }
  }
}

TEST_CASE("faults: a 30 s standstill on stop-and-go") {
  const Run& run = stop_and_go_run();
  check_contract(run);
  // The standstill from the truth: the frames whose true position is that of the first standing frame (the
  // scenario's speed ramps are smooth: the ego stands from ~7 s after the first frame and creeps off before
  // 38 s, so fixed times would take in the braking or the driving off).
  const auto& truth = run.input.truth_T_NB;
  std::size_t stop = 1;
  while (stop < truth.size() && (truth[stop].translation() - truth[stop - 1].translation()).norm() > 1e-4) ++stop;
  std::size_t go = stop;
  while (go + 1 < truth.size() && (truth[go + 1].translation() - truth[stop].translation()).norm() < 1e-4) ++go;
  const double t_stop = run.t[stop], t_go = run.t[go];
  MESSAGE("standing (truth) from " << t_stop << " to " << t_go << " s");
  REQUIRE(t_go - t_stop > 29.0);
  // The stop-and-go runs through the standstill without divergence: every frame estimated, each within the
  // fused frame bound before, during and after the stop.
  CHECK(run.result.estimated == kStopGoFrames);
  MESSAGE("worst error before the stop " << max_error(run, 0, t_stop) << " m, standing " << max_error(run, t_stop, t_go)
                                         << " m, after " << max_error(run, t_go, 1e9) << " m; ZUPT keyframes "
                                         << run.result.stats.zupt_keyframes << " of " << run.result.stats.keyframes);
  CHECK(max_error(run, 0, 1e9) < kFrameBound);
  // Standing, from 1 s after the stop (the first keyframe after it compares with one from the braking). Each
  // GNSS keyframe holds a fix and the window averages its ~10 fixes (0.122 / sqrt(10) = 0.04 m 3-D RMS): over
  // the stop the position stays within one fix's 3-D RMS (0.122 m) of its first standing position. The
  // zero-velocity factor (sigma 0.01 m/s) holds the keyframes' speed, and the frames between them are
  // predicted with the IMU from it for <= 1 s: the speed stays below 0.05 m/s (five ZUPT sigmas).
  Eigen::Vector3d first = Eigen::Vector3d::Zero();
  bool have_first = false;
  double drift = 0, speed = 0;
  for (std::size_t i = 0; i < run.t.size(); ++i) {
    if (run.t[i] < t_stop + 1 || run.t[i] > t_go) continue;
    const FrameEstimate& e = run.result.frames[i];
    if (!have_first) first = e.T_NB.translation(), have_first = true;
    drift = std::max(drift, (e.T_NB.translation() - first).norm());
    speed = std::max(speed, e.v_N.norm());
  }
  REQUIRE(have_first);
  MESSAGE("standing: position moved up to " << drift << " m, speed up to " << speed << " m/s");
  CHECK(drift < 0.122);
  CHECK(speed < 0.05);
  // The standstill is detected: GNSS alone makes a keyframe a second, ~29 while standing; at least 25 get
  // the factor.
  CHECK(run.result.stats.zupt_keyframes >= 25);
  CHECK(run.metrics["estimator"]["zupt_keyframes"].get<int>() == run.result.stats.zupt_keyframes);
  // Objects stay finite through the stop.
  for (const auto& ob : run.result.objects) {
    for (const ObjectEstimate& e : ob.estimates) CHECK_MESSAGE((e.T_NO.translation().allFinite() && std::isfinite(e.scale)), ob.name);
  }
}

TEST_CASE("faults: ZUPT is not applied while driving") {
  // Urban never stops: a keyframe flagged standing while the vehicle moves would pull its speed to zero.
  CHECK(outage_run().result.stats.zupt_keyframes == 0);
}

TEST_CASE("faults: state sizes stay bounded") {
  // Over the two longest runs (~40 s each): the window never exceeds its size (+1 between adding a keyframe
  // and marginalising the oldest), map points are only those seen in the window (each of at most
  // max_features per keyframe), and an object track is dropped after max_missed keyframes without its box,
  // so tracks are at most the boxes of max_missed + 1 frames.
  for (const Run* run : {&outage_run(), &stop_and_go_run()}) {
    const auto& c = run->options.config;
    std::size_t boxes = 0;
    for (const auto& d : run->input.detections) boxes = std::max(boxes, d.size());
    MESSAGE(run->options.out_dir << ": window " << run->result.max_window << ", map points " << run->result.max_points << ", object tracks "
                                 << run->result.max_object_tracks << " (most boxes in a frame: " << boxes << ")");
    CHECK(run->result.max_window <= c.estimator.window_size + 1);
    CHECK(run->result.max_points <= (c.estimator.window_size + 1) * c.frontend.max_features);
    CHECK(run->result.max_object_tracks <= int((c.objects.max_missed + 1) * boxes));
    CHECK(run->result.max_points > 0);
  }
}

}  // namespace test_faults
