#pragma once
// KITTI replicas (issue 5): render a real KITTI tracking sequence from its oxts, calib and label_02.
//
// - The real oxts/SSSS.txt, label_02/SSSS.txt and calib/SSSS.txt are copied unchanged (with --frames N:
//   the first N oxts lines and the labels of frames < N, byte for byte), so the ground truth is KITTI's.
// - Frame times come from DIR/timestamps/SSSS.txt (the raw sync drive's oxts time stamps); without it,
//   frame / 10, said on stderr and in the summary.
// - The camera sits exactly at the oxts pose of each frame: T_NB from lat/lon/alt (ENU at the first
//   record, gnss::LocalTangentPlane) and R_NB = Rz(yaw) Ry(pitch) Rx(roll); T_C2_B from the real calib.
// - The 100 Hz IMU is the exact derivative of a C2 interpolation through those poses: natural cubic
//   splines (non-uniform knots at the frame times) of x, y, z and of roll, pitch, unwrapped yaw;
//   omega_B = (roll' - sin(pitch) yaw', cos(roll) pitch' + sin(roll) cos(pitch) yaw',
//              -sin(roll) pitch' + cos(roll) cos(pitch) yaw')  (ZYX Euler rates),
//   f_B = R_NB^T (p'' - g). The oxts positions jitter by centimetres from frame to frame, which the
//   spline's second derivative turns into specific-force spikes of up to a few m/s^2.
// - Every labelled object (not DontCare) is a box of its labelled size, placed exactly as labelled
//   (the label's box in camera 0: corners loc + Ry(ry) [+-l/2, -h..0, +-w/2], taken into N with the
//   frame's camera pose); across gaps in a track the bottom centre and yaw are interpolated linearly in N.
// - The static world lines the real path (a route through the oxts positions, ground at the body's
//   height minus 0.93 m), clear of the path, of every object position and of the line of sight from the
//   camera to every labelled object.
// Image_02 projection: the renderer uses the camera centre t2 = K^-1 P2[:,3], so it projects exactly as
// P2 does (DESIGN's (P2[0,3]/fx, P2[1,3]/fy, P2[2,3]) differs from it by ~1.7 px in x for KITTI's P2).

#include "dynavig/gnss/geodesy.hpp"
#include "dynavig/sim/calib.hpp"
#include "dynavig/sim/imu.hpp"
#include "dynavig/sim/kitti_writers.hpp"
#include "dynavig/sim/render.hpp"
#include "dynavig/sim/sequence.hpp"
#include "dynavig/sim/world.hpp"

#include <opencv2/imgcodecs.hpp>

#include <Eigen/Dense>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

