#pragma once
// KITTI text formats written by the simulator (DESIGN §6), byte for byte as KITTI spells them:
// - oxts records: 30 space-separated values (columns of KITTI raw oxts/dataformat.txt: lat lon alt roll
//   pitch yaw vn ve vf vl vu ax ay az af al au wx wy wz wf wl wu pos_accuracy vel_accuracy navstat numsats
//   posmode velmode orimode), "%.14g" for the reals as the originals have 14 significant digits; a tracking
//   oxts/SSSS.txt line ends with a space, a raw oxts/data/NNNNNNNNNN.txt record does not;
// - raw time stamps: "2011-09-26 13:10:51.175862102" (date, time, nanoseconds);
// - label_02 lines: frame track type truncated occluded alpha x1 y1 x2 y2 h w l x y z rotation_y, "%.6f".
//
// Frames of the oxts columns: v_f, v_l (forward, left) are the horizontal velocity in the heading frame
// Rz(yaw); a*, w* are in the body frame; a_f, a_l, a_u and w_f, w_l, w_u are the same vectors in the level
// frame Rz(yaw)^T R_NB = Ry(pitch) Rx(roll) ("parallel to earth surface"). Attitude is R_NB =
// Rz(yaw) Ry(pitch) Rx(roll) w.r.t. the simulator's ENU frame N, whose origin is the geodetic origin.

#include "dynavig/gnss/geodesy.hpp"
#include "dynavig/sim/trajectory.hpp"

#include <Eigen/Core>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <string>

namespace dynavig::sim {

constexpr double kRadToDeg = 180.0 / kPi;

// "YYYY-MM-DD HH:MM:SS.nnnnnnnnn" for a time `t` seconds after `base_seconds_of_day` on `date`.
inline std::string format_timestamp(double t, const std::string& date = "2011-09-26", double base_seconds_of_day = 13.0 * 3600.0) {
  const long long total = std::llround((base_seconds_of_day + t) * 1e9);
  const long long ns = total % 1000000000LL, secs = total / 1000000000LL;
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%s %02lld:%02lld:%02lld.%09lld", date.c_str(), (secs / 3600) % 24, (secs / 60) % 60,
                secs % 60, ns);
  return buf;
}

// Rounds t to whole nanoseconds, so that printed time stamps and trajectory times agree.
inline double round_to_ns(double t) { return static_cast<double>(std::llround(t * 1e9)) * 1e-9; }

struct OxtsStatus {
  double pos_accuracy = 0.05, vel_accuracy = 0.02;
  int navstat = 4, numsats = 10, posmode = 4, velmode = 4, orimode = 0;
};

// One oxts record. `p_origin_N` is the point of the scenario frame at the geodetic origin of `ltp`.
inline std::string format_oxts(const EgoState& s, const Eigen::Vector3d& gyro, const Eigen::Vector3d& accel,
                               const gnss::LocalTangentPlane& ltp, const Eigen::Vector3d& p_origin_N,
                               bool trailing_space, const OxtsStatus& status = OxtsStatus()) {
  const gnss::Geodetic g = ltp.geodetic_from_enu(s.T_NB.translation() - p_origin_N);
  const Eigen::Matrix3d R_level = rot_y(s.pitch) * rot_x(s.roll);
  const Eigen::Vector3d v_h = rot_z(s.yaw).transpose() * s.v_N;
  const Eigen::Vector3d a_l = R_level * accel, w_l = R_level * gyro;
  const double v[25] = {g.lat * kRadToDeg, g.lon * kRadToDeg, g.alt, s.roll, s.pitch, s.yaw,
                        s.v_N.y(), s.v_N.x(), v_h.x(), v_h.y(), s.v_N.z(),
                        accel.x(), accel.y(), accel.z(), a_l.x(), a_l.y(), a_l.z(),
                        gyro.x(), gyro.y(), gyro.z(), w_l.x(), w_l.y(), w_l.z(),
                        status.pos_accuracy, status.vel_accuracy};
  std::string out;
  char buf[64];
  for (double x : v) {
    std::snprintf(buf, sizeof(buf), "%.14g ", x == 0.0 ? 0.0 : x);  // no "-0"
    out += buf;
  }
  std::snprintf(buf, sizeof(buf), "%d %d %d %d %d", status.navstat, status.numsats, status.posmode, status.velmode,
                status.orimode);
  out += buf;
  if (trailing_space) out += ' ';
  out += '\n';
  return out;
}

struct Label {
  int frame = 0, track = 0;
  std::string type;
  int truncated = 0, occluded = 0;
  double alpha = 0, x1 = 0, y1 = 0, x2 = 0, y2 = 0, h = 0, w = 0, l = 0, x = 0, y = 0, z = 0, rotation_y = 0;
  // not written: for tests and summaries
  int object = -1;
  double truncation = 0.0;         // fraction of the projected box outside the image
  double visible_fraction = 1.0;   // rendered pixels / silhouette pixels
  long visible_pixels = 0;
};

inline std::string format_label(const Label& b) {
  char buf[512];
  std::snprintf(buf, sizeof(buf), "%d %d %s %d %d %.6f %.6f %.6f %.6f %.6f %.6f %.6f %.6f %.6f %.6f %.6f %.6f\n", b.frame,
                b.track, b.type.c_str(), b.truncated, b.occluded, b.alpha, b.x1, b.y1, b.x2, b.y2, b.h, b.w, b.l, b.x,
                b.y, b.z, b.rotation_y);
  return buf;
}

}  // namespace dynavig::sim
