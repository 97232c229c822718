#pragma once
// One simulated sequence in KITTI's layout (issue 5):
//   DIR/image_02/SSSS/FFFFFF.png        rendered frames, 1242x375
//   DIR/calib/SSSS.txt                  P0..P3, R_rect, Tr_velo_cam, Tr_imu_velo
//   DIR/oxts/SSSS.txt                   one oxts record per frame (ground truth, noise-free IMU channels)
//   DIR/label_02/SSSS.txt               labels from the true 3-D boxes
//   DIR/raw/SSSS/image_02/timestamps.txt  frame times
//   DIR/raw/SSSS/oxts/data/NNNNNNNNNN.txt + timestamps.txt   100 Hz records: ground-truth navigation
//                                       columns, measured (noisy, biased) IMU columns, optional bad stretches
//
// Frame times: KITTI frames are not 10 Hz (in tracking 0003 the spacing is 0.0998-0.1103 s, mean 0.1036 s);
// spacings are drawn from the triangular distribution on [0.0998, 0.1103] with mode 0.1007, whose mean is
// (0.0998 + 0.1007 + 0.1103) / 3 = 0.1036 s, and every time is rounded to whole nanoseconds.

#include "dynavig/gnss/geodesy.hpp"
#include "dynavig/sim/calib.hpp"
#include "dynavig/sim/imu.hpp"
#include "dynavig/sim/kitti_writers.hpp"
#include "dynavig/sim/labels.hpp"
#include "dynavig/sim/render.hpp"
#include "dynavig/sim/scenario.hpp"
#include "dynavig/sim/world.hpp"

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <random>
#include <string>
#include <vector>

