// dynavig-bench-frontend (issue 6): the front-end per frame on 1242x375 images of a dynavig-sim clip (urban,
// label boxes as detections: 3-6 objects a frame after the first frames), split by stage. One OpenCV
// thread (the goal is per frame on one core). Frames cycle through the clip; at the wrap a new Frontend
// takes the clip's first frame outside the timing, so every timed frame is a tracking frame. Each frame's
// true camera pose is handed back after it (as the back-end's would be), so the motion state runs.
// Counters: per-stage milliseconds of thread CPU time (means over the iterations), features and objects
// per frame.
#include <benchmark/benchmark.h>

#include <opencv2/core.hpp>

#include "dynavig/frontend/frontend.hpp"
#include "frontend/sim_clip.hpp"

using namespace dynavig;
using namespace dynavig::frontend;

namespace {

const test::SimClip& clip() {
  static const test::SimClip c = test::make_sim_clip("urban", 30, 3.0);
  return c;
}

void run(benchmark::State& state, bool verify) {
  cv::setNumThreads(1);
  const test::SimClip& c = clip();
  FrontendConfig config = c.config();
  config.max_features = int(state.range(0));
  config.verify_descriptors = verify;
  config.cpu_stage_times = true;  // the machine is shared: stages in CPU time, beside the wall time
  const int n = int(c.gray.size());
  Frontend fe(config);
  fe.set_camera_pose(fe.process(c.gray[0], c.times[0], c.detections(0)).index, c.T_NC[0]);
  int f = 1;
  double track = 0, verify_ms = 0, ransac = 0, associate = 0, detect = 0, features = 0, objects = 0;
  for (auto _ : state) {
    const FrontendFrame out = fe.process(c.gray[std::size_t(f)], c.times[std::size_t(f)], c.detections(f));
    fe.set_camera_pose(out.index, c.T_NC[std::size_t(f)]);
    track += out.times.track, verify_ms += out.times.verify, ransac += out.times.ransac;
    associate += out.times.associate, detect += out.times.detect;
    features += double(out.features.size()), objects += double(out.objects.size());
    if (++f == n) {
      state.PauseTiming();
      fe = Frontend(config);
      fe.set_camera_pose(fe.process(c.gray[0], c.times[0], c.detections(0)).index, c.T_NC[0]);
      f = 1;
      state.ResumeTiming();
    }
  }
  const auto avg = benchmark::Counter::kAvgIterations;
  state.counters["track_ms"] = benchmark::Counter(track, avg);
  state.counters["verify_ms"] = benchmark::Counter(verify_ms, avg);
  state.counters["ransac_ms"] = benchmark::Counter(ransac, avg);
  state.counters["associate_ms"] = benchmark::Counter(associate, avg);
  state.counters["detect_ms"] = benchmark::Counter(detect, avg);
  state.counters["features"] = benchmark::Counter(features, avg);
  state.counters["objects"] = benchmark::Counter(objects, avg);
}

void BM_Frontend(benchmark::State& state) { run(state, true); }
void BM_FrontendNoDescriptors(benchmark::State& state) { run(state, false); }

}  // namespace

BENCHMARK(BM_Frontend)->Arg(150)->Arg(250)->Arg(300)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_FrontendNoDescriptors)->Arg(250)->Unit(benchmark::kMillisecond);
