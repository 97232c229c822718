// dynavig-sim: synthetic KITTI-layout sequences with rendered images, IMU, labels and ground truth (issue 5).
//
//   dynavig-sim --out DIR [--seq SSSS] [--scenario NAME] [--seed N] [--frames N] [--bad-imu] ...
//
// Writes DIR/{image_02/SSSS/*.png, calib/SSSS.txt, oxts/SSSS.txt, label_02/SSSS.txt,
// raw/SSSS/image_02/timestamps.txt, raw/SSSS/oxts/{data/*.txt, timestamps.txt}} and a description of
// what was simulated in DIR/sim/SSSS.json. Same arguments, byte-identical files. See docs/sim.md.

#include "dynavig/sim/replica.hpp"
#include "dynavig/sim/sequence.hpp"

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <cstdio>
#include <fstream>
#include <iostream>
#include <string>

namespace {

void progress_bar(int done, int total) {
  const int width = 40;
  const int filled = total > 0 ? done * width / total : width;
  std::fprintf(stderr, "\r[%s%s] %d/%d frames", std::string(static_cast<std::size_t>(filled), '#').c_str(),
               std::string(static_cast<std::size_t>(width - filled), ' ').c_str(), done, total);
  if (done == total) std::fprintf(stderr, "\n");
  std::fflush(stderr);
}

nlohmann::json describe(const dynavig::sim::SimOptions& o, const dynavig::sim::SimSummary& s) {
  using namespace dynavig::sim;
  nlohmann::json j;
  j["generator"] = "dynavig-sim";
  j["scenario"] = o.scenario;
  j["seed"] = o.seed;
  j["sequence"] = o.seq;
  j["frames"] = s.frame_times.size();
  j["first_frame_time_s"] = s.frame_times.front();
  j["origin"] = {{"lat_deg", o.origin.lat * kRadToDeg}, {"lon_deg", o.origin.lon * kRadToDeg}, {"alt_m", o.origin.alt}};
  j["imu"] = {{"rate_hz", kImuRate},
              {"records_clean", s.imu_records_clean},
              {"records_written", s.imu_records_written},
              {"gyro_noise_density", o.noise.gyro_noise_density},
              {"accel_noise_density", o.noise.accel_noise_density},
              {"gyro_bias_random_walk", o.noise.gyro_bias_random_walk},
              {"accel_bias_random_walk", o.noise.accel_bias_random_walk},
              {"gyro_bias_initial_sigma", o.noise.gyro_bias_initial},
              {"accel_bias_initial_sigma", o.noise.accel_bias_initial},
              {"gravity", kGravity}};
  nlohmann::json bad = nlohmann::json::array();
  for (const auto& b : s.bad_stretches)
    bad.push_back({{"kind", bad_stretch_name(b.kind)}, {"first_record", b.first}, {"count", b.count}, {"time_error_s", b.time_error}});
  j["imu"]["bad_stretches"] = bad;
  nlohmann::json objects = nlohmann::json::array();
  for (const auto& ob : s.scenario.objects) objects.push_back({{"type", class_name(ob.cls)}, {"h", ob.h}, {"w", ob.w}, {"l", ob.l}});
  j["objects"] = objects;
  j["image_noise"] = o.image_noise;
  j["exposure_change"] = o.exposure_change;
  return j;
}

}  // namespace

