// dynavig-bench-replay: the whole pipeline (issue 8's benchmark) on the simulated default, the sequence
// the README's first command replays: dynavig-sim urban, 100 frames, seed 1, GNSS 0.5 m at 1 Hz, labels as
// detections. One iteration = one run of the dynavig-replay binary, as a user runs it: images read from PNG,
// front-end thread (tracking, detections, association), estimator on its own thread, outputs and report.png
// written. Goal: at least 5x real time (10 Hz input) on the 2-core machine. Counters, from the run's
// metrics.json: real_time_factor (sequence duration / the replay's wall time, input loading excluded),
// ms_per_frame (wall), frontend_ms and backend_keyframe_ms (the replay's medians).
// It runs the binaries (dynavig-sim writes the sequence once, to a temporary folder removed at exit) rather than
// compiling the replay again: that compile took 8 CPU-minutes in Release.

#include <benchmark/benchmark.h>
#include <nlohmann/json.hpp>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

#include <unistd.h>

namespace {

// Runs a command line quietly; empty on success, else what failed.
std::string run(const std::string& command) {
  const int status = std::system((command + " > /dev/null 2>&1").c_str());
  return status == 0 ? std::string() : "failed (status " + std::to_string(status) + "): " + command;
}

struct DefaultSequence {
  std::filesystem::path dir = std::filesystem::temp_directory_path() / ("dynavig_bench_replay_" + std::to_string(::getpid()));
  std::string error;
  DefaultSequence() { error = run(std::string(DYNAVIG_SIM_BIN) + " --out " + (dir / "sim").string() + " --scenario urban --frames 100 --quiet"); }
  ~DefaultSequence() {
    std::error_code ec;
    std::filesystem::remove_all(dir, ec);
  }
};

const DefaultSequence& sequence() {
  static const DefaultSequence s;
  return s;
}

void replay(benchmark::State& state, const std::string& mode) {
  const DefaultSequence& s = sequence();
  if (!s.error.empty()) {
    state.SkipWithError(s.error.c_str());
    return;
  }
  const std::string data = (s.dir / "sim").string(), out = (s.dir / ("replay_" + mode)).string();
  const std::string command = std::string(DYNAVIG_REPLAY_BIN) + " --data " + data + " --raw " + data +
                              "/raw/0000 --seq 0000 --mode " + mode + " --out " + out + " --quiet";
  double wall = 0, duration = 0, frames = 0, frontend = 0, backend = 0;
  int runs = 0;
  for (auto _ : state) {
    const std::string error = run(command);
    if (!error.empty()) {
      state.SkipWithError(error.c_str());
      return;
    }
    std::ifstream in(out + "/metrics.json");
    const auto m = nlohmann::json::parse(in, nullptr, false);
    if (m.is_discarded() || !m.contains("wall_s") || !m.contains("real_time_factor") || !m.contains("timing_ms") ||
        !m.contains("frames")) {
      state.SkipWithError((out + "/metrics.json: unreadable or without wall_s / real_time_factor / timing_ms / frames").c_str());
      return;
    }
    const double w = m["wall_s"].get<double>();
    wall += w, duration = m["real_time_factor"].get<double>() * w;  // the sequence's duration
    frontend += m["timing_ms"]["frontend"].get<double>(), backend += m["timing_ms"]["backend_keyframe"].get<double>();
    frames = m["frames"].get<double>();
    ++runs;
  }
  state.counters["real_time_factor"] = duration * runs / wall;
  state.counters["ms_per_frame"] = 1e3 * wall / (runs * frames);
  state.counters["frontend_ms"] = frontend / runs;
  state.counters["backend_keyframe_ms"] = backend / runs;
}

}  // namespace

BENCHMARK_CAPTURE(replay, full, std::string("full"))->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(1);
BENCHMARK_CAPTURE(replay, no_objects, std::string("no-objects"))->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(1);
BENCHMARK_CAPTURE(replay, vio, std::string("vio"))->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(1);
BENCHMARK_CAPTURE(replay, ins_gnss, std::string("ins-gnss"))->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(1);
