// The Snavely (BAL) camera residual: the model against a direct evaluation with Eigen's AngleAxis, and
// both analytic Jacobians against central differences (tests/support/numeric_diff.hpp), in float and
// double, for ordinary rotations, a near-pi rotation and the small-angle branch.
#include <doctest/doctest.h>

#include <Eigen/Geometry>

#include "dynavig/camera/snavely.hpp"
#include "support/numeric_diff.hpp"

using dynavig::camera::SnavelyReprojection;
using dynavig::camera::angle_axis_to_rotation;

namespace {

template <typename Scalar>
using Camera = Eigen::Matrix<Scalar, 9, 1>;

// Cameras like BAL's (the camera looks down -z, so points sit at negative P_z): rotation angles from 0
// to near pi, focal about 500 px, mild radial distortion.
template <typename Scalar>
Camera<Scalar> camera_case(int k) {
  Camera<Scalar> c;
  switch (k) {
    case 0: c << Scalar(0.01), Scalar(-0.02), Scalar(0.015), Scalar(0.1), Scalar(-0.2), Scalar(-3.0), Scalar(500), Scalar(-0.1), Scalar(0.05); break;
    case 1: c << Scalar(0.4), Scalar(-0.9), Scalar(1.2), Scalar(0.3), Scalar(0.1), Scalar(-2.5), Scalar(420), Scalar(0.02), Scalar(-0.01); break;
    case 2: c << Scalar(2.0), Scalar(1.8), Scalar(-1.1), Scalar(-0.2), Scalar(0.4), Scalar(-4.0), Scalar(610), Scalar(-0.3), Scalar(0.2); break;
    default: c << Scalar(1e-5), Scalar(2e-5), Scalar(-1e-5), Scalar(0.0), Scalar(0.1), Scalar(-3.5), Scalar(480), Scalar(0.01), Scalar(0.0); break;
  }
  return c;
}

template <typename Scalar>
Eigen::Matrix<Scalar, 3, 1> point_for(const Camera<Scalar>& c) {
  // A point 3 units in front of the camera (P_z = -3), off the axis, expressed in the world.
  const Eigen::Matrix<Scalar, 3, 1> w = c.template head<3>();
  Eigen::Matrix<Scalar, 3, 3> R;
  angle_axis_to_rotation<Scalar>(w, &R);
  const Eigen::Matrix<Scalar, 3, 1> P(Scalar(0.4), Scalar(-0.3), Scalar(-3.0));
  return R.transpose() * (P - c.template segment<3>(3));
}

template <typename Scalar>
Eigen::Matrix<Scalar, 2, 1> residual_of(const SnavelyReprojection<Scalar>& r, const Camera<Scalar>& c,
                                        const Eigen::Matrix<Scalar, 3, 1>& X) {
  const Scalar* blocks[2] = {c.data(), X.data()};
  Eigen::Matrix<Scalar, 2, 1> out;
  REQUIRE(r.evaluate(blocks, out.data(), nullptr));
  return out;
}

template <typename Scalar>
void check_jacobians() {
  using Vector3 = Eigen::Matrix<Scalar, 3, 1>;
  for (int k = 0; k < 4; ++k) {
    CAPTURE(k);
    const Camera<Scalar> c = camera_case<Scalar>(k);
    const Vector3 X = point_for(c);
    const SnavelyReprojection<Scalar> r(Scalar(12.5), Scalar(-7.25));
    Eigen::Matrix<Scalar, 2, 9, Eigen::RowMajor> Jc;
    Eigen::Matrix<Scalar, 2, 3, Eigen::RowMajor> Jp;
    Scalar* jacobians[2] = {Jc.data(), Jp.data()};
    const Scalar* blocks[2] = {c.data(), X.data()};
    Eigen::Matrix<Scalar, 2, 1> res;
    REQUIRE(r.evaluate(blocks, res.data(), jacobians));
    CHECK((res - residual_of(r, c, X)).norm() == Scalar(0));

    // Unit scale, as numeric_diff.hpp's bound assumes: residuals in units of f, and the focal length's
    // column differentiated with a step relative to f (an absolute step would be lost in f's rounding).
    const Scalar scale = Scalar(1) / c(6);
    const Scalar h = dynavig::test::diff_step<Scalar>();
    Eigen::Matrix<Scalar, 2, 9> numeric_c, analytic_c = scale * Jc;
    for (int i = 0; i < 9; ++i) {
      const Scalar step = i == 6 ? h * c(6) : h;
      Camera<Scalar> cp = c, cm = c;
      cp(i) += step;
      cm(i) -= step;
      numeric_c.col(i) = scale * (residual_of(r, cp, X) - residual_of(r, cm, X)) / (cp(i) - cm(i));
    }
    analytic_c.col(6) *= c(6);  // d(u/f)/d(f/f0): unit scale
    numeric_c.col(6) *= c(6);
    const auto num_p = dynavig::test::numeric_jacobian<2, 3, Scalar>([&](const Vector3& dp, const Vector3& dm) {
      return Eigen::Matrix<Scalar, 2, 1>(scale * (residual_of(r, c, Vector3(X + dp)) - residual_of(r, c, Vector3(X + dm))));
    });
    CHECK(dynavig::test::jacobian_error(analytic_c, numeric_c) < dynavig::test::jacobian_tolerance<Scalar>());
    CHECK(dynavig::test::jacobian_error(Eigen::Matrix<Scalar, 2, 3>(scale * Jp), num_p) <
          dynavig::test::jacobian_tolerance<Scalar>());
  }
}

}  // namespace

TEST_CASE("Snavely model: Rodrigues rotation matches Eigen's AngleAxis, prediction by hand") {
  for (int k = 0; k < 4; ++k) {
    const Camera<double> c = camera_case<double>(k);
    const Eigen::Vector3d w = c.head<3>();
    Eigen::Matrix3d R;
    angle_axis_to_rotation<double>(w, &R);
    const Eigen::Matrix3d R_eigen = Eigen::AngleAxisd(w.norm(), w.normalized()).toRotationMatrix();
    CHECK((R - R_eigen).cwiseAbs().maxCoeff() < 1e-9);

    const Eigen::Vector3d X(0.3, -1.2, 2.0);
    const Eigen::Vector3d P = R_eigen * X + c.segment<3>(3);
    const Eigen::Vector2d p = -P.head<2>() / P.z();
    const double d = 1 + c(7) * p.squaredNorm() + c(8) * p.squaredNorm() * p.squaredNorm();
    const Eigen::Vector2d expected = c(6) * d * p - Eigen::Vector2d(1.0, 2.0);
    const SnavelyReprojection<double> r(1.0, 2.0);
    CHECK((residual_of(r, c, X) - expected).norm() < 1e-9);
  }
}

TEST_CASE("Snavely model: a point at P_z = 0 has no projection") {
  Camera<double> c = Camera<double>::Zero();
  c(6) = 500;
  const Eigen::Vector3d X(1.0, 2.0, 0.0);
  const double* blocks[2] = {c.data(), X.data()};
  Eigen::Vector2d res;
  CHECK_FALSE(SnavelyReprojection<double>(0.0, 0.0).evaluate(blocks, res.data(), nullptr));
}

TEST_CASE_TEMPLATE("Snavely residual: analytic Jacobians match central differences", Scalar, float, double) {
  check_jacobians<Scalar>();
}
