#pragma once
// The prior height model (DESIGN §4): an object of class height h whose 2-D box spans y1 (top) to y2
// (bottom) on the normalised plane stands at depth d = h / (y2 - y1); its feature k, observed at (x_k, y_k),
// starts at d [x_k, y_k, 1] in C, and the scale s = true height / prior height starts at 1.
//
// Default class sizes: the means over the tracks of the KITTI tracking training labels (label_02,
// sequences 0000-0018 without 0010, one height per track id: 446 cars, 38 vans, 11 trucks, 103
// pedestrians, 28 cyclists); sigma_scale is the relative standard deviation of those heights, the
// spread a class's scale has around 1 (docs/objects.md gives the command).
//
// The object frame O has its origin at the 3-D box's centre and x along the heading. The initial centre
// is where the class's 3-D box projects onto the observed box (box_centre: the box factor's model;
// d = h / (y2 - y1) holds for a flat plate only), the points at the depth of the object's near part. The
// heading comes from the object's motion when it moves (psi = atan2(v_n, v_e) of the velocity fitted to
// the first positions, DESIGN §3); a still object gets
// the heading, along or across the camera's ground direction, whose predicted box aspect ratio
// (|l sin a| + |w cos a|) / h, a = psi - bearing, is closer to the observed (x2 - x1) / (y2 - y1).

#include <Eigen/Core>
#include <Eigen/LU>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <vector>

#include "dynavig/lie/pose4.hpp"
#include "dynavig/lie/se3.hpp"

