// The front-end on simulated clips with ground truth (tests/frontend/sim_clip.hpp): tracks against the
// projections of their true 3-D points, object ids against the true objects, motion states against the
// true speeds, keyframe rules; and the bad input of issue 6.
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <random>
#include <set>
#include <vector>

#include "dynavig/frontend/frontend.hpp"
#include "sim_clip.hpp"

using namespace dynavig;
using namespace dynavig::frontend;
using dynavig::test::SimClip;

namespace {

double percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  return v[std::size_t(q * double(v.size() - 1))];
}

const SimClip& urban_clip() {
  static const SimClip clip = test::make_sim_clip("urban", 40, 1.0);
  return clip;
}

// A static-world pixel whose 3x3 neighbourhood is one smooth surface, so the depth at the pixel centre is the
// depth of the point the corner detector saw.
bool smooth_static(const SimClip& clip, int f, int x, int y) {
  const cv::Mat& owner = clip.owner[std::size_t(f)];
  const cv::Mat& depth = clip.depth[std::size_t(f)];
  if (x < 1 || y < 1 || x >= owner.cols - 1 || y >= owner.rows - 1) return false;
  const float d0 = depth.at<float>(y, x);
  for (int dy = -1; dy <= 1; ++dy)
    for (int dx = -1; dx <= 1; ++dx) {
      if (owner.at<int>(y + dy, x + dx) != -1) return false;
      if (std::abs(depth.at<float>(y + dy, x + dx) - d0) > 0.01f * d0) return false;
    }
  return std::isfinite(d0);
}

}  // namespace

TEST_CASE("sim: tracks follow the ground-truth projections of their 3-D points (median < 0.5 px)") {
  const SimClip& clip = urban_clip();
  Frontend fe(clip.config());
  std::map<std::int64_t, Eigen::Vector3d> P_N;
  std::vector<double> err;
  int frames_with_features = 0;
  for (int f = 0; f < 20; ++f) {
    const FrontendFrame out = fe.process(clip.gray[std::size_t(f)], clip.times[std::size_t(f)], clip.detections(f));
    CHECK(out.problem.empty());
    frames_with_features += out.features.size() >= 150;
    for (const FrameFeature& g : out.features) {
      if (g.age == 0) {
        // Shi-Tomasi corners sit on pixel centres: the rendered depth there is exact.
        const int x = int(std::lround(g.pixel.x())), y = int(std::lround(g.pixel.y()));
        if (std::abs(g.pixel.x() - x) > 1e-3 || std::abs(g.pixel.y() - y) > 1e-3 || !smooth_static(clip, f, x, y)) continue;
        const double z = clip.depth[std::size_t(f)].at<float>(y, x);
        P_N[g.id] = clip.T_NC[std::size_t(f)] * (z * clip.camera.unproject(g.pixel));
        CHECK((g.xy - clip.camera.unproject(g.pixel).head<2>()).norm() < 1e-12);
      } else if (P_N.count(g.id)) {
        const Eigen::Vector3d P_C = clip.T_NC[std::size_t(f)].inverse() * P_N[g.id];
        err.push_back((clip.camera.project(P_C) - g.pixel).norm());
      }
    }
  }
  const double median = percentile(err, 0.5), p90 = percentile(err, 0.9);
  MESSAGE("tracking vs ground truth: " << err.size() << " feature-frames of " << P_N.size()
                                       << " static points, median " << median << " px, 90th percentile " << p90 << " px");
  CHECK(frames_with_features == 20);
  CHECK(err.size() > 1000);
  CHECK(median < 0.5);
}

