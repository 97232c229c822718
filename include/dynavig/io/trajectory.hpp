#pragma once
// Trajectory files (DESIGN §6), readable by evo and the KITTI devkit:
// - TUM: one pose a line, "t tx ty tz qx qy qz qw" (seconds, metres, Hamilton quaternion stored x y z w);
//   lines starting with '#' and blank lines are comments (TUM RGB-D ground-truth files carry such headers).
// - KITTI: one pose a line, the 12 numbers of the top 3x4 of T_WC row-major, "r00 r01 r02 tx r10 ... tz";
//   no time stamps: the pose of line k belongs to frame k (k from 0).
// A pose maps the trajectory's frame into its world frame (T_WC, DESIGN §3). Readers reject, naming file and
// line: wrong column counts, non-numeric or non-finite values, quaternions of norm far from 1 and rotation
// blocks far from orthonormal (tolerance kUnitTolerance, see below), and TUM time stamps that do not
// increase (association by time needs them strictly ordered).

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "dynavig/io/result.hpp"
#include "dynavig/lie/se3.hpp"

namespace dynavig::io {

struct Trajectory {
  std::vector<double> t;                 // seconds (TUM), frame index (KITTI)
  std::vector<SE3<double>> T_WC;         // pose of each sample
  std::vector<std::size_t> line;         // line of each sample in its file (1-based; 0 when built in memory)
  bool has_time = false;                 // true when t holds real time stamps (TUM)

