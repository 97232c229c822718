#pragma once
// A residual on one navigation state (ambient 16, tangent 15) as the solver sees it through imu::SplitNavState
// (blocks pose [p, q] (7 / 6) and speed-bias [v, bg, ba] (9 / 9), row-major Jacobians) against the residual r and
// Jacobian J of its typed evaluate at x, entry by entry within tol.

#include <doctest/doctest.h>

#include <Eigen/Core>

#include <cmath>

#include "dynavig/imu/nav_state.hpp"
#include "dynavig/imu/split_nav_state.hpp"

namespace dynavig::test {

template <typename F, typename S, int M>
void check_split_matches(const F& factor, const NavState<S>& x, const Eigen::Matrix<S, M, 1>& r,
                         const Eigen::Matrix<S, M, 15>& J, S tol) {
  const imu::SplitNavState<F> split(factor);
  S ambient[16];
  x.to_ambient(ambient);
  const S* blocks[2] = {ambient, ambient + 7};
  S res[M], J_pose[M * 6], J_sb[M * 9];
  S* jacobians[2] = {J_pose, J_sb};
  REQUIRE(split.evaluate(blocks, res, jacobians));
  for (int a = 0; a < M; ++a) {
    CHECK(std::abs(res[a] - r(a)) <= tol);
    for (int b = 0; b < 6; ++b) CHECK(std::abs(J_pose[a * 6 + b] - J(a, b)) <= tol);
    for (int b = 0; b < 9; ++b) CHECK(std::abs(J_sb[a * 9 + b] - J(a, 6 + b)) <= tol);
  }
}

}  // namespace dynavig::test
