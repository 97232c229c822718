// One harness over every Lie group and scalar (in the manner of Sophus' LieGroupTests): group axioms,
// exp/log round trips at random and edge-case angles, and every analytic Jacobian against central
// differences (tolerance derived in tests/support/numeric_diff.hpp).
#include <doctest/doctest.h>

#include <unsupported/Eigen/MatrixFunctions>

#include <random>
#include <vector>

#include "dynavig/lie/pose4.hpp"
#include "dynavig/lie/se3.hpp"
#include "dynavig/lie/so3.hpp"
#include "support/numeric_diff.hpp"

using namespace dynavig;
using dynavig::test::jacobian_error;
using dynavig::test::jacobian_tolerance;
using dynavig::test::numeric_jacobian;

namespace {

// Rotation part of a tangent (the angle lives there), per group.
template <typename G>
struct RotationPart;
template <typename S>
struct RotationPart<SO3<S>> {
  static constexpr int offset = 0, size = 3;
};
template <typename S>
struct RotationPart<SE3<S>> {
  static constexpr int offset = 3, size = 3;
};
template <typename S>
struct RotationPart<Pose4<S>> {
  static constexpr int offset = 3, size = 1;
};

template <typename G>
typename G::Tangent tangent_with_angle(std::mt19937& rng, typename G::Scalar angle) {
  using S = typename G::Scalar;
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  typename G::Tangent tau;
  for (int i = 0; i < G::DoF; ++i) tau(i) = S(2.0 * unit(rng));
  auto rot = tau.template segment<RotationPart<G>::size>(RotationPart<G>::offset);
  rot = rot.normalized() * angle;
  return tau;
}

// Random angles in [0, pi) plus the edge cases of the closed forms: 0, tiny, the Taylor switch, near pi.
template <typename G>
std::vector<typename G::Tangent> sample_tangents(bool include_near_pi = true) {
  using S = typename G::Scalar;
  std::mt19937 rng(20261213);
  std::uniform_real_distribution<double> angle(0.0, 3.0);
  std::vector<typename G::Tangent> out;
  const S switch_angle = lie_detail::small_angle<S>();
  // Central differences of Log straddle the cut at pi unless the angle stays 10 steps below it.
  const S near_pi = S(M_PI) - S(10) * dynavig::test::diff_step<S>();
  std::vector<S> edges = {S(0), S(1e-12), S(1e-6), switch_angle * S(0.999), switch_angle * S(1.001), S(1)};
  if (include_near_pi) edges.push_back(near_pi);
  for (S a : edges) out.push_back(tangent_with_angle<G>(rng, a));
  for (int i = 0; i < 20; ++i) out.push_back(tangent_with_angle<G>(rng, S(angle(rng))));
  return out;
}

template <typename G>
G random_element(std::mt19937& rng) {
  std::uniform_real_distribution<double> angle(0.0, 3.0);
  return G::exp(tangent_with_angle<G>(rng, typename G::Scalar(angle(rng))));
}

// The action through the group's matrix: R p for SO(3), (T [p; 1]).head(3) for the others.
template <typename G>
typename G::Point act_by_matrix(const G& g, const typename G::Point& p) {
  const auto M = g.matrix();
  if constexpr (decltype(M)::RowsAtCompileTime == 3) {
    return M * p;
  } else {
    return (M * p.homogeneous()).template head<3>();
  }
}

template <typename G>
typename G::Tangent between(const G& a, const G& b) {
  return b.minus(a);
}

}  // namespace

#define DYNAVIG_LIE_TYPES SO3<double>, SO3<float>, SE3<double>, SE3<float>, Pose4<double>, Pose4<float>

TEST_CASE_TEMPLATE("exp and log are inverse, hat and vee are inverse", G, DYNAVIG_LIE_TYPES) {
  using S = typename G::Scalar;
  const S tol = S(100) * std::numeric_limits<S>::epsilon();
  for (const auto& tau : sample_tangents<G>()) {
    const auto back = G::exp(tau).log();
    CHECK((back - tau).cwiseAbs().maxCoeff() <= tol * (S(1) + tau.norm()));
    CHECK((G::vee(G::hat(tau)) - tau).norm() == S(0));
  }
}

TEST_CASE_TEMPLATE("exp agrees with the matrix exponential of hat", G, DYNAVIG_LIE_TYPES) {
  using S = typename G::Scalar;
  for (const auto& tau : sample_tangents<G>()) {
    const auto hat_d = G::hat(tau).template cast<double>().eval();
    const auto expected = hat_d.exp().eval();
    const auto actual = G::exp(tau).matrix().template cast<double>().eval();
    CHECK((actual - expected).cwiseAbs().maxCoeff() <= 50.0 * std::numeric_limits<S>::epsilon() * (1.0 + double(tau.norm())));
  }
}

