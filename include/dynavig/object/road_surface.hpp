#pragma once
// The road's height near an object, from where the ego has been (for the ground-contact factor,
// object/ground_factor.hpp). Each ego keyframe gives a sample of the road: the contact point c = p_NB -
// body_height n under the body and the road's normal there, n = R_NB e_z (the body's up axis). The road
// under a point q (horizontal position) is the plane of the sample nearest q horizontally, at distance d:
//   z_g(q) = c_z - (n_x (q_x - c_x) + n_y (q_y - c_y)) / n_z,
//   sigma_g(d) = hypot(sigma_height, sigma_attitude d + curvature d^2 / 2).
// sigma_height: the road's roughness and the ego's height error; sigma_attitude: the body's tilt against the
// road (suspension pitch and roll, the road's crossfall), radians; curvature: the grade's change per metre
// (1 / m). The defaults: 0.05 m; 0.01 rad (0.6 deg, a car's pitch when braking); 0.0015 / m, the sharpest
// vertical curve of roads designed for 50 km/h (AASHTO: K = 7 m per percent of grade change, 1 / (100 K)),
// and the steepest bend of dynavig-sim's hills (3 m over tanh(x / 30 m): 0.0013 / m). At 10 / 20 / 30 m:
// 0.18 / 0.50 / 0.98 m, so the factor speaks mostly for objects close to a place the ego has seen: an object
// the ego drives behind gets a sharp road height once the ego reaches where it was.
// The samples are the estimator's keyframes; their errors, and the road's, are shared by an object's
// consecutive states, which each take the road as independent (docs/objects.md).

#include <Eigen/Core>

#include <cmath>
#include <cstddef>
#include <deque>

namespace dynavig::object {

template <typename Scalar>
struct RoadSurfaceOptions {
  Scalar body_height = Scalar(0.93);  // body (IMU) origin above the road: KITTI's, 1.65 m - 0.72 m
  Scalar sigma_height = Scalar(0.05);
  Scalar sigma_attitude = Scalar(0.01);
  Scalar curvature = Scalar(0.0015);
  Scalar max_distance = Scalar(60);  // beyond: no road height
  int max_samples = 400;             // oldest dropped first
};

template <typename Scalar>
class RoadSurface {
 public:
  using Vector3 = Eigen::Matrix<Scalar, 3, 1>;
  using Vector2 = Eigen::Matrix<Scalar, 2, 1>;

  explicit RoadSurface(const RoadSurfaceOptions<Scalar>& options = {}) : options_(options) {}

  // A sample from a body pose: p_NB and the body's up axis in N. Ignored when not finite or tilted beyond
  // 60 degrees (no road plane to extrapolate).
  void add(const Vector3& p_NB, const Vector3& up_N) {
    if (!p_NB.allFinite() || !up_N.allFinite() || up_N.norm() < Scalar(1e-6)) return;
    const Vector3 n = up_N.normalized();
    if (n.z() < Scalar(0.5)) return;
    samples_.push_back({p_NB - options_.body_height * n, n});
    if (samples_.size() > static_cast<std::size_t>(options_.max_samples)) samples_.pop_front();
  }
  std::size_t size() const { return samples_.size(); }

  // The road's height under the horizontal position q and its deviation; false without a sample within
  // max_distance.
  bool height_at(const Vector2& q, Scalar* z, Scalar* sigma) const {
    const Sample* best = nullptr;
    Scalar best_d2 = options_.max_distance * options_.max_distance;
    for (const auto& s : samples_) {
      const Scalar d2 = (q - s.c.template head<2>()).squaredNorm();
      if (d2 <= best_d2) best_d2 = d2, best = &s;
    }
    if (!best) return false;
    const Vector2 dq = q - best->c.template head<2>();
    *z = best->c.z() - best->n.template head<2>().dot(dq) / best->n.z();
    const Scalar d = std::sqrt(best_d2);
    const Scalar slope = options_.sigma_attitude * d + Scalar(0.5) * options_.curvature * d * d;
    *sigma = std::sqrt(options_.sigma_height * options_.sigma_height + slope * slope);
    return true;
  }

 private:
  struct Sample {
    Vector3 c;  // contact point
    Vector3 n;  // unit normal
  };
  RoadSurfaceOptions<Scalar> options_;
  std::deque<Sample> samples_;
};

}  // namespace dynavig::object
