#pragma once
// KITTI labels from the objects' true 3-D boxes.
//
// 2-D box: the box (8 corners in N) is taken into camera 0, clipped against the plane z = near (its 12
// edges cut there), projected with P2 and bounded; then clipped to the image [0, W-1] x [0, H-1] as KITTI's
// boxes are (x2 <= 1241, y2 <= 374). truncation = 1 - area(clipped) / area(unclipped); level 0 when
// nothing is outside, 1 below one half, 2 above. Occlusion from the renderer: visible fraction = pixels
// showing the object / pixels its own faces cover; level 0 at >= 0.95, 1 at >= 0.5, else 2.
// Location: the bottom centre in camera 0; rotation_y = atan2(-d_z, d_x) with d = R_C0N (cos yaw, sin yaw, 0)
// (KITTI: Ry(ry) maps the object x axis to (cos ry, 0, -sin ry)); alpha = ry - atan2(x, z), wrapped.
// With camera 0 tilted against N (calibration, pitch) the label's upright box differs from the true box by
// that tilt; the 2-D box is the true box's.

#include "dynavig/sim/kitti_writers.hpp"
#include "dynavig/sim/scenario.hpp"

#include <Eigen/Core>

#include <algorithm>
#include <array>
#include <cmath>

namespace dynavig::sim {

inline std::array<Eigen::Vector3d, 8> box_corners_N(const ObjectPose& pose, double l, double w, double h) {
  const Eigen::Vector3d ex(std::cos(pose.yaw), std::sin(pose.yaw), 0.0), ey(-std::sin(pose.yaw), std::cos(pose.yaw), 0.0);
  std::array<Eigen::Vector3d, 8> c;
  int k = 0;
  for (int sz = 0; sz < 2; ++sz)
    for (int sx = -1; sx <= 1; sx += 2)
      for (int sy = -1; sy <= 1; sy += 2)
        c[k++] = pose.p_N + sx * 0.5 * l * ex + sy * 0.5 * w * ey + Eigen::Vector3d(0, 0, sz * h);
  return c;
}

struct Box2d {
  bool valid = false;
  double x1 = 0, y1 = 0, x2 = 0, y2 = 0;
  double area() const { return valid ? std::max(0.0, x2 - x1) * std::max(0.0, y2 - y1) : 0.0; }
};

// Bounding box of the projection of the near-clipped box (corners in camera 0), unclipped to the image.
inline Box2d project_box(const std::array<Eigen::Vector3d, 8>& X_C0, const Eigen::Matrix<double, 3, 4>& P,
                         double near = 0.05) {
  Box2d b;
  b.x1 = b.y1 = 1e300, b.x2 = b.y2 = -1e300;
  auto add = [&](const Eigen::Vector3d& X) {
    const Eigen::Vector3d x = P.leftCols<3>() * X + P.col(3);
    const double u = x.x() / x.z(), v = x.y() / x.z();
    b.x1 = std::min(b.x1, u), b.x2 = std::max(b.x2, u), b.y1 = std::min(b.y1, v), b.y2 = std::max(b.y2, v);
    b.valid = true;
  };
  for (const auto& X : X_C0)
    if (X.z() >= near) add(X);
  // edges: corners differing in exactly one of the three index bits
  for (int i = 0; i < 8; ++i)
    for (int bit = 1; bit < 8; bit <<= 1) {
      const int j = i ^ bit;
      if (j < i) continue;
      const double zi = X_C0[i].z(), zj = X_C0[j].z();
      if ((zi >= near) != (zj >= near)) add(X_C0[i] + (near - zi) / (zj - zi) * (X_C0[j] - X_C0[i]));
    }
  return b;
}

inline Box2d clip_box(const Box2d& b, int width, int height) {
  Box2d c = b;
  if (!b.valid) return c;
  c.x1 = std::clamp(b.x1, 0.0, width - 1.0), c.x2 = std::clamp(b.x2, 0.0, width - 1.0);
  c.y1 = std::clamp(b.y1, 0.0, height - 1.0), c.y2 = std::clamp(b.y2, 0.0, height - 1.0);
  c.valid = c.x2 > c.x1 && c.y2 > c.y1;
  return c;
}

// The geometric part of a label (everything but track id, frame and occlusion).
inline Label geometric_label(const ObjectTrack& o, const ObjectPose& pose, const Eigen::Matrix4d& T_C0_N,
                             const Eigen::Matrix<double, 3, 4>& P2, int width, int height) {
  Label lab;
  lab.type = class_name(o.cls);
  lab.h = o.h, lab.w = o.w, lab.l = o.l;
  const Eigen::Matrix3d R = T_C0_N.topLeftCorner<3, 3>();
  const Eigen::Vector3d t = T_C0_N.topRightCorner<3, 1>();
  std::array<Eigen::Vector3d, 8> X;
  const auto corners = box_corners_N(pose, o.l, o.w, o.h);
  for (int k = 0; k < 8; ++k) X[k] = R * corners[k] + t;
  const Box2d full = project_box(X, P2);
  const Box2d clipped = clip_box(full, width, height);
  const Eigen::Vector3d loc = R * pose.p_N + t;
  lab.x = loc.x(), lab.y = loc.y(), lab.z = loc.z();
  const Eigen::Vector3d d = R * Eigen::Vector3d(std::cos(pose.yaw), std::sin(pose.yaw), 0.0);
  lab.rotation_y = std::atan2(-d.z(), d.x());
  lab.alpha = wrap_angle(lab.rotation_y - std::atan2(lab.x, lab.z));
  if (!clipped.valid) {
    lab.truncation = 1.0;
    lab.x1 = lab.y1 = lab.x2 = lab.y2 = -1;
    return lab;
  }
  lab.x1 = clipped.x1, lab.y1 = clipped.y1, lab.x2 = clipped.x2, lab.y2 = clipped.y2;
  const double fa = full.area();
  lab.truncation = fa > 0 ? std::clamp(1.0 - clipped.area() / fa, 0.0, 1.0) : 1.0;
  lab.truncated = (full.x1 >= 0 && full.y1 >= 0 && full.x2 <= width - 1.0 && full.y2 <= height - 1.0)
                      ? 0
                      : (lab.truncation < 0.5 ? 1 : 2);
  return lab;
}

inline int occlusion_level(double visible_fraction) {
  if (visible_fraction >= 0.95) return 0;
  if (visible_fraction >= 0.5) return 1;
  return 2;
}

}  // namespace dynavig::sim
