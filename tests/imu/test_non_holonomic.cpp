// Non-holonomic constraint (imu/non_holonomic.hpp): the residual of a velocity along and across the body,
// the Jacobian against central differences (typed API and the solver's raw-pointer concept through
// SplitNavState), float and double; a row turned off; invalid sigmas refused.
#include <doctest/doctest.h>

#include <cmath>
#include <limits>

#include "dynavig/imu/non_holonomic.hpp"
#include "support/numeric_diff.hpp"
#include "support/split_check.hpp"

using namespace dynavig;
using namespace dynavig::imu;
using dynavig::test::jacobian_error;
using dynavig::test::jacobian_tolerance;
using dynavig::test::numeric_jacobian;

namespace {

template <typename S>
NavState<S> moving_state() {
  using V3 = Eigen::Matrix<S, 3, 1>;
  NavState<S> x;
  x.R = SO3<S>::exp(V3(S(0.05), S(-0.08), S(1.1)));
  x.p = V3(S(4), S(-2), S(1));
  x.v = V3(S(4.0), S(7.5), S(0.3));
  x.bg = V3(S(1e-3), S(-2e-3), S(5e-4));
  x.ba = V3(S(0.02), S(0.01), S(-0.03));
  return x;
}

}  // namespace

TEST_CASE_TEMPLATE("non-holonomic factor: residual and Jacobian", S, double, float) {
  using V2 = Eigen::Matrix<S, 2, 1>;
  using V3 = Eigen::Matrix<S, 3, 1>;
  using V15 = Eigen::Matrix<S, 15, 1>;
  const NavState<S> x = moving_state<S>();
  const S sigma_y(0.1), sigma_z(0.2);
  const NonHolonomicFactor<S> f(sigma_y, sigma_z);
  REQUIRE(f.valid());
  V2 r;
  Eigen::Matrix<S, 2, 15> J;
  REQUIRE(f.evaluate(x, &r, &J));
  const V3 v_B = x.R.matrix().transpose() * x.v;
  const S eps = std::numeric_limits<S>::epsilon();
  CHECK(std::abs(r(0) - v_B.y() / sigma_y) <= S(100) * eps * v_B.norm() / sigma_y);
  CHECK(std::abs(r(1) - v_B.z() / sigma_z) <= S(100) * eps * v_B.norm() / sigma_z);
  const auto delta = [&](const V15& dp, const V15& dm) {
    V2 a, b;
    f.evaluate(x.plus(dp), &a);
    f.evaluate(x.plus(dm), &b);
    return V2(a - b);
  };
  const S err = jacobian_error(J, numeric_jacobian<2, 15, S>(delta));
  MESSAGE("non-holonomic Jacobian error " << err << " (tolerance " << jacobian_tolerance<S>() << ")");
  CHECK(err < jacobian_tolerance<S>());
  // Only the attitude and the velocity enter.
  CHECK(J.template leftCols<3>().norm() == S(0));
  CHECK(J.template rightCols<6>().norm() == S(0));

  // A velocity along the body's x axis satisfies the constraint exactly; a sideways one does not.
  NavState<S> along = x;
  along.v = x.R * V3(S(12), S(0), S(0));
  REQUIRE(f.evaluate(along, &r));
  CHECK(r.norm() <= S(100) * eps * S(12) / sigma_y);
  along.v = x.R * V3(S(12), S(0.05), S(0));
  REQUIRE(f.evaluate(along, &r));
  CHECK(r(0) == doctest::Approx(S(0.5)).epsilon(1e-4));

  // The solver's concept through SplitNavState. The state's round trip through the quaternion moves R by ~eps:
  // the residual and Jacobian by eps |v| / sigma.
  REQUIRE(f.evaluate(x, &r, &J));
  test::check_split_matches(f, x, r, J, S(100) * eps * x.v.norm() / sigma_y);
}

TEST_CASE_TEMPLATE("non-holonomic factor: a sigma of 0 turns its row off; invalid sigmas are refused", S, double, float) {
  const NavState<S> x = moving_state<S>();
  Eigen::Matrix<S, 2, 1> r_both, r;
  Eigen::Matrix<S, 2, 15> J_both, J;
  REQUIRE(NonHolonomicFactor<S>(S(0.1), S(0.2)).evaluate(x, &r_both, &J_both));
  REQUIRE(NonHolonomicFactor<S>(S(0.1), S(0)).evaluate(x, &r, &J));
  CHECK(r(0) == r_both(0));
  CHECK(r(1) == S(0));
  CHECK(J.row(0) == J_both.row(0));
  CHECK(J.row(1).norm() == S(0));
  REQUIRE(NonHolonomicFactor<S>(S(0), S(0.2)).evaluate(x, &r, &J));
  CHECK(r(0) == S(0));
  CHECK(r(1) == r_both(1));

  CHECK_FALSE(NonHolonomicFactor<S>(S(0), S(0)).valid());
  CHECK_FALSE(NonHolonomicFactor<S>(S(-0.1), S(0.2)).valid());
  CHECK_FALSE(NonHolonomicFactor<S>(S(0.1), std::numeric_limits<S>::quiet_NaN()).valid());
  CHECK_FALSE(NonHolonomicFactor<S>(std::numeric_limits<S>::infinity(), S(0.2)).evaluate(x, &r));
}
