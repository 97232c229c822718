#pragma once
// Navigation state (DESIGN §3): R = R_NB, p = p_NB, v = v_NB expressed in N, gyro bias bg, accel bias ba.
//
// Ambient layout (16 scalars, the solver's parameter block and the window files' state):
//   [p(3), q(x, y, z, w)(4), v(3), bg(3), ba(3)]        (Hamilton quaternion, scalar last)
// Tangent (15): [dp, dphi, dv, dbg, dba] with
//   plus(d) = (p + dp, R Exp(dphi), v + dv, bg + dbg, ba + dba)   (decoupled update, right perturbation)
//   a.minus(b) = [a.p - b.p, Log(b.R^T a.R), a.v - b.v, a.bg - b.bg, a.ba - b.ba], so b.plus(a.minus(b)) = a.

#include <Eigen/Core>

#include "dynavig/lie/so3.hpp"

namespace dynavig {

template <typename Scalar_>
struct NavState {
  using Scalar = Scalar_;
  static constexpr int kAmbientSize = 16;
  static constexpr int kTangentSize = 15;
  using Vector3 = Eigen::Matrix<Scalar, 3, 1>;
  using Tangent = Eigen::Matrix<Scalar, 15, 1>;

  // Offsets of the tangent blocks.
  static constexpr int kP = 0, kR = 3, kV = 6, kBg = 9, kBa = 12;

  SO3<Scalar> R;
  Vector3 p = Vector3::Zero();
  Vector3 v = Vector3::Zero();
  Vector3 bg = Vector3::Zero();
  Vector3 ba = Vector3::Zero();

  static NavState from_ambient(const Scalar* x) {
    NavState s;
    s.p = Vector3(x[0], x[1], x[2]);
    s.R = SO3<Scalar>(Eigen::Quaternion<Scalar>(x[6], x[3], x[4], x[5]));  // Eigen's ctor takes (w, x, y, z)
    s.v = Vector3(x[7], x[8], x[9]);
    s.bg = Vector3(x[10], x[11], x[12]);
    s.ba = Vector3(x[13], x[14], x[15]);
    return s;
  }

  void to_ambient(Scalar* x) const {
    const Eigen::Quaternion<Scalar>& q = R.quaternion();
    for (int i = 0; i < 3; ++i) {
      x[i] = p[i];
      x[7 + i] = v[i];
      x[10 + i] = bg[i];
      x[13 + i] = ba[i];
    }
    x[3] = q.x();
    x[4] = q.y();
    x[5] = q.z();
    x[6] = q.w();
  }

  NavState plus(const Tangent& d) const {
    NavState s;
    s.p = p + d.template segment<3>(kP);
    s.R = R.plus(d.template segment<3>(kR));
    s.v = v + d.template segment<3>(kV);
    s.bg = bg + d.template segment<3>(kBg);
    s.ba = ba + d.template segment<3>(kBa);
    return s;
  }

  // this (-) other.
  Tangent minus(const NavState& other) const {
    Tangent d;
    d.template segment<3>(kP) = p - other.p;
    d.template segment<3>(kR) = R.minus(other.R);
    d.template segment<3>(kV) = v - other.v;
    d.template segment<3>(kBg) = bg - other.bg;
    d.template segment<3>(kBa) = ba - other.ba;
    return d;
  }

  template <typename NewScalar>
  NavState<NewScalar> cast() const {
    NavState<NewScalar> s;
    s.R = R.template cast<NewScalar>();
    s.p = p.template cast<NewScalar>();
    s.v = v.template cast<NewScalar>();
    s.bg = bg.template cast<NewScalar>();
    s.ba = ba.template cast<NewScalar>();
    return s;
  }
};

using NavStated = NavState<double>;
using NavStatef = NavState<float>;

// The solver's residual concept (solver/residual.hpp) for an M-residual factor on one NavState block (ambient
// 16, row-major M x 15 tangent Jacobian), from the factor's `evaluate(const NavState&, r, J)`: the prior, GNSS,
// zero-velocity, non-holonomic and heading-position factors share it.
template <int M, typename Factor, typename Scalar>
bool evaluate_state(const Factor& factor, const Scalar* const* blocks, Scalar* residual, Scalar* const* jacobians) {
  using VectorM = Eigen::Matrix<Scalar, M, 1>;
  using MatrixM = Eigen::Matrix<Scalar, M, 15>;
  using RowMatrixM = Eigen::Matrix<Scalar, M, 15, Eigen::RowMajor>;
  const NavState<Scalar> x = NavState<Scalar>::from_ambient(blocks[0]);
  const bool want = jacobians && jacobians[0];
  VectorM r;
  MatrixM J;
  if (!factor.evaluate(x, &r, want ? &J : nullptr)) return false;
  // Named maps: `Eigen::Map<V>(residual) = r;` would parse as a declaration of a variable `residual`.
  Eigen::Map<VectorM> r_out(residual);
  r_out = r;
  if (want) {
    Eigen::Map<RowMatrixM> J_out(jacobians[0]);
    J_out = J;
  }
  return true;
}

// The solver's residual concept (solver/residual.hpp) for a 15-residual factor between two NavState blocks
// (ambient 16, row-major 15 x 15 tangent Jacobians), from the factor's
// `evaluate(const NavState&, const NavState&, r, J_i, J_j)`: the IMU and constant-velocity factors share it.
template <typename Factor, typename Scalar>
bool evaluate_state_pair(const Factor& factor, const Scalar* const* blocks, Scalar* residual, Scalar* const* jacobians) {
  using Vector15 = Eigen::Matrix<Scalar, 15, 1>;
  using Matrix15 = Eigen::Matrix<Scalar, 15, 15>;
  using RowMatrix15 = Eigen::Matrix<Scalar, 15, 15, Eigen::RowMajor>;
  const NavState<Scalar> si = NavState<Scalar>::from_ambient(blocks[0]);
  const NavState<Scalar> sj = NavState<Scalar>::from_ambient(blocks[1]);
  const bool want_i = jacobians && jacobians[0], want_j = jacobians && jacobians[1];
  Vector15 r;
  Matrix15 Ji, Jj;
  if (!factor.evaluate(si, sj, &r, want_i ? &Ji : nullptr, want_j ? &Jj : nullptr)) return false;
  // Named maps: `Eigen::Map<V>(residual) = r;` would parse as a declaration of a variable `residual`.
  Eigen::Map<Vector15> r_out(residual);
  r_out = r;
  if (want_i) {
    Eigen::Map<RowMatrix15> J_out(jacobians[0]);
    J_out = Ji;
  }
  if (want_j) {
    Eigen::Map<RowMatrix15> J_out(jacobians[1]);
    J_out = Jj;
  }
  return true;
}

}  // namespace dynavig
