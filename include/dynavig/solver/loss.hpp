#pragma once
// Robust losses rho(s) of the squared whitened residual norm s = |r|^2; the cost of a residual is
// 0.5 rho(s). They are applied with the corrected residual / Jacobian of Triggs et al., "Bundle
// Adjustment - A Modern Synthesis" (2000), §4.3, as Ceres' Corrector does, so Gauss-Newton on the
// corrected system has the robust cost's gradient and a first-order-correct Hessian.

#include <cmath>

namespace dynavig::solver {

enum class LossKind { kTrivial, kHuber, kCauchy };

template <typename Scalar>
struct Loss {
  LossKind kind = LossKind::kTrivial;
  Scalar scale = Scalar(1);  // delta: where the loss departs from least squares (whitened units)

  static Loss trivial() { return {}; }
  static Loss huber(Scalar delta) { return {LossKind::kHuber, delta}; }
  static Loss cauchy(Scalar delta) { return {LossKind::kCauchy, delta}; }

  // rho(s) and its first two derivatives.
  void evaluate(Scalar s, Scalar* rho, Scalar* rho1, Scalar* rho2) const {
    using std::log;
    using std::sqrt;
    const Scalar d2 = scale * scale;
    switch (kind) {
      case LossKind::kTrivial:
        *rho = s, *rho1 = Scalar(1), *rho2 = Scalar(0);
        return;
      case LossKind::kHuber:
        if (s <= d2) {
          *rho = s, *rho1 = Scalar(1), *rho2 = Scalar(0);
        } else {
          const Scalar r = sqrt(s);
          *rho = Scalar(2) * scale * r - d2;
          *rho1 = scale / r;
          *rho2 = -*rho1 / (Scalar(2) * s);
        }
        return;
      case LossKind::kCauchy: {
        const Scalar inv = Scalar(1) / (Scalar(1) + s / d2);
        *rho = d2 * log(Scalar(1) + s / d2);
        *rho1 = inv;
        *rho2 = -inv * inv / d2;
        return;
      }
    }
  }

  // Triggs' correction: r_c = sqrt(rho1) / (1 - alpha) r, J_c = sqrt(rho1) (I - alpha r r^T / s) J, with
  // alpha = 1 - sqrt(1 + 2 s rho2 / rho1). Where rho2 <= 0 (Huber's and Cauchy's outlier region) the
  // corrected Hessian could lose positive definiteness, so, as Ceres does, the correction reduces to
  // scaling by sqrt(rho1) (iteratively reweighted least squares); the gradient is exact either way.
  struct Correction {
    Scalar residual_scale;
    Scalar jacobian_scale;
    Scalar alpha_over_s;  // coefficient of the rank-1 term r r^T J; 0 when absent
  };
  Correction correction(Scalar s, Scalar rho1, Scalar rho2) const {
    using std::sqrt;
    const Scalar sqrt_rho1 = sqrt(rho1);
    if (s == Scalar(0) || rho2 <= Scalar(0)) return {sqrt_rho1, sqrt_rho1, Scalar(0)};
    const Scalar alpha = Scalar(1) - sqrt(Scalar(1) + Scalar(2) * s * rho2 / rho1);
    return {sqrt_rho1 / (Scalar(1) - alpha), sqrt_rho1, alpha / s};
  }
};

}  // namespace dynavig::solver
