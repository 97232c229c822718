// dynavig-bench-replay: the whole pipeline (issue 8's benchmark) on the simulated default, the sequence
// the README's first command replays: dynavig-sim urban, 100 frames, seed 1, GNSS 0.5 m at 1 Hz, labels as
// detections. One iteration = one run_replay as dynavig-replay does it: images read from PNG, front-end
// thread (tracking, detections, association), estimator on its own thread, outputs and report.png written.
// Goal: at least 5x real time (10 Hz input) on the 2-core machine. Counters: real_time_factor (sequence
// duration / wall time), ms_per_frame (wall), frontend_ms and backend_keyframe_ms (the replay's medians).
// The sequence is written once, to a temporary folder removed at exit.

#include "dynavig/sim/sequence.hpp"
#include "dynavig/system/replay.hpp"

#include <benchmark/benchmark.h>

#include <cstdio>
#include <filesystem>
#include <memory>
#include <string>

#include <unistd.h>

namespace {

using namespace dynavig;

struct DefaultSequence {
  std::filesystem::path dir = std::filesystem::temp_directory_path() / ("dynavig_bench_replay_" + std::to_string(::getpid()));
  std::string error;
  DefaultSequence() {
    sim::SimOptions o;
    o.out_dir = (dir / "sim").string();
    o.scenario = "urban";
    o.frames = 100;
    sim::SimSummary summary;
    if (!sim::generate_sequence(o, &summary, &error)) error = "dynavig-sim urban: " + error;
  }
  ~DefaultSequence() {
    std::error_code ec;
    std::filesystem::remove_all(dir, ec);
  }
};

const DefaultSequence& sequence() {
  static const DefaultSequence s;
  return s;
}

void replay(benchmark::State& state, system::ReplayMode mode) {
  const DefaultSequence& s = sequence();
  if (!s.error.empty()) {
    state.SkipWithError(s.error.c_str());
    return;
  }
  system::ReplayOptions o;
  o.data_dir = (s.dir / "sim").string();
  o.raw_dir = o.data_dir + "/raw/0000";
  o.out_dir = (s.dir / (std::string("replay_") + system::to_string(mode))).string();
  o.mode = mode;
  const auto in = system::load_replay_input(o);
  if (!in) {
    state.SkipWithError(in.error.c_str());
    return;
  }
  const double duration = in.value.frame_times.back() - in.value.frame_times.front();
  double wall = 0, frontend = 0, backend = 0;
  int runs = 0;
  for (auto _ : state) {
    const auto r = system::run_replay(o, in.value);
    if (!r) {
      state.SkipWithError(r.error.c_str());
      return;
    }
    wall += r.value.wall_s, frontend += r.value.frontend_ms_median, backend += r.value.backend_keyframe_ms_median;
    ++runs;
  }
  const double frames = double(in.value.frame_times.size());
  state.counters["real_time_factor"] = duration * runs / wall;
  state.counters["ms_per_frame"] = 1e3 * wall / (runs * frames);
  state.counters["frontend_ms"] = frontend / runs;
  state.counters["backend_keyframe_ms"] = backend / runs;
}

}  // namespace

BENCHMARK_CAPTURE(replay, full, system::ReplayMode::kFull)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(1);
BENCHMARK_CAPTURE(replay, no_objects, system::ReplayMode::kNoObjects)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(1);
BENCHMARK_CAPTURE(replay, vio, system::ReplayMode::kVio)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(1);
BENCHMARK_CAPTURE(replay, ins_gnss, system::ReplayMode::kInsGnss)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(1);