int main(int argc, char** argv) {
  using namespace dynavig::sim;
  SimOptions o;
  CLI::App app{"dynavig-sim: synthetic KITTI-layout sequences (images, IMU, labels, ground truth)"};
  std::string scenarios;
  for (const auto& n : scenario_names()) scenarios += (scenarios.empty() ? "" : ", ") + n;
  double lat_deg = o.origin.lat * kRadToDeg, lon_deg = o.origin.lon * kRadToDeg;
  bool no_imu_noise = false, quiet = false;
  std::string from_kitti;
  app.add_option("--out", o.out_dir, "output directory (KITTI tracking layout + raw/)")->required();
  app.add_option("--seq", o.seq, "sequence number, four digits")->capture_default_str();
  app.add_option("--scenario", o.scenario, "one of: " + scenarios)->capture_default_str();
  app.add_option("--seed", o.seed, "seed of every random choice")->capture_default_str();
  app.add_option("--frames", o.frames, "number of frames (default: the scenario's duration)");
  app.add_flag("--bad-imu", o.bad_imu, "inject KITTI-like bad IMU stretches (duplicates, time-stamp errors, gaps)");
  app.add_option("--bad-stretches", o.bad_stretches, "how many bad stretches with --bad-imu")->capture_default_str();
  app.add_option("--stop-seconds", o.stop_seconds, "stop-and-go: how long the ego stands, s")->capture_default_str();
  app.add_option("--gyro-noise", o.noise.gyro_noise_density, "gyro noise density, rad/s/sqrt(Hz)")->capture_default_str();
  app.add_option("--accel-noise", o.noise.accel_noise_density, "accelerometer noise density, m/s^2/sqrt(Hz)")->capture_default_str();
  app.add_option("--gyro-bias-rw", o.noise.gyro_bias_random_walk, "gyro bias random walk, rad/s^2/sqrt(Hz)")->capture_default_str();
  app.add_option("--accel-bias-rw", o.noise.accel_bias_random_walk, "accelerometer bias random walk, m/s^3/sqrt(Hz)")->capture_default_str();
  app.add_option("--gyro-bias0", o.noise.gyro_bias_initial, "sigma of the initial gyro bias, rad/s")->capture_default_str();
  app.add_option("--accel-bias0", o.noise.accel_bias_initial, "sigma of the initial accelerometer bias, m/s^2")->capture_default_str();
  app.add_flag("--no-imu-noise", no_imu_noise, "exact IMU samples (no noise, no bias)");
  app.add_option("--origin-lat", lat_deg, "geodetic latitude of the first frame, degrees")->capture_default_str();
  app.add_option("--origin-lon", lon_deg, "geodetic longitude of the first frame, degrees")->capture_default_str();
  app.add_option("--origin-alt", o.origin.alt, "ellipsoidal height of the first frame, metres")->capture_default_str();
  app.add_option("--image-noise", o.image_noise, "std of additive image noise, grey levels")->capture_default_str();
  app.add_option("--exposure-change", o.exposure_change, "relative amplitude of a slow exposure change, in [0, 1)")->capture_default_str();
  app.add_flag("--quiet", quiet, "no progress bar");
  app.add_option("--from-kitti", from_kitti,
                 "KITTI replica: a KITTI tracking training folder (oxts/, calib/, label_02/, timestamps/) whose "
                 "sequence --seq is rendered; its oxts, labels and calib are copied unchanged");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  if (app.count("--frames") && o.frames <= 0) {
    std::cerr << "dynavig-sim: --frames must be positive, got " << o.frames << "\n";
    return 2;
  }
  if (no_imu_noise) o.noise = ImuNoise::none();
  if (!from_kitti.empty()) {
    if (!app.count("--seq")) {
      std::cerr << "dynavig-sim: --from-kitti needs --seq (the sequence to replicate)\n";
      return 2;
    }
    if (app.count("--scenario") || app.count("--bad-imu")) {
      std::cerr << "dynavig-sim: --scenario and --bad-imu do not apply to --from-kitti\n";
      return 2;
    }
    ReplicaOptions r;
    r.kitti_dir = from_kitti, r.out_dir = o.out_dir, r.seq = o.seq, r.frames = o.frames, r.seed = o.seed;
    r.noise = o.noise, r.image_noise = o.image_noise, r.exposure_change = o.exposure_change;
    std::string error;
    if (!check_options(o, &error)) {
      std::cerr << "dynavig-sim: " << error << "\n";
      return 2;
    }
    ReplicaSummary rs;
    if (!generate_replica(r, &rs, &error, quiet ? Progress() : Progress(progress_bar))) {
      std::cerr << (quiet ? "" : "\n") << "dynavig-sim: " << error << "\n";
      return 1;
    }
    if (rs.times_from_frame_index)
      std::fprintf(stderr, "dynavig-sim: no %s/timestamps/%s.txt: frame times are frame / 10\n", from_kitti.c_str(), o.seq.c_str());
    nlohmann::json j;
    j["generator"] = "dynavig-sim --from-kitti";
    j["source"] = from_kitti;
    j["sequence"] = o.seq;
    j["frames"] = rs.frame_times.size();
    j["frame_times_from_frame_index"] = rs.times_from_frame_index;
    j["interpolated_object_boxes"] = rs.interpolated;
    j["imu"] = {{"rate_hz", kImuRate}, {"records", rs.imu_records}, {"gyro_noise_density", o.noise.gyro_noise_density},
                {"accel_noise_density", o.noise.accel_noise_density}, {"gyro_bias_random_walk", o.noise.gyro_bias_random_walk},
                {"accel_bias_random_walk", o.noise.accel_bias_random_walk}, {"source", "C2 cubic spline through the oxts poses"}};
    const std::filesystem::path meta = std::filesystem::path(o.out_dir) / "sim";
    std::error_code ec;
    std::filesystem::create_directories(meta, ec);
    std::ofstream f(meta / (o.seq + ".json"), std::ios::binary | std::ios::trunc);
    f << j.dump(2) << "\n";
    if (!f) {
      std::cerr << "dynavig-sim: cannot write " << (meta / (o.seq + ".json")).string() << "\n";
      return 1;
    }
    std::fprintf(stderr, "dynavig-sim: replica of %s seq %s: %zu frames (%d interpolated boxes), %d IMU records in %s; render %.1f ms/frame\n",
                 from_kitti.c_str(), o.seq.c_str(), rs.frame_times.size(), rs.interpolated, rs.imu_records, o.out_dir.c_str(),
                 1e3 * rs.render_seconds / rs.frame_times.size());
    return 0;
  }
  o.origin.lat = lat_deg / kRadToDeg;
  o.origin.lon = lon_deg / kRadToDeg;
  std::string error;
  if (!check_options(o, &error)) {
    std::cerr << "dynavig-sim: " << error << "\n";
    return 2;
  }
  SimSummary summary;
  if (!generate_sequence(o, &summary, &error, quiet ? Progress() : Progress(progress_bar))) {
    std::cerr << (quiet ? "" : "\n") << "dynavig-sim: " << error << "\n";
    return 1;
  }
  const std::filesystem::path meta = std::filesystem::path(o.out_dir) / "sim";
  std::error_code ec;
  std::filesystem::create_directories(meta, ec);
  std::ofstream f(meta / (o.seq + ".json"), std::ios::binary | std::ios::trunc);
  f << describe(o, summary).dump(2) << "\n";
  if (!f) {
    std::cerr << "dynavig-sim: cannot write " << (meta / (o.seq + ".json")).string() << "\n";
    return 1;
  }
  std::size_t n_labels = 0;
  for (const auto& l : summary.labels) n_labels += l.size();
  std::fprintf(stderr, "dynavig-sim: %s seq %s: %zu frames, %zu labels, %d IMU records (%zu bad stretches) in %s; "
               "render %.1f ms/frame, total %.1f s\n",
               o.scenario.c_str(), o.seq.c_str(), summary.frame_times.size(), n_labels, summary.imu_records_written,
               summary.bad_stretches.size(), o.out_dir.c_str(), 1e3 * summary.render_seconds / summary.frame_times.size(),
               summary.total_seconds);
  return 0;
}
