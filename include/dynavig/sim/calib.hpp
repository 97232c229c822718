#pragma once
// The simulator's KITTI-like calibration (DESIGN §6).
//
// T_C0_B = R_rect * Tr_velo_cam * Tr_imu_velo (each extended to 4x4), image_02 at t2 = (P2[0,3]/fx,
// P2[1,3]/fy, P2[2,3]) from camera 0: X_C2 = X_C0 + t2, T_C2_B = [I | t2] T_C0_B. The simulator keeps
// P2[2,3] = 0 so that this reading of P2 is exact, not the usual approximation (real KITTI has 2.7e-3 m).
//
// The values are KITTI-like, not KITTI's: the intrinsics are the 2011_09_26 rectified ones the project
// targets (fx = fy = 721.5377, cx = 609.5593, cy = 172.854), the extrinsics are rounded lever arms of the
// same size as KITTI's (IMU 0.81 m behind, 0.32 m right of and 0.80 m below the Velodyne; camera 0.27 m in
// front of and 0.08 m below it) with small rotations (< 1 degree) of our own. Every matrix is rounded
// through its printed form ("%.12e", as KITTI prints), so the renderer uses exactly what the file says.

#include "dynavig/lie/se3.hpp"
#include "dynavig/sim/trajectory.hpp"

#include <Eigen/Core>

#include <cstdio>
#include <cstdlib>
#include <string>

namespace dynavig::sim {

struct KittiCalib {
  Eigen::Matrix<double, 3, 4> P[4];
  Eigen::Matrix3d R_rect = Eigen::Matrix3d::Identity();
  Eigen::Matrix<double, 3, 4> Tr_velo_cam = Eigen::Matrix<double, 3, 4>::Zero();
  Eigen::Matrix<double, 3, 4> Tr_imu_velo = Eigen::Matrix<double, 3, 4>::Zero();

  double fx() const { return P[2](0, 0); }
  double fy() const { return P[2](1, 1); }
  double cx() const { return P[2](0, 2); }
  double cy() const { return P[2](1, 2); }
  Eigen::Vector3d t2() const { return Eigen::Vector3d(P[2](0, 3) / fx(), P[2](1, 3) / fy(), P[2](2, 3)); }

  static Eigen::Matrix4d to4(const Eigen::Matrix<double, 3, 4>& m) {
    Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
    T.topRows<3>() = m;
    return T;
  }
  Eigen::Matrix4d T_C0_B() const {
    Eigen::Matrix4d Rr = Eigen::Matrix4d::Identity();
    Rr.topLeftCorner<3, 3>() = R_rect;
    return Rr * to4(Tr_velo_cam) * to4(Tr_imu_velo);
  }
  Eigen::Matrix4d T_C2_B() const {
    Eigen::Matrix4d S = Eigen::Matrix4d::Identity();
    S.topRightCorner<3, 1>() = t2();
    return S * T_C0_B();
  }
};

namespace detail {
inline double round_printed(double v) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.12e", v);
  return std::strtod(buf, nullptr);
}
template <typename M>
M round_printed(M m) {
  for (int i = 0; i < m.rows(); ++i)
    for (int j = 0; j < m.cols(); ++j) m(i, j) = round_printed(m(i, j));
  return m;
}
inline Eigen::Matrix3d small_rotation(double rx, double ry, double rz) { return rot_z(rz) * rot_y(ry) * rot_x(rx); }
}  // namespace detail

inline KittiCalib make_sim_calib() {
  KittiCalib c;
  const double fx = 721.5377, fy = 721.5377, cx = 609.5593, cy = 172.854;
  Eigen::Matrix3d K;
  K << fx, 0, cx, 0, fy, cy, 0, 0, 1;
  // Camera offsets from camera 0 (rectified): grey right at -0.537 m baseline, colour cameras beside them.
  const Eigen::Vector3d t_cam[4] = {{0.0, 0.0, 0.0}, {-0.5372, 0.0, 0.0}, {0.0600, -0.0003, 0.0},
                                    {-0.4770, 0.0030, 0.0}};
  for (int i = 0; i < 4; ++i) {
    c.P[i].leftCols<3>() = K;
    c.P[i].col(3) = K * t_cam[i];
    c.P[i] = detail::round_printed(c.P[i]);
  }
  c.R_rect = detail::round_printed(detail::small_rotation(0.0044, -0.0074, -0.0098));
  // Velodyne (x forward, y left, z up) -> camera (x right, y down, z forward).
  Eigen::Matrix3d perm;
  perm << 0, -1, 0, 0, 0, -1, 1, 0, 0;
  c.Tr_velo_cam.leftCols<3>() = perm * detail::small_rotation(0.0148, -0.0006, -0.0075);
  c.Tr_velo_cam.col(3) << -0.0040, -0.0760, -0.2720;
  c.Tr_velo_cam = detail::round_printed(c.Tr_velo_cam);
  c.Tr_imu_velo.leftCols<3>() = detail::small_rotation(0.0148, 0.0020, -0.0008);
  c.Tr_imu_velo.col(3) << -0.8100, 0.3200, -0.8000;
  c.Tr_imu_velo = detail::round_printed(c.Tr_imu_velo);
  return c;
}

// The original tracking spelling (P0: .. P3:, R_rect, Tr_velo_cam, Tr_imu_velo), lines ending in two spaces.
inline std::string format_calib(const KittiCalib& c) {
  std::string out;
  char buf[64];
  auto line = [&](const std::string& name, const double* v, int n) {
    out += name;
    for (int i = 0; i < n; ++i) {
      std::snprintf(buf, sizeof(buf), " %.12e", v[i]);
      out += buf;
    }
    out += "  \n";
  };
  for (int i = 0; i < 4; ++i) {
    const Eigen::Matrix<double, 3, 4, Eigen::RowMajor> m = c.P[i];
    line("P" + std::to_string(i) + ":", m.data(), 12);
  }
  const Eigen::Matrix<double, 3, 3, Eigen::RowMajor> r = c.R_rect;
  line("R_rect", r.data(), 9);
  const Eigen::Matrix<double, 3, 4, Eigen::RowMajor> vc = c.Tr_velo_cam;
  line("Tr_velo_cam", vc.data(), 12);
  const Eigen::Matrix<double, 3, 4, Eigen::RowMajor> iv = c.Tr_imu_velo;
  line("Tr_imu_velo", iv.data(), 12);
  return out;
}

}  // namespace dynavig::sim