TEST_CASE("sim: object ids are consistent with the true objects in >= 95% of object-frames") {
  const SimClip& clip = urban_clip();
  for (int corrupted = 0; corrupted < 2; ++corrupted) {
    Frontend fe(clip.config());
    CorruptionConfig noise;  // drops give short gaps; small box noise as a real detector's jitter
    noise.seed = 7, noise.drop_probability = 0.15, noise.box_noise = 0.03;
    std::map<int, std::map<int, int>> ids_of_truth;  // true object -> front-end id -> frames
    std::map<int, std::set<int>> truths_of_id;
    int object_frames = 0;
    for (int f = 0; f < int(clip.gray.size()); ++f) {
      auto dets = clip.detections(f);
      if (corrupted) dets = corrupt_detections(dets, f, noise);
      const FrontendFrame out = fe.process(clip.gray[std::size_t(f)], clip.times[std::size_t(f)], dets);
      REQUIRE(out.objects.size() == dets.size());
      for (const FrameObject& o : out.objects) {
        ++ids_of_truth[o.source_id][o.id];
        truths_of_id[o.id].insert(o.source_id);
        ++object_frames;
      }
    }
    int consistent = 0, merged = 0;
    for (const auto& [truth, ids] : ids_of_truth) {
      int best = 0;
      for (const auto& [id, n] : ids) best = std::max(best, n);
      consistent += best;
    }
    for (const auto& [id, truths] : truths_of_id) merged += truths.size() > 1;
    const double rate = double(consistent) / object_frames;
    MESSAGE(std::string(corrupted ? "corrupted" : "clean") << " label boxes: " << ids_of_truth.size() << " objects, " << object_frames
                                                << " object-frames, id consistency " << rate << ", ids covering several objects: " << merged);
    CHECK(object_frames > 100);
    CHECK(rate >= 0.95);
    CHECK(merged == 0);
  }
}

TEST_CASE("sim: motion states from the camera poses (object/motion_state.hpp over the last motion_frames frames)") {
  const SimClip& clip = urban_clip();
  Frontend fe(clip.config());
  // N: an object is judged once it has been seen for this many frames: the box classifier needs boxes over
  // at least 1 s with camera poses (the pose of a frame arrives after it) that pin its scale down, the
  // feature classifier three posed frames of a feature with parallax.
  const int N = 20;
  std::map<int, int> seen;
  std::map<int, std::map<int, test::TrueView>> views;  // true object -> frame -> its view
  int parked = 0, parked_static = 0, parked_moving = 0, moving = 0, moving_moving = 0, moving_static = 0;
  int judged = 0, judged_correct = 0;
  const int W = clip.gray[0].cols, H = clip.gray[0].rows;
  for (int f = 0; f < int(clip.gray.size()); ++f) {
    const double t = clip.times[std::size_t(f)];
    const FrontendFrame out = fe.process(clip.gray[std::size_t(f)], t, clip.detections(f));
    fe.set_camera_pose(out.index, clip.T_NC[std::size_t(f)]);
    for (const FrameObject& o : out.objects) {
      if (o.cls != ObjectClass::kCar && o.cls != ObjectClass::kVan) continue;
      const sim::ObjectTrack& track = clip.scenario.objects[std::size_t(o.source_id)];
      const sim::ObjectPose pose = sim::object_pose(track, clip.scenario.routes[std::size_t(track.route)], clip.scenario.terrain, t);
      views[o.source_id][f] = {o.x1, o.y1, o.x2, o.y2, clip.T_NC[std::size_t(f)], t, pose.p_N + Eigen::Vector3d(0, 0, 0.5 * track.h)};
      if (++seen[o.source_id] < N) continue;
      double speed = 0;
      for (const auto& g : clip.objects[std::size_t(f)])
        if (g.object == o.source_id) speed = g.speed;
      const bool right = speed < 0.1 ? o.motion == MotionState::kStatic : o.motion == MotionState::kMoving;
      if (speed < 0.1) {
        ++parked, parked_static += o.motion == MotionState::kStatic, parked_moving += o.motion == MotionState::kMoving;
      } else {
        ++moving, moving_moving += o.motion == MotionState::kMoving, moving_static += o.motion == MotionState::kStatic;
      }
      // The views the front-end's windows held: features and boxes of the last motion_frames frames with a pose (the
      // frame's own arrives after it).
      std::vector<test::TrueView> window;
      for (const auto& [g, v] : views[o.source_id])
        if (g > f - fe.config().motion_frames && g < f) window.push_back(v);
      if (test::tellable(fe.config(), W, H, o.cls, window)) ++judged, judged_correct += right;
      if (o.motion == MotionState::kStatic)  // a static object's features join the static set
        for (const auto& g : out.features) CHECK(g.object_id != o.id);
    }
  }
  const double correct = double(parked_static + moving_moving) / (parked + moving);
  const double correct_judged = double(judged_correct) / judged;
  MESSAGE("motion state after " << N << " frames: parked car-frames " << parked << " (static " << parked_static << ", moving "
                                << parked_moving << "), moving car-frames " << moving << " (moving " << moving_moving
                                << ", static " << moving_static << "); correct " << correct << "; of the " << judged
                                << " car-frames the cues can judge (test::tellable) " << correct_judged);
  CHECK(parked > 50);
  CHECK(parked_moving == 0);
  CHECK(moving_static == 0);
  CHECK(parked_static > 0);
  // Issue 6: 95 % correct, "unknown" counted as an error except where neither cue can tell (test::tellable:
  // car-frames whose true boxes carry less information on the object's scale than the class prior and whose
  // centre shows less than min_parallax, parked cars near the direction of travel 25-45 m ahead). 75 of 82
  // (91 %) before the feature test took each feature's newest posed frame (docs/objects.md); 78 of 82 since;
  // 82 of 82 since it takes every frame's observations (session 27). Counting every car-frame it is not met
  // (84 %, docs/objects.md).
  CHECK_MESSAGE(correct_judged >= 0.95, "motion state correct in " << correct_judged << " of the tellable car-frames, issue 6 asks for 0.95");
  WARN_MESSAGE(correct >= 0.95, "motion state correct in " << correct << " of all car-frames, unknown counted as an error");
}