namespace dynavig::sim {

// Natural cubic spline through (t_i, y_i), t strictly increasing; C2, exact first and second derivatives.
class CubicSpline {
 public:
  CubicSpline() = default;
  CubicSpline(const std::vector<double>& t, const std::vector<double>& y) : t_(t), y_(y), m_(t.size(), 0.0) {
    const std::size_t n = t.size();
    if (n < 3) return;
    // second derivatives m: h_{i-1} m_{i-1} + 2 (h_{i-1} + h_i) m_i + h_i m_{i+1} = 6 (d_i - d_{i-1}), m_0 = m_n-1 = 0
    std::vector<double> a(n, 0.0), b(n, 1.0), c(n, 0.0), r(n, 0.0);
    for (std::size_t i = 1; i + 1 < n; ++i) {
      const double h0 = t[i] - t[i - 1], h1 = t[i + 1] - t[i];
      a[i] = h0, b[i] = 2.0 * (h0 + h1), c[i] = h1;
      r[i] = 6.0 * ((y[i + 1] - y[i]) / h1 - (y[i] - y[i - 1]) / h0);
    }
    for (std::size_t i = 1; i < n; ++i) {  // Thomas algorithm
      const double w = a[i] / b[i - 1];
      b[i] -= w * c[i - 1];
      r[i] -= w * r[i - 1];
    }
    m_[n - 1] = r[n - 1] / b[n - 1];
    for (std::size_t i = n - 1; i-- > 0;) m_[i] = (r[i] - c[i] * m_[i + 1]) / b[i];
  }
  // value, first and second derivative at t (clamped to the knot range)
  void eval(double t, double* v, double* d1, double* d2) const {
    const std::size_t n = t_.size();
    if (n == 1) {
      *v = y_[0], *d1 = 0, *d2 = 0;
      return;
    }
    t = std::clamp(t, t_.front(), t_.back());
    std::size_t i = static_cast<std::size_t>(std::upper_bound(t_.begin(), t_.end(), t) - t_.begin());
    i = std::clamp<std::size_t>(i, 1, n - 1) - 1;
    const double h = t_[i + 1] - t_[i], A = (t_[i + 1] - t) / h, B = (t - t_[i]) / h;
    *v = A * y_[i] + B * y_[i + 1] + ((A * A * A - A) * m_[i] + (B * B * B - B) * m_[i + 1]) * h * h / 6.0;
    *d1 = (y_[i + 1] - y_[i]) / h + (-(3.0 * A * A - 1.0) * m_[i] + (3.0 * B * B - 1.0) * m_[i + 1]) * h / 6.0;
    *d2 = A * m_[i] + B * m_[i + 1];
  }

 private:
  std::vector<double> t_, y_, m_;
};

// The C2 trajectory through the oxts poses.
class SplineTrajectory {
 public:
  SplineTrajectory() = default;
  SplineTrajectory(const std::vector<double>& t, const std::vector<Eigen::Vector3d>& p, const std::vector<Eigen::Vector3d>& rpy) {
    std::vector<double> ch[6];
    double yaw_prev = 0.0, unwrap = 0.0;
    for (std::size_t k = 0; k < t.size(); ++k) {
      for (int i = 0; i < 3; ++i) ch[i].push_back(p[k][i]);
      ch[3].push_back(rpy[k].x()), ch[4].push_back(rpy[k].y());
      if (k > 0) unwrap += wrap_angle(rpy[k].z() - yaw_prev);
      else unwrap = rpy[k].z();
      yaw_prev = rpy[k].z();
      ch[5].push_back(unwrap);
    }
    for (int i = 0; i < 6; ++i) s_[i] = CubicSpline(t, ch[i]);
  }
  EgoState state(double t) const {
    double v[6], d1[6], d2[6];
    for (int i = 0; i < 6; ++i) s_[i].eval(t, &v[i], &d1[i], &d2[i]);
    EgoState s;
    s.t = t;
    s.roll = v[3], s.pitch = v[4], s.yaw = wrap_angle(v[5]);
    const Eigen::Matrix3d R = rot_z(v[5]) * rot_y(v[4]) * rot_x(v[3]);
    s.T_NB = SE3<double>(SO3<double>(R), Eigen::Vector3d(v[0], v[1], v[2]));
    s.v_N = Eigen::Vector3d(d1[0], d1[1], d1[2]);
    s.a_N = Eigen::Vector3d(d2[0], d2[1], d2[2]);
    const double cr = std::cos(v[3]), sr = std::sin(v[3]), cp = std::cos(v[4]), sp = std::sin(v[4]);
    s.omega_B << d1[3] - sp * d1[5], cr * d1[4] + sr * cp * d1[5], -sr * d1[4] + cr * cp * d1[5];
    s.f_B = R.transpose() * (s.a_N - Eigen::Vector3d(0.0, 0.0, -kGravity));
    return s;
  }