namespace dynavig::sim {

constexpr double kFrameSpacingMin = 0.0998, kFrameSpacingMode = 0.1007, kFrameSpacingMax = 0.1103;
constexpr double kImuRate = 100.0;

struct SimOptions {
  std::string out_dir;
  std::string seq = "0000";
  std::string scenario = "urban";
  unsigned seed = 1;
  int frames = 0;  // 0: the scenario's default duration
  ImuNoise noise;
  bool bad_imu = false;
  int bad_stretches = 3;
  gnss::Geodetic origin{49.0110 / kRadToDeg, 8.4240 / kRadToDeg, 115.0};  // geodetic position of frame 0 (Karlsruhe)
  double image_noise = 0.0;  // standard deviation of additive pixel noise (grey levels)
  double exposure_change = 0.0;  // relative amplitude of a slow gain change: g(t) = 1 + a sin(2 pi t / 7 s)
  bool render = true;  // false: trajectory, oxts, IMU and time stamps only (no images, no labels)
  double stop_seconds = 8.0;  // stop-and-go: length of the standstill (s)
};

struct SimSummary {
  Scenario scenario;
  KittiCalib calib;
  std::vector<double> frame_times;  // trajectory times of the frames
  std::vector<BadStretch> bad_stretches;
  int imu_records_clean = 0, imu_records_written = 0;
  double imu_t0 = 0.0;
  Eigen::Vector3d p_origin_N = Eigen::Vector3d::Zero();  // scenario point at the geodetic origin
  std::vector<std::vector<Label>> labels;  // per frame
  double render_seconds = 0.0, total_seconds = 0.0;
  int static_triangles = 0;
};

inline std::vector<double> make_frame_times(int n, unsigned seed) {
  std::mt19937_64 rng(seed * 6364136223846793005ULL + 1442695040888963407ULL);
  const double a = kFrameSpacingMin, c = kFrameSpacingMode, b = kFrameSpacingMax;
  const double Fc = (c - a) / (b - a);
  std::vector<double> t(static_cast<std::size_t>(std::max(n, 0)));
  double now = kFirstFrameTime;
  for (int k = 0; k < n; ++k) {
    t[static_cast<std::size_t>(k)] = round_to_ns(now);
    const double u = static_cast<double>(rng() >> 11) * 0x1.0p-53;  // inverse CDF of the triangular law
    now += u < Fc ? a + std::sqrt(u * (b - a) * (c - a)) : b - std::sqrt((1.0 - u) * (b - a) * (b - c));
  }
  return t;
}

inline int default_frames(const Scenario& sc) {
  return static_cast<int>(std::floor(sc.default_duration / (kFrameSpacingMin + kFrameSpacingMode + kFrameSpacingMax) * 3.0));
}

// Checks the options; false with a message for the user.
inline bool check_options(const SimOptions& o, std::string* error) {
  auto fail = [&](const std::string& m) {
    if (error) *error = m;
    return false;
  };
  if (o.out_dir.empty()) return fail("--out: an output directory is required");
  if (o.seq.size() != 4 || o.seq.find_first_not_of("0123456789") != std::string::npos)
    return fail("--seq: expected four digits (e.g. 0000), got '" + o.seq + "'");
  bool known = false;
  std::string names;
  for (const auto& n : scenario_names()) known = known || n == o.scenario, names += (names.empty() ? "" : ", ") + n;
  if (!known) return fail("--scenario: unknown scenario '" + o.scenario + "' (known: " + names + ")");
  if (o.frames < 0) return fail("--frames: must be positive, got " + std::to_string(o.frames));
  const double d[6] = {o.noise.gyro_noise_density, o.noise.accel_noise_density, o.noise.gyro_bias_random_walk,
                       o.noise.accel_bias_random_walk, o.noise.gyro_bias_initial, o.noise.accel_bias_initial};
  for (double x : d)
    if (!(x >= 0.0) || !std::isfinite(x)) return fail("IMU noise parameters must be finite and non-negative");
  if (!(o.image_noise >= 0.0) || !std::isfinite(o.image_noise)) return fail("--image-noise: must be finite and >= 0");
  if (!(o.exposure_change >= 0.0 && o.exposure_change < 1.0)) return fail("--exposure-change: must be in [0, 1)");
  if (o.bad_stretches < 0) return fail("--bad-stretches: must be >= 0");
  if (!(o.stop_seconds >= 0.0 && o.stop_seconds <= 3600.0)) return fail("--stop-seconds: must be in [0, 3600]");
  if (!(std::abs(o.origin.lat) < 0.5 * kPi - 1e-3)) return fail("--origin-lat: must be within (-90, 90) degrees");
  return true;
}

namespace detail {
inline bool write_text(const std::filesystem::path& p, const std::string& text, std::string* error) {
  std::ofstream f(p, std::ios::binary | std::ios::trunc);
  if (f) f.write(text.data(), static_cast<std::streamsize>(text.size()));
  if (!f) {
    if (error) *error = "cannot write " + p.string();
    return false;
  }
  return true;
}
inline bool make_dir(const std::filesystem::path& p, std::string* error) {
  std::error_code ec;
  if (std::filesystem::exists(p, ec) && !std::filesystem::is_directory(p, ec)) {
    if (error) *error = p.string() + " exists and is not a directory";
    return false;
  }
  std::filesystem::create_directories(p, ec);
  if (ec || !std::filesystem::is_directory(p)) {
    if (error) *error = "cannot create directory " + p.string() + (ec ? ": " + ec.message() : "");
    return false;
  }
  return true;
}
// Removes files named like ours (stale frames of a longer earlier run) from a directory.
inline void remove_matching(const std::filesystem::path& dir, const std::string& ext, std::size_t stem_digits) {
  std::error_code ec;
  if (!std::filesystem::is_directory(dir, ec)) return;
  for (const auto& e : std::filesystem::directory_iterator(dir, ec)) {
    const auto stem = e.path().stem().string();
    if (e.path().extension() == ext && stem.size() == stem_digits && stem.find_first_not_of("0123456789") == std::string::npos)
      std::filesystem::remove(e.path(), ec);
  }
}
}  // namespace detail

using Progress = std::function<void(int done, int total)>;

// Exposure change (gain 1 + a sin(2 pi t / 7 s)) and additive Gaussian noise, deterministic per frame.
inline void photometric(cv::Mat& image, double t, double exposure_change, double noise, std::uint64_t seed) {
  if (exposure_change <= 0.0 && noise <= 0.0) return;
  const double gain = 1.0 + exposure_change * std::sin(2.0 * kPi * t / 7.0);
  Gaussian g(seed);
  for (int y = 0; y < image.rows; ++y) {
    auto* row = image.ptr<std::uint8_t>(y);
    for (int x = 0; x < 3 * image.cols; ++x) {
      const double v = row[x] * gain + (noise > 0.0 ? noise * g() : 0.0);
      row[x] = static_cast<std::uint8_t>(std::clamp(std::lround(v), 0L, 255L));
    }
  }
}

inline bool generate_sequence(const SimOptions& opt, SimSummary* summary, std::string* error,
                              const Progress& progress = Progress()) {
  namespace fs = std::filesystem;
  const auto start = std::chrono::steady_clock::now();
  if (!check_options(opt, error)) return false;
  SimSummary local;
  SimSummary& S = summary ? *summary : local;
  S = SimSummary();

  // Frames and trajectory span.
  Scenario probe;
  make_scenario(opt.scenario, opt.seed, 10.0, probe, opt.stop_seconds);
  const int n_frames = opt.frames > 0 ? opt.frames : default_frames(probe);
  S.frame_times = make_frame_times(n_frames, opt.seed);
  const double t_last = S.frame_times.back();
  const double t_imu_end = t_last + 1.0;
  if (!make_scenario(opt.scenario, opt.seed, t_imu_end + 1.0, S.scenario, opt.stop_seconds)) {
    if (error) *error = "unknown scenario " + opt.scenario;
    return false;
  }
  const Scenario& sc = S.scenario;
  S.calib = make_sim_calib();
  const KittiCalib& calib = S.calib;

  // Directories.
  const fs::path out(opt.out_dir);
  const fs::path img_dir = out / "image_02" / opt.seq, raw = out / "raw" / opt.seq;
  for (const fs::path& d : {out, img_dir, out / "calib", out / "oxts", out / "label_02", raw / "image_02", raw / "oxts" / "data"})
    if (!detail::make_dir(d, error)) return false;
  detail::remove_matching(img_dir, ".png", 6);
  detail::remove_matching(raw / "oxts" / "data", ".txt", 10);

  // Ground truth frame of reference.
  const Eigen::Matrix4d T_C0_B = calib.T_C0_B();
  const Eigen::Matrix4d T_C2_B = calib.T_C2_B();
  const SE3<double> T_B_C2 = SE3<double>(T_C2_B).inverse();
  S.p_origin_N = sc.ego.state(S.frame_times.front()).T_NB.translation();
  const gnss::LocalTangentPlane ltp(opt.origin);

  // World and frames.
  const StaticWorld world = build_world(sc, opt.seed, 0.0, t_imu_end);
  S.static_triangles = static_cast<int>(world.triangles.size());
  Renderer renderer(calib);
  const int W = renderer.width(), H = renderer.height();
  std::map<int, int> track_of;  // object -> track id, in order of first appearance
  std::string labels_text, oxts_text, frame_stamps;
  S.labels.resize(static_cast<std::size_t>(n_frames));
  cv::Mat image, mask(H, W, CV_8U);
  std::vector<Triangle> dyn;
  std::vector<Surface> surfaces;
  for (int f = 0; f < n_frames; ++f) {
    const double t = S.frame_times[static_cast<std::size_t>(f)];
    const EgoState ego = sc.ego.state(t);
    oxts_text += format_oxts(ego, ego.omega_B, ego.f_B, ltp, S.p_origin_N, true);
    frame_stamps += format_timestamp(t) + "\n";
    if (!opt.render) {
      if (progress) progress(f + 1, n_frames);
      continue;
    }
    const SE3<double> T_N_C2 = ego.T_NB * T_B_C2;
    const Eigen::Matrix4d T_C0_N = T_C0_B * ego.T_NB.inverse().matrix();
    dyn.clear();
    surfaces = world.surfaces;
    object_triangles(sc, t, dyn, surfaces);
    const auto r0 = std::chrono::steady_clock::now();
    renderer.render({&world.triangles, &dyn}, surfaces, T_N_C2.inverse(), image);
    S.render_seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - r0).count();

    // Labels: geometry from the true boxes, occlusion from the rendered surfaces.
    std::vector<int> first_tri(sc.objects.size(), -1);
    for (std::size_t k = 0; k < dyn.size(); ++k) {
      const int obj = surfaces[dyn[k].surface].object;
      if (obj >= 0 && first_tri[static_cast<std::size_t>(obj)] < 0) first_tri[static_cast<std::size_t>(obj)] = static_cast<int>(k);
    }
    for (std::size_t i = 0; i < sc.objects.size(); ++i) {
      if (first_tri[i] < 0) continue;
      const ObjectTrack& o = sc.objects[i];
      const ObjectPose pose = object_pose(o, sc.routes[o.route], sc.terrain, t);
      Label lab = geometric_label(o, pose, T_C0_N, calib.P[2], W, H);
      if (lab.x2 <= lab.x1) continue;
      const std::vector<Triangle> own(dyn.begin() + first_tri[i], dyn.begin() + first_tri[i] + 10);
      mask.setTo(0);
      renderer.coverage(own, T_N_C2.inverse(), mask);
      long silhouette = 0, visible = 0;
      for (int y = static_cast<int>(lab.y1); y <= static_cast<int>(std::ceil(lab.y2)) && y < H; ++y)
        for (int x = static_cast<int>(lab.x1); x <= static_cast<int>(std::ceil(lab.x2)) && x < W; ++x) {
          if (!mask.at<std::uint8_t>(y, x)) continue;
          ++silhouette;
          const std::uint32_t sid = renderer.surface_at(x, y);
          if (sid != Renderer::kNone && surfaces[sid].object == static_cast<int>(i)) ++visible;
        }
      if (visible == 0) continue;
      lab.object = static_cast<int>(i);
      lab.visible_pixels = visible;
      lab.visible_fraction = static_cast<double>(visible) / static_cast<double>(silhouette);
      lab.occluded = occlusion_level(lab.visible_fraction);
      lab.frame = f;
      auto it = track_of.find(lab.object);
      if (it == track_of.end()) it = track_of.emplace(lab.object, static_cast<int>(track_of.size())).first;
      lab.track = it->second;
      labels_text += format_label(lab);
      S.labels[static_cast<std::size_t>(f)].push_back(lab);
    }

    photometric(image, t, opt.exposure_change, opt.image_noise, opt.seed * 1000003ULL + static_cast<std::uint64_t>(f));
    {
      char name[32];
      std::snprintf(name, sizeof(name), "%06d.png", f);
      if (!cv::imwrite((img_dir / name).string(), image, {cv::IMWRITE_PNG_COMPRESSION, 3})) {
        if (error) *error = "cannot write " + (img_dir / name).string();
        return false;
      }
    }
    if (progress) progress(f + 1, n_frames);
  }

