#pragma once
// Ground-contact factor: a road object stands on the road. With the object pose x = [p_NO, psi] (origin at
// the 3-D box centre, DESIGN §3), the scale s and the class's prior height h, the box's bottom is at
// z_O - s h / 2; the road's height z_g under the object and its deviation sigma_g come from a road model
// (object/road_surface.hpp):
//   r = (z_O - s h / 2 - z_g) / sigma_g,   d r / d x = [0, 0, 1, 0] / sigma_g,   d r / d s = -h / (2 sigma_g).
// Why: the box factor ties s h to the depth (the box's height in pixels), the features leave s a gauge, and
// over a few seconds the ego's motion observes s only weakly against the object's own acceleration, so the
// scale stayed near its prior (docs/objects.md). The bottom's height, seen from a camera h_c above the road,
// fixes the depth d along the ray to the box's bottom edge: d z / d d = -h_c / d, i.e. sigma_g of road height
// is sigma_g d / h_c of depth, the monocular ground-plane cue. (The object's pitch on a slope is not modelled:
// Pose4 holds no pitch, and the box centre moves ~ (l / 2) grade against the bottom's centre, within sigma_g.)
// Blocks: object pose 4 / 4, scale 1 / 1.

#include <Eigen/Core>

#include <array>

namespace dynavig::object {

template <typename Scalar_>
class GroundContactFactor {
 public:
  using Scalar = Scalar_;
  static constexpr int kNumResiduals = 1;
  static constexpr std::array<int, 2> kAmbientSizes = {4, 1};
  static constexpr std::array<int, 2> kTangentSizes = {4, 1};

  // prior_height: the class's h; z_ground, sigma: the road's height under the object and its deviation (m).
  GroundContactFactor(Scalar prior_height, Scalar z_ground, Scalar sigma)
      : half_height_(Scalar(0.5) * prior_height), z_ground_(z_ground), inv_sigma_(Scalar(1) / sigma) {}

  bool evaluate(const Scalar* const* blocks, Scalar* residual, Scalar* const* jacobians) const {
    residual[0] = inv_sigma_ * (blocks[0][2] - blocks[1][0] * half_height_ - z_ground_);
    if (!jacobians) return true;
    if (jacobians[0]) {
      Eigen::Map<Eigen::Matrix<Scalar, 1, 4>> J(jacobians[0]);
      J.setZero();
      J(2) = inv_sigma_;
    }
    if (jacobians[1]) jacobians[1][0] = -inv_sigma_ * half_height_;
    return true;
  }

 private:
  Scalar half_height_;
  Scalar z_ground_;
  Scalar inv_sigma_;
};

}  // namespace dynavig::object