 private:
  CubicSpline s_[6];
};

// Ground height from the nearest sample of the path (body height minus `imu_height`).
class PathTerrain {
 public:
  PathTerrain(const std::vector<Eigen::Vector3d>& path, double imu_height) {
    for (const auto& p : path) keep_.points.push_back(p.head<2>()), keep_.radius.push_back(0.0), z_.push_back(p.z() - imu_height);
    keep_.cell = 10.0;
    keep_.build();
  }
  double height(const Eigen::Vector2d& p) const {
    // nearest path sample within 200 m (beyond: the nearest found with a growing search)
    for (double reach : {40.0, 200.0, 2000.0}) {
      int best = -1;
      double bd = reach;
      const int x0 = std::max(0, static_cast<int>((p.x() - reach - keep_.origin.x()) / keep_.cell));
      const int x1 = std::min(keep_.nx - 1, static_cast<int>((p.x() + reach - keep_.origin.x()) / keep_.cell));
      const int y0 = std::max(0, static_cast<int>((p.y() - reach - keep_.origin.y()) / keep_.cell));
      const int y1 = std::min(keep_.ny - 1, static_cast<int>((p.y() + reach - keep_.origin.y()) / keep_.cell));
      for (int gy = y0; gy <= y1; ++gy)
        for (int gx = x0; gx <= x1; ++gx)
          for (int i : keep_.grid[static_cast<std::size_t>(gy) * keep_.nx + gx]) {
            const double d = (keep_.points[static_cast<std::size_t>(i)] - p).norm();
            if (d < bd) bd = d, best = i;
          }
      if (best >= 0) return z_[static_cast<std::size_t>(best)];
    }
    return z_.empty() ? 0.0 : z_.front();
  }