TEST_CASE_TEMPLATE("group axioms and the adjoint", G, DYNAVIG_LIE_TYPES) {
  using S = typename G::Scalar;
  const S tol = S(200) * std::numeric_limits<S>::epsilon();
  std::mt19937 rng(7);
  for (int i = 0; i < 20; ++i) {
    const G a = random_element<G>(rng), b = random_element<G>(rng), c = random_element<G>(rng);
    CHECK(((a * b) * c).matrix().isApprox((a * (b * c)).matrix(), tol));
    CHECK((a * a.inverse()).matrix().isApprox(G::identity().matrix(), tol));
    CHECK((G::identity() * a).matrix().isApprox(a.matrix(), tol));
    CHECK((a * b).matrix().isApprox(a.matrix() * b.matrix(), tol));
    const typename G::Point p = G::Point::Random();
    CHECK((a * p).isApprox(act_by_matrix(a, p), tol));
    // X Exp(tau) = Exp(Adj(X) tau) X
    const auto tau = tangent_with_angle<G>(rng, S(0.7));
    CHECK((a * G::exp(tau)).matrix().isApprox((G::exp(a.adjoint() * tau) * a).matrix(), tol));
    // Jl(tau) = Adj(Exp(tau)) Jr(tau)
    CHECK(G::left_jacobian(tau).isApprox(G::exp(tau).adjoint() * G::right_jacobian(tau), tol));
  }
}

TEST_CASE_TEMPLATE("right and left Jacobians and their inverses", G, DYNAVIG_LIE_TYPES) {
  using S = typename G::Scalar;
  using Tangent = typename G::Tangent;
  constexpr int N = G::DoF;
  const S tol = jacobian_tolerance<S>();
  for (const auto& tau : sample_tangents<G>()) {
    CAPTURE(tau.transpose());
    // Exp(tau + d) = Exp(tau) Exp(Jr d)
    const auto Jr_num = numeric_jacobian<N, N, S>([&](const Tangent& dp, const Tangent& dm) {
      return between(G::exp(Tangent(tau + dm)), G::exp(Tangent(tau + dp)));
    });
    CHECK(jacobian_error(G::right_jacobian(tau), Jr_num) <= tol);
    // Exp(tau + d) = Exp(Jl d) Exp(tau)
    const auto Jl_num = numeric_jacobian<N, N, S>([&](const Tangent& dp, const Tangent& dm) {
      return (G::exp(Tangent(tau + dp)) * G::exp(Tangent(tau + dm)).inverse()).log();
    });
    CHECK(jacobian_error(G::left_jacobian(tau), Jl_num) <= tol);
    using Jac = typename G::Jacobian;
    const S inv_tol = S(1000) * std::numeric_limits<S>::epsilon();
    CHECK((G::right_jacobian_inverse(tau) * G::right_jacobian(tau) - Jac::Identity()).cwiseAbs().maxCoeff() <= inv_tol);
    CHECK((G::left_jacobian_inverse(tau) * G::left_jacobian(tau) - Jac::Identity()).cwiseAbs().maxCoeff() <= inv_tol);
  }
}

TEST_CASE_TEMPLATE("Jacobians of exp, log, plus and minus", G, DYNAVIG_LIE_TYPES) {
  using S = typename G::Scalar;
  using Tangent = typename G::Tangent;
  using Jac = typename G::Jacobian;
  constexpr int N = G::DoF;
  const S tol = jacobian_tolerance<S>();
  std::mt19937 rng(11);
  for (const auto& tau : sample_tangents<G>()) {
    CAPTURE(tau.transpose());
    Jac J_exp, J_log;
    const G X = G::exp(tau, &J_exp);
    CHECK(jacobian_error(J_exp, G::right_jacobian(tau)) <= tol);
    X.log(&J_log);
    const auto J_log_num = numeric_jacobian<N, N, S>(
        [&](const Tangent& dp, const Tangent& dm) { return Tangent(X.plus(dp).log() - X.plus(dm).log()); });
    CHECK(jacobian_error(J_log, J_log_num) <= tol);

    const G Y = random_element<G>(rng);
    const Tangent d = tangent_with_angle<G>(rng, S(0.4));
    Jac J_plus_X, J_plus_d;
    const G Z = Y.plus(d, &J_plus_X, &J_plus_d);
    CHECK(jacobian_error(J_plus_X, numeric_jacobian<N, N, S>([&](const Tangent& dp, const Tangent& dm) {
                           return between(Y.plus(dm).plus(d), Y.plus(dp).plus(d));
                         })) <= tol);
    CHECK(jacobian_error(J_plus_d, numeric_jacobian<N, N, S>([&](const Tangent& dp, const Tangent& dm) {
                           return between(Y.plus(Tangent(d + dm)), Y.plus(Tangent(d + dp)));
                         })) <= tol);

    Jac J_minus_Z, J_minus_Y;
    Z.minus(Y, &J_minus_Z, &J_minus_Y);
    CHECK(jacobian_error(J_minus_Z, numeric_jacobian<N, N, S>([&](const Tangent& dp, const Tangent& dm) {
                           return Tangent(Z.plus(dp).minus(Y) - Z.plus(dm).minus(Y));
                         })) <= tol);
    CHECK(jacobian_error(J_minus_Y, numeric_jacobian<N, N, S>([&](const Tangent& dp, const Tangent& dm) {
                           return Tangent(Z.minus(Y.plus(dp)) - Z.minus(Y.plus(dm)));
                         })) <= tol);
  }
}

