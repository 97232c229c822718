#pragma once
// Analytic vehicle trajectories with exact IMU samples, for the preintegration and factor tests.
//
// Position: an arc of radius r whose angle theta(t) = th1 t + th2 t^2 + th3 sin(om3 t) (curving; th2 and th3
// make it accelerate), climbing with z(t) = c1 t + c2 sin(om2 t). Attitude R_NB = Rz(yaw) Ry(pitch) Rx(roll)
// with yaw = theta + y1 sin(om_y t), pitch = p0 + p1 sin(om_p t), roll = r1 sin(om_r t).
// Exact IMU: w_B = [r' - y' sin p, p' cos r + y' sin r cos p, -p' sin r + y' cos r cos p] (ZYX body rates),
// f_B = R_NB^T (a_N - g). All in double.

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <cmath>
#include <vector>

#include "dynavig/imu/imu_types.hpp"
#include "dynavig/imu/nav_state.hpp"

namespace dynavig::test {

struct TrajectoryParams {
  double radius = 40.0;
  double th1 = 0.2, th2 = 0.02, th3 = 0.0, om3 = 0.0;  // arc angle
  double c1 = 0.0, c2 = 0.0, om2 = 0.0;                // climb
  double y1 = 0.0, om_y = 0.0;                          // yaw wiggle
  double p0 = 0.0, p1 = 0.0, om_p = 0.0;                // pitch
  double r1 = 0.0, om_r = 0.0;                          // roll
};

inline TrajectoryParams curving() {  // steady turn at 8 m/s, no climb, small attitude wiggle
  TrajectoryParams p;
  p.th1 = 0.2;
  p.th2 = 0.0;
  p.y1 = 0.05;
  p.om_y = 0.9;
  return p;
}
inline TrajectoryParams accelerating() {  // large-radius arc, speed 5 -> 25 m/s with varying acceleration
  TrajectoryParams p;
  p.radius = 400.0;
  p.th1 = 0.0125;
  p.th2 = 0.005;
  p.th3 = 0.002;
  p.om3 = 1.5;
  p.p0 = 0.01;
  p.p1 = 0.02;
  p.om_p = 0.7;
  return p;
}
inline TrajectoryParams climbing() {  // accelerating turn, climbing, rolling and pitching
  TrajectoryParams p;
  p.th1 = 0.2;
  p.th2 = 0.02;
  p.th3 = 0.01;
  p.om3 = 0.8;
  p.c1 = 0.4;
  p.c2 = 0.5;
  p.om2 = 0.6;
  p.y1 = 0.05;
  p.om_y = 0.9;
  p.p0 = 0.02;
  p.p1 = 0.04;
  p.om_p = 0.5;
  p.r1 = 0.03;
  p.om_r = 1.1;
  return p;
}

class AnalyticTrajectory {
 public:
  using V3 = Eigen::Vector3d;
  explicit AnalyticTrajectory(const TrajectoryParams& p, V3 gravity = V3(0, 0, -9.81)) : p_(p), g_(gravity) {}

