// GNSS position factor: residual, whitening by a full 3 x 3 covariance, lever arm, Jacobian against
// central differences (typed and raw-pointer row-major), float and double.
#include <doctest/doctest.h>

#include <random>

#include "dynavig/gnss/gnss_factor.hpp"
#include "support/numeric_diff.hpp"

using namespace dynavig;
using dynavig::gnss::GnssFactor;
using dynavig::test::jacobian_error;
using dynavig::test::jacobian_tolerance;
using dynavig::test::numeric_jacobian;

TEST_CASE_TEMPLATE("GNSS factor: residual, whitening, lever arm and Jacobians", S, double, float) {
  using V3 = Eigen::Matrix<S, 3, 1>;
  using M3 = Eigen::Matrix<S, 3, 3>;
  using V15 = Eigen::Matrix<S, 15, 1>;
  NavState<S> x;
  x.R = SO3<S>::exp(V3(S(0.2), S(-0.4), S(1.3)));
  x.p = V3(S(10), S(-5), S(2));
  const V3 t_BG(S(0.5), S(-0.3), S(1.2));
  const V3 z(S(10.4), S(-4.1), S(3.5));
  M3 cov;
  cov << S(0.25), S(0.05), S(0.01), S(0.05), S(0.30), S(0.02), S(0.01), S(0.02), S(1.0);
  const GnssFactor<S> f(z, cov, t_BG);
  REQUIRE(f.valid());
  V3 r;
  Eigen::Matrix<S, 3, 15> J;
  REQUIRE(f.evaluate(x, &r, &J));
  const V3 raw = x.R.matrix() * t_BG + x.p - z;
  // 0.5 |r_w|^2 = 0.5 raw^T Sigma^-1 raw.
  const S cost = S(0.5) * raw.dot(cov.ldlt().solve(raw));
  CHECK(std::abs(S(0.5) * r.squaredNorm() - cost) <= S(100) * std::numeric_limits<S>::epsilon() * cost);
  const auto delta = [&](const V15& dp, const V15& dm) {
    V3 a = V3::Zero(), b = V3::Zero();
    f.evaluate(x.plus(dp), &a);
    f.evaluate(x.plus(dm), &b);
    return V3(a - b);
  };
  const S err = jacobian_error(J, numeric_jacobian<3, 15, S>(delta));
  MESSAGE("GNSS Jacobian error " << err << " (tolerance " << jacobian_tolerance<S>() << ")");
  CHECK(err < jacobian_tolerance<S>());
  CHECK(J.template rightCols<9>().norm() == S(0));  // v, bg, ba do not enter

  // Solver concept: ambient 16, tangent 15, row-major 3 x 15.
  static_assert(GnssFactor<S>::kNumResiduals == 3 && GnssFactor<S>::kAmbientSizes[0] == 16 &&
                GnssFactor<S>::kTangentSizes[0] == 15);
  S block[16], res[3], jac[45];
  x.to_ambient(block);
  const S* blocks[1] = {block};
  S* jacs[1] = {jac};
  REQUIRE(f.evaluate(blocks, res, jacs));
  for (int a = 0; a < 3; ++a) {
    CHECK(res[a] == doctest::Approx(r(a)).epsilon(1e-5));
    for (int b = 0; b < 15; ++b) CHECK(jac[a * 15 + b] == doctest::Approx(J(a, b)).epsilon(1e-5));
  }

  // Zero lever arm (KITTI): the residual is p - z whitened; sigmas helper.
  const auto g = GnssFactor<S>::from_sigmas(z, V3(S(0.5), S(0.5), S(1.0)));
  REQUIRE(g.evaluate(x, &r));
  CHECK((r - V3((x.p - z).x() / S(0.5), (x.p - z).y() / S(0.5), (x.p - z).z())).norm() < S(1e-5));

  // A covariance that is not positive definite is refused, not turned into inf.
  const GnssFactor<S> bad(z, M3::Zero());
  CHECK_FALSE(bad.valid());
  CHECK_FALSE(bad.evaluate(x, &r));
}
