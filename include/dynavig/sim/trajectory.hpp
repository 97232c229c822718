#pragma once
// Analytic trajectories for the simulator (dynavig-sim, issue 5).
//
// Everything here is a closed-form function of time (or of arc length) with analytic first and second
// derivatives, so that the IMU samples synthesised from it are exact and the ground truth written to the
// KITTI files is the very trajectory the renderer used.
//
// Profile: v(t) = v0 + sum_i dv_i S((t - t_i) / T_i) with the quintic smootherstep
//   S(x) = 6x^5 - 15x^4 + 10x^3 on [0, 1] (0 before, 1 after), S' and S'' vanish at both ends, so v is C2.
//   Its integral is closed-form: int_0^x S = x^6 - 3x^5 + 5/2 x^4 on [0, 1], 1/2 + (x - 1) after.
//
// Terrain: h(x, y) = A/2 (1 + tanh((d . p - s0) / L)), a smooth slope of A metres across a band of ~4L.
//
// Ego (body B = IMU, x forward, y left, z up; N = ENU, DESIGN §3):
//   yaw psi(t) = psi0 + int r,  horizontal speed u(t) (both Profiles), p_xy(t) = p_xy0 + int u e_psi,
//   p_z = h(p_xy) + c (c = IMU height above the ground),
//   R_NB = Rz(psi) Ry(theta), theta = -atan(g), g = grad h . e_psi  (KITTI pitch, positive = nose down),
//   roll = 0.  Derivatives: v_xy = u e_psi, a_xy = u' e_psi + u r e_psi_perp,
//   v_z = grad h . v_xy, a_z = v_xy^T H v_xy + grad h . a_xy,
//   g' = e_psi^T H v_xy + grad h . e_psi_perp r,  theta' = -g' / (1 + g^2),
//   omega_B = Ry(theta)^T (0, 0, r) + (0, theta', 0) = (-sin(theta) r, theta', cos(theta) r),
//   specific force f_B = R_NB^T (a_N - g_N) with g_N = (0, 0, -9.81).
// The horizontal position is the only integral without closed form: it is tabulated every 10 ms with
// 5-point Gauss-Legendre quadrature (exact for polynomials of degree 9; error far below 1e-9 m here) and
// completed the same way from the nearest node.

#include "dynavig/lie/se3.hpp"

#include <Eigen/Core>

#include <algorithm>
#include <cmath>
#include <vector>

namespace dynavig::sim {

constexpr double kPi = 3.14159265358979323846;
constexpr double kGravity = 9.81;

inline double smootherstep(double x) {
  if (x <= 0.0) return 0.0;
  if (x >= 1.0) return 1.0;
  return x * x * x * (x * (6.0 * x - 15.0) + 10.0);
}
inline double smootherstep_d1(double x) {
  if (x <= 0.0 || x >= 1.0) return 0.0;
  return 30.0 * x * x * (x - 1.0) * (x - 1.0);
}
inline double smootherstep_d2(double x) {
  if (x <= 0.0 || x >= 1.0) return 0.0;
  return 60.0 * x * (x - 1.0) * (2.0 * x - 1.0);
}
inline double smootherstep_integral(double x) {
  if (x <= 0.0) return 0.0;
  if (x >= 1.0) return 0.5 + (x - 1.0);
  return x * x * x * x * (x * (x - 3.0) + 2.5);
}

inline double wrap_angle(double a) {
  a = std::fmod(a + kPi, 2.0 * kPi);
  if (a < 0.0) a += 2.0 * kPi;
  return a - kPi;
}

// A C2 scalar function of time built from smooth ramps.
class Profile {
 public:
  explicit Profile(double v0 = 0.0) : v0_(v0) {}

  // Adds `delta` to the value, spread over [t0, t0 + duration] (duration > 0).
  Profile& ramp(double t0, double duration, double delta) {
    ramps_.push_back({t0, std::max(duration, 1e-3), delta});
    return *this;
  }
  // A pulse: up by `delta` over `rise`, hold for `hold`, back down over `rise`.
  Profile& pulse(double t0, double rise, double hold, double delta) {
    ramp(t0, rise, delta);
    return ramp(t0 + rise + hold, rise, -delta);
  }

  double value(double t) const {
    double v = v0_;
    for (const Ramp& r : ramps_) v += r.delta * smootherstep((t - r.t0) / r.T);
    return v;
  }
  double rate(double t) const {
    double v = 0.0;
    for (const Ramp& r : ramps_) v += r.delta / r.T * smootherstep_d1((t - r.t0) / r.T);
    return v;
  }
  double rate2(double t) const {
    double v = 0.0;
    for (const Ramp& r : ramps_) v += r.delta / (r.T * r.T) * smootherstep_d2((t - r.t0) / r.T);
    return v;
  }
  // int_0^t value(tau) dtau.
  double integral(double t) const {
    double v = v0_ * t;
    for (const Ramp& r : ramps_)
      v += r.delta * r.T * (smootherstep_integral((t - r.t0) / r.T) - smootherstep_integral(-r.t0 / r.T));
    return v;
  }