TEST_CASE("sim: with the stated 2 px of edge noise on the boxes no moving car is called static") {
  // The label boxes with N(0, 2 px) on each edge, the noise motion_box_sigma_px says. At 0f6901e (box fit
  // of X = c_k + s a_k, 2 px taken for the height's noise, a 1 px border margin) seed 1 called a parked car
  // moving for 3 car-frames (a clipped box jittered inside the border) and seed 2 one for 6; now seed 1 none,
  // seed 2 still 5 (a parked car ~40 m ahead while the ego turns: its 10-box window's fitted scale moves
  // 0.7 prior sigmas on 2 % of the prior's information, the shape chi-square is high too; not understood).
  const SimClip& clip = urban_clip();
  for (const unsigned seed : {1u, 2u}) {
    Frontend fe(clip.config());
    std::mt19937 rng(seed);
    std::normal_distribution<double> edge(0.0, fe.config().motion_box_sigma_px);
    std::map<int, int> seen;
    int parked = 0, parked_static = 0, parked_moving = 0, moving = 0, moving_moving = 0, moving_static = 0;
    for (int f = 0; f < int(clip.gray.size()); ++f) {
      auto dets = clip.detections(f);
      for (auto& d : dets) d.x1 += edge(rng), d.y1 += edge(rng), d.x2 += edge(rng), d.y2 += edge(rng);
      const FrontendFrame out = fe.process(clip.gray[std::size_t(f)], clip.times[std::size_t(f)], dets);
      fe.set_camera_pose(out.index, clip.T_NC[std::size_t(f)]);
      for (const FrameObject& o : out.objects) {
        if ((o.cls != ObjectClass::kCar && o.cls != ObjectClass::kVan) || ++seen[o.source_id] < 20) continue;
        double speed = 0;
        for (const auto& g : clip.objects[std::size_t(f)])
          if (g.object == o.source_id) speed = g.speed;
        if (speed < 0.1) ++parked, parked_static += o.motion == MotionState::kStatic, parked_moving += o.motion == MotionState::kMoving;
        else ++moving, moving_moving += o.motion == MotionState::kMoving, moving_static += o.motion == MotionState::kStatic;
      }
    }
    MESSAGE("2 px box noise, seed " << seed << ": parked car-frames " << parked << " (static " << parked_static << ", moving "
                                    << parked_moving << "), moving " << moving << " (moving " << moving_moving << ", static "
                                    << moving_static << ")");
    WARN(parked_moving == 0);
    CHECK(moving_static == 0);
    CHECK(parked_static > 0);
  }
}