  // Angle theta and its derivatives 0..2.
  void theta(double t, double* th, double* thd, double* thdd) const {
    *th = p_.th1 * t + p_.th2 * t * t + p_.th3 * std::sin(p_.om3 * t);
    *thd = p_.th1 + 2 * p_.th2 * t + p_.th3 * p_.om3 * std::cos(p_.om3 * t);
    *thdd = 2 * p_.th2 - p_.th3 * p_.om3 * p_.om3 * std::sin(p_.om3 * t);
  }
  V3 position(double t) const {
    double th, thd, thdd;
    theta(t, &th, &thd, &thdd);
    return V3(p_.radius * std::sin(th), p_.radius * (1 - std::cos(th)), p_.c1 * t + p_.c2 * std::sin(p_.om2 * t));
  }
  V3 velocity(double t) const {
    double th, thd, thdd;
    theta(t, &th, &thd, &thdd);
    return V3(p_.radius * std::cos(th) * thd, p_.radius * std::sin(th) * thd, p_.c1 + p_.c2 * p_.om2 * std::cos(p_.om2 * t));
  }
  V3 acceleration(double t) const {
    double th, thd, thdd;
    theta(t, &th, &thd, &thdd);
    const double r = p_.radius;
    return V3(r * (std::cos(th) * thdd - std::sin(th) * thd * thd), r * (std::sin(th) * thdd + std::cos(th) * thd * thd),
              -p_.c2 * p_.om2 * p_.om2 * std::sin(p_.om2 * t));
  }
  // Euler angles (yaw, pitch, roll) and their rates.
  void euler(double t, V3* e, V3* ed) const {
    double th, thd, thdd;
    theta(t, &th, &thd, &thdd);
    *e = V3(th + p_.y1 * std::sin(p_.om_y * t), p_.p0 + p_.p1 * std::sin(p_.om_p * t), p_.r1 * std::sin(p_.om_r * t));
    *ed = V3(thd + p_.y1 * p_.om_y * std::cos(p_.om_y * t), p_.p1 * p_.om_p * std::cos(p_.om_p * t),
             p_.r1 * p_.om_r * std::cos(p_.om_r * t));
  }
  Eigen::Matrix3d rotation(double t) const {
    V3 e, ed;
    euler(t, &e, &ed);
    return (Eigen::AngleAxisd(e[0], V3::UnitZ()) * Eigen::AngleAxisd(e[1], V3::UnitY()) *
            Eigen::AngleAxisd(e[2], V3::UnitX()))
        .toRotationMatrix();
  }
  V3 gyro(double t) const {
    V3 e, ed;
    euler(t, &e, &ed);
    const double sp = std::sin(e[1]), cp = std::cos(e[1]), sr = std::sin(e[2]), cr = std::cos(e[2]);
    return V3(ed[2] - ed[0] * sp, ed[1] * cr + ed[0] * sr * cp, -ed[1] * sr + ed[0] * cr * cp);
  }
  V3 specific_force(double t) const { return rotation(t).transpose() * (acceleration(t) - g_); }

  NavState<double> state(double t) const {
    NavState<double> s;
    s.R = SO3<double>(Eigen::Matrix3d(rotation(t)));
    s.p = position(t);
    s.v = velocity(t);
    return s;
  }

  // Exact samples at t0 + k/rate, k = 0..n.
  std::vector<imu::ImuSample<double>> samples(double t0, double t1, double rate) const {
    std::vector<imu::ImuSample<double>> out;
    const int n = int(std::lround((t1 - t0) * rate));
    for (int k = 0; k <= n; ++k) {
      const double t = t0 + k / rate;
      out.push_back({t, gyro(t), specific_force(t)});
    }
    return out;
  }

  // max over [t0, t1] (1 ms grid) of |w|, |w'|, |w''|, |p'''|, |p''''|, |f_B|: the constants of the bound.
  struct Maxima {
    double w0 = 0, w1 = 0, w2 = 0, p3 = 0, p4 = 0, f0 = 0;
  };
  Maxima maxima(double t0, double t1) const {
    // Derivatives by central differences of the analytic w and a_N with step e = 1e-3 s: truncation
    // e^2/6 |next derivative| < 1e-6 relative for these smooth signals, far inside the bound's slack.
    const double e = 1e-3;
    Maxima m;
    for (double t = t0; t <= t1 + 1e-12; t += 1e-3) {
      m.w0 = std::max(m.w0, gyro(t).norm());
      m.w1 = std::max(m.w1, ((gyro(t + e) - gyro(t - e)) / (2 * e)).norm());
      m.w2 = std::max(m.w2, ((gyro(t + e) - 2 * gyro(t) + gyro(t - e)) / (e * e)).norm());
      m.p3 = std::max(m.p3, ((acceleration(t + e) - acceleration(t - e)) / (2 * e)).norm());
      m.p4 = std::max(m.p4, ((acceleration(t + e) - 2 * acceleration(t) + acceleration(t - e)) / (e * e)).norm());
      m.f0 = std::max(m.f0, specific_force(t).norm());
    }
    return m;
  }

  const V3& gravity() const { return g_; }

 private:
  TrajectoryParams p_;
  V3 g_;
};

}  // namespace dynavig::test
