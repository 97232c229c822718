// dynavig-replay: a KITTI tracking sequence (real, or written by dynavig-sim) through the front-end and the
// estimator (issue 8; include/dynavig/system/replay.hpp for inputs, threads and outputs).
//
//   dynavig-replay --data DIR --seq SSSS [--raw DIR] [--out DIR] [--detections labels|none|FILE|rrc:DIR|yolo:MODEL]
//                  [--gnss-sigma M] [--gnss-rate HZ] [--seed N] [--mode full|no-objects|vio|ins-gnss|no-imu]
//                  [--gnss-outage BEGIN,END ...] [--gnss-outlier T,DE[,DN[,DU]] ...] [--config FILE] [--overlay] [--max-frames N] [--quiet]
//
// Exit status: 0 done, 1 an input or output failed (the message names the file and line), 2 bad arguments.

#include "dynavig/system/replay.hpp"

#include <CLI/CLI.hpp>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <string>

namespace {

void progress_bar(int done, int total, double fps) {
  const int width = 40;
  const int filled = total > 0 ? done * width / total : width;
  std::fprintf(stderr, "\r[%s%s] %d/%d frames, %.1f frames/s", std::string(std::size_t(filled), '#').c_str(),
               std::string(std::size_t(width - filled), ' ').c_str(), done, total, fps);
  if (done == total) std::fprintf(stderr, "\n");
  std::fflush(stderr);
}

}  // namespace

int main(int argc, char** argv) {
  using namespace dynavig;
  system::ReplayOptions o;
  o.out_dir = "out/replay";
  std::string mode = "full", config_path;
  std::vector<std::string> outages, outliers;
  bool quiet = false;
  CLI::App app{"dynavig-replay: a KITTI tracking sequence through DynaVIG's front-end and estimator"};
  app.add_option("--data", o.data_dir, "KITTI tracking split folder (image_02/ oxts/ label_02/ calib/)")->required();
  app.add_option("--seq", o.seq, "sequence, four digits")->required();
  app.add_option("--raw", o.raw_dir, "KITTI raw drive folder (oxts/data/, oxts/timestamps.txt, image_02/timestamps.txt)");
  app.add_option("--out", o.out_dir, "output folder")->capture_default_str();
  app.add_option("--detections", o.detections, "labels, none, a KITTI tracking results file, rrc:DIR (DIR/<Class>/SSSS.txt boxes frame,x1,y1,x2,y2,score), or yolo:MODEL.onnx")->capture_default_str();
  app.add_option("--gnss-sigma", o.gnss_sigma, "simulated GNSS: horizontal sigma, m (vertical: twice it)")->capture_default_str();
  app.add_option("--gnss-rate", o.gnss_rate, "simulated GNSS: rate, Hz")->capture_default_str();
  app.add_option("--seed", o.seed, "simulated GNSS: seed of its noise")->capture_default_str();
  app.add_option("--gnss-outage", outages, "GNSS outage BEGIN,END in seconds after the first frame (repeatable)");
  app.add_option("--gnss-outlier", outliers, "GNSS outlier T,DE[,DN[,DU]]: the fix nearest to T s after the first frame moved by (DE, DN, DU) m (repeatable)");
  app.add_option("--mode", mode, "full, no-objects, vio (GNSS only initialises), ins-gnss (no vision) or no-imu (constant-velocity model)")
      ->capture_default_str();
  app.add_option("--max-frames", o.max_frames, "replay only the first N frames (0: all)")->capture_default_str();
  app.add_option("--config", config_path, "YAML configuration (keys of config/default.yaml; those given override the defaults)");
  app.add_flag("--overlay", o.overlay, "write annotated frames to OUT/overlay/");
  app.add_flag("--quiet", quiet, "no progress bar");
  CLI11_PARSE(app, argc, argv);

  if (!system::parse_replay_mode(mode, &o.mode)) {
    std::cerr << "dynavig-replay: unknown --mode '" << mode << "' (full, no-objects, vio, ins-gnss, no-imu)\n";
    return 2;
  }
  if (!(o.gnss_sigma > 0) || !(o.gnss_rate > 0) || o.max_frames < 0) {
    std::cerr << "dynavig-replay: --gnss-sigma and --gnss-rate must be positive, --max-frames >= 0\n";
    return 2;
  }
  for (const std::string& s : outages) {
    double b = 0, e = 0;
    char tail = 0;
    if (std::sscanf(s.c_str(), "%lf,%lf%c", &b, &e, &tail) != 2 || !(e > b)) {
      std::cerr << "dynavig-replay: --gnss-outage '" << s << "' is not BEGIN,END with END > BEGIN (seconds)\n";
      return 2;
    }
    o.gnss_outages.emplace_back(b, e);
  }
  for (const std::string& s : outliers) {
    system::ReplayGnssOutlier x;
    char tail = 0;
    const int n = std::sscanf(s.c_str(), "%lf,%lf,%lf,%lf%c", &x.t, &x.offset.x(), &x.offset.y(), &x.offset.z(), &tail);
    if (n < 2 || n > 4 || !x.offset.allFinite() || !std::isfinite(x.t)) {
      std::cerr << "dynavig-replay: --gnss-outlier '" << s << "' is not T,DE[,DN[,DU]] (seconds, metres east, north, up)\n";
      return 2;
    }
    o.gnss_outliers.push_back(x);
  }

  if (!config_path.empty()) {
    const auto config = system::read_config(config_path, o.config);
    if (!config) {
      std::cerr << "dynavig-replay: " << config.error << "\n";
      return 1;
    }
    o.config = config.value;
  }
  const auto input = system::load_replay_input(o);
  if (!input) {
    std::cerr << "dynavig-replay: " << input.error << "\n";
    return 1;
  }
  for (const auto& w : input.value.warnings) std::cerr << "dynavig-replay: warning: " << w << "\n";
  const auto result = system::run_replay(o, input.value, quiet ? std::function<void(int, int, double)>() : progress_bar);
  if (!result) {
    std::cerr << "dynavig-replay: " << result.error << "\n";
    return 1;
  }
  const auto& r = result.value;
  const auto metrics = system::replay_metrics(o, input.value, r);
  const std::string metrics_path = o.out_dir + "/metrics.json";
  std::ofstream(metrics_path) << metrics.dump(2) << "\n";
  if (!std::ifstream(metrics_path)) {
    std::cerr << "dynavig-replay: " << metrics_path << ":0: cannot write\n";
    return 1;
  }
  std::fprintf(stderr,
               "dynavig-replay: %zu frames (%d estimated), camera ATE %.3f m, RPE %.4f m/f %.4f deg/f; %zu objects; "
               "front-end %.1f ms, back-end %.1f ms a frame, %.1f ms a keyframe (medians), %.1f x real time\n",
               r.frames.size(), r.estimated, r.ate_rmse_m, r.rpe_t_m_per_frame, r.rpe_r_deg_per_frame, r.objects.size(),
               r.frontend_ms_median, r.backend_ms_median, r.backend_keyframe_ms_median, metrics["real_time_factor"].get<double>());
  std::fprintf(stderr, "dynavig-replay: outputs in %s (camera.tum, camera.kitti, objects/, gt/, metrics.json, report.png)\n", o.out_dir.c_str());
  return 0;
}