 private:
  struct Ramp {
    double t0, T, delta;
  };
  double v0_;
  std::vector<Ramp> ramps_;
};

// Smooth terrain: a single slope of `amplitude` metres along direction `dir`, centred at d . p = s0.
struct Terrain {
  double amplitude = 0.0;
  double s0 = 0.0;
  double length = 40.0;
  Eigen::Vector2d dir = Eigen::Vector2d(1.0, 0.0);

  double height(const Eigen::Vector2d& p) const {
    return 0.5 * amplitude * (1.0 + std::tanh((dir.dot(p) - s0) / length));
  }
  Eigen::Vector2d gradient(const Eigen::Vector2d& p) const {
    const double th = std::tanh((dir.dot(p) - s0) / length);
    return (0.5 * amplitude * (1.0 - th * th) / length) * dir;
  }
  Eigen::Matrix2d hessian(const Eigen::Vector2d& p) const {
    const double th = std::tanh((dir.dot(p) - s0) / length);
    return (-amplitude * th * (1.0 - th * th) / (length * length)) * (dir * dir.transpose());
  }
};

// The true state of the body (IMU) frame at time t.
struct EgoState {
  double t = 0.0;
  SE3<double> T_NB;
  double roll = 0.0, pitch = 0.0, yaw = 0.0;  // KITTI oxts convention: R_NB = Rz(yaw) Ry(pitch) Rx(roll)
  Eigen::Vector3d v_N = Eigen::Vector3d::Zero();
  Eigen::Vector3d a_N = Eigen::Vector3d::Zero();
  Eigen::Vector3d omega_B = Eigen::Vector3d::Zero();  // angular rate of B w.r.t. N, in B
  Eigen::Vector3d f_B = Eigen::Vector3d::Zero();      // specific force in B
};

inline Eigen::Matrix3d rot_z(double a) {
  Eigen::Matrix3d R;
  R << std::cos(a), -std::sin(a), 0, std::sin(a), std::cos(a), 0, 0, 0, 1;
  return R;
}
inline Eigen::Matrix3d rot_y(double a) {
  Eigen::Matrix3d R;
  R << std::cos(a), 0, std::sin(a), 0, 1, 0, -std::sin(a), 0, std::cos(a);
  return R;
}
inline Eigen::Matrix3d rot_x(double a) {
  Eigen::Matrix3d R;
  R << 1, 0, 0, 0, std::cos(a), -std::sin(a), 0, std::sin(a), std::cos(a);
  return R;
}

class EgoTrajectory {
 public:
  EgoTrajectory() = default;
  // Valid on [0, t_max]; outside it the profiles continue analytically but the position table is clamped.
  EgoTrajectory(const Eigen::Vector2d& xy0, double yaw0, const Profile& yaw_rate, const Profile& speed,
                const Terrain& terrain, double imu_height, double t_max)
      : xy0_(xy0), yaw0_(yaw0), yaw_rate_(yaw_rate), speed_(speed), terrain_(terrain), imu_height_(imu_height) {
    const int n = static_cast<int>(std::ceil(t_max / kStep)) + 2;
    table_.resize(n);
    table_[0] = xy0_;
    for (int k = 1; k < n; ++k) table_[k] = table_[k - 1] + segment((k - 1) * kStep, k * kStep);
  }

  double yaw(double t) const { return yaw0_ + yaw_rate_.integral(t); }
  double speed(double t) const { return speed_.value(t); }
  const Terrain& terrain() const { return terrain_; }
  double imu_height() const { return imu_height_; }

  Eigen::Vector2d xy(double t) const {
    int k = static_cast<int>(std::floor(t / kStep));
    k = std::clamp(k, 0, static_cast<int>(table_.size()) - 1);
    return table_[k] + segment(k * kStep, t);
  }