 private:
  detail::Keepout keep_;
  std::vector<double> z_;
};

// A route through the path, or a straight road through a standing ego.
inline Route route_through(const std::vector<Eigen::Vector2d>& pts, double fallback_heading) {
  std::vector<Eigen::Vector2d> clean;
  for (const auto& p : pts)
    if (clean.empty() || (p - clean.back()).norm() > 0.05) clean.push_back(p);
  double length = 0.0;
  for (std::size_t i = 1; i < clean.size(); ++i) length += (clean[i] - clean[i - 1]).norm();
  if (clean.size() < 3 || length < 5.0) {
    const Eigen::Vector2d d(std::cos(fallback_heading), std::sin(fallback_heading));
    return Route::from_segments(pts.front() - 150.0 * d, fallback_heading, {{300.0, 0.0}});
  }
  return Route::from_polyline(clean);
}

struct ReplicaOptions {
  std::string kitti_dir;  // KITTI tracking training folder (oxts/, calib/, label_02/, timestamps/)
  std::string out_dir;
  std::string seq = "0000";
  int frames = 0;  // 0: all
  unsigned seed = 1;
  ImuNoise noise;
  double image_noise = 0.0;
  double exposure_change = 0.0;
  bool render = true;  // false: no images (scene, ground-truth copies, time stamps and IMU only)
};

struct ReplicaObject {
  std::string type;
  int track = 0;
  double h = 0, w = 0, l = 0;
  Eigen::Vector3d p_N;                   // bottom centre
  Eigen::Matrix3d axes_N;                // columns: object x (heading), y (left), z (up), in N
  bool labelled = true;                  // false: interpolated across a gap
  Eigen::Vector4d box = Eigen::Vector4d::Zero();  // the label's 2-D box (x1 y1 x2 y2) when labelled
  int truncated = 0, occluded = 0;
};

struct ReplicaSummary {
  KittiCalib calib;
  SplineTrajectory trajectory;  // body pose through the oxts poses, t = 0 at frame 0
  std::vector<double> frame_times;  // seconds after the first frame
  bool times_from_frame_index = false;
  std::vector<std::vector<ReplicaObject>> objects;  // per frame
  std::vector<EgoState> poses;                      // the camera's oxts poses per frame (body)
  int imu_records = 0;
  double render_seconds = 0.0;
  int interpolated = 0;
  StaticWorld world;  // the synthetic static world along the real path
};

namespace detail {

inline bool read_lines(const std::filesystem::path& p, std::vector<std::string>& out, std::string* error) {
  std::ifstream f(p, std::ios::binary);
  if (!f) {
    if (error) *error = "cannot read " + p.string();
    return false;
  }
  for (std::string line; std::getline(f, line);) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    out.push_back(line);
  }
  return true;
}

inline bool parse_numbers(const std::string& line, std::size_t skip, std::vector<double>& out) {
  std::istringstream ss(line);
  std::string tok;
  std::size_t k = 0;
  while (ss >> tok) {
    if (k++ < skip) continue;
    char* end = nullptr;
    const double v = std::strtod(tok.c_str(), &end);
    if (end == tok.c_str() || *end != '\0' || !std::isfinite(v)) return false;
    out.push_back(v);
  }
  return true;
}

// KITTI tracking calib in either spelling (P2: / R_rect or R0_rect: / Tr_velo_cam or Tr_velo_to_cam: /
// Tr_imu_velo or Tr_imu_to_velo:).
inline bool read_kitti_calib(const std::filesystem::path& p, KittiCalib& c, std::string* error) {
  std::vector<std::string> lines;
  if (!read_lines(p, lines, error)) return false;
  bool have[7] = {false};
  for (std::size_t li = 0; li < lines.size(); ++li) {
    std::istringstream ss(lines[li]);
    std::string key;
    if (!(ss >> key)) continue;
    if (key.back() == ':') key.pop_back();
    std::vector<double> v;
    if (!parse_numbers(lines[li], 1, v)) {
      if (error) *error = p.string() + ":" + std::to_string(li + 1) + ": not a number in '" + key + "'";
      return false;
    }
    auto need = [&](std::size_t n) {
      if (v.size() == n) return true;
      if (error) *error = p.string() + ":" + std::to_string(li + 1) + ": " + key + " has " + std::to_string(v.size()) + " values, expected " + std::to_string(n);
      return false;
    };
    if (key.size() == 2 && key[0] == 'P' && key[1] >= '0' && key[1] <= '3') {
      if (!need(12)) return false;
      const int i = key[1] - '0';
      for (int k = 0; k < 12; ++k) c.P[i](k / 4, k % 4) = v[static_cast<std::size_t>(k)];
      have[i] = true;
    } else if (key == "R_rect" || key == "R0_rect") {
      if (!need(9)) return false;
      for (int k = 0; k < 9; ++k) c.R_rect(k / 3, k % 3) = v[static_cast<std::size_t>(k)];
      have[4] = true;
    } else if (key == "Tr_velo_cam" || key == "Tr_velo_to_cam") {
      if (!need(12)) return false;
      for (int k = 0; k < 12; ++k) c.Tr_velo_cam(k / 4, k % 4) = v[static_cast<std::size_t>(k)];
      have[5] = true;
    } else if (key == "Tr_imu_velo" || key == "Tr_imu_to_velo") {
      if (!need(12)) return false;
      for (int k = 0; k < 12; ++k) c.Tr_imu_velo(k / 4, k % 4) = v[static_cast<std::size_t>(k)];
      have[6] = true;
    }
  }
  const char* names[7] = {"P0", "P1", "P2", "P3", "R_rect", "Tr_velo_cam", "Tr_imu_velo"};
  for (int i = 0; i < 7; ++i)
    if (!have[i]) {
      if (error) *error = p.string() + ": missing " + names[i];
      return false;
    }
  return true;
}

// "2011-09-26 13:10:51.175862102" -> date and seconds of the day.
inline bool parse_stamp(const std::string& s, std::string& date, double& seconds) {
  if (s.size() < 19 || s[10] != ' ' || s[13] != ':' || s[16] != ':') return false;
  date = s.substr(0, 10);
  const int hh = std::atoi(s.substr(11, 2).c_str()), mm = std::atoi(s.substr(14, 2).c_str());
  seconds = hh * 3600.0 + mm * 60.0 + std::strtod(s.substr(17).c_str(), nullptr);
  return true;
}

inline bool copy_prefix(const std::vector<std::string>& lines, std::size_t n, const std::filesystem::path& dst, std::string* error) {
  std::string text;
  for (std::size_t i = 0; i < n && i < lines.size(); ++i) text += lines[i] + "\n";
  return write_text(dst, text, error);
}

}  // namespace detail