TEST_CASE_TEMPLATE("Jacobians of compose, inverse and action", G, DYNAVIG_LIE_TYPES) {
  using S = typename G::Scalar;
  using Tangent = typename G::Tangent;
  using Jac = typename G::Jacobian;
  using Point = typename G::Point;
  constexpr int N = G::DoF;
  const S tol = jacobian_tolerance<S>();
  std::mt19937 rng(13);
  for (int i = 0; i < 25; ++i) {
    const G a = random_element<G>(rng), b = random_element<G>(rng);
    Jac J_ab_a, J_ab_b, J_inv;
    a.compose(b, &J_ab_a, &J_ab_b);
    CHECK(jacobian_error(J_ab_a, numeric_jacobian<N, N, S>([&](const Tangent& dp, const Tangent& dm) {
                           return between(a.plus(dm) * b, a.plus(dp) * b);
                         })) <= tol);
    CHECK(jacobian_error(J_ab_b, numeric_jacobian<N, N, S>([&](const Tangent& dp, const Tangent& dm) {
                           return between(a * b.plus(dm), a * b.plus(dp));
                         })) <= tol);
    a.inverse(&J_inv);
    CHECK(jacobian_error(J_inv, numeric_jacobian<N, N, S>([&](const Tangent& dp, const Tangent& dm) {
                           return between(a.plus(dm).inverse(), a.plus(dp).inverse());
                         })) <= tol);

    const Point p = Point::Random() * S(3);
    Eigen::Matrix<S, 3, N> J_ap_a;
    Eigen::Matrix<S, 3, 3> J_ap_p;
    a.act(p, &J_ap_a, &J_ap_p);
    CHECK(jacobian_error(J_ap_a, numeric_jacobian<3, N, S>([&](const Tangent& dp, const Tangent& dm) {
                           return Point(a.plus(dp) * p - a.plus(dm) * p);
                         })) <= tol);
    CHECK(jacobian_error(J_ap_p, numeric_jacobian<3, 3, S>([&](const Point& dp, const Point& dm) {
                           return Point(a * Point(p + dp) - a * Point(p + dm));
                         })) <= tol);
  }
}

TEST_CASE_TEMPLATE("rotations at and next to pi", G, SO3<double>, SO3<float>) {
  using S = typename G::Scalar;
  const typename G::Tangent axis = typename G::Tangent(1, -2, 0.5).normalized();
  for (S offset : {S(0), S(1e-12), S(1e-7), S(1e-4)}) {
    const G R = G::exp(axis * (S(M_PI) - offset));
    const auto phi = R.log();
    CHECK(phi.allFinite());
    CHECK(phi.norm() <= S(M_PI) + S(4) * std::numeric_limits<S>::epsilon());
    // Log at pi is defined up to the sign of the axis; the rotation it gives back must match.
    CHECK(G::exp(phi).matrix().isApprox(R.matrix(), S(20) * std::numeric_limits<S>::epsilon()));
    CHECK(G::right_jacobian_inverse(phi).allFinite());
  }
}

TEST_CASE("Pose4 is the z-rotation subgroup of SE(3)") {
  std::mt19937 rng(5);
  for (int i = 0; i < 20; ++i) {
    const Pose4d a = random_element<Pose4d>(rng), b = random_element<Pose4d>(rng);
    CHECK((a * b).to_se3().matrix().isApprox((a.to_se3() * b.to_se3()).matrix(), 1e-12));
    CHECK(a.to_se3().so3().log().head<2>().norm() <= 1e-15);
    CHECK(std::abs(a.yaw()) <= M_PI);
  }
  // Yaw wraps: two half turns and a bit compose to a small yaw.
  const Pose4d half_turn(Eigen::Vector3d::Zero(), M_PI - 0.1);
  CHECK((half_turn * half_turn).yaw() == doctest::Approx(-0.2).epsilon(1e-12));
}
