#pragma once
// Prior on an object's scale s = true height / class prior height (DESIGN §4): r = (s - 1) / sigma_s.
//
// The feature factor sees only s P_O, so s and the object points are jointly free up to s -> k s,
// P_O -> P_O / k; this prior fixes that gauge. sigma_s is the relative spread of the class's heights
// (e.g. 0.1 for cars whose heights spread about 10% around the class height).

#include <array>

namespace dynavig::object {

template <typename Scalar_>
class ScalePriorFactor {
 public:
  using Scalar = Scalar_;
  static constexpr int kNumResiduals = 1;
  static constexpr std::array<int, 1> kAmbientSizes = {1};
  static constexpr std::array<int, 1> kTangentSizes = {1};

  explicit ScalePriorFactor(Scalar sigma_s) : inv_sigma_(Scalar(1) / sigma_s) {}

  bool evaluate(const Scalar* const* blocks, Scalar* residual, Scalar* const* jacobians) const {
    residual[0] = (blocks[0][0] - Scalar(1)) * inv_sigma_;
    if (jacobians && jacobians[0]) jacobians[0][0] = inv_sigma_;
    return true;
  }

 private:
  Scalar inv_sigma_;
};

}  // namespace dynavig::object
