// Heading-and-position prior (imu/heading_position_prior.hpp): zero at its mean; a rotation about N's vertical
// gives exactly its angle and one about a horizontal axis nothing; velocity and biases do not enter; the
// Jacobian against central differences away from the mean (typed API and through SplitNavState), float and
// double; invalid sigmas refused.
#include <doctest/doctest.h>

#include <cmath>
#include <limits>

#include "dynavig/imu/heading_position_prior.hpp"
#include "support/numeric_diff.hpp"
#include "support/split_check.hpp"

using namespace dynavig;
using namespace dynavig::imu;
using dynavig::test::jacobian_error;
using dynavig::test::jacobian_tolerance;
using dynavig::test::numeric_jacobian;

namespace {

template <typename S>
NavState<S> mean_state() {
  using V3 = Eigen::Matrix<S, 3, 1>;
  NavState<S> x;
  x.R = SO3<S>::exp(V3(S(0.04), S(-0.06), S(2.2)));
  x.p = V3(S(40), S(-12), S(3));
  x.v = V3(S(-7), S(6), S(0.2));
  x.bg = V3(S(1e-3), S(-2e-3), S(5e-4));
  x.ba = V3(S(0.02), S(0.01), S(-0.03));
  return x;
}

}  // namespace

TEST_CASE_TEMPLATE("heading-position prior: heading about N's vertical only, position, nothing else", S, double, float) {
  using V3 = Eigen::Matrix<S, 3, 1>;
  using V4 = Eigen::Matrix<S, 4, 1>;
  const NavState<S> x0 = mean_state<S>();
  const S sigma_p(0.01), sigma_psi(0.002);
  const HeadingPositionPrior<S> f(x0, sigma_p, sigma_psi);
  REQUIRE(f.valid());
  const S eps = std::numeric_limits<S>::epsilon();
  V4 r;
  REQUIRE(f.evaluate(x0, &r));
  CHECK(r.norm() <= S(100) * eps / sigma_psi);

  // A rotation about N's vertical by psi: r_psi = psi / sigma exactly (R = Exp(psi e_z) R0).
  NavState<S> x = x0;
  const S psi(0.3);
  x.R = SO3<S>::exp(V3(S(0), S(0), psi)) * x0.R;
  REQUIRE(f.evaluate(x, &r));
  CHECK(std::abs(r(3) - psi / sigma_psi) <= S(1e3) * eps / sigma_psi);
  CHECK(r.template head<3>().norm() == S(0));
  // About a horizontal axis of N (roll / pitch, observed through gravity): nothing.
  x.R = SO3<S>::exp(V3(S(0.2), S(-0.1), S(0))) * x0.R;
  REQUIRE(f.evaluate(x, &r));
  CHECK(std::abs(r(3)) <= S(1e3) * eps / sigma_psi);
  // Position in N; velocity and biases do not enter.
  x = x0;
  x.p += V3(S(0.03), S(-0.02), S(0.01));
  x.v += V3(S(1), S(2), S(3));
  x.bg += V3(S(0.01), S(0.01), S(0.01));
  x.ba += V3(S(0.1), S(0.1), S(0.1));
  REQUIRE(f.evaluate(x, &r));
  CHECK(std::abs(r(0) - S(3)) <= S(1e4) * eps);
  CHECK(std::abs(r(1) + S(2)) <= S(1e4) * eps);
  CHECK(std::abs(r(2) - S(1)) <= S(1e4) * eps);
  CHECK(std::abs(r(3)) <= S(1e3) * eps / sigma_psi);

  CHECK_FALSE(HeadingPositionPrior<S>(x0, S(0), sigma_psi).valid());
  CHECK_FALSE(HeadingPositionPrior<S>(x0, sigma_p, S(-1)).valid());
  CHECK_FALSE(HeadingPositionPrior<S>(x0, std::numeric_limits<S>::quiet_NaN(), sigma_psi).evaluate(x0, &r));
}

TEST_CASE_TEMPLATE("heading-position prior: Jacobian", S, double, float) {
  using V3 = Eigen::Matrix<S, 3, 1>;
  using V4 = Eigen::Matrix<S, 4, 1>;
  using V15 = Eigen::Matrix<S, 15, 1>;
  const NavState<S> x0 = mean_state<S>();
  // Unit sigmas keep the numeric Jacobian's rounding at the residual's scale.
  const HeadingPositionPrior<S> f(x0, S(1), S(1));
  // Away from the mean, so Jr^-1(phi) differs from I.
  NavState<S> x = x0;
  x.R = x0.R * SO3<S>::exp(V3(S(0.3), S(-0.4), S(0.5)));
  x.p += V3(S(0.5), S(-0.2), S(0.1));
  V4 r;
  Eigen::Matrix<S, 4, 15> J;
  REQUIRE(f.evaluate(x, &r, &J));
  const auto delta = [&](const V15& dp, const V15& dm) {
    V4 a = V4::Zero(), b = V4::Zero();
    f.evaluate(x.plus(dp), &a);
    f.evaluate(x.plus(dm), &b);
    return V4(a - b);
  };
  const S err = jacobian_error(J, numeric_jacobian<4, 15, S>(delta));
  MESSAGE("heading-position prior Jacobian error " << err << " (tolerance " << jacobian_tolerance<S>() << ")");
  CHECK(err < jacobian_tolerance<S>());
  CHECK(J.template rightCols<9>().norm() == S(0));

  // Through SplitNavState; the quaternion round trip moves R by ~eps.
  test::check_split_matches(f, x, r, J, S(1e3) * std::numeric_limits<S>::epsilon());
}
