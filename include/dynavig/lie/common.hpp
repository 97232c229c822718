#pragma once
// Shared conventions and numerics of the Lie groups.
//
// Perturbations are on the right (DESIGN §3): X (+) tau = X * Exp(tau), Y (-) X = Log(X^-1 * Y).
// Jacobians follow Solà, Deray, Atchuthan, "A micro Lie theory for state estimation in robotics"
// (arXiv:1812.01537), written J_out_in as in manif: J_ab_a is d(a*b)/da under right perturbations.
//
// The closed-form series of SO(3)/SE(3) lose digits to cancellation for small angles (the third-order
// coefficient of SE(3)'s Q loses eps/theta^4 of relative accuracy). Below theta = eps^(1/8)
// (0.011 in double, 0.137 in float) the coefficients come from their Taylor series to theta^4, whose
// truncation error (< theta^6/5040) is below eps there.

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <cmath>
#include <limits>

namespace dynavig {
namespace lie_detail {

// The floating-point type underneath Scalar (a jet specialises this to its value type).
template <typename Scalar>
struct BaseScalar {
  using type = Scalar;
};

template <typename Scalar>
Scalar small_angle() {
  using Base = typename BaseScalar<Scalar>::type;
  return Scalar(Base(std::pow(double(std::numeric_limits<Base>::epsilon()), 0.125)));
}

// Coefficient functions of the angle theta; each returns its value, stable for all theta >= 0.
// a(theta) = (1 - cos theta) / theta^2
template <typename Scalar>
Scalar coeff_a(const Scalar& theta) {
  using std::cos;
  if (theta < small_angle<Scalar>()) {
    const Scalar t2 = theta * theta;
    return Scalar(0.5) - t2 / Scalar(24) + t2 * t2 / Scalar(720);
  }
  return (Scalar(1) - cos(theta)) / (theta * theta);
}

// b(theta) = (theta - sin theta) / theta^3
template <typename Scalar>
Scalar coeff_b(const Scalar& theta) {
  using std::sin;
  if (theta < small_angle<Scalar>()) {
    const Scalar t2 = theta * theta;
    return Scalar(1) / Scalar(6) - t2 / Scalar(120) + t2 * t2 / Scalar(5040);
  }
  return (theta - sin(theta)) / (theta * theta * theta);
}

// sinc(theta) = sin theta / theta
template <typename Scalar>
Scalar sinc(const Scalar& theta) {
  using std::sin;
  if (theta < small_angle<Scalar>()) {
    const Scalar t2 = theta * theta;
    return Scalar(1) - t2 / Scalar(6) + t2 * t2 / Scalar(120);
  }
  return sin(theta) / theta;
}

// Coefficient of [phi]x^2 in the inverse right/left Jacobian of SO(3):
// d(theta) = 1/theta^2 - (1 + cos theta) / (2 theta sin theta) = 1/theta^2 - cot(theta/2) / (2 theta).
// The cot form stays finite at theta = pi, where sin theta = 0.
template <typename Scalar>
Scalar coeff_jr_inv(const Scalar& theta) {
  using std::sin;
  using std::cos;
  if (theta < small_angle<Scalar>()) {
    const Scalar t2 = theta * theta;
    return Scalar(1) / Scalar(12) + t2 / Scalar(720) + t2 * t2 / Scalar(30240);
  }
  const Scalar half = theta / Scalar(2);
  return Scalar(1) / (theta * theta) - cos(half) / (sin(half) * Scalar(2) * theta);
}

// Coefficients of SE(3)'s Q(rho, theta) (Solà eq. 180 / Barfoot eq. 7.86):
// c2 = (theta^2 + 2 cos theta - 2) / (2 theta^4), c3 = (2 theta - 3 sin theta + theta cos theta) / (2 theta^5).
template <typename Scalar>
Scalar coeff_c2(const Scalar& theta) {
  using std::cos;
  if (theta < small_angle<Scalar>()) {
    const Scalar t2 = theta * theta;
    return Scalar(1) / Scalar(24) - t2 / Scalar(720) + t2 * t2 / Scalar(40320);
  }
  const Scalar t2 = theta * theta;
  return (t2 + Scalar(2) * cos(theta) - Scalar(2)) / (Scalar(2) * t2 * t2);
}

template <typename Scalar>
Scalar coeff_c3(const Scalar& theta) {
  using std::sin;
  using std::cos;
  if (theta < small_angle<Scalar>()) {
    const Scalar t2 = theta * theta;
    return Scalar(1) / Scalar(120) - t2 / Scalar(2520) + t2 * t2 / Scalar(120960);
  }
  const Scalar t2 = theta * theta;
  return (Scalar(2) * theta - Scalar(3) * sin(theta) + theta * cos(theta)) / (Scalar(2) * t2 * t2 * theta);
}

}  // namespace lie_detail
}  // namespace dynavig
