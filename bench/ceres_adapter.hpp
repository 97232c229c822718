#pragma once
// Ceres peers of the project's residuals for the benchmarks: the solver's residual concept (residual.hpp)
// as a ceres::CostFunction, and the pose manifold whose PlusJacobian makes Ceres' chain rule return the
// residuals' own tangent Jacobians. Both Ceres and DynaVIG then solve exactly the same residuals.

#ifdef DYNAVIG_HAVE_CERES

#include <ceres/ceres.h>

#include <Eigen/Core>

#include <algorithm>

#include "dynavig/solver/manifold.hpp"

namespace dynavig::bench {

// The pose block [p, q(x, y, z, w)] with the project's decoupled update (solver::PoseManifold); the
// factors' Jacobians are already tangent, so PlusJacobian is [I6; 0] and Ceres' chain rule returns them.
class PoseTangentManifold final : public ceres::Manifold {
 public:
  int AmbientSize() const override { return 7; }
  int TangentSize() const override { return 6; }
  bool Plus(const double* x, const double* delta, double* x_plus_delta) const override {
    dynavig::solver::PoseManifold::plus(x, delta, x_plus_delta);
    return true;
  }
  bool PlusJacobian(const double*, double* jacobian) const override {
    Eigen::Map<Eigen::Matrix<double, 7, 6, Eigen::RowMajor>> J(jacobian);
    J.setZero();
    J.topRows<6>().setIdentity();
    return true;
  }
  bool Minus(const double* y, const double* x, double* y_minus_x) const override {
    dynavig::solver::PoseManifold::minus(y, x, y_minus_x);
    return true;
  }
  bool MinusJacobian(const double*, double* jacobian) const override {
    Eigen::Map<Eigen::Matrix<double, 6, 7, Eigen::RowMajor>> J(jacobian);
    J.setZero();
    J.leftCols<6>().setIdentity();
    return true;
  }
};

// A residual of the solver's concept (residual.hpp) as a ceres::CostFunction: ambient Jacobian
// [tangent Jacobian, 0] (row-major M x ambient); blocks whose ambient and tangent sizes agree are written
// in place.
template <typename R>
class CeresAdapter final : public ceres::CostFunction {
 public:
  static constexpr int M = R::kNumResiduals;
  static constexpr int K = int(R::kTangentSizes.size());

  explicit CeresAdapter(const R& residual) : residual_(residual) {
    set_num_residuals(M);
    for (int k = 0; k < K; ++k) mutable_parameter_block_sizes()->push_back(R::kAmbientSizes[k]);
  }

  bool Evaluate(double const* const* parameters, double* residuals, double** jacobians) const override {
    if (!jacobians) return residual_.evaluate(parameters, residuals, nullptr);
    // Filled by residual_.evaluate before use wherever it is read; zeroing it would tax the peer.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
    double buffer[K][M * 15];
    double* tangent[K];
    for (int k = 0; k < K; ++k) {
      tangent[k] = !jacobians[k] ? nullptr : R::kAmbientSizes[k] == R::kTangentSizes[k] ? jacobians[k] : buffer[k];
    }
    if (!residual_.evaluate(parameters, residuals, tangent)) return false;
    for (int k = 0; k < K; ++k) {
      if (!jacobians[k] || tangent[k] == jacobians[k]) continue;
      const int a = R::kAmbientSizes[k], t = R::kTangentSizes[k];
      for (int i = 0; i < M; ++i) {
        for (int j = 0; j < t; ++j) jacobians[k][i * a + j] = buffer[k][i * t + j];
        for (int j = t; j < a; ++j) jacobians[k][i * a + j] = 0.0;
      }
    }
    return true;
#pragma GCC diagnostic pop
  }

 private:
  static_assert(*std::max_element(R::kTangentSizes.begin(), R::kTangentSizes.end()) <= 15, "buffer size");
  R residual_;
};

}  // namespace dynavig::bench

#endif  // DYNAVIG_HAVE_CERES