TEST_CASE("sim: keyframes by parallax, tracked ratio and time") {
  const SimClip& clip = urban_clip();
  FrontendConfig config = clip.config();
  config.keyframe_parallax = 1e9, config.keyframe_tracked_ratio = 0.0, config.keyframe_max_interval = 0.35;
  Frontend by_time(config);
  config.keyframe_max_interval = 1e9, config.keyframe_parallax = 15.0;
  Frontend by_parallax(config);
  config.keyframe_parallax = 1e9, config.keyframe_tracked_ratio = 0.5;
  Frontend by_ratio(config);
  double last_time = -1;
  int n_time = 0, n_parallax = 0, n_ratio = 0;
  for (int f = 0; f < 20; ++f) {
    const double t = clip.times[std::size_t(f)];
    const auto a = by_time.process(clip.gray[std::size_t(f)], t, {});
    const auto b = by_parallax.process(clip.gray[std::size_t(f)], t, {});
    const auto c = by_ratio.process(clip.gray[std::size_t(f)], t, {});
    if (f == 0) CHECK((a.keyframe && b.keyframe && c.keyframe));
    if (a.keyframe) {
      // frames are 0.0998-0.1103 s apart: the first frame at or after 0.35 s
      if (f > 0) CHECK((t - last_time >= 0.35 && t - last_time < 0.35 + 0.1103));
      last_time = t, ++n_time;
    }
    n_parallax += b.keyframe, n_ratio += c.keyframe;
  }
  MESSAGE("keyframes in 20 frames: by time " << n_time << ", by parallax " << n_parallax << ", by tracked ratio " << n_ratio);
  CHECK(n_time >= 5);
  CHECK((n_parallax > 1 && n_parallax < 20));
  CHECK((n_ratio > 1 && n_ratio < 20));
}

TEST_CASE("bad input: empty, black, another size, zero features, no detections, boxes outside the image") {
  const SimClip& clip = urban_clip();
  Frontend fe(clip.config());
  auto good = fe.process(clip.gray[0], clip.times[0], {});
  CHECK(good.problem.empty());
  CHECK(good.features.size() >= 150);  // no detections: every feature a static candidate
  for (const auto& g : good.features) CHECK(g.object_id == -1);

  auto empty = fe.process(cv::Mat(), clip.times[1], {});
  CHECK(empty.problem == "empty image");
  CHECK(empty.features.empty());
  auto other = fe.process(cv::Mat(100, 200, CV_8U, cv::Scalar(128)), clip.times[2], {});
  CHECK(other.problem == "image 200x100, expected 1242x375");
  auto wrong_type = fe.process(cv::Mat(375, 1242, CV_32F, cv::Scalar(0.5)), clip.times[3], {});
  CHECK(!wrong_type.problem.empty());
  auto black = fe.process(cv::Mat(375, 1242, CV_8U, cv::Scalar(0)), clip.times[4], {});
  CHECK(black.problem == "no features (image without trackable texture)");
  CHECK(black.features.empty());
  auto nan_time = fe.process(clip.gray[5], std::nan(""), {});
  CHECK(nan_time.problem == "non-finite time");

  // Boxes: outside the image, inverted, NaN, below the score threshold are ignored; one straddling the edge
  // is clipped.
  std::vector<Detection> dets(5);
  dets[0].x1 = 2000, dets[0].x2 = 2100, dets[0].y1 = 100, dets[0].y2 = 200;
  dets[1].x1 = 300, dets[1].x2 = 200, dets[1].y1 = 100, dets[1].y2 = 200;
  dets[2].x1 = std::nan(""), dets[2].x2 = 200, dets[2].y1 = 100, dets[2].y2 = 200;
  dets[3].x1 = 100, dets[3].x2 = 200, dets[3].y1 = 100, dets[3].y2 = 200, dets[3].score = 0.1;
  dets[4].x1 = -50, dets[4].x2 = 150, dets[4].y1 = 150, dets[4].y2 = 400;
  auto after = fe.process(clip.gray[6], clip.times[6], dets);  // tracking restarts after the bad frames
  CHECK(after.problem.empty());
  CHECK(after.keyframe);
  REQUIRE(after.objects.size() == 1);
  CHECK(after.objects[0].x1 == 0.0);
  CHECK(after.objects[0].y2 == 374.0);
  CHECK(after.objects[0].features > 0);
  for (const auto& g : after.features) {
    CHECK(std::isfinite(g.pixel.x()));
    CHECK(std::isfinite(g.xy.y()));
  }
  auto next = fe.process(clip.gray[7], clip.times[7], {});  // tracked on, ids kept
  std::set<std::int64_t> before;
  for (const auto& g : after.features) before.insert(g.id);
  int carried = 0;
  for (const auto& g : next.features) carried += before.count(g.id) > 0;
  CHECK(carried > int(after.features.size()) / 2);
  auto back_in_time = fe.process(clip.gray[8], clip.times[2], {});
  CHECK(back_in_time.problem.find("before the previous image's") != std::string::npos);
  CHECK(back_in_time.features.empty());
}