  EgoState state(double t) const {
    EgoState s;
    s.t = t;
    const double psi = yaw(t), r = yaw_rate_.value(t);
    const double u = speed_.value(t), du = speed_.rate(t);
    const Eigen::Vector2d e(std::cos(psi), std::sin(psi)), e_perp(-std::sin(psi), std::cos(psi));
    const Eigen::Vector2d p = xy(t);
    const Eigen::Vector2d grad = terrain_.gradient(p);
    const Eigen::Matrix2d H = terrain_.hessian(p);
    const Eigen::Vector2d v_xy = u * e;
    const Eigen::Vector2d a_xy = du * e + u * r * e_perp;
    s.v_N << v_xy, grad.dot(v_xy);
    s.a_N << a_xy, v_xy.dot(H * v_xy) + grad.dot(a_xy);
    const double g = grad.dot(e);
    const double dg = e.dot(H * v_xy) + grad.dot(e_perp) * r;
    const double theta = -std::atan(g), dtheta = -dg / (1.0 + g * g);
    s.roll = 0.0;
    s.pitch = theta;
    s.yaw = wrap_angle(psi);
    const Eigen::Matrix3d R = rot_z(psi) * rot_y(theta);
    s.T_NB = SE3<double>(SO3<double>(R), Eigen::Vector3d(p.x(), p.y(), terrain_.height(p) + imu_height_));
    s.omega_B << -std::sin(theta) * r, dtheta, std::cos(theta) * r;
    s.f_B = R.transpose() * (s.a_N - Eigen::Vector3d(0.0, 0.0, -kGravity));
    return s;
  }

 private:
  static constexpr double kStep = 0.01;
  // int_{t0}^{t1} u e_psi dt, 5-point Gauss-Legendre.
  Eigen::Vector2d segment(double t0, double t1) const {
    static const double x[5] = {0.0, -0.5384693101056831, 0.5384693101056831, -0.9061798459386640,
                                0.9061798459386640};
    static const double w[5] = {0.5688888888888889, 0.4786286704993665, 0.4786286704993665,
                                0.2369268850561891, 0.2369268850561891};
    const double half = 0.5 * (t1 - t0), mid = 0.5 * (t0 + t1);
    Eigen::Vector2d acc = Eigen::Vector2d::Zero();
    for (int i = 0; i < 5; ++i) {
      const double t = mid + half * x[i];
      const double psi = yaw(t);
      acc += w[i] * speed_.value(t) * Eigen::Vector2d(std::cos(psi), std::sin(psi));
    }
    return half * acc;
  }

  Eigen::Vector2d xy0_ = Eigen::Vector2d::Zero();
  double yaw0_ = 0.0;
  Profile yaw_rate_, speed_;
  Terrain terrain_;
  double imu_height_ = 0.93;
  std::vector<Eigen::Vector2d> table_;
};

// A planar route parametrised by arc length s, tabulated every `ds` metres (linear interpolation,
// straight extrapolation beyond both ends). Roads and object paths follow routes.
class Route {
 public:
  Route() = default;

  // Piecewise constant curvature: segments of (length, curvature) from a start point and heading.
  static Route from_segments(const Eigen::Vector2d& start, double heading,
                             const std::vector<std::pair<double, double>>& segments, double ds = 0.25) {
    Route r;
    r.ds_ = ds;
    Eigen::Vector2d p = start;
    double h = heading;
    r.points_.push_back(p);
    r.headings_.push_back(h);
    for (const auto& [length, kappa] : segments) {
      const int n = std::max(1, static_cast<int>(std::lround(length / ds)));
      for (int i = 0; i < n; ++i) {
        // exact arc step
        const double dh = kappa * ds;
        if (std::abs(kappa) < 1e-12) {
          p += ds * Eigen::Vector2d(std::cos(h), std::sin(h));
        } else {
          p += Eigen::Vector2d(std::sin(h + dh) - std::sin(h), -std::cos(h + dh) + std::cos(h)) / kappa;
        }
        h += dh;
        r.points_.push_back(p);
        r.headings_.push_back(h);
      }
    }
    return r;
  }

  // The horizontal path of the ego, re-sampled by arc length, extended straight where it stands still.
  static Route from_ego(const EgoTrajectory& ego, double t_begin, double t_end, double ds = 0.25) {
    Route r;
    r.ds_ = ds;
    const double dt = 0.005;
    Eigen::Vector2d prev = ego.xy(t_begin);
    r.points_.push_back(prev);
    r.headings_.push_back(ego.yaw(t_begin));
    double acc = 0.0;
    for (double t = t_begin + dt; t <= t_end + 1e-9; t += dt) {
      const Eigen::Vector2d p = ego.xy(t);
      const double step = (p - prev).norm();
      acc += step;
      while (acc >= ds) {
        // place a node at exactly ds past the last one along the chord
        const double back = acc - ds;
        const Eigen::Vector2d node = p - (step > 0 ? back / step : 0.0) * (p - prev);
        r.points_.push_back(node);
        r.headings_.push_back(ego.yaw(t));
        acc -= ds;
      }
      prev = p;
    }
    return r;
  }

