// Jets and the autodiff wrapper against the hand-written reprojection Jacobians, and the robust losses.
#include <doctest/doctest.h>

#include "dynavig/solver/autodiff.hpp"
#include "dynavig/solver/loss.hpp"
#include "solver/ba_fixture.hpp"

using namespace dynavig;
using namespace dynavig::test;

namespace {
struct ReprojectionFunctor {
  Eigen::Vector2d observed;
  double focal, sigma;
  template <typename T>
  bool operator()(const T* const* blocks, T* residual) const {
    const Eigen::Matrix<T, 3, 1> p(blocks[0][0], blocks[0][1], blocks[0][2]);
    const Eigen::Quaternion<T> q(blocks[0][6], blocks[0][3], blocks[0][4], blocks[0][5]);
    const Eigen::Matrix<T, 3, 1> X(blocks[1][0], blocks[1][1], blocks[1][2]);
    const Eigen::Matrix<T, 3, 1> P = q.toRotationMatrix().transpose() * (X - p);
    residual[0] = (T(focal) * P.x() / P.z() - T(observed.x())) / T(sigma);
    residual[1] = (T(focal) * P.y() / P.z() - T(observed.y())) / T(sigma);
    return true;
  }
};
}  // namespace

TEST_CASE("autodiff Jacobians equal the analytic ones in tangent coordinates") {
  const BAScene scene = make_ba_scene(4, 30, 1.0, 41);
  BAState state = perturbed_state(scene, 0.05, 0.3, 0.3, 42, 0);
  for (std::size_t i = 0; i < scene.observations.size(); i += 7) {
    const auto& o = scene.observations[i];
    PixelReprojection<double> analytic;
    analytic.observed = o.pixel, analytic.focal = scene.focal, analytic.sigma = 0.7;
    solver::AutoDiffResidual<double, ReprojectionFunctor, 2, solver::PoseManifold, solver::Euclidean<3>> automatic(
        ReprojectionFunctor{o.pixel, scene.focal, 0.7});
    const double* blocks[2] = {state.cameras[o.camera].data(), state.points[o.point].data()};
    double ra[2], rj[2], Ja0[12], Ja1[6], Jj0[12], Jj1[6];
    double* ja[2] = {Ja0, Ja1};
    double* jj[2] = {Jj0, Jj1};
    REQUIRE(analytic.evaluate(blocks, ra, ja));
    REQUIRE(automatic.evaluate(blocks, rj, jj));
    for (int k = 0; k < 2; ++k) CHECK(rj[k] == doctest::Approx(ra[k]).epsilon(1e-14));
    for (int k = 0; k < 12; ++k) CHECK(Jj0[k] == doctest::Approx(Ja0[k]).epsilon(1e-12).scale(1.0));
    for (int k = 0; k < 6; ++k) CHECK(Jj1[k] == doctest::Approx(Ja1[k]).epsilon(1e-12).scale(1.0));
  }
}

TEST_CASE("robust losses: values, derivatives and the corrected gradient") {
  using solver::Loss;
  for (const auto& loss : {Loss<double>::huber(1.5), Loss<double>::cauchy(1.5), Loss<double>::trivial()}) {
    for (double s : {0.0, 0.5, 2.25, 4.0, 100.0}) {
      double rho = 0, rho1 = 0, rho2 = 0, rp = 0, r1p = 0, r2p = 0, rm = 0, r1m = 0, r2m = 0;
      const double h = 1e-5;
      loss.evaluate(s, &rho, &rho1, &rho2);
      loss.evaluate(s + h, &rp, &r1p, &r2p);
      loss.evaluate(std::max(0.0, s - h), &rm, &r1m, &r2m);
      const double denom = s + h - std::max(0.0, s - h);
      CAPTURE(s);
      if (s != 0.0 && s != 2.25) {  // central differences inside the domain; Huber's rho'' jumps at delta^2
        CHECK(rho1 == doctest::Approx((rp - rm) / denom).epsilon(1e-6));
        CHECK(rho2 == doctest::Approx((r1p - r1m) / denom).epsilon(1e-5).scale(1e-3));
      }
      // The corrected residual/Jacobian reproduce the robust gradient rho' J^T r for any J.
      const Eigen::Vector2d r = std::sqrt(s / 2.0) * Eigen::Vector2d(1.0, 1.0);
      const Eigen::Matrix2d J = (Eigen::Matrix2d() << 1.0, 2.0, -0.5, 3.0).finished();
      const auto c = loss.correction(s, rho1, rho2);
      const Eigen::Vector2d r_c = c.residual_scale * r;
      const Eigen::Matrix2d J_c = c.jacobian_scale * (J - c.alpha_over_s * r * (r.transpose() * J));
      CHECK((J_c.transpose() * r_c - rho1 * J.transpose() * r).norm() <= 1e-12 * (1.0 + (J.transpose() * r).norm()));
    }
  }
}
