// Tests of the simulator (issue 5): files and formats, determinism, labels against the written calibration
// and oxts, rendered silhouettes against labels, IMU against the trajectory, frame times, bad stretches,
// trackable texture, and the command line's errors.
#include <doctest/doctest.h>

#include "dynavig/gnss/geodesy.hpp"
#include "dynavig/sim/replica.hpp"
#include "dynavig/sim/sequence.hpp"

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/video/tracking.hpp>

#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

using namespace dynavig;
using namespace dynavig::sim;
namespace fs = std::filesystem;

namespace {

// Scratch space under the temporary directory, removed when the test binary exits (filtered runs too).
struct ScratchRoot {
  fs::path root = fs::temp_directory_path() / ("dynavig-test-sim-" + std::to_string(::getpid()));
  ~ScratchRoot() {
    std::error_code ec;
    fs::remove_all(root, ec);
  }
};
fs::path scratch(const std::string& name) {
  static ScratchRoot r;
  const fs::path p = r.root / name;
  fs::create_directories(p);
  return p;
}

std::string slurp(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

std::vector<std::string> lines_of(const fs::path& p) {
  std::vector<std::string> out;
  std::ifstream f(p);
  for (std::string line; std::getline(f, line);) out.push_back(line);
  return out;
}

std::vector<std::string> fields(const std::string& line) {
  std::vector<std::string> out;
  std::istringstream ss(line);
  for (std::string s; ss >> s;) out.push_back(s);
  return out;
}

std::vector<double> numbers(const std::string& line, std::size_t skip = 0) {
  std::vector<double> out;
  const auto f = fields(line);
  for (std::size_t i = skip; i < f.size(); ++i) out.push_back(std::stod(f[i]));
  return out;
}

// "2011-09-26 13:00:01.103279155" -> seconds after 13:00:00, exact to the nanosecond.
double stamp_seconds(const std::string& s) {
  const int hh = std::stoi(s.substr(11, 2)), mm = std::stoi(s.substr(14, 2)), ss = std::stoi(s.substr(17, 2));
  const long long ns = std::stoll(s.substr(20, 9));
  return static_cast<double>((hh - 13) * 3600 + mm * 60 + ss) + static_cast<double>(ns) * 1e-9;
}

struct OxtsPose {
  Eigen::Matrix3d R;
  Eigen::Vector3d p, v;
  Eigen::Vector3d accel, gyro;
};

// Reads a record (30 columns) into the scenario frame: p = ENU(lat, lon, alt) + p_origin.
OxtsPose parse_oxts(const std::string& line, const gnss::LocalTangentPlane& ltp, const Eigen::Vector3d& p_origin) {
  const auto v = numbers(line);
  OxtsPose o;
  const double d2r = kPi / 180.0;
  o.p = ltp.enu_from_geodetic(gnss::Geodetic{v[0] * d2r, v[1] * d2r, v[2]}) + p_origin;
  o.R = rot_z(v[5]) * rot_y(v[4]) * rot_x(v[3]);
  o.v = Eigen::Vector3d(v[7], v[6], v[10]);
  o.accel = Eigen::Vector3d(v[11], v[12], v[13]);
  o.gyro = Eigen::Vector3d(v[17], v[18], v[19]);
  return o;
}

// frame track truncated occluded alpha x1 y1 x2 y2 h w l x y z ry (the type skipped)
std::vector<double> parse_label(const std::string& line) {
  const auto f = fields(line);
  std::vector<double> v;
  for (std::size_t i = 0; i < f.size(); ++i)
    if (i != 2) v.push_back(std::stod(f[i]));
  return v;
}

KittiCalib parse_calib(const fs::path& p) {
  KittiCalib c;
  for (const auto& line : lines_of(p)) {
    const auto f = fields(line);
    const auto v = numbers(line, 1);
    if (f[0].size() == 3 && f[0][0] == 'P') {
      const int i = f[0][1] - '0';
      for (int k = 0; k < 12; ++k) c.P[i](k / 4, k % 4) = v[static_cast<std::size_t>(k)];
    } else if (f[0] == "R_rect") {
      for (int k = 0; k < 9; ++k) c.R_rect(k / 3, k % 3) = v[static_cast<std::size_t>(k)];
    } else if (f[0] == "Tr_velo_cam") {
      for (int k = 0; k < 12; ++k) c.Tr_velo_cam(k / 4, k % 4) = v[static_cast<std::size_t>(k)];
    } else if (f[0] == "Tr_imu_velo") {
      for (int k = 0; k < 12; ++k) c.Tr_imu_velo(k / 4, k % 4) = v[static_cast<std::size_t>(k)];
    }
  }
  return c;
}

// One shared small urban sequence (30 frames) for the read-only checks.
struct Shared {
  SimOptions opt;
  SimSummary sum;
  fs::path dir;
  double seconds = 0.0;
};
const Shared& shared_urban() {
  static std::unique_ptr<Shared> s;
  if (!s) {
    s = std::make_unique<Shared>();
    s->dir = scratch("urban");
    s->opt.out_dir = s->dir.string();
    s->opt.frames = 30;
    s->opt.seed = 7;
    std::string err;
    const auto t0 = std::chrono::steady_clock::now();
    REQUIRE_MESSAGE(generate_sequence(s->opt, &s->sum, &err), err);
    s->seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    MESSAGE("30-frame urban sequence in " << s->seconds << " s, render " << 1e3 * s->sum.render_seconds / 30 << " ms/frame");
  }
  return *s;
}

}  // namespace

TEST_CASE("frame times: KITTI-like non-uniform spacing, monotonic, written to the nanosecond") {
  const int n = 5000;
  const auto t = make_frame_times(n, 3);
  double mean = 0.0, lo = 1e9, hi = 0.0;
  for (int k = 1; k < n; ++k) {
    const double d = t[k] - t[k - 1];
    mean += d, lo = std::min(lo, d), hi = std::max(hi, d);
  }
  mean /= n - 1;
  // within the range of 0003, with 1 ns of rounding either side
  CHECK(lo >= kFrameSpacingMin - 2e-9);
  CHECK(hi <= kFrameSpacingMax + 2e-9);
  // triangular law: sigma^2 = (a^2 + b^2 + c^2 - ab - ac - bc) / 18; the mean within 4 sigma / sqrt(n)
  const double a = kFrameSpacingMin, b = kFrameSpacingMax, c = kFrameSpacingMode;
  const double sigma = std::sqrt((a * a + b * b + c * c - a * b - a * c - b * c) / 18.0);
  CHECK(std::abs(mean - 0.1036) < 4.0 * sigma / std::sqrt(n - 1.0) + 1e-5);
  MESSAGE("spacing mean " << mean << " s, range " << lo << " .. " << hi);

  const Shared& s = shared_urban();
  const auto stamps = lines_of(s.dir / "raw" / "0000" / "image_02" / "timestamps.txt");
  REQUIRE(stamps.size() == 30);
  for (std::size_t k = 0; k < stamps.size(); ++k) {
    CHECK(stamps[k].size() == 29);  // "2011-09-26 13:10:51.175862102"
    CHECK(std::abs(stamp_seconds(stamps[k]) - s.sum.frame_times[k]) < 1e-9);
    if (k > 0) {
      const double d = stamp_seconds(stamps[k]) - stamp_seconds(stamps[k - 1]);
      CHECK(d >= kFrameSpacingMin - 2e-9);
      CHECK(d <= kFrameSpacingMax + 2e-9);
    }
  }
}

TEST_CASE("files: every file present with the right line and column counts") {
  const Shared& s = shared_urban();
  const fs::path d = s.dir;
  for (int f = 0; f < 30; ++f) {
    char name[32];
    std::snprintf(name, sizeof(name), "%06d.png", f);
    const cv::Mat im = cv::imread((d / "image_02" / "0000" / name).string(), cv::IMREAD_UNCHANGED);
    REQUIRE(!im.empty());
    CHECK(im.cols == 1242);
    CHECK(im.rows == 375);
    CHECK(im.type() == CV_8UC3);
  }
  CHECK(!fs::exists(d / "image_02" / "0000" / "000030.png"));

  const auto calib = lines_of(d / "calib" / "0000.txt");
  REQUIRE(calib.size() == 7);
  const char* names[7] = {"P0:", "P1:", "P2:", "P3:", "R_rect", "Tr_velo_cam", "Tr_imu_velo"};
  const std::size_t counts[7] = {12, 12, 12, 12, 9, 12, 12};
  for (int i = 0; i < 7; ++i) {
    const auto f = fields(calib[i]);
    CHECK(f[0] == names[i]);
    CHECK(f.size() == counts[i] + 1);
  }

  const auto oxts = lines_of(d / "oxts" / "0000.txt");
  REQUIRE(oxts.size() == 30);
  for (const auto& line : oxts) {
    CHECK(fields(line).size() == 30);
    CHECK(line.back() == ' ');  // tracking oxts lines end with a space
  }

  const auto raw_stamps = lines_of(d / "raw" / "0000" / "oxts" / "timestamps.txt");
  CHECK(static_cast<int>(raw_stamps.size()) == s.sum.imu_records_written);
  int n_data = 0;
  for (const auto& e : fs::directory_iterator(d / "raw" / "0000" / "oxts" / "data")) {
    (void)e;
    ++n_data;
  }
  CHECK(n_data == s.sum.imu_records_written);
  // 100 Hz from t = 0 to one second after the last frame
  CHECK(s.sum.imu_records_written == static_cast<int>(std::floor((s.sum.frame_times.back() + 1.0) * 100.0)) + 1);
  for (int k : {0, 1, n_data / 2, n_data - 1}) {
    char name[32];
    std::snprintf(name, sizeof(name), "%010d.txt", k);
    const std::string text = slurp(d / "raw" / "0000" / "oxts" / "data" / name);
    REQUIRE(!text.empty());
    CHECK(text.back() == '\n');
    CHECK(text[text.size() - 2] != ' ');  // raw records do not end with a space
    CHECK(fields(text).size() == 30);
  }

  const auto labels = lines_of(d / "label_02" / "0000.txt");
  std::size_t n_labels = 0;
  for (const auto& l : s.sum.labels) n_labels += l.size();
  CHECK(labels.size() == n_labels);
  CHECK(n_labels >= 30);
  std::map<std::string, int> classes;
  for (const auto& line : labels) {
    const auto f = fields(line);
    REQUIRE(f.size() == 17);
    classes[f[2]]++;
    CHECK(std::stoi(f[0]) >= 0);
    CHECK(std::stoi(f[0]) < 30);
  }
  CHECK(classes["Car"] > 0);
  CHECK(classes["Pedestrian"] > 0);
  MESSAGE("labels: " << n_labels << " (Car " << classes["Car"] << ", Van " << classes["Van"] << ", Pedestrian "
                     << classes["Pedestrian"] << ", Cyclist " << classes["Cyclist"] << ")");
}

TEST_CASE("determinism: the same arguments give byte-identical files") {
  SimOptions o;
  o.scenario = "turning";
  o.frames = 6;
  o.seed = 11;
  o.bad_imu = true;
  std::vector<std::map<std::string, std::string>> runs;
  for (const char* name : {"det-a", "det-b"}) {
    o.out_dir = scratch(name).string();
    std::string err;
    REQUIRE_MESSAGE(generate_sequence(o, nullptr, &err), err);
    std::map<std::string, std::string> files;
    for (const auto& e : fs::recursive_directory_iterator(o.out_dir))
      if (e.is_regular_file()) files[fs::relative(e.path(), o.out_dir).string()] = slurp(e.path());
    runs.push_back(files);
  }
  REQUIRE(runs[0].size() == runs[1].size());
  int differing = 0;
  for (const auto& [name, bytes] : runs[0]) differing += runs[1].count(name) == 0 || runs[1].at(name) != bytes;
  CHECK(differing == 0);
  MESSAGE(runs[0].size() << " files compared");
  // a different seed changes them
  o.seed = 12;
  o.out_dir = scratch("det-c").string();
  std::string err;
  REQUIRE(generate_sequence(o, nullptr, &err));
  CHECK(slurp(fs::path(o.out_dir) / "label_02" / "0000.txt") != runs[0].at("label_02/0000.txt"));
}

TEST_CASE("oxts: the written records are the analytic trajectory") {
  const Shared& s = shared_urban();
  const gnss::LocalTangentPlane ltp(s.opt.origin);
  const auto oxts = lines_of(s.dir / "oxts" / "0000.txt");
  double dp = 0.0, dR = 0.0, dv = 0.0;
  for (std::size_t k = 0; k < oxts.size(); ++k) {
    const OxtsPose o = parse_oxts(oxts[k], ltp, s.sum.p_origin_N);
    const EgoState e = s.sum.scenario.ego.state(s.sum.frame_times[k]);
    dp = std::max(dp, (o.p - e.T_NB.translation()).norm());
    dR = std::max(dR, SO3<double>(Eigen::Matrix3d(e.T_NB.so3().matrix().transpose() * o.R)).log().norm());
    dv = std::max(dv, (o.v - e.v_N).norm());
  }
  // 14 significant digits: latitude 1e-12 deg = 1.1e-7 m; angles and velocities ~1e-13
  CHECK(dp < 3e-7);
  CHECK(dR < 1e-12);
  CHECK(dv < 1e-12);
  MESSAGE("oxts vs trajectory: " << dp << " m, " << dR << " rad, " << dv << " m/s");
}

TEST_CASE("labels: the 2-D boxes are the clipped projections of the true 3-D boxes with the written calib and oxts") {
  const Shared& s = shared_urban();
  const KittiCalib calib = parse_calib(s.dir / "calib" / "0000.txt");
  const gnss::LocalTangentPlane ltp(s.opt.origin);
  const auto oxts = lines_of(s.dir / "oxts" / "0000.txt");
  const auto labels = lines_of(s.dir / "label_02" / "0000.txt");
  const Eigen::Matrix4d T_C0_B = calib.T_C0_B();
  std::size_t li = 0;
  int compared = 0, near_clipped = 0;
  double worst_box = 0.0, worst_loc = 0.0, worst_upright = 0.0, worst_upright_bound = 0.0;
  for (std::size_t f = 0; f < s.sum.labels.size(); ++f) {
    const OxtsPose o = parse_oxts(oxts[f], ltp, s.sum.p_origin_N);
    Eigen::Matrix4d T_NB = Eigen::Matrix4d::Identity();
    T_NB.topLeftCorner<3, 3>() = o.R;
    T_NB.topRightCorner<3, 1>() = o.p;
    const Eigen::Matrix4d T_C0_N = T_C0_B * T_NB.inverse();
    // tilt of camera 0's y axis against N's down axis (calibration and pitch)
    const Eigen::Vector3d down_C0 = T_C0_N.topLeftCorner<3, 3>() * Eigen::Vector3d(0, 0, -1);
    const double tilt = std::acos(std::clamp(down_C0.y(), -1.0, 1.0));
    for (const Label& truth : s.sum.labels[f]) {
      REQUIRE(li < labels.size());
      const auto v = parse_label(labels[li++]);
      REQUIRE(v.size() == 16);
      const ObjectTrack& ob = s.sum.scenario.objects[static_cast<std::size_t>(truth.object)];
      const ObjectPose pose = object_pose(ob, s.sum.scenario.routes[ob.route], s.sum.scenario.terrain, s.sum.frame_times[f]);
      const auto corners = box_corners_N(pose, ob.l, ob.w, ob.h);
      // independent projection: every corner in front of the camera, bbox of the 8 projections, clipped
      double x1 = 1e9, y1 = 1e9, x2 = -1e9, y2 = -1e9;
      bool in_front = true;
      for (const auto& c : corners) {
        const Eigen::Vector4d X = T_C0_N * c.homogeneous();
        in_front = in_front && X.z() > 0.05;
        const Eigen::Vector3d x = calib.P[2] * X;
        x1 = std::min(x1, x.x() / x.z()), x2 = std::max(x2, x.x() / x.z());
        y1 = std::min(y1, x.y() / x.z()), y2 = std::max(y2, x.y() / x.z());
      }
      const double bx1 = v[5], by1 = v[6], bx2 = v[7], by2 = v[8];
      const Eigen::Vector3d loc(v[12], v[13], v[14]);
      worst_loc = std::max(worst_loc, (loc - (T_C0_N * pose.p_N.homogeneous()).head<3>()).norm());
      if (!in_front) {
        ++near_clipped;
        continue;
      }
      ++compared;
      const bool inside = x1 >= 0 && y1 >= 0 && x2 <= 1241 && y2 <= 374;
      CHECK((v[2] == 0.0) == inside);  // truncated 0 exactly when the whole projection is in the image
      x1 = std::clamp(x1, 0.0, 1241.0), x2 = std::clamp(x2, 0.0, 1241.0);
      y1 = std::clamp(y1, 0.0, 374.0), y2 = std::clamp(y2, 0.0, 374.0);
      worst_box = std::max({worst_box, std::abs(bx1 - x1), std::abs(by1 - y1), std::abs(bx2 - x2), std::abs(by2 - y2)});
      // The label's own upright box (KITTI: corners Ry(ry) [+-l/2, -h..0, +-w/2] + location) is the true box
      // rotated by the camera tilt about the bottom centre: corners agree within tilt * (distance to it).
      const double ry = v[15], h = v[9], w = v[10], l = v[11];
      Eigen::Matrix3d Ry;
      Ry << std::cos(ry), 0, std::sin(ry), 0, 1, 0, -std::sin(ry), 0, std::cos(ry);
      const double r = std::sqrt(0.25 * l * l + 0.25 * w * w + h * h);
      double deviation = 0.0;
      for (const auto& c : corners) {
        const Eigen::Vector3d X = (T_C0_N * c.homogeneous()).head<3>();
        double best = 1e9;
        for (int sx = -1; sx <= 1; sx += 2)
          for (int sy = 0; sy <= 1; ++sy)
            for (int sz = -1; sz <= 1; sz += 2)
              best = std::min(best, (X - (loc + Ry * Eigen::Vector3d(sx * 0.5 * l, -sy * h, sz * 0.5 * w))).norm());
        deviation = std::max(deviation, best);
      }
      // The two boxes differ by a rotation about the bottom centre whose angle is the tilt to first order
      // (its yaw part is second order): a corner at distance r moves by <= (tilt + tilt^2) r; the printed
      // 6 decimals add 1e-5 m.
      const double bound = (tilt + tilt * tilt) * r + 1e-5;
      CHECK(deviation <= bound);
      worst_upright = std::max(worst_upright, deviation);
      worst_upright_bound = std::max(worst_upright_bound, bound);
    }
  }
  CHECK(li == labels.size());
  CHECK(compared > 20);
  // labels print 6 decimals (5e-7 px); the written oxts carry 1e-7 m, seen from >= 2 m: < 1e-4 px
  CHECK(worst_box < 1e-3);
  CHECK(worst_loc < 1e-5);
  MESSAGE(compared << " boxes compared (" << near_clipped << " cut by the near plane), worst corner " << worst_box
                   << " px, location " << worst_loc << " m, upright-box deviation " << worst_upright << " m (bound "
                   << worst_upright_bound << " m)");
}

TEST_CASE("geometry: rendered silhouettes sit exactly inside the labelled boxes") {
  const Shared& s = shared_urban();
  const Scenario& sc = s.sum.scenario;
  const StaticWorld world = build_world(sc, s.opt.seed, 0.0, s.sum.frame_times.back() + 1.0);
  Renderer renderer(s.sum.calib);
  const SE3<double> T_B_C2 = SE3<double>(Eigen::Matrix4d(s.sum.calib.T_C2_B())).inverse();
  int compared = 0;
  double worst = 0.0;
  for (int f : {0, 10, 20, 29}) {
    const double t = s.sum.frame_times[static_cast<std::size_t>(f)];
    std::vector<Triangle> dyn;
    std::vector<Surface> surfaces = world.surfaces;
    object_triangles(sc, t, dyn, surfaces);
    cv::Mat image;
    renderer.render({&world.triangles, &dyn}, surfaces, (sc.ego.state(t).T_NB * T_B_C2).inverse(), image);
    // the re-render is the written image
    char name[32];
    std::snprintf(name, sizeof(name), "%06d.png", f);
    const cv::Mat written = cv::imread((s.dir / "image_02" / "0000" / name).string());
    CHECK(cv::norm(image, written, cv::NORM_INF) == 0.0);
    for (const Label& lab : s.sum.labels[static_cast<std::size_t>(f)]) {
      if (lab.truncated != 0 || lab.visible_fraction < 0.999 || lab.visible_pixels < 50) continue;
      int x1 = 1 << 30, y1 = 1 << 30, x2 = -1, y2 = -1;
      for (int y = 0; y < renderer.height(); ++y)
        for (int x = 0; x < renderer.width(); ++x) {
          const auto sid = renderer.surface_at(x, y);
          if (sid == Renderer::kNone || surfaces[sid].object != lab.object) continue;
          x1 = std::min(x1, x), x2 = std::max(x2, x), y1 = std::min(y1, y), y2 = std::max(y2, y);
        }
      // pixel centres inside the silhouette: the first covered pixel is within 1 px inside the true extreme
      CHECK(x1 >= lab.x1 - 1e-6);
      CHECK(x1 < lab.x1 + 1.0);
      CHECK(x2 <= lab.x2 + 1e-6);
      CHECK(x2 > lab.x2 - 1.0);
      CHECK(y1 >= lab.y1 - 1e-6);
      CHECK(y1 < lab.y1 + 1.0);
      CHECK(y2 <= lab.y2 + 1e-6);
      CHECK(y2 > lab.y2 - 1.0);
      worst = std::max({worst, x1 - lab.x1, lab.x2 - x2, y1 - lab.y1, lab.y2 - y2});
      ++compared;
    }
  }
  CHECK(compared >= 8);
  MESSAGE(compared << " unoccluded silhouettes, worst inset " << worst << " px (bound 1 px)");
}

TEST_CASE("kinematics: noise-free 100 Hz IMU integrated from ground truth reproduces the raw oxts poses") {
  SimOptions o;
  o.out_dir = scratch("imu").string();
  o.scenario = "urban";
  o.frames = 260;  // ~27 s: both turns, the braking and the slope
  o.noise = ImuNoise::none();
  o.render = false;
  SimSummary sum;
  std::string err;
  REQUIRE_MESSAGE(generate_sequence(o, &sum, &err), err);
  const gnss::LocalTangentPlane ltp(o.origin);
  const fs::path data = fs::path(o.out_dir) / "raw" / "0000" / "oxts" / "data";
  std::vector<OxtsPose> rec;
  for (int k = 0; k < sum.imu_records_written; ++k) {
    char name[32];
    std::snprintf(name, sizeof(name), "%010d.txt", k);
    rec.push_back(parse_oxts(slurp(data / name), ltp, sum.p_origin_N));
  }
  const auto stamps = lines_of(fs::path(o.out_dir) / "raw" / "0000" / "oxts" / "timestamps.txt");
  const double h = 0.01;
  for (std::size_t k = 1; k < stamps.size(); ++k) CHECK(std::abs(stamp_seconds(stamps[k]) - stamp_seconds(stamps[k - 1]) - h) < 2e-9);

  // Maxima of the derivatives the error bound needs, from the analytic trajectory (1 ms central differences;
  // 1.5x covers peaks between the sampled instants).
  double w_max = 0, dw_max = 0, ddw_max = 0, f_max = 0, dda_max = 0;
  const EgoTrajectory& ego = sum.scenario.ego;
  const double d = 1e-3, T = stamp_seconds(stamps.back());
  for (double t = d; t < T - d; t += 0.005) {
    const EgoState a = ego.state(t - d), b = ego.state(t), c = ego.state(t + d);
    w_max = std::max(w_max, b.omega_B.norm());
    dw_max = std::max(dw_max, ((c.omega_B - a.omega_B) / (2 * d)).norm());
    ddw_max = std::max(ddw_max, ((c.omega_B - 2 * b.omega_B + a.omega_B) / (d * d)).norm());
    f_max = std::max(f_max, b.f_B.norm());
    dda_max = std::max(dda_max, ((c.a_N - 2 * b.a_N + a.a_N) / (d * d)).norm());
  }
  w_max *= 1.5, dw_max *= 1.5, ddw_max *= 1.5, f_max *= 1.5, dda_max *= 1.5;

  // Trapezoidal strapdown over windows of n = 100 steps, each started from the ground truth:
  //   R+ = R Exp(h (w_k + w_k+1) / 2)   v+ = v + h (a_k + a_k+1) / 2   p+ = p + h v + h^2 (2 a_k + a_k+1) / 6
  // with a = R f + g. Per step: rotation error <= h^3/12 (|w''| + |w||w'|) (trapezoid + coning term);
  // velocity <= h^3/12 |a''| + h |f| e_R; position <= h^4/16 |a''| + h e_v + h^2/2 |f| e_R; summed over n
  // steps (worst case, no cancellation), plus 2e-7 m for the 14-digit latitude in the written records.
  const int n = 100;
  const double eR = n * h * h * h / 12.0 * (ddw_max + w_max * dw_max);
  const double ev = n * h * h * h / 12.0 * dda_max + n * h * f_max * eR;
  const double ep = n * (h * h * h * h / 16.0 * dda_max + h * ev + 0.5 * h * h * f_max * eR) + 2e-7;
  const Eigen::Vector3d g(0, 0, -kGravity);
  double worst_R = 0, worst_v = 0, worst_p = 0;
  int windows = 0;
  for (std::size_t k0 = 0; k0 + n < rec.size(); k0 += n) {
    Eigen::Matrix3d R = rec[k0].R;
    Eigen::Vector3d v = rec[k0].v, p = rec[k0].p;
    for (std::size_t k = k0; k < k0 + n; ++k) {
      const Eigen::Vector3d a0 = R * rec[k].accel + g;
      const Eigen::Matrix3d R1 = R * SO3<double>::exp(0.5 * h * (rec[k].gyro + rec[k + 1].gyro)).matrix();
      const Eigen::Vector3d a1 = R1 * rec[k + 1].accel + g;
      p += h * v + h * h / 6.0 * (2.0 * a0 + a1);
      v += 0.5 * h * (a0 + a1);
      R = R1;
    }
    const OxtsPose& gt = rec[k0 + n];
    worst_R = std::max(worst_R, SO3<double>(Eigen::Matrix3d(gt.R.transpose() * R)).log().norm());
    worst_v = std::max(worst_v, (v - gt.v).norm());
    worst_p = std::max(worst_p, (p - gt.p).norm());
    ++windows;
  }
  CHECK(windows >= 25);
  CHECK(worst_R <= eR);
  CHECK(worst_v <= ev);
  CHECK(worst_p <= ep);
  MESSAGE(windows << " one-second windows: rotation " << worst_R << " rad (bound " << eR << "), velocity " << worst_v
                  << " m/s (bound " << ev << "), position " << worst_p << " m (bound " << ep << ")");
}

TEST_CASE("IMU noise: measured minus true matches the configured densities") {
  const EgoTrajectory& ego = shared_urban().sum.scenario.ego;
  ImuNoise noise;  // defaults, with larger biases switched off to see the white noise alone
  noise.gyro_bias_random_walk = noise.accel_bias_random_walk = 0.0;
  noise.gyro_bias_initial = noise.accel_bias_initial = 0.0;
  const int n = 3000;
  const auto rec = synthesize_imu(ego, 0.0, n, 0.01, noise, 5);
  double sg = 0, sa = 0;
  for (const auto& r : rec) sg += (r.gyro - r.truth.omega_B).squaredNorm(), sa += (r.accel - r.truth.f_B).squaredNorm();
  sg = std::sqrt(sg / (3.0 * n)), sa = std::sqrt(sa / (3.0 * n));
  // discrete sigma = density * sqrt(rate); a sample standard deviation of 3n values is within 5% at > 6 sigma
  CHECK(std::abs(sg / (noise.gyro_noise_density * 10.0) - 1.0) < 0.05);
  CHECK(std::abs(sa / (noise.accel_noise_density * 10.0) - 1.0) < 0.05);
  // bias random walk: after N steps the spread is sigma_b sqrt(N dt); check over 200 independent walks
  ImuNoise walk = ImuNoise::none();
  walk.gyro_bias_random_walk = 1e-4;
  double var = 0.0;
  for (unsigned s = 0; s < 200; ++s) var += synthesize_imu(ego, 0.0, 101, 0.01, walk, 100 + s).back().bg.squaredNorm();
  const double spread = std::sqrt(var / 600.0);
  CHECK(std::abs(spread / (1e-4 * std::sqrt(1.0)) - 1.0) < 0.15);  // 600 samples: 1/sqrt(2*600) = 3% sigma
  MESSAGE("gyro noise " << sg << " rad/s, accel noise " << sa << " m/s^2, bias walk spread after 1 s " << spread);
}

TEST_CASE("bad IMU stretches: duplicates, time-stamp errors and gaps where stated, the rest untouched") {
  SimOptions o;
  o.scenario = "stop-and-go";
  o.frames = 150;
  o.render = false;
  o.seed = 4;
  o.out_dir = scratch("clean").string();
  SimSummary clean_sum, bad_sum;
  std::string err;
  REQUIRE(generate_sequence(o, &clean_sum, &err));
  o.bad_imu = true;
  o.bad_stretches = 6;
  o.out_dir = scratch("bad").string();
  REQUIRE(generate_sequence(o, &bad_sum, &err));
  REQUIRE(bad_sum.bad_stretches.size() == 6);
  auto records = [](const fs::path& dir, int n) {
    std::vector<std::string> r;
    for (int k = 0; k < n; ++k) {
      char name[32];
      std::snprintf(name, sizeof(name), "%010d.txt", k);
      r.push_back(slurp(dir / "raw" / "0000" / "oxts" / "data" / name));
    }
    return r;
  };
  const auto clean = records(scratch("clean"), clean_sum.imu_records_written);
  const auto bad = records(scratch("bad"), bad_sum.imu_records_written);
  const auto clean_t = lines_of(scratch("clean") / "raw" / "0000" / "oxts" / "timestamps.txt");
  const auto bad_t = lines_of(scratch("bad") / "raw" / "0000" / "oxts" / "timestamps.txt");
  int gap_records = 0;
  for (const auto& b : bad_sum.bad_stretches) gap_records += b.kind == BadStretch::Gap ? b.count : 0;
  CHECK(bad_sum.imu_records_written == clean_sum.imu_records_written - gap_records);
  CHECK(bad.size() == bad_t.size());
  // map written index -> clean index
  std::vector<int> source;
  std::vector<bool> gone(clean.size(), false);
  for (const auto& b : bad_sum.bad_stretches)
    if (b.kind == BadStretch::Gap)
      for (int k = 0; k < b.count; ++k) gone[static_cast<std::size_t>(b.first + k)] = true;
  for (int k = 0; k < static_cast<int>(clean.size()); ++k)
    if (!gone[static_cast<std::size_t>(k)]) source.push_back(k);
  REQUIRE(source.size() == bad.size());
  std::vector<int> kind_of(clean.size(), -1);
  for (const auto& b : bad_sum.bad_stretches) {
    CHECK(b.count * 0.01 <= 0.1 + 1e-12);  // every stretch within 0.1 s
    if (b.kind == BadStretch::Duplicate)
      for (int k = 1; k <= b.count; ++k) kind_of[static_cast<std::size_t>(b.first + k)] = BadStretch::Duplicate;
    if (b.kind == BadStretch::TimeStep) {
      kind_of[static_cast<std::size_t>(b.first)] = BadStretch::TimeStep;
      CHECK(b.time_error >= -0.05 - 1e-12);
      CHECK(b.time_error <= -0.02 + 1e-12);
    }
  }
  int dup = 0, step = 0, untouched = 0;
  for (std::size_t i = 0; i < bad.size(); ++i) {
    const int k = source[i];
    switch (kind_of[static_cast<std::size_t>(k)]) {
      case BadStretch::Duplicate:
        CHECK(bad[i] == bad[i - 1]);  // a copy of the record before, time stamp included
        CHECK(bad_t[i] == bad_t[i - 1]);
        CHECK(bad[i] != clean[static_cast<std::size_t>(k)]);
        ++dup;
        break;
      case BadStretch::TimeStep:
        CHECK(bad[i] == clean[static_cast<std::size_t>(k)]);
        CHECK(stamp_seconds(bad_t[i]) < stamp_seconds(bad_t[i - 1]));  // goes back in time
        ++step;
        break;
      default:
        CHECK(bad[i] == clean[static_cast<std::size_t>(k)]);
        CHECK(bad_t[i] == clean_t[static_cast<std::size_t>(k)]);
        ++untouched;
    }
  }
  // gaps: time stamp jumps of (count + 1) * 10 ms
  for (const auto& b : bad_sum.bad_stretches) {
    if (b.kind != BadStretch::Gap) continue;
    const auto it = std::find(source.begin(), source.end(), b.first + b.count);
    REQUIRE(it != source.end());
    const std::size_t i = static_cast<std::size_t>(it - source.begin());
    CHECK(std::abs(stamp_seconds(bad_t[i]) - stamp_seconds(bad_t[i - 1]) - 0.01 * (b.count + 1)) < 2e-9);
  }
  CHECK(dup >= 2 * 2);
  CHECK(step == 2);
  MESSAGE(bad_sum.bad_stretches.size() << " stretches: " << dup << " duplicated records, " << step
                                       << " time-stamp errors, " << gap_records << " records missing; " << untouched
                                       << " records untouched");
}

TEST_CASE("texture: every scenario's frames have trackable Shi-Tomasi corners across the image") {
  for (const auto& name : scenario_names()) {
    SimOptions o;
    o.scenario = name;
    o.frames = 12;
    o.seed = 2;
    o.out_dir = scratch("tex-" + name).string();
    std::string err;
    REQUIRE_MESSAGE(generate_sequence(o, nullptr, &err), err);
    int min_corners = 1 << 30, min_columns = 99;
    double min_tracked = 1.0;
    int min_tracked_count = 1 << 30;
    cv::Mat prev;
    std::vector<cv::Point2f> prev_pts;
    for (int f = 0; f < o.frames; ++f) {
      char file[32];
      std::snprintf(file, sizeof(file), "%06d.png", f);
      cv::Mat grey = cv::imread((fs::path(o.out_dir) / "image_02" / "0000" / file).string(), cv::IMREAD_GRAYSCALE);
      REQUIRE(!grey.empty());
      std::vector<cv::Point2f> pts;
      // the front-end's detector settings: up to 1000 corners, quality 0.01, 10 px apart
      cv::goodFeaturesToTrack(grey, pts, 1000, 0.01, 10.0);
      int columns[8] = {0};
      for (const auto& p : pts) columns[std::min(7, static_cast<int>(p.x / (grey.cols / 8.0)))]++;
      int filled = 0;
      for (int c : columns) filled += c >= 5;
      min_corners = std::min(min_corners, static_cast<int>(pts.size()));
      min_columns = std::min(min_columns, filled);
      if (f > 0 && !prev_pts.empty()) {  // pyramidal LK with a forward-backward check of 0.5 px
        std::vector<cv::Point2f> fwd, back;
        std::vector<unsigned char> st1, st2;
        std::vector<float> e1, e2;
        cv::calcOpticalFlowPyrLK(prev, grey, prev_pts, fwd, st1, e1, cv::Size(21, 21), 3);
        cv::calcOpticalFlowPyrLK(grey, prev, fwd, back, st2, e2, cv::Size(21, 21), 3);
        int good = 0;
        for (std::size_t i = 0; i < prev_pts.size(); ++i)
          good += st1[i] && st2[i] && cv::norm(back[i] - prev_pts[i]) < 0.5;
        min_tracked = std::min(min_tracked, static_cast<double>(good) / prev_pts.size());
        min_tracked_count = std::min(min_tracked_count, good);
      }
      prev = grey, prev_pts = pts;
    }
    CHECK_MESSAGE(min_corners >= 300, name);
    CHECK_MESSAGE(min_columns >= 7, name);
    // A sliding-window front-end keeps ~150 tracked features (VINS-Mono's default max_cnt); corners that
    // leave the image or move beyond LK's reach (ground next to the car at highway speed) are not
    // counted against the texture, so the requirement is on the number tracked, not on the fraction.
    CHECK_MESSAGE(min_tracked_count >= 150, name);
    MESSAGE(name << ": at least " << min_corners << " corners per frame, in >= " << min_columns << " of 8 columns; at least "
                 << min_tracked_count << " (" << 100 * min_tracked << "%) tracked frame to frame");
  }
}

TEST_CASE("objects: label trajectories are continuous and physically plausible") {
  const Shared& s = shared_urban();
  const gnss::LocalTangentPlane ltp(s.opt.origin);
  const auto oxts = lines_of(s.dir / "oxts" / "0000.txt");
  const Eigen::Matrix4d T_C0_B = s.sum.calib.T_C0_B();
  std::map<int, std::vector<std::pair<double, Eigen::Vector4d>>> tracks;  // track -> (t, x y z yaw in N)
  std::map<int, std::string> type;
  for (std::size_t f = 0; f < s.sum.labels.size(); ++f) {
    const OxtsPose o = parse_oxts(oxts[f], ltp, s.sum.p_origin_N);
    Eigen::Matrix4d T_NB = Eigen::Matrix4d::Identity();
    T_NB.topLeftCorner<3, 3>() = o.R, T_NB.topRightCorner<3, 1>() = o.p;
    const Eigen::Matrix4d T_N_C0 = T_NB * T_C0_B.inverse();
    for (const Label& l : s.sum.labels[f]) {
      const Eigen::Vector3d p = (T_N_C0 * Eigen::Vector4d(l.x, l.y, l.z, 1.0)).head<3>();
      const Eigen::Vector3d d = T_N_C0.topLeftCorner<3, 3>() * Eigen::Vector3d(std::cos(l.rotation_y), 0, -std::sin(l.rotation_y));
      tracks[l.track].push_back({s.sum.frame_times[f], Eigen::Vector4d(p.x(), p.y(), p.z(), std::atan2(d.y(), d.x()))});
      type[l.track] = l.type;
    }
  }
  double v_car = 0, v_ped = 0, yaw_rate = 0;
  for (const auto& [id, tr] : tracks)
    for (std::size_t k = 1; k < tr.size(); ++k) {
      const double dt = tr[k].first - tr[k - 1].first;
      const double v = (tr[k].second.head<3>() - tr[k - 1].second.head<3>()).norm() / dt;
      (type[id] == "Pedestrian" ? v_ped : v_car) = std::max(type[id] == "Pedestrian" ? v_ped : v_car, v);
      yaw_rate = std::max(yaw_rate, std::abs(wrap_angle(tr[k].second.w() - tr[k - 1].second.w())) / dt);
    }
  CHECK(v_car < 20.0);    // urban traffic: 14 m/s fastest
  CHECK(v_ped < 2.5);     // walking
  CHECK(yaw_rate < 1.0);  // cars on roads with radius >= 15 m
  MESSAGE(tracks.size() << " tracks: max speed " << v_car << " m/s (vehicles), " << v_ped << " m/s (pedestrians), max yaw rate "
                        << yaw_rate << " rad/s");
}

#ifdef DYNAVIG_SIM_BIN
TEST_CASE("command line: clear errors and non-zero exits for bad arguments") {
  const std::string bin = DYNAVIG_SIM_BIN;
  const fs::path dir = scratch("cli");
  const fs::path file = dir / "a-file";
  std::ofstream(file) << "x";
  auto run = [&](const std::string& args) {
    const std::string cmd = bin + " " + args + " --quiet > " + (dir / "log").string() + " 2>&1";
    const int rc = std::system(cmd.c_str());
    return std::make_pair(rc, slurp(dir / "log"));
  };
  auto [rc1, out1] = run("--out " + (file / "sub").string() + " --frames 2");
  CHECK(rc1 != 0);
  CHECK(out1.find("cannot create directory") != std::string::npos);
  auto [rc0, out0] = run("--out " + file.string() + " --frames 2");
  CHECK(rc0 != 0);
  CHECK(out0.find("exists and is not a directory") != std::string::npos);
  auto [rc2, out2] = run("--out " + (dir / "x").string() + " --scenario moon");
  CHECK(rc2 != 0);
  CHECK(out2.find("unknown scenario 'moon'") != std::string::npos);
  auto [rc3, out3] = run("--out " + (dir / "x").string() + " --frames 0");
  CHECK(rc3 != 0);
  CHECK(out3.find("--frames must be positive") != std::string::npos);
  auto [rc4, out4] = run("--out " + (dir / "x").string() + " --frames -3");
  CHECK(rc4 != 0);
  auto [rc5, out5] = run("--frames 3");
  CHECK(rc5 != 0);
  CHECK(out5.find("--out") != std::string::npos);
  auto [rc6, out6] = run("--out " + (dir / "x").string() + " --seq 12");
  CHECK(rc6 != 0);
  CHECK(out6.find("four digits") != std::string::npos);
  auto [rc7, out7] = run("--out " + (dir / "ok").string() + " --frames 2 --scenario highway");
  CHECK(rc7 == 0);
  CHECK(fs::exists(dir / "ok" / "image_02" / "0000" / "000001.png"));
  CHECK(fs::exists(dir / "ok" / "sim" / "0000.json"));
}
#endif

TEST_CASE("replica: real KITTI 0003 and 0005 rendered, ground truth copied, boxes agree with label_02") {
  const fs::path kitti = fs::path(DYNAVIG_SHARED_DATA) / "kitti" / "tracking";
  if (!fs::exists(kitti / "oxts" / "0003.txt")) {
    MESSAGE("SKIPPED LOUDLY: no KITTI data at " << kitti.string());
    return;
  }
  // Both sequences whole, without writing images (render = false writes everything else a rendered run
  // writes: the copies, time stamps, IMU): byte-identical copies, the IMU, the boxes and the texture over the
  // whole drive, the texture on frames rendered in memory exactly as generate_replica renders them (photometric() is the identity at its defaults, PNG is lossless; the
  // replica determinism test checks written frames against this in-memory render).
  for (const std::string seq : {"0003", "0005"}) {
    ReplicaOptions o;
    o.kitti_dir = kitti.string();
    o.seq = seq;
    o.render = false;
    o.out_dir = scratch("replica-" + seq).string();
    o.noise = ImuNoise::none();
    ReplicaSummary rs;
    std::string err;
    const auto t0 = std::chrono::steady_clock::now();
    REQUIRE_MESSAGE(generate_replica(o, &rs, &err), err);
    const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    const std::size_t n = rs.frame_times.size();
    CHECK_FALSE(rs.times_from_frame_index);
    const auto src_oxts = lines_of(kitti / "oxts" / (seq + ".txt"));
    CHECK(n == src_oxts.size());
    for (const char* sub : {"oxts", "label_02", "calib"})
      CHECK_MESSAGE(slurp(fs::path(o.out_dir) / sub / (seq + ".txt")) == slurp(kitti / sub / (seq + ".txt")), sub);
    CHECK_FALSE(fs::exists(fs::path(o.out_dir) / "image_02" / seq / "000000.png"));
    const auto stamps = lines_of(fs::path(o.out_dir) / "raw" / seq / "image_02" / "timestamps.txt");
    const auto src_stamps = lines_of(kitti / "timestamps" / (seq + ".txt"));
    REQUIRE(stamps.size() == n);
    for (std::size_t k = 0; k < n; ++k) CHECK(stamps[k] == src_stamps[k]);

    // Boxes against label_02's 2-D boxes, where not truncated, in two steps that together say the rendered
    // objects' boxes are the annotated ones:
    // (1) the labelled 3-D box as the renderer draws it (its silhouette: all faces, no depth test, so
    //     occlusion does not count) covers exactly the pixels whose centres lie inside the convex hull of its
    //     8 corners projected with P2: an independent path (P2 and T_C0_N, not the renderer's camera);
    // (2) the box of that exact projection has IoU >= 0.9 with label_02's box.
    // The rendered box itself is known only to the pixel: it is reported, not bounded, because each of its
    // edges moves by up to half a pixel, which alone can take a w x w box below IoU 0.9 when (1 - 1/w)^2 < 0.9,
    // i.e. under 20 px.
    Renderer renderer(rs.calib);
    const SE3<double> T_B_C2 = SE3<double>(Eigen::Matrix4d(T_C2_B_exact(rs.calib))).inverse();
    double min_iou = 1.0, sum_iou = 0.0, min_iou_proj = 1.0, widest_below = 0.0;
    int compared = 0, below = 0, below_proj = 0, leaving = 0, raster_mismatch = 0;
    cv::Mat mask(renderer.height(), renderer.width(), CV_8U);
    const auto iou_of = [](const Eigen::Vector4d& a, const Eigen::Vector4d& b) {
      const double ix = std::max(0.0, std::min(a[2], b[2]) - std::max(a[0], b[0]));
      const double iy = std::max(0.0, std::min(a[3], b[3]) - std::max(a[1], b[1]));
      const double uni = (a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - ix * iy;
      return uni > 0 ? ix * iy / uni : 0.0;
    };
    for (std::size_t f = 0; f < n; ++f) {
      const SE3<double> T_CN = (rs.poses[f].T_NB * T_B_C2).inverse();
      const Eigen::Matrix4d T_C0_N = rs.calib.T_C0_B() * rs.poses[f].T_NB.inverse().matrix();
      for (const ReplicaObject& ob : rs.objects[f]) {
        if (!ob.labelled || ob.truncated != 0) continue;
        std::vector<Eigen::Vector2d> corners;
        Eigen::Vector4d projected(1e9, 1e9, -1e9, -1e9);
        for (int k = 0; k < 8; ++k) {
          const Eigen::Vector3d c = ob.p_N + ((k & 1) ? 0.5 : -0.5) * ob.l * ob.axes_N.col(0) +
                                    ((k & 2) ? 0.5 : -0.5) * ob.w * ob.axes_N.col(1) + ((k & 4) ? ob.h : 0.0) * ob.axes_N.col(2);
          const Eigen::Vector3d x = rs.calib.P[2] * (T_C0_N * c.homogeneous());
          corners.emplace_back(x.x() / x.z(), x.y() / x.z());
          projected.head<2>() = projected.head<2>().cwiseMin(corners.back());
          projected.tail<2>() = projected.tail<2>().cwiseMax(corners.back());
        }
        // KITTI flags some boxes cut by the image border as untruncated: leave out every box whose
        // projection leaves the image
        if (projected[0] < 0 || projected[1] < 0 || projected[2] > 1241 || projected[3] > 374) {
          ++leaving;
          continue;
        }
        // (1) convex hull (Andrew's monotone chain, counter-clockwise), then the extreme pixel centres inside
        // it, counted inside when within 1e-6 px of an edge (outer) or only when 1e-6 px inside (inner): the
        // rasteriser's first/last covered pixel must lie between the two.
        std::sort(corners.begin(), corners.end(), [](const auto& p, const auto& q) { return p.x() < q.x() || (p.x() == q.x() && p.y() < q.y()); });
        const auto cross = [](const Eigen::Vector2d& o, const Eigen::Vector2d& p, const Eigen::Vector2d& q) {
          return (p - o).x() * (q - o).y() - (p - o).y() * (q - o).x();
        };
        std::vector<Eigen::Vector2d> hull(16);
        std::size_t h = 0;
        for (int pass = 0; pass < 2; ++pass) {
          const std::size_t start = h;
          for (std::size_t i = 0; i < corners.size(); ++i) {
            const Eigen::Vector2d& p = pass == 0 ? corners[i] : corners[corners.size() - 1 - i];
            while (h >= start + 2 && cross(hull[h - 2], hull[h - 1], p) <= 0) --h;
            hull[h++] = p;
          }
          --h;  // the last point of each chain starts the other
        }
        hull.resize(h);
        const auto extent = [&](double eps) {
          Eigen::Vector4i e(1 << 30, 1 << 30, -1, -1);
          for (int y = static_cast<int>(std::floor(projected[1])); y <= static_cast<int>(std::ceil(projected[3])); ++y)
            for (int x = static_cast<int>(std::floor(projected[0])); x <= static_cast<int>(std::ceil(projected[2])); ++x) {
              bool inside = true;
              for (std::size_t i = 0; i < hull.size() && inside; ++i) {
                const Eigen::Vector2d& p = hull[i];
                const Eigen::Vector2d& q = hull[(i + 1) % hull.size()];
                inside = cross(p, q, Eigen::Vector2d(x, y)) / (q - p).norm() >= eps;
              }
              if (inside) e = Eigen::Vector4i(std::min(e[0], x), std::min(e[1], y), std::max(e[2], x), std::max(e[3], y));
            }
          return e;
        };
        const Eigen::Vector4i outer = extent(-1e-6), inner = extent(1e-6);
        std::vector<Triangle> tris;
        std::vector<Surface> surfaces;
        add_box(tris, surfaces, ob.p_N, ob.axes_N, ob.l, ob.w, ob.h, Surface());
        mask.setTo(0);
        renderer.coverage(tris, T_CN, mask);
        const cv::Rect r = cv::boundingRect(mask);
        if (r.area() == 0 || outer[2] < 0) continue;
        const Eigen::Vector4i drawn(r.x, r.y, r.x + r.width - 1, r.y + r.height - 1);
        const bool exact = drawn[0] >= outer[0] && drawn[0] <= inner[0] && drawn[1] >= outer[1] && drawn[1] <= inner[1] &&
                           drawn[2] <= outer[2] && drawn[2] >= inner[2] && drawn[3] <= outer[3] && drawn[3] >= inner[3];
        raster_mismatch += !exact;
        // (2) and the report: pixel extents -> continuous box (pixel i covers [i - 0.5, i + 0.5])
        const Eigen::Vector4d rendered(r.x - 0.5, r.y - 0.5, r.x + r.width - 0.5, r.y + r.height - 0.5);
        const double iou = iou_of(rendered, ob.box);
        const double iou_proj = iou_of(projected, ob.box);
        min_iou_proj = std::min(min_iou_proj, iou_proj);
        below_proj += iou_proj < 0.9;
        min_iou = std::min(min_iou, iou), sum_iou += iou, ++compared, below += iou < 0.9;
        if (iou < 0.9) widest_below = std::max(widest_below, std::min(projected[2] - projected[0], projected[3] - projected[1]));
      }
    }
    CHECK(compared > 300);
    CHECK(raster_mismatch == 0);
    CHECK(below_proj == 0);
    MESSAGE(seq << ": " << n << " frames (no images) in " << secs << " s, " << rs.interpolated
                << " boxes interpolated across gaps; over all frames, " << compared << " untruncated boxes (" << leaving
                << " more leave the image): rasterised exactly as P2 projects them in " << compared - raster_mismatch
                << "; IoU of the exact projection with label_02: min " << min_iou_proj << ", " << below_proj
                << " below 0.9; of the rendered (pixel) box: min " << min_iou << ", mean " << sum_iou / std::max(compared, 1) << ", "
                << below << " below 0.9" << (below > 0 ? ", all on boxes at most " + std::to_string(widest_below) + " px on their shorter side" : std::string()));

    // Trackable texture in every rendered frame.
    int min_corners = 1 << 30;
    std::vector<Triangle> dyn;
    std::vector<Surface> surfaces;
    cv::Mat image, grey;
    const auto r0 = std::chrono::steady_clock::now();
    for (std::size_t f = 0; f < n; ++f) {
      replica_frame_geometry(rs, f, o.seed, dyn, surfaces);
      renderer.render({&rs.world.triangles, &dyn}, surfaces, (rs.poses[f].T_NB * T_B_C2).inverse(), image);
      cv::cvtColor(image, grey, cv::COLOR_BGR2GRAY);
      std::vector<cv::Point2f> pts;
      cv::goodFeaturesToTrack(grey, pts, 1000, 0.01, 10.0);
      min_corners = std::min(min_corners, static_cast<int>(pts.size()));
    }
    const double render_secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - r0).count();
    CHECK(min_corners >= 300);
    MESSAGE(seq << ": at least " << min_corners << " Shi-Tomasi corners in every one of " << n << " frames (render + corners "
                << 1e3 * render_secs / n << " ms/frame)");

    // The 100 Hz IMU is the exact derivative of the C2 spline through the oxts poses.
    // (1) the spline passes through every frame's oxts pose;
    const gnss::LocalTangentPlane ltp = [&] {
      const auto v = numbers(src_oxts[0]);
      return gnss::LocalTangentPlane(gnss::Geodetic{v[0] * kPi / 180.0, v[1] * kPi / 180.0, v[2]});
    }();
    double knot_dp = 0.0, knot_dR = 0.0;
    for (std::size_t k = 0; k < n; ++k) {
      const OxtsPose op = parse_oxts(src_oxts[k], ltp, Eigen::Vector3d::Zero());
      const EgoState e = rs.trajectory.state(rs.frame_times[k]);
      knot_dp = std::max(knot_dp, (e.T_NB.translation() - op.p).norm());
      knot_dR = std::max(knot_dR, SO3<double>(Eigen::Matrix3d(op.R.transpose() * e.T_NB.so3().matrix())).log().norm());
    }
    CHECK(knot_dp < 1e-8);  // ECEF rounding: 2.2e-16 * 6.4e6 m = 1.4e-9 m per conversion, a few conversions
    CHECK(knot_dR < 1e-12);
    // (2) the written records' angular rate and specific force are the derivatives of the spline's pose:
    // central differences with step d and d/2 (away from knots, where the spline is a polynomial); by
    // Richardson their error is ~ |D(d) - D(d/2)| / 3, allowed twice that plus the 14-digit printing.
    const fs::path data = fs::path(o.out_dir) / "raw" / seq / "oxts" / "data";
    double worst_w = 0.0, worst_f = 0.0, max_f = 0.0, max_jump = 0.0;
    Eigen::Vector3d f_prev = Eigen::Vector3d::Zero();
    const double d = 1e-3;
    for (int k = 0; k < rs.imu_records; ++k) {
      char name[32];
      std::snprintf(name, sizeof(name), "%010d.txt", k);
      const OxtsPose rec = parse_oxts(slurp(data / name), ltp, Eigen::Vector3d::Zero());
      max_f = std::max(max_f, (rec.accel - Eigen::Vector3d(0, 0, kGravity)).norm());
      if (k > 0) max_jump = std::max(max_jump, (rec.accel - f_prev).norm());
      f_prev = rec.accel;
      const double t = 0.01 * k;
      bool near_knot = false;
      for (double tk : rs.frame_times) near_knot = near_knot || std::abs(tk - t) < 2.0 * d;
      if (near_knot || t < 2 * d || t > rs.frame_times.back() - 2 * d) continue;
      auto numeric = [&](double h, Eigen::Vector3d& w, Eigen::Vector3d& f) {
        const EgoState a = rs.trajectory.state(t - h), b = rs.trajectory.state(t), c = rs.trajectory.state(t + h);
        w = SO3<double>(Eigen::Matrix3d(a.T_NB.so3().matrix().transpose() * c.T_NB.so3().matrix())).log() / (2 * h);
        const Eigen::Vector3d acc = (c.T_NB.translation() - 2 * b.T_NB.translation() + a.T_NB.translation()) / (h * h);
        f = b.T_NB.so3().matrix().transpose() * (acc + Eigen::Vector3d(0, 0, kGravity));
      };
      Eigen::Vector3d w1, f1, w2, f2;
      numeric(d, w1, f1);
      numeric(0.5 * d, w2, f2);
      const double bw = 2.0 * (w1 - w2).norm() + 1e-9, bf = 2.0 * (f1 - f2).norm() + 1e-6;  // 1e-6: rounding in the second difference
      CHECK((rec.gyro - w2).norm() <= bw);
      CHECK((rec.accel - f2).norm() <= bf);
      worst_w = std::max(worst_w, (rec.gyro - w2).norm());
      worst_f = std::max(worst_f, (rec.accel - f2).norm());
    }
    MESSAGE(seq << ": spline through the oxts poses within " << knot_dp << " m / " << knot_dR << " rad; written IMU vs "
                << "numerical derivatives: " << worst_w << " rad/s, " << worst_f << " m/s^2; specific force minus gravity up to "
                << max_f << " m/s^2, sample-to-sample jumps up to " << max_jump << " m/s^2 (oxts jitter)");
    const auto imu_stamps = lines_of(fs::path(o.out_dir) / "raw" / seq / "oxts" / "timestamps.txt");
    CHECK(static_cast<int>(imu_stamps.size()) == rs.imu_records);
    CHECK(imu_stamps.front() == src_stamps.front());
  }
}

TEST_CASE("image noise and exposure change do what they say") {
  auto frames = [](double noise, double exposure, const std::string& name) {
    SimOptions o;
    o.scenario = "stationary", o.frames = 3, o.seed = 5, o.image_noise = noise, o.exposure_change = exposure;
    o.out_dir = scratch(name).string();
    std::string err;
    REQUIRE_MESSAGE(generate_sequence(o, nullptr, &err), err);
    std::vector<cv::Mat> out;
    for (int f = 0; f < 3; ++f) {
      char file[32];
      std::snprintf(file, sizeof(file), "%06d.png", f);
      cv::Mat m;
      cv::imread((fs::path(o.out_dir) / "image_02" / "0000" / file).string()).convertTo(m, CV_64FC3);
      out.push_back(m);
    }
    return out;
  };
  const auto clean = frames(0.0, 0.0, "pn-clean"), noisy = frames(3.0, 0.0, "pn-noise"), lit = frames(0.0, 0.2, "pn-lit");
  const auto t = make_frame_times(3, 5);
  for (int f = 0; f < 3; ++f) {
    // noise: the residual's standard deviation is the configured one with the rounding to integers,
    // sqrt(3^2 + 1/12) = 3.014 (clipping at 0/255 is rare here; 1.4e6 samples: sd known to 0.2%)
    cv::Scalar mean, sd;
    const cv::Mat diff = noisy[f] - clean[f];
    cv::meanStdDev(diff.reshape(1), mean, sd);
    CHECK(std::abs(sd[0] - std::sqrt(9.0 + 1.0 / 12.0)) < 0.02);
    CHECK(std::abs(mean[0]) < 0.05);
    // exposure: every pixel is round(clean * (1 + 0.2 sin(2 pi t / 7))), saturated at 255
    const double gain = 1.0 + 0.2 * std::sin(2.0 * kPi * t[f] / 7.0);
    int wrong = 0;
    const cv::Mat a = clean[f].reshape(1), b = lit[f].reshape(1);
    for (int y = 0; y < a.rows; ++y)
      for (int x = 0; x < a.cols; ++x)
        wrong += b.at<double>(y, x) != std::min(255.0, static_cast<double>(std::lround(a.at<double>(y, x) * gain)));
    CHECK(wrong == 0);
    const double ratio = cv::sum(lit[f])[0] / cv::sum(clean[f])[0];
    MESSAGE("frame " << f << ": noise sd " << sd[0] << ", brightness ratio " << ratio << " (gain " << gain << ")");
  }
}

TEST_CASE("replica: objects are interpolated across gaps in their tracks (0004, track 40, frames 2 -> 23)") {
  const fs::path kitti = fs::path(DYNAVIG_SHARED_DATA) / "kitti" / "tracking";
  if (!fs::exists(kitti / "oxts" / "0004.txt")) {
    MESSAGE("SKIPPED LOUDLY: no KITTI data at " << kitti.string());
    return;
  }
  ReplicaOptions o;
  o.kitti_dir = kitti.string(), o.seq = "0004", o.frames = 25;
  o.render = false;  // the interpolated objects are in the summary; images are not needed
  o.out_dir = scratch("replica-0004").string();
  ReplicaSummary rs;
  std::string err;
  REQUIRE_MESSAGE(generate_replica(o, &rs, &err), err);
  auto find = [&](std::size_t f) -> const ReplicaObject* {
    for (const auto& ob : rs.objects[f])
      if (ob.track == 40) return &ob;
    return nullptr;
  };
  REQUIRE(find(2) != nullptr);
  REQUIRE(find(23) != nullptr);
  CHECK(find(2)->labelled);
  CHECK(find(23)->labelled);
  const Eigen::Vector3d a = find(2)->p_N, b = find(23)->p_N;
  double worst = 0.0;
  for (std::size_t f = 3; f < 23; ++f) {
    const ReplicaObject* ob = find(f);
    REQUIRE(ob != nullptr);
    CHECK_FALSE(ob->labelled);
    const double s = (static_cast<double>(f) - 2.0) / 21.0;
    worst = std::max(worst, (ob->p_N - ((1 - s) * a + s * b)).norm());
  }
  CHECK(worst < 1e-12);
  CHECK(rs.interpolated == 20);
  MESSAGE("track 40: 20 frames interpolated over " << (b - a).norm() << " m");
}

TEST_CASE("replica determinism: the same arguments give byte-identical files") {
  const fs::path kitti = fs::path(DYNAVIG_SHARED_DATA) / "kitti" / "tracking";
  if (!fs::exists(kitti / "oxts" / "0005.txt")) {
    MESSAGE("SKIPPED LOUDLY: no KITTI data at " << kitti.string());
    return;
  }
  std::vector<std::map<std::string, std::string>> runs;
  const int frames = 4;
  for (const char* name : {"rep-a", "rep-b"}) {
    ReplicaOptions o;
    o.kitti_dir = kitti.string(), o.seq = "0005", o.frames = frames, o.seed = 3;
    o.out_dir = scratch(name).string();
    std::string err;
    ReplicaSummary rs;
    REQUIRE_MESSAGE(generate_replica(o, &rs, &err), err);
    std::map<std::string, std::string> files;
    for (const auto& e : fs::recursive_directory_iterator(o.out_dir))
      if (e.is_regular_file()) files[fs::relative(e.path(), o.out_dir).string()] = slurp(e.path());
    runs.push_back(files);
    if (runs.size() > 1) continue;
    // With --frames: byte-identical prefixes of the oxts and labels, the calib whole.
    const std::string src = slurp(kitti / "oxts" / "0005.txt");
    const std::string out = files["oxts/0005.txt"];
    CHECK(src.compare(0, out.size(), out) == 0);
    CHECK(lines_of(fs::path(o.out_dir) / "oxts" / "0005.txt").size() == static_cast<std::size_t>(frames));
    std::string kept;
    for (const auto& line : lines_of(kitti / "label_02" / "0005.txt"))
      if (std::stoi(line) < frames) kept += line + "\n";
    CHECK(files["label_02/0005.txt"] == kept);
    CHECK(files["calib/0005.txt"] == slurp(kitti / "calib" / "0005.txt"));
    // The written frames are the in-memory renders the replica texture check looks at.
    Renderer renderer(rs.calib);
    const SE3<double> T_B_C2 = SE3<double>(Eigen::Matrix4d(T_C2_B_exact(rs.calib))).inverse();
    std::vector<Triangle> dyn;
    std::vector<Surface> surfaces;
    cv::Mat image;
    for (int f = 0; f < frames; ++f) {
      replica_frame_geometry(rs, static_cast<std::size_t>(f), o.seed, dyn, surfaces);
      renderer.render({&rs.world.triangles, &dyn}, surfaces, (rs.poses[static_cast<std::size_t>(f)].T_NB * T_B_C2).inverse(), image);
      char file[32];
      std::snprintf(file, sizeof(file), "%06d.png", f);
      const cv::Mat written = cv::imread((fs::path(o.out_dir) / "image_02" / "0005" / file).string(), cv::IMREAD_COLOR);
      REQUIRE(!written.empty());
      CHECK(cv::norm(written, image, cv::NORM_INF) == 0.0);
    }
  }
  CHECK(runs[0] == runs[1]);
  MESSAGE(runs[0].size() << " files compared");
}