  // IMU at 100 Hz from t = 0 to one second after the last frame.
  const int n_imu = static_cast<int>(std::floor(t_imu_end * kImuRate)) + 1;
  S.imu_t0 = 0.0;
  const std::vector<ImuRecord> clean = synthesize_imu(sc.ego, 0.0, n_imu, 1.0 / kImuRate, opt.noise, opt.seed * 2654435761ULL + 99ULL);
  S.imu_records_clean = n_imu;
  if (opt.bad_imu) S.bad_stretches = plan_bad_stretches(n_imu, opt.bad_stretches, opt.seed);
  const std::vector<ImuRecord> records = apply_bad_stretches(clean, S.bad_stretches);
  S.imu_records_written = static_cast<int>(records.size());
  std::string imu_stamps;
  for (std::size_t k = 0; k < records.size(); ++k) {
    char name[32];
    std::snprintf(name, sizeof(name), "%010zu.txt", k);
    if (!detail::write_text(raw / "oxts" / "data" / name,
                            format_oxts(records[k].truth, records[k].gyro, records[k].accel, ltp, S.p_origin_N, false), error))
      return false;
    imu_stamps += format_timestamp(records[k].t) + "\n";
  }

  bool ok = detail::write_text(out / "calib" / (opt.seq + ".txt"), format_calib(calib), error) &&
            detail::write_text(out / "oxts" / (opt.seq + ".txt"), oxts_text, error) &&
            detail::write_text(out / "label_02" / (opt.seq + ".txt"), labels_text, error) &&
            detail::write_text(raw / "image_02" / "timestamps.txt", frame_stamps, error) &&
            detail::write_text(raw / "oxts" / "timestamps.txt", imu_stamps, error);
  S.total_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return ok;
}

}  // namespace dynavig::sim