// The image_02 camera centre exactly as P2 projects: X_C2 = X_C0 + K^-1 P2[:,3].
inline Eigen::Matrix4d T_C2_B_exact(const KittiCalib& c) {
  Eigen::Matrix4d S = Eigen::Matrix4d::Identity();
  S.topRightCorner<3, 1>() = c.P[2].leftCols<3>().inverse() * c.P[2].col(3);
  return S * c.T_C0_B();
}

// The surfaces (world's, then the objects') and the object triangles of frame f: every object of the frame
// as a textured box of its labelled size, in its class's material.
inline void replica_frame_geometry(const ReplicaSummary& S, std::size_t f, unsigned seed, std::vector<Triangle>& dyn,
                                   std::vector<Surface>& surfaces) {
  const Eigen::Vector3f colours[7] = {{0.75f, 0.1f, 0.1f}, {0.1f, 0.2f, 0.6f}, {0.85f, 0.85f, 0.85f}, {0.15f, 0.15f, 0.15f},
                                      {0.5f, 0.5f, 0.55f}, {0.2f, 0.45f, 0.25f}, {0.8f, 0.6f, 0.15f}};
  dyn.clear();
  surfaces = S.world.surfaces;
  for (const ReplicaObject& o : S.objects[f]) {
    Surface s;
    s.object = o.track;
    s.seed = static_cast<std::uint32_t>(o.track * 2654435761u + seed);
    const bool person = o.type == "Pedestrian" || o.type == "Person_sitting" || o.type == "Person" || o.type == "Cyclist";
    s.material = person ? Material::Person : Material::Vehicle;
    s.colour = colours[s.seed % 7];
    add_box(dyn, surfaces, o.p_N, o.axes_N, o.l, o.w, o.h, s);
  }
}