  std::size_t size() const { return T_WC.size(); }
  bool empty() const { return T_WC.empty(); }
  void push_back(double time, const SE3<double>& pose, std::size_t at_line = 0) {
    t.push_back(time);
    T_WC.push_back(pose);
    line.push_back(at_line);
  }
};

// Values written with >= 4 decimals are within 1e-4 of unit norm / orthonormal; 1e-3 accepts any honest
// rounding and rejects real mistakes (a wrong column order, a scaled rotation). Accepted values are
// re-normalised.
constexpr double kUnitTolerance = 1e-3;

namespace trajectory_detail {

inline bool parse_numbers(const std::vector<std::string>& tok, double* v, std::string* problem) {
  for (std::size_t i = 0; i < tok.size(); ++i) {
    std::string p;
    if (!text::to_double(tok[i], &v[i], &p)) {
      *problem = "column " + std::to_string(i + 1) + ": " + p;
      return false;
    }
  }
  return true;
}

inline std::string fmt(double x) {
  char buf[48];
  std::snprintf(buf, sizeof buf, "%.9f", x == 0.0 ? 0.0 : x);  // no "-0.000000000"
  return buf;
}

inline bool write_text(const std::string& path, const std::string& body, std::string* error) {
  std::FILE* out = std::fopen(path.c_str(), "w");
  if (!out) {
    *error = path + ":0: cannot open file for writing";
    return false;
  }
  const bool ok = std::fwrite(body.data(), 1, body.size(), out) == body.size();
  if (std::fclose(out) != 0 || !ok) {
    *error = path + ":0: write failed";
    return false;
  }
  return true;
}

}  // namespace trajectory_detail

// parse_tum takes the file's lines (`path` names the source in messages), read_tum a path.
inline Result<Trajectory> parse_tum(const std::string& path, const std::vector<std::string>& lines) {
  using R = Result<Trajectory>;
  Trajectory traj;
  traj.has_time = true;
  for (std::size_t i = 0; i < lines.size(); ++i) {
    if (text::blank(lines[i])) continue;
    const std::vector<std::string> tok = text::split(lines[i]);
    if (tok[0][0] == '#') continue;
    const std::string at = where(path, i + 1);
    if (tok.size() != 8)
      return R::failure(at + "expected 8 columns (t tx ty tz qx qy qz qw), found " + std::to_string(tok.size()));
    double v[8];
    std::string problem;
    if (!trajectory_detail::parse_numbers(tok, v, &problem)) return R::failure(at + problem);
    const Eigen::Quaterniond q(v[7], v[4], v[5], v[6]);
    if (std::abs(q.norm() - 1.0) > kUnitTolerance)
      return R::failure(at + "quaternion (qx qy qz qw) has norm " + std::to_string(q.norm()) + ", not 1");
    if (!traj.empty() && !(v[0] > traj.t.back()))
      return R::failure(at + "time stamp " + trajectory_detail::fmt(v[0]) + " does not increase (previous " +
                        trajectory_detail::fmt(traj.t.back()) + " on line " + std::to_string(traj.line.back()) + ")");
    traj.push_back(v[0], SE3<double>(SO3<double>(q), Eigen::Vector3d(v[1], v[2], v[3])), i + 1);
  }
  if (traj.empty()) return R::failure(path + ":0: empty file (no poses)");
  return R::success(std::move(traj));
}
inline Result<Trajectory> read_tum(const std::string& path) {
  std::vector<std::string> lines;
  std::string err;
  if (!text::read_lines(path, &lines, &err)) return Result<Trajectory>::failure(err);
  return parse_tum(path, lines);
}

// parse_kitti_poses takes the file's lines (`path` names the source in messages), read_kitti_poses a path.
inline Result<Trajectory> parse_kitti_poses(const std::string& path, const std::vector<std::string>& lines) {
  using R = Result<Trajectory>;
  Trajectory traj;
  for (std::size_t i = 0; i < lines.size(); ++i) {
    const std::string at = where(path, i + 1);
    if (text::blank(lines[i])) {
      // The line number is the frame number: a blank line may only end the file.
      for (std::size_t k = i + 1; k < lines.size(); ++k)
        if (!text::blank(lines[k])) return R::failure(at + "blank line inside the poses (line k is frame k - 1)");
      break;
    }
    const std::vector<std::string> tok = text::split(lines[i]);
    if (tok.size() != 12)
      return R::failure(at + "expected 12 columns (3x4 pose, row-major), found " + std::to_string(tok.size()));
    double v[12];
    std::string problem;
    if (!trajectory_detail::parse_numbers(tok, v, &problem)) return R::failure(at + problem);
    Eigen::Matrix3d Rm;
    Rm << v[0], v[1], v[2], v[4], v[5], v[6], v[8], v[9], v[10];
    const double ortho = (Rm.transpose() * Rm - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
    if (ortho > kUnitTolerance || Rm.determinant() < 0.0)
      return R::failure(at + "rotation block is not a rotation (max |R^T R - I| = " + std::to_string(ortho) +
                        ", det = " + std::to_string(Rm.determinant()) + ")");
    traj.push_back(double(traj.size()), SE3<double>(SO3<double>(Rm), Eigen::Vector3d(v[3], v[7], v[11])), i + 1);
  }
  if (traj.empty()) return R::failure(path + ":0: empty file (no poses)");
  return R::success(std::move(traj));
}
inline Result<Trajectory> read_kitti_poses(const std::string& path) {
  std::vector<std::string> lines;
  std::string err;
  if (!text::read_lines(path, &lines, &err)) return Result<Trajectory>::failure(err);
  return parse_kitti_poses(path, lines);
}

// Writers: "%.9f" (nanoseconds, nanometres, 1e-9 in unit quantities). Result value true on success.
// One TUM line "t x y z qx qy qz qw" (w >= 0 of q and -q, as evo writes) and one KITTI line (the 3x4 of T,
// row-major), each with its newline: writers that stream poses as they come use these too.
inline std::string tum_line(double t, const SE3<double>& T) {
  const Eigen::Vector3d& p = T.translation();
  Eigen::Quaterniond q = T.so3().quaternion();
  if (q.w() < 0) q.coeffs() = -q.coeffs();
  const double v[8] = {t, p.x(), p.y(), p.z(), q.x(), q.y(), q.z(), q.w()};
  std::string line;
  for (int i = 0; i < 8; ++i) line += (i ? " " : "") + trajectory_detail::fmt(v[i]);
  return line + '\n';
}

inline std::string kitti_line(const SE3<double>& T) {
  const Eigen::Matrix4d M = T.matrix();
  std::string line;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 4; ++c) line += (r || c ? " " : "") + trajectory_detail::fmt(M(r, c));
  return line + '\n';
}

inline Result<bool> write_tum(const std::string& path, const Trajectory& traj) {
  std::string body;
  for (std::size_t k = 0; k < traj.size(); ++k) body += tum_line(traj.t[k], traj.T_WC[k]);
  std::string err;
  if (!trajectory_detail::write_text(path, body, &err)) return Result<bool>::failure(err);
  return Result<bool>::success(true);
}

inline Result<bool> write_kitti_poses(const std::string& path, const Trajectory& traj) {
  std::string body;
  for (std::size_t k = 0; k < traj.size(); ++k) body += kitti_line(traj.T_WC[k]);
  std::string err;
  if (!trajectory_detail::write_text(path, body, &err)) return Result<bool>::failure(err);
  return Result<bool>::success(true);
}

}  // namespace dynavig::io