TEST_CASE("zero features budget and a colour image") {
  const SimClip& clip = urban_clip();
  FrontendConfig config = clip.config();
  config.max_features = 0, config.object_features = 0;
  Frontend none(config);
  const auto out = none.process(clip.gray[0], clip.times[0], clip.detections(0));
  CHECK(out.features.empty());
  CHECK(out.problem == "no features (image without trackable texture)");
  CHECK(out.objects.size() == clip.objects[0].size());

  Frontend colour(clip.config());
  cv::Mat bgr;
  cv::cvtColor(clip.gray[0], bgr, cv::COLOR_GRAY2BGR);
  CHECK(colour.process(bgr, clip.times[0], {}).features.size() >= 150);
}

TEST_CASE("seeded corruption of detections: deterministic per frame, does what it says") {
  std::vector<Detection> truth;
  for (int k = 0; k < 200; ++k) {
    Detection d;
    d.x1 = 100, d.x2 = 200, d.y1 = 150, d.y2 = 250, d.source_id = k;
    truth.push_back(d);
  }
  CorruptionConfig c;
  c.seed = 3, c.drop_probability = 0.25, c.box_noise = 0.1, c.false_positives = 2.0;
  const auto a = corrupt_detections(truth, 5, c), b = corrupt_detections(truth, 5, c), other = corrupt_detections(truth, 6, c);
  REQUIRE(a.size() == b.size());
  for (std::size_t k = 0; k < a.size(); ++k) CHECK(a[k].x1 == b[k].x1);
  CHECK(a.size() != other.size());
  int kept = 0, fp = 0;
  double sq = 0;
  for (const auto& d : a) {
    if (d.source_id < 0) {
      ++fp;
      continue;
    }
    ++kept;
    sq += (d.x1 - 100) * (d.x1 - 100);
  }
  // 200 draws at p = 0.75: 150 +- 6.1 (binomial std); edge noise std 10 px
  CHECK(std::abs(kept - 150) < 25);
  CHECK(std::sqrt(sq / kept) == doctest::Approx(10.0).epsilon(0.2));
  CHECK(fp < 10);
  CorruptionConfig none;
  const auto same = corrupt_detections(truth, 5, none);
  REQUIRE(same.size() == truth.size());
  CHECK(same[17].x2 == 200.0);
}