inline bool generate_replica(const ReplicaOptions& opt, ReplicaSummary* summary, std::string* error,
                             const Progress& progress = Progress()) {
  namespace fs = std::filesystem;
  ReplicaSummary local;
  ReplicaSummary& S = summary ? *summary : local;
  S = ReplicaSummary();
  const fs::path in(opt.kitti_dir);
  if (opt.seq.size() != 4 || opt.seq.find_first_not_of("0123456789") != std::string::npos) {
    if (error) *error = "--seq: expected four digits, got '" + opt.seq + "'";
    return false;
  }
  std::vector<std::string> oxts_lines, label_lines, calib_lines, stamp_lines;
  if (!detail::read_lines(in / "oxts" / (opt.seq + ".txt"), oxts_lines, error) ||
      !detail::read_lines(in / "label_02" / (opt.seq + ".txt"), label_lines, error) ||
      !detail::read_kitti_calib(in / "calib" / (opt.seq + ".txt"), S.calib, error))
    return false;
  while (!oxts_lines.empty() && oxts_lines.back().empty()) oxts_lines.pop_back();
  if (oxts_lines.empty()) {
    if (error) *error = (in / "oxts" / (opt.seq + ".txt")).string() + ": no records";
    return false;
  }
  const std::size_t n = opt.frames > 0 ? std::min<std::size_t>(static_cast<std::size_t>(opt.frames), oxts_lines.size()) : oxts_lines.size();

  // Frame times.
  std::string date = "2011-09-26";
  double day0 = 13.0 * 3600.0;
  if (detail::read_lines(in / "timestamps" / (opt.seq + ".txt"), stamp_lines, nullptr) && stamp_lines.size() >= n) {
    for (std::size_t k = 0; k < n; ++k) {
      std::string d;
      double sec = 0.0;
      if (!detail::parse_stamp(stamp_lines[k], d, sec)) {
        if (error) *error = (in / "timestamps" / (opt.seq + ".txt")).string() + ":" + std::to_string(k + 1) + ": bad time stamp";
        return false;
      }
      if (k == 0) date = d, day0 = sec;
      S.frame_times.push_back(sec - day0);
      if (k > 0 && !(S.frame_times[k] > S.frame_times[k - 1])) {
        if (error) *error = (in / "timestamps" / (opt.seq + ".txt")).string() + ":" + std::to_string(k + 1) + ": time stamps not increasing";
        return false;
      }
    }
  } else {
    S.times_from_frame_index = true;
    stamp_lines.clear();
    for (std::size_t k = 0; k < n; ++k) {
      S.frame_times.push_back(0.1 * static_cast<double>(k));
      stamp_lines.push_back(format_timestamp(S.frame_times.back(), date, day0));
    }
  }

  // Poses.
  std::vector<Eigen::Vector3d> pos, rpy;
  std::unique_ptr<gnss::LocalTangentPlane> ltp;
  for (std::size_t k = 0; k < n; ++k) {
    std::vector<double> v;
    if (!detail::parse_numbers(oxts_lines[k], 0, v) || v.size() != 30) {
      if (error) *error = (in / "oxts" / (opt.seq + ".txt")).string() + ":" + std::to_string(k + 1) + ": expected 30 numbers";
      return false;
    }
    const gnss::Geodetic g{v[0] / kRadToDeg, v[1] / kRadToDeg, v[2]};
    if (!ltp) ltp = std::make_unique<gnss::LocalTangentPlane>(g);
    pos.push_back(ltp->enu_from_geodetic(g));
    rpy.push_back(Eigen::Vector3d(v[3], v[4], v[5]));
    EgoState e;
    e.T_NB = SE3<double>(SO3<double>(Eigen::Matrix3d(rot_z(v[5]) * rot_y(v[4]) * rot_x(v[3]))), pos.back());
    e.roll = v[3], e.pitch = v[4], e.yaw = v[5];
    S.poses.push_back(e);
  }
  S.trajectory = SplineTrajectory(S.frame_times, pos, rpy);
  const SplineTrajectory& traj = S.trajectory;

  // Objects per frame from the labels, interpolated across gaps.
  const Eigen::Matrix4d T_C0_B = S.calib.T_C0_B();
  const Eigen::Matrix4d T_B_C0 = T_C0_B.inverse();
  S.objects.assign(n, {});
  std::map<int, std::vector<std::pair<std::size_t, ReplicaObject>>> tracks;
  for (std::size_t li = 0; li < label_lines.size(); ++li) {
    std::istringstream ss(label_lines[li]);
    std::vector<std::string> f;
    for (std::string t; ss >> t;) f.push_back(t);
    if (f.empty()) continue;
    if (f.size() < 17) {
      if (error) *error = (in / "label_02" / (opt.seq + ".txt")).string() + ":" + std::to_string(li + 1) + ": expected 17 fields";
      return false;
    }
    if (f[2] == "DontCare") continue;
    const int frame = std::atoi(f[0].c_str());
    if (frame < 0 || static_cast<std::size_t>(frame) >= n) continue;
    ReplicaObject o;
    o.type = f[2];
    o.track = std::atoi(f[1].c_str());
    o.truncated = std::atoi(f[3].c_str()), o.occluded = std::atoi(f[4].c_str());
    o.box = Eigen::Vector4d(std::stod(f[6]), std::stod(f[7]), std::stod(f[8]), std::stod(f[9]));
    o.h = std::stod(f[10]), o.w = std::stod(f[11]), o.l = std::stod(f[12]);
    const Eigen::Vector3d loc(std::stod(f[13]), std::stod(f[14]), std::stod(f[15]));
    const double ry = std::stod(f[16]);
    const Eigen::Matrix4d T_N_C0 = S.poses[static_cast<std::size_t>(frame)].T_NB.matrix() * T_B_C0;
    const Eigen::Matrix3d R = T_N_C0.topLeftCorner<3, 3>();
    const Eigen::Vector3d ex(std::cos(ry), 0.0, -std::sin(ry)), ez(0.0, -1.0, 0.0);
    o.axes_N.col(0) = R * ex, o.axes_N.col(2) = R * ez, o.axes_N.col(1) = R * ez.cross(ex);
    o.p_N = (T_N_C0 * loc.homogeneous()).head<3>();
    tracks[o.track].push_back({static_cast<std::size_t>(frame), o});
  }
  for (auto& [id, seq] : tracks) {
    std::sort(seq.begin(), seq.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
    for (std::size_t i = 0; i < seq.size(); ++i) {
      S.objects[seq[i].first].push_back(seq[i].second);
      if (i + 1 == seq.size() || seq[i + 1].first <= seq[i].first + 1) continue;
      const ReplicaObject& a = seq[i].second;
      const ReplicaObject& b = seq[i + 1].second;
      const double ya = std::atan2(a.axes_N(1, 0), a.axes_N(0, 0)), yb = std::atan2(b.axes_N(1, 0), b.axes_N(0, 0));
      for (std::size_t f = seq[i].first + 1; f < seq[i + 1].first; ++f) {
        const double s = static_cast<double>(f - seq[i].first) / static_cast<double>(seq[i + 1].first - seq[i].first);
        ReplicaObject o = a;
        o.labelled = false;
        o.p_N = (1.0 - s) * a.p_N + s * b.p_N;
        const double yaw = ya + s * wrap_angle(yb - ya);
        o.axes_N = rot_z(yaw);
        S.objects[f].push_back(o);
        ++S.interpolated;
      }
    }
  }

  // The static world along the real path.
  std::vector<Eigen::Vector2d> path_xy;
  std::vector<Eigen::Vector3d> path;
  for (double t = 0.0; t <= S.frame_times.back() + 1e-9; t += 0.05) {
    const Eigen::Vector3d p = traj.state(t).T_NB.translation();
    path.push_back(p), path_xy.push_back(p.head<2>());
  }
  const Route road = route_through(path_xy, rpy.front().z());
  const PathTerrain terrain(path, 0.93);
  Keepout keep;
  for (const auto& p : path_xy) keep.add(p, 2.5);
  for (const auto& frame : S.objects)
    for (const auto& o : frame) keep.add(o.p_N.head<2>(), 0.5 * std::hypot(o.l, o.w) + 0.5);
  // A labelled object was seen by the real camera, so nothing may stand between them: the wedge from the
  // camera to the object's footprint (sampled every metre, as wide as the footprint's reach at that distance)
  // stays clear of the world, else a building would hide a car the labels say is in view.
  const SE3<double> T_B_C2 = SE3<double>(Eigen::Matrix4d(T_C2_B_exact(S.calib))).inverse();
  for (std::size_t f = 0; f < S.objects.size(); ++f) {
    const Eigen::Vector2d eye = (S.poses[f].T_NB * T_B_C2).translation().head<2>();
    for (const auto& o : S.objects[f]) {
      if (!o.labelled) continue;
      const Eigen::Vector2d ray = o.p_N.head<2>() - eye;
      const int samples = static_cast<int>(ray.norm());
      for (int i = 1; i < samples; ++i) {
        const double share = static_cast<double>(i) / samples;
        keep.add(eye + share * ray, share * 0.5 * std::hypot(o.l, o.w));
      }
    }
  }
  RoadLayout layout;
  S.world = build_world(road, layout, terrain, keep, opt.seed);
  const StaticWorld& world = S.world;

  // Output.
  const fs::path out(opt.out_dir);
  const fs::path img_dir = out / "image_02" / opt.seq, raw = out / "raw" / opt.seq;
  for (const fs::path& d : {out, img_dir, out / "calib", out / "oxts", out / "label_02", raw / "image_02", raw / "oxts" / "data"})
    if (!detail::make_dir(d, error)) return false;
  detail::remove_matching(img_dir, ".png", 6);
  detail::remove_matching(raw / "oxts" / "data", ".txt", 10);
  std::vector<std::string> labels_kept;
  for (const auto& line : label_lines) {
    const int frame = std::atoi(line.c_str());
    if (!line.empty() && frame >= 0 && static_cast<std::size_t>(frame) < n) labels_kept.push_back(line);
  }
  bool ok = true;
  if (n == oxts_lines.size()) {  // whole sequence: byte-identical copies
    std::error_code ec;
    for (const char* sub : {"oxts", "label_02", "calib"}) {
      fs::copy_file(in / sub / (opt.seq + ".txt"), out / sub / (opt.seq + ".txt"), fs::copy_options::overwrite_existing, ec);
      if (ec) {
        if (error) *error = "cannot copy " + (in / sub / (opt.seq + ".txt")).string() + ": " + ec.message();
        return false;
      }
    }
  } else {
    ok = detail::copy_prefix(oxts_lines, n, out / "oxts" / (opt.seq + ".txt"), error) &&
         detail::copy_prefix(labels_kept, labels_kept.size(), out / "label_02" / (opt.seq + ".txt"), error);
    std::error_code ec;
    fs::copy_file(in / "calib" / (opt.seq + ".txt"), out / "calib" / (opt.seq + ".txt"), fs::copy_options::overwrite_existing, ec);
    if (ec || !ok) {
      if (error && ec) *error = "cannot copy calib: " + ec.message();
      return false;
    }
  }
  if (!detail::copy_prefix(stamp_lines, n, raw / "image_02" / "timestamps.txt", error)) return false;

  Renderer renderer(S.calib);
  cv::Mat image;
  for (std::size_t f = 0; f < n && opt.render; ++f) {
    std::vector<Triangle> dyn;
    std::vector<Surface> surfaces;
    replica_frame_geometry(S, f, opt.seed, dyn, surfaces);
    const auto r0 = std::chrono::steady_clock::now();
    renderer.render({&world.triangles, &dyn}, surfaces, (S.poses[f].T_NB * T_B_C2).inverse(), image);
    S.render_seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - r0).count();
    photometric(image, S.frame_times[f], opt.exposure_change, opt.image_noise, opt.seed * 1000003ULL + f);
    char name[32];
    std::snprintf(name, sizeof(name), "%06zu.png", f);
    if (!cv::imwrite((img_dir / name).string(), image, {cv::IMWRITE_PNG_COMPRESSION, 3})) {
      if (error) *error = "cannot write " + (img_dir / name).string();
      return false;
    }
    if (progress) progress(static_cast<int>(f + 1), static_cast<int>(n));
  }

  // 100 Hz IMU over the frames' span from the spline, the last sample at or after the last frame (an IMU
  // that stops before it leaves that frame without a prediction; past the end the spline holds its last state).
  const int n_imu = static_cast<int>(std::ceil(S.frame_times.back() * kImuRate - 1e-9)) + 1;
  const auto records = synthesize_imu(traj, 0.0, n_imu, 1.0 / kImuRate, opt.noise, opt.seed * 2654435761ULL + 99ULL);
  S.imu_records = n_imu;
  std::string imu_stamps;
  for (std::size_t k = 0; k < records.size(); ++k) {
    char name[32];
    std::snprintf(name, sizeof(name), "%010zu.txt", k);
    if (!detail::write_text(raw / "oxts" / "data" / name,
                            format_oxts(records[k].truth, records[k].gyro, records[k].accel, *ltp, Eigen::Vector3d::Zero(), false), error))
      return false;
    imu_stamps += format_timestamp(records[k].t, date, day0) + "\n";
  }
  return detail::write_text(raw / "oxts" / "timestamps.txt", imu_stamps, error);
}

}  // namespace dynavig::sim
