#pragma once
// Central differences on manifolds, for checking analytic Jacobians.
//
// Error bound used by the tests: with step h = cbrt(eps), the central difference of a smooth f has
// truncation error h^2 |f'''| / 6 and rounding error eps |f| / h, both O(eps^(2/3)) (Nocedal & Wright,
// "Numerical Optimization", §8.1). For the unit-scale inputs of the tests |f|, |f'''| <= ~10, so
// |J_analytic - J_numeric| <= 100 eps^(2/3) (1 + |J|): 3.7e-9 in double, 2.4e-3 in float.

#include <Eigen/Core>

#include <cmath>
#include <limits>
#include <random>

namespace dynavig::test {

template <typename Scalar>
Scalar diff_step() {
  return std::cbrt(std::numeric_limits<Scalar>::epsilon());
}

template <typename Scalar>
Scalar jacobian_tolerance() {
  return Scalar(100) * std::pow(std::numeric_limits<Scalar>::epsilon(), Scalar(2) / Scalar(3));
}

// Relative discrepancy max|A - B| / (1 + max|B|).
template <typename DerivedA, typename DerivedB>
typename DerivedA::Scalar jacobian_error(const Eigen::MatrixBase<DerivedA>& analytic,
                                         const Eigen::MatrixBase<DerivedB>& numeric) {
  using Scalar = typename DerivedA::Scalar;
  return (analytic - numeric).cwiseAbs().maxCoeff() / (Scalar(1) + numeric.cwiseAbs().maxCoeff());
}

// J = d f(x (+) d) / d d at d = 0, where the caller's `delta(d_plus, d_minus)` returns
// f(x (+) d_plus) (-) f(x (+) d_minus) in the output's tangent (a vector difference for vector outputs).
template <int Rows, int Cols, typename Scalar, typename DeltaFn>
Eigen::Matrix<Scalar, Rows, Cols> numeric_jacobian(DeltaFn&& delta) {
  const Scalar h = diff_step<Scalar>();
  Eigen::Matrix<Scalar, Rows, Cols> J;
  for (int k = 0; k < Cols; ++k) {
    Eigen::Matrix<Scalar, Cols, 1> d = Eigen::Matrix<Scalar, Cols, 1>::Zero();
    d(k) = h;
    J.col(k) = delta(d, Eigen::Matrix<Scalar, Cols, 1>(-d)) / (Scalar(2) * h);
  }
  return J;
}

// A perturbation with entries uniform in [-scale, scale], for the points at which Jacobians are checked.
template <typename Scalar, int N>
Eigen::Matrix<Scalar, N, 1> random_vector(std::mt19937& rng, double scale) {
  std::uniform_real_distribution<double> u(-scale, scale);
  Eigen::Matrix<Scalar, N, 1> d;
  for (int i = 0; i < N; ++i) d(i) = Scalar(u(rng));
  return d;
}

}  // namespace dynavig::test