namespace dynavig::object {

enum class ObjectClass { kCar, kVan, kTruck, kPedestrian, kCyclist, kUnknown };
constexpr int kNumObjectClasses = 5;

// KITTI's type names; Person_sitting, Tram, Misc and DontCare have no prior and map to kUnknown.
inline ObjectClass object_class_from_name(const char* name) {
  if (!name) return ObjectClass::kUnknown;
  if (std::strcmp(name, "Car") == 0) return ObjectClass::kCar;
  if (std::strcmp(name, "Van") == 0) return ObjectClass::kVan;
  if (std::strcmp(name, "Truck") == 0) return ObjectClass::kTruck;
  if (std::strcmp(name, "Pedestrian") == 0) return ObjectClass::kPedestrian;
  if (std::strcmp(name, "Cyclist") == 0) return ObjectClass::kCyclist;
  return ObjectClass::kUnknown;
}

template <typename Scalar>
struct ClassPrior {
  Scalar height = Scalar(0), width = Scalar(0), length = Scalar(0);  // m
  Scalar sigma_scale = Scalar(0.1);                                 // relative spread of the class's heights
  // Relative spread of length and width at a given height (of l / h and w / h): the box factor's shape spread.
  Scalar sigma_length = Scalar(0), sigma_width = Scalar(0);
};

template <typename Scalar>
struct PriorHeights {
  // car, van, truck, pedestrian, cyclist (KITTI tracking label means, see above).
  ClassPrior<Scalar> classes[kNumObjectClasses] = {
      {Scalar(1.52), Scalar(1.62), Scalar(3.91), Scalar(0.081), Scalar(0.125), Scalar(0.085)},
      {Scalar(2.17), Scalar(1.89), Scalar(4.92), Scalar(0.165), Scalar(0.101), Scalar(0.110)},
      {Scalar(3.32), Scalar(2.55), Scalar(9.23), Scalar(0.121), Scalar(0.268), Scalar(0.079)},
      {Scalar(1.74), Scalar(0.63), Scalar(0.78), Scalar(0.084), Scalar(0.303), Scalar(0.203)},
      {Scalar(1.74), Scalar(0.60), Scalar(1.74), Scalar(0.068), Scalar(0.090), Scalar(0.242)},
  };
  // Null for kUnknown or an entry without a positive height (such objects are not initialised).
  const ClassPrior<Scalar>* find(ObjectClass c) const {
    const int i = int(c);
    if (i < 0 || i >= kNumObjectClasses || !(classes[i].height > Scalar(0))) return nullptr;
    return &classes[i];
  }
};

// A 2-D box on the normalised plane (x right, y down): x1 < x2, y1 (top) < y2 (bottom).
template <typename Scalar>
struct NormalizedBox {
  Scalar x1 = Scalar(0), y1 = Scalar(0), x2 = Scalar(0), y2 = Scalar(0);
  bool valid() const {
    return std::isfinite(double(x1)) && std::isfinite(double(y1)) && std::isfinite(double(x2)) &&
           std::isfinite(double(y2)) && x2 > x1 && y2 > y1;
  }
  Eigen::Matrix<Scalar, 2, 1> centre() const {
    return Eigen::Matrix<Scalar, 2, 1>(Scalar(0.5) * (x1 + x2), Scalar(0.5) * (y1 + y2));
  }
};

// d = h / (y2 - y1); false for an invalid box or height.
template <typename Scalar>
bool prior_depth(const NormalizedBox<Scalar>& box, Scalar height, Scalar* depth) {
  if (!box.valid() || !(height > Scalar(0))) return false;
  const Scalar d = height / (box.y2 - box.y1);
  if (!std::isfinite(double(d))) return false;
  *depth = d;
  return true;
}

// Heading in N of the ray through the box centre (the bearing) and of the camera's optical axis.
template <typename Scalar>
Scalar ray_heading(const SE3<Scalar>& T_NC, const Eigen::Matrix<Scalar, 2, 1>& xy) {
  using std::atan2;
  const Eigen::Matrix<Scalar, 3, 1> r = T_NC.so3() * Eigen::Matrix<Scalar, 3, 1>(xy.x(), xy.y(), Scalar(1));
  return atan2(r.y(), r.x());
}

// The object's extent along a ray of heading `bearing` and its width across it, for heading psi.
template <typename Scalar>
void box_extents(const ClassPrior<Scalar>& prior, Scalar psi, Scalar bearing, Scalar* along, Scalar* across) {
  using std::abs;
  using std::cos;
  using std::sin;
  const Scalar a = psi - bearing;
  *along = abs(prior.length * cos(a)) + abs(prior.width * sin(a));
  *across = abs(prior.length * sin(a)) + abs(prior.width * cos(a));
}

// Heading of a still object from its box (see the header comment).
template <typename Scalar>
Scalar yaw_from_box(const SE3<Scalar>& T_NC, const NormalizedBox<Scalar>& box, const ClassPrior<Scalar>& prior) {
  using std::abs;
  const Scalar bearing = ray_heading(T_NC, box.centre());
  const Scalar axis = ray_heading(T_NC, Eigen::Matrix<Scalar, 2, 1>(Eigen::Matrix<Scalar, 2, 1>::Zero()));
  const Scalar observed = (box.x2 - box.x1) / (box.y2 - box.y1);
  Scalar best = axis, best_error = Scalar(-1);
  for (const Scalar psi : {axis, Scalar(axis + Scalar(1.5707963267948966))}) {
    Scalar along(0), across(0);
    box_extents(prior, psi, bearing, &along, &across);
    const Scalar error = abs(across / prior.height - observed);
    if (best_error < Scalar(0) || error < best_error) best = psi, best_error = error;
  }
  return Pose4<Scalar>::wrap_angle(best);
}

// Least-squares velocity through positions p_i at times t_i (the slope of a line fit; two positions give
// their difference quotient). False with fewer than two positions or coincident times.
template <typename Scalar>
bool fit_velocity(const std::vector<Eigen::Matrix<Scalar, 3, 1>>& positions, const std::vector<Scalar>& times,
                  Eigen::Matrix<Scalar, 3, 1>* velocity) {
  const std::size_t n = positions.size();
  if (n < 2 || times.size() != n) return false;
  Scalar t_mean(0);
  Eigen::Matrix<Scalar, 3, 1> p_mean = Eigen::Matrix<Scalar, 3, 1>::Zero();
  for (std::size_t i = 0; i < n; ++i) t_mean += times[i], p_mean += positions[i];
  t_mean /= Scalar(n);
  p_mean /= Scalar(n);
  Scalar stt(0);
  Eigen::Matrix<Scalar, 3, 1> stp = Eigen::Matrix<Scalar, 3, 1>::Zero();
  for (std::size_t i = 0; i < n; ++i) {
    const Scalar dt = times[i] - t_mean;
    stt += dt * dt;
    stp += dt * (positions[i] - p_mean);
  }
  if (!(stt > Scalar(0))) return false;
  const Eigen::Matrix<Scalar, 3, 1> v = stp / stt;
  if (!v.allFinite()) return false;
  *velocity = v;
  return true;
}

// Heading from a velocity in N (psi = atan2(v_n, v_e)), or `fallback` below min_speed horizontally.
template <typename Scalar>
Scalar yaw_from_velocity(const Eigen::Matrix<Scalar, 3, 1>& v_N, Scalar min_speed, Scalar fallback) {
  using std::atan2;
  using std::hypot;
  return hypot(v_N.x(), v_N.y()) >= min_speed ? atan2(v_N.y(), v_N.x()) : fallback;
}

// The centre P_C (in C) at which the class's box (l, w, h) with heading psi projects onto the observed box:
// its top and bottom edge and its horizontal centre, the box factor's three residuals (object/box_factor.hpp)
// at s = 1, solved for the three coordinates by Gauss-Newton from the prior-height start, half the extent
// beyond d on the box centre's ray. d = h / (y2 - y1) is the depth of a flat upright plate only: a car's
// box also spans its far top corners when its roof is below the camera (a car 31 m ahead seen from behind:
// d = 28.0 m against its rear face's 29.0 m), and the 2-D box's centre is not the projected 3-D centre when
// it is seen obliquely. That start anchors the shape and gauge priors, and for an object that moves with the
// camera nothing but the scale prior corrects it (docs/objects.md). The extreme corners are re-chosen at each
// step; d (y or x of a corner) / d P_C = (0, 1, -y) / z or (1, 0, -x) / z. False (centre untouched) when a
// corner reaches the camera plane or the iteration does not settle.
template <typename Scalar>
bool box_centre(const SE3<Scalar>& T_NC, const NormalizedBox<Scalar>& box, const ClassPrior<Scalar>& prior, Scalar psi,
                Eigen::Matrix<Scalar, 3, 1>* centre_C) {
  using Vector3 = Eigen::Matrix<Scalar, 3, 1>;
  Scalar d(0), along(0), across(0);
  if (!prior_depth(box, prior.height, &d) || !std::isfinite(double(psi))) return false;
  box_extents(prior, psi, ray_heading(T_NC, box.centre()), &along, &across);
  const Eigen::Matrix<Scalar, 3, 3> R_CO = T_NC.so3().inverse().matrix() * Pose4<Scalar>(Vector3::Zero(), psi).rotation();
  if (!R_CO.allFinite()) return false;
  std::array<Vector3, 8> corners;
  for (int k = 0; k < 8; ++k) {
    corners[std::size_t(k)] = R_CO * Vector3(Scalar((k & 1) ? 0.5 : -0.5) * prior.length,
                                             Scalar((k & 2) ? 0.5 : -0.5) * prior.width,
                                             Scalar((k & 4) ? 0.5 : -0.5) * prior.height);
  }
  Vector3 c = (d + Scalar(0.5) * along) * Vector3(box.centre().x(), box.centre().y(), Scalar(1));
  for (int iteration = 0; iteration < 30; ++iteration) {
    // Extremes: argmin x, argmax x, argmin y, argmax y.
    int e[4] = {0, 0, 0, 0};
    Vector3 P[8];
    for (int k = 0; k < 8; ++k) {
      P[k] = c + corners[std::size_t(k)];
      if (!(P[k].z() > Scalar(0.1))) return false;
      const Scalar x = P[k].x() / P[k].z(), y = P[k].y() / P[k].z();
      if (x < P[e[0]].x() / P[e[0]].z()) e[0] = k;
      if (x > P[e[1]].x() / P[e[1]].z()) e[1] = k;
      if (y < P[e[2]].y() / P[e[2]].z()) e[2] = k;
      if (y > P[e[3]].y() / P[e[3]].z()) e[3] = k;
    }
    auto dx = [&](int k) {
      const Scalar z = P[k].z();
      return Eigen::Matrix<Scalar, 1, 3>(Scalar(1) / z, Scalar(0), -P[k].x() / (z * z));
    };
    auto dy = [&](int k) {
      const Scalar z = P[k].z();
      return Eigen::Matrix<Scalar, 1, 3>(Scalar(0), Scalar(1) / z, -P[k].y() / (z * z));
    };
    const Vector3 r(P[e[2]].y() / P[e[2]].z() - box.y1, P[e[3]].y() / P[e[3]].z() - box.y2,
                    Scalar(0.5) * (P[e[0]].x() / P[e[0]].z() + P[e[1]].x() / P[e[1]].z()) - box.centre().x());
    Eigen::Matrix<Scalar, 3, 3> J;
    J.row(0) = dy(e[2]);
    J.row(1) = dy(e[3]);
    J.row(2) = Scalar(0.5) * (dx(e[0]) + dx(e[1]));
    const Vector3 step = J.fullPivLu().solve(-r);
    if (!step.allFinite()) return false;
    // At most half the depth per step: the extent falls about as 1 / z, so a full step can overshoot.
    const Scalar limit = Scalar(0.5) * c.z(), length = step.norm();
    c += length > limit ? Vector3(step * (limit / length)) : step;
    if (length <= Scalar(1e-6) * c.z()) {
      *centre_C = c;
      return true;
    }
  }
  return false;
}

// The prior-height view of an object in one keyframe: its depth, centre in N, and its features in N.
template <typename Scalar>
struct PriorHeightView {
  Scalar depth = Scalar(0);
  Eigen::Matrix<Scalar, 3, 1> centre_N = Eigen::Matrix<Scalar, 3, 1>::Zero();
  std::vector<Eigen::Matrix<Scalar, 3, 1>> points_N;  // d [x_k, y_k, 1] in C, moved into N
  bool box_model = false;  // the centre is box_centre's (else on the box centre's ray beyond d)
};

// Applies the model to one keyframe's observation, with heading psi for the centre offset; box_model false
// (a box cut by the image border, whose edges are not the object's) keeps the prior-height start. False
// (view untouched) for an invalid box or class, or non-finite input.
template <typename Scalar>
bool prior_height_view(const SE3<Scalar>& T_NC, const NormalizedBox<Scalar>& box, const ClassPrior<Scalar>& prior,
                       Scalar psi, const std::vector<Eigen::Matrix<Scalar, 2, 1>>& features_xy,
                       PriorHeightView<Scalar>* view, bool box_model = true) {
  using Vector3 = Eigen::Matrix<Scalar, 3, 1>;
  Scalar d(0);
  if (!prior_depth(box, prior.height, &d)) return false;
  if (!T_NC.translation().allFinite() || !T_NC.so3().matrix().allFinite() || !std::isfinite(double(psi))) return false;
  Scalar along(0), across(0);
  box_extents(prior, psi, ray_heading(T_NC, box.centre()), &along, &across);
  // The centre from the box model where it settles, else half the extent beyond d on the box centre's ray;
  // the points at the depth of the object's near part.
  Vector3 c = (d + Scalar(0.5) * along) * Vector3(box.centre().x(), box.centre().y(), Scalar(1));
  PriorHeightView<Scalar> out;
  out.box_model = box_model && box_centre(T_NC, box, prior, psi, &c);
  if (out.box_model) d = std::max(Scalar(0.5) * c.z(), c.z() - Scalar(0.5) * along);
  out.depth = d;
  out.centre_N = T_NC * c;
  for (const auto& xy : features_xy) {
    if (!std::isfinite(double(xy.x())) || !std::isfinite(double(xy.y()))) return false;
    out.points_N.push_back(T_NC * Vector3(d * xy.x(), d * xy.y(), d));
  }
  *view = out;
  return true;
}

// Object-frame coordinates of points in N for the pose (p_NO, psi) and scale s: P_O = Rz(psi)^T (P_N - p_NO) / s.
template <typename Scalar>
Eigen::Matrix<Scalar, 3, 1> to_object_frame(const Pose4<Scalar>& T_NO, Scalar s, const Eigen::Matrix<Scalar, 3, 1>& P_N) {
  return T_NO.rotation().transpose() * (P_N - T_NO.translation()) / s;
}

}  // namespace dynavig::object