  // Through a polyline (points at least a few centimetres apart), re-sampled every ds along it; headings
  // from the chord directions averaged over +-2 m.
  static Route from_polyline(const std::vector<Eigen::Vector2d>& pts, double ds = 0.25) {
    Route r;
    r.ds_ = ds;
    std::vector<double> acc(pts.size(), 0.0);
    for (std::size_t i = 1; i < pts.size(); ++i) acc[i] = acc[i - 1] + (pts[i] - pts[i - 1]).norm();
    std::size_t seg = 0;
    for (double s = 0.0; s <= acc.back() + 1e-9; s += ds) {
      while (seg + 2 < pts.size() && acc[seg + 1] < s) ++seg;
      const double len = acc[seg + 1] - acc[seg];
      const double f = len > 0 ? std::clamp((s - acc[seg]) / len, 0.0, 1.0) : 0.0;
      r.points_.push_back((1.0 - f) * pts[seg] + f * pts[seg + 1]);
    }
    const int n = static_cast<int>(r.points_.size()), k = std::max(1, static_cast<int>(std::lround(2.0 / ds)));
    double prev = 0.0;
    for (int i = 0; i < n; ++i) {
      const Eigen::Vector2d d = r.points_[std::min(n - 1, i + k)] - r.points_[std::max(0, i - k)];
      double h = std::atan2(d.y(), d.x());
      if (i > 0) h = prev + wrap_angle(h - prev);
      r.headings_.push_back(h);
      prev = h;
    }
    return r;
  }

  double length() const { return ds_ * static_cast<double>(points_.size() - 1); }
  Eigen::Vector2d point(double s) const {
    const auto [k, f] = locate(s);
    if (s < 0.0) return points_.front() + s * dir(headings_.front());
    if (s > length()) return points_.back() + (s - length()) * dir(headings_.back());
    return (1.0 - f) * points_[k] + f * points_[k + 1];
  }
  double heading(double s) const {
    const auto [k, f] = locate(s);
    return (1.0 - f) * headings_[k] + f * headings_[k + 1];
  }
  Eigen::Vector2d normal(double s) const {  // left of the direction of travel
    const double h = heading(s);
    return Eigen::Vector2d(-std::sin(h), std::cos(h));
  }
  const std::vector<Eigen::Vector2d>& points() const { return points_; }
  double ds() const { return ds_; }

 private:
  static Eigen::Vector2d dir(double h) { return Eigen::Vector2d(std::cos(h), std::sin(h)); }
  std::pair<int, double> locate(double s) const {
    const int n = static_cast<int>(points_.size());
    if (n < 2) return {0, 0.0};
    const double x = std::clamp(s / ds_, 0.0, static_cast<double>(n - 1));
    int k = std::min(static_cast<int>(x), n - 2);
    return {k, x - k};
  }
  double ds_ = 0.25;
  std::vector<Eigen::Vector2d> points_;
  std::vector<double> headings_;
};

enum class ObjectClass { Car, Van, Pedestrian, Cyclist };

inline const char* class_name(ObjectClass c) {
  switch (c) {
    case ObjectClass::Car: return "Car";
    case ObjectClass::Van: return "Van";
    case ObjectClass::Pedestrian: return "Pedestrian";
    case ObjectClass::Cyclist: return "Cyclist";
  }
  return "Misc";
}

// A rigid upright box moving along a route: s(t) = s0 + sign * int speed, lateral offset l(t) from the
// route (lane changes), yaw = route heading + atan2(l', sign * speed). Position = bottom centre on the
// terrain (roll = pitch = 0, DESIGN §3: Pose4).
struct ObjectTrack {
  ObjectClass cls = ObjectClass::Car;
  double h = 1.53, w = 1.63, l = 3.88;  // KITTI Car means (m)
  int route = 0;                        // index into Scenario::routes
  double s0 = 0.0;
  double sign = 1.0;  // +1 along the route, -1 against it
  Profile speed;      // >= 0
  Profile lateral;    // metres, left of the route direction
  double t_begin = -1e9, t_end = 1e9;
  unsigned colour_seed = 0;
};

struct ObjectPose {
  Eigen::Vector3d p_N;  // bottom centre
  double yaw = 0.0;     // heading in N (x axis of O), from east, counter-clockwise
  double speed = 0.0;
};

inline ObjectPose object_pose(const ObjectTrack& o, const Route& route, const Terrain& terrain, double t) {
  const double s = o.s0 + o.sign * o.speed.integral(t);
  const double l = o.lateral.value(t), dl = o.lateral.rate(t), v = o.speed.value(t);
  const Eigen::Vector2d xy = route.point(s) + l * route.normal(s);
  ObjectPose pose;
  pose.p_N << xy, terrain.height(xy);
  double offset = (o.sign < 0.0) ? kPi : 0.0;
  if (std::abs(dl) > 1e-9 || std::abs(v) > 1e-9) offset = std::atan2(dl, o.sign * v);
  pose.yaw = wrap_angle(route.heading(s) + offset);
  pose.speed = std::hypot(v, dl);
  return pose;
}

}  // namespace dynavig::sim