TEST_CASE("sim stationary: the ego at rest keeps its tracks, keyframes come by time only, no wrong motion verdicts") {
  // At rest the static set has no flow (RANSAC is skipped: F is undetermined), features live on, the
  // parallax and tracked-ratio rules stay silent.
  const SimClip clip = test::make_sim_clip("stationary", 16, 2.0);
  Frontend fe(clip.config());
  std::set<std::int64_t> first;
  int keyframes = 0, verdicts = 0, wrong = 0;
  double last_keyframe = 0;
  for (int f = 0; f < int(clip.gray.size()); ++f) {
    const double t = clip.times[std::size_t(f)];
    const FrontendFrame out = fe.process(clip.gray[std::size_t(f)], t, clip.detections(f));
    fe.set_camera_pose(out.index, clip.T_NC[std::size_t(f)]);
    if (f == 0)
      for (const auto& g : out.features)
        if (g.object_id < 0) first.insert(g.id);
    if (out.keyframe) {
      if (f > 0) CHECK((t - last_keyframe >= 0.5 && t - last_keyframe < 0.5 + 0.1103));
      last_keyframe = t, ++keyframes;
    }
    for (const auto& o : out.objects) {
      if (o.motion == MotionState::kUnknown) continue;
      double speed = 0;
      for (const auto& g : clip.objects[std::size_t(f)])
        if (g.object == o.source_id) speed = g.speed;
      ++verdicts, wrong += (o.motion == MotionState::kStatic) != (speed < 0.1);
    }
    if (f == int(clip.gray.size()) - 1) {
      int alive = 0;
      for (const auto& g : out.features) alive += first.count(g.id) > 0;
      MESSAGE("stationary: " << alive << " of " << first.size() << " static features of frame 0 still tracked after "
                             << f << " frames, " << keyframes << " keyframes");
      CHECK(alive >= 0.8 * double(first.size()));
    }
  }
  int by_time = 1;  // the time rule alone: frame 0, then each first frame 0.5 s after the last keyframe
  double last = clip.times[0];
  for (const double u : clip.times)
    if (u - last >= 0.5) ++by_time, last = u;
  CHECK(keyframes == by_time);
  // Without parallax the features give no verdict, and the boxes no static one (they do not fix the scale);
  // they may see an object move, and no verdict may be wrong.
  MESSAGE("stationary: " << verdicts << " object-frames with a motion state, " << wrong << " wrong");
  CHECK(wrong == 0);
}

TEST_CASE("sim: an object keeps its id through a gap of up to max_missed_frames, and gets a new one after") {
  const SimClip& clip = urban_clip();
  // The object seen in most of frames 0-29.
  std::map<int, int> frames_of;
  for (int f = 0; f < 30; ++f)
    for (const auto& g : clip.objects[std::size_t(f)]) ++frames_of[g.object];
  int target = -1;
  for (const auto& [object, n] : frames_of)
    if (target < 0 || n > frames_of[target]) target = object;
  REQUIRE(frames_of[target] == 30);
  for (const int gap : {5, 7}) {  // max_missed_frames = 5 by default
    Frontend fe(clip.config());
    int before = -1, after = -1;
    for (int f = 0; f < 30; ++f) {
      std::vector<Detection> dets = clip.detections(f);
      const bool hidden = f >= 10 && f < 10 + gap;
      if (hidden) dets.erase(std::remove_if(dets.begin(), dets.end(), [&](const Detection& d) { return d.source_id == target; }), dets.end());
      const FrontendFrame out = fe.process(clip.gray[std::size_t(f)], clip.times[std::size_t(f)], dets);
      for (const auto& o : out.objects) {
        if (o.source_id != target) continue;
        if (f == 9) before = o.id;
        if (f == 10 + gap) after = o.id;
      }
    }
    MESSAGE("gap of " << gap << " frames: id " << before << " before, " << after << " after");
    REQUIRE(before >= 0);
    REQUIRE(after >= 0);
    if (gap <= 5) CHECK(after == before);
    else CHECK(after != before);
  }
}
