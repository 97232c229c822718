#pragma once
// Manifolds of parameter blocks (DESIGN §5). A manifold type M provides
//   static constexpr int kAmbient, kTangent;
//   template <typename T> static void plus(const T* x, const T* delta, T* x_plus);   // x (+) delta
//   template <typename T> static void minus(const T* y, const T* x, T* delta);       // y (-) x
// with y = x (+) (y (-) x). The solver stores plus / minus as plain function pointers per block, so blocks
// of any manifold share one problem; the templated forms also serve the jet (autodiff) wrapper.

#include "dynavig/lie/so3.hpp"

namespace dynavig::solver {

template <int N>
struct Euclidean {
  static constexpr int kAmbient = N;
  static constexpr int kTangent = N;
  template <typename T>
  static void plus(const T* x, const T* delta, T* x_plus) {
    for (int i = 0; i < N; ++i) x_plus[i] = x[i] + delta[i];
  }
  template <typename T>
  static void minus(const T* y, const T* x, T* delta) {
    for (int i = 0; i < N; ++i) delta[i] = y[i] - x[i];
  }
};

// Unit quaternion (x, y, z, w) with right perturbation q (x) Exp(dphi).
struct QuaternionManifold {
  static constexpr int kAmbient = 4;
  static constexpr int kTangent = 3;
  template <typename T>
  static void plus(const T* x, const T* delta, T* x_plus) {
    const SO3<T> R(Eigen::Quaternion<T>(x[3], x[0], x[1], x[2]));
    const SO3<T> out = R * SO3<T>::exp(Eigen::Map<const Eigen::Matrix<T, 3, 1>>(delta));
    Eigen::Map<Eigen::Matrix<T, 4, 1>> q_out(x_plus);
    q_out = out.quaternion().coeffs();
  }
  template <typename T>
  static void minus(const T* y, const T* x, T* delta) {
    const SO3<T> Ry(Eigen::Quaternion<T>(y[3], y[0], y[1], y[2]));
    const SO3<T> Rx(Eigen::Quaternion<T>(x[3], x[0], x[1], x[2]));
    Eigen::Map<Eigen::Matrix<T, 3, 1>> d(delta);
    d = Ry.minus(Rx);
  }
};

// Pose (p, q(x, y, z, w)): 7 ambient, tangent [dp, dphi] with the decoupled update p + dp, R Exp(dphi)
// (DESIGN §3). It is the leading part of the navigation state, whose ambient layout
// [p, q, v, bg, ba] is a pose block followed by a Euclidean<9> speed-bias block.
struct PoseManifold {
  static constexpr int kAmbient = 7;
  static constexpr int kTangent = 6;
  template <typename T>
  static void plus(const T* x, const T* delta, T* x_plus) {
    Euclidean<3>::plus(x, delta, x_plus);
    QuaternionManifold::plus(x + 3, delta + 3, x_plus + 3);
  }
  template <typename T>
  static void minus(const T* y, const T* x, T* delta) {
    Euclidean<3>::minus(y, x, delta);
    QuaternionManifold::minus(y + 3, x + 3, delta + 3);
  }
};

}  // namespace dynavig::solver
