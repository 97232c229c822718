#pragma once
// Forward-mode automatic differentiation: Jet<T, N> = a + v . eps with eps_i eps_j = 0 (dual numbers with
// N infinitesimal parts), in the manner of Ceres' jet.h. Enough of <cmath> and Eigen's NumTraits for the
// Lie groups and the project's residuals to run on jets.

#include <Eigen/Core>

#include <cmath>
#include <limits>

#include "dynavig/lie/common.hpp"

namespace dynavig::solver {

template <typename T, int N>
struct Jet {
  T a;
  Eigen::Matrix<T, N, 1> v;

  Jet() : a(0), v(Eigen::Matrix<T, N, 1>::Zero()) {}
  Jet(T value) : a(value), v(Eigen::Matrix<T, N, 1>::Zero()) {}  // NOLINT: implicit, as a scalar constant
  // The i-th independent variable with value `value`.
  Jet(T value, int i) : a(value), v(Eigen::Matrix<T, N, 1>::Zero()) { v(i) = T(1); }
  template <typename Derived>
  Jet(T value, const Eigen::MatrixBase<Derived>& dv) : a(value), v(dv) {}

  Jet& operator+=(const Jet& o) { a += o.a, v += o.v; return *this; }
  Jet& operator-=(const Jet& o) { a -= o.a, v -= o.v; return *this; }
  Jet& operator*=(const Jet& o) { *this = *this * o; return *this; }
  Jet& operator/=(const Jet& o) { *this = *this / o; return *this; }
};

template <typename T, int N> Jet<T, N> operator+(const Jet<T, N>& x) { return x; }
template <typename T, int N> Jet<T, N> operator-(const Jet<T, N>& x) { return Jet<T, N>(-x.a, -x.v); }
template <typename T, int N> Jet<T, N> operator+(const Jet<T, N>& x, const Jet<T, N>& y) { return Jet<T, N>(x.a + y.a, x.v + y.v); }
template <typename T, int N> Jet<T, N> operator-(const Jet<T, N>& x, const Jet<T, N>& y) { return Jet<T, N>(x.a - y.a, x.v - y.v); }
template <typename T, int N> Jet<T, N> operator*(const Jet<T, N>& x, const Jet<T, N>& y) {
  return Jet<T, N>(x.a * y.a, x.a * y.v + y.a * x.v);
}
template <typename T, int N> Jet<T, N> operator/(const Jet<T, N>& x, const Jet<T, N>& y) {
  const T inv = T(1) / y.a;
  const T q = x.a * inv;
  return Jet<T, N>(q, (x.v - q * y.v) * inv);
}
template <typename T, int N> Jet<T, N> operator+(const Jet<T, N>& x, T s) { return Jet<T, N>(x.a + s, x.v); }
template <typename T, int N> Jet<T, N> operator+(T s, const Jet<T, N>& x) { return Jet<T, N>(x.a + s, x.v); }
template <typename T, int N> Jet<T, N> operator-(const Jet<T, N>& x, T s) { return Jet<T, N>(x.a - s, x.v); }
template <typename T, int N> Jet<T, N> operator-(T s, const Jet<T, N>& x) { return Jet<T, N>(s - x.a, -x.v); }
template <typename T, int N> Jet<T, N> operator*(const Jet<T, N>& x, T s) { return Jet<T, N>(x.a * s, x.v * s); }
template <typename T, int N> Jet<T, N> operator*(T s, const Jet<T, N>& x) { return Jet<T, N>(x.a * s, x.v * s); }
template <typename T, int N> Jet<T, N> operator/(const Jet<T, N>& x, T s) { return Jet<T, N>(x.a / s, x.v / s); }
template <typename T, int N> Jet<T, N> operator/(T s, const Jet<T, N>& x) {
  const T inv = T(1) / x.a;
  return Jet<T, N>(s * inv, -s * inv * inv * x.v);
}

#define DYNAVIG_JET_COMPARE(op)                                                                        \
  template <typename T, int N> bool operator op(const Jet<T, N>& x, const Jet<T, N>& y) { return x.a op y.a; } \
  template <typename T, int N> bool operator op(const Jet<T, N>& x, T s) { return x.a op s; }                 \
  template <typename T, int N> bool operator op(T s, const Jet<T, N>& x) { return s op x.a; }
DYNAVIG_JET_COMPARE(<)
DYNAVIG_JET_COMPARE(<=)
DYNAVIG_JET_COMPARE(>)
DYNAVIG_JET_COMPARE(>=)
DYNAVIG_JET_COMPARE(==)
DYNAVIG_JET_COMPARE(!=)
#undef DYNAVIG_JET_COMPARE

// Elementary functions (found by argument-dependent lookup next to `using std::sqrt` etc.).
template <typename T, int N> Jet<T, N> sqrt(const Jet<T, N>& x) {
  const T s = std::sqrt(x.a);
  return Jet<T, N>(s, x.v / (T(2) * s));
}
template <typename T, int N> Jet<T, N> sin(const Jet<T, N>& x) { return Jet<T, N>(std::sin(x.a), std::cos(x.a) * x.v); }
template <typename T, int N> Jet<T, N> cos(const Jet<T, N>& x) { return Jet<T, N>(std::cos(x.a), -std::sin(x.a) * x.v); }
template <typename T, int N> Jet<T, N> tan(const Jet<T, N>& x) {
  const T t = std::tan(x.a);
  return Jet<T, N>(t, (T(1) + t * t) * x.v);
}
template <typename T, int N> Jet<T, N> exp(const Jet<T, N>& x) {
  const T e = std::exp(x.a);
  return Jet<T, N>(e, e * x.v);
}
template <typename T, int N> Jet<T, N> log(const Jet<T, N>& x) { return Jet<T, N>(std::log(x.a), x.v / x.a); }
template <typename T, int N> Jet<T, N> abs(const Jet<T, N>& x) { return x.a < T(0) ? -x : x; }
template <typename T, int N> Jet<T, N> atan2(const Jet<T, N>& y, const Jet<T, N>& x) {
  const T r2 = x.a * x.a + y.a * y.a;
  return Jet<T, N>(std::atan2(y.a, x.a), (x.a * y.v - y.a * x.v) / r2);
}
template <typename T, int N> Jet<T, N> asin(const Jet<T, N>& x) {
  return Jet<T, N>(std::asin(x.a), x.v / std::sqrt(T(1) - x.a * x.a));
}
template <typename T, int N> Jet<T, N> acos(const Jet<T, N>& x) {
  return Jet<T, N>(std::acos(x.a), -x.v / std::sqrt(T(1) - x.a * x.a));
}
template <typename T, int N> Jet<T, N> atan(const Jet<T, N>& x) { return Jet<T, N>(std::atan(x.a), x.v / (T(1) + x.a * x.a)); }
template <typename T, int N> Jet<T, N> pow(const Jet<T, N>& x, T p) {
  const T xp = std::pow(x.a, p - T(1));
  return Jet<T, N>(xp * x.a, p * xp * x.v);
}
template <typename T, int N> bool isfinite(const Jet<T, N>& x) { return std::isfinite(x.a) && x.v.allFinite(); }
template <typename T, int N> bool isnan(const Jet<T, N>& x) { return std::isnan(x.a) || x.v.hasNaN(); }

}  // namespace dynavig::solver

template <typename T, int N>
struct dynavig::lie_detail::BaseScalar<dynavig::solver::Jet<T, N>> {
  using type = T;
};

namespace std {
template <typename T, int N>
struct numeric_limits<dynavig::solver::Jet<T, N>> : numeric_limits<T> {
  static dynavig::solver::Jet<T, N> epsilon() { return numeric_limits<T>::epsilon(); }
  static dynavig::solver::Jet<T, N> min() { return numeric_limits<T>::min(); }
  static dynavig::solver::Jet<T, N> max() { return numeric_limits<T>::max(); }
  static dynavig::solver::Jet<T, N> quiet_NaN() { return numeric_limits<T>::quiet_NaN(); }
  static dynavig::solver::Jet<T, N> infinity() { return numeric_limits<T>::infinity(); }
};
}  // namespace std

namespace Eigen {
template <typename T, int N>
struct NumTraits<dynavig::solver::Jet<T, N>> : GenericNumTraits<dynavig::solver::Jet<T, N>> {
  using Real = dynavig::solver::Jet<T, N>;
  using NonInteger = dynavig::solver::Jet<T, N>;
  using Nested = dynavig::solver::Jet<T, N>;
  using Literal = dynavig::solver::Jet<T, N>;
  enum { IsComplex = 0, IsInteger = 0, IsSigned = 1, RequireInitialization = 1, ReadCost = 1, AddCost = 1, MulCost = 3 };
  static inline Real epsilon() { return Real(std::numeric_limits<T>::epsilon()); }
  static inline Real dummy_precision() { return Real(T(1e-12)); }
  static inline Real highest() { return Real(std::numeric_limits<T>::max()); }
  static inline Real lowest() { return Real(-std::numeric_limits<T>::max()); }
  static inline int digits10() { return NumTraits<T>::digits10(); }
};
template <typename T, int N, typename BinaryOp>
struct ScalarBinaryOpTraits<dynavig::solver::Jet<T, N>, T, BinaryOp> {
  using ReturnType = dynavig::solver::Jet<T, N>;
};
template <typename T, int N, typename BinaryOp>
struct ScalarBinaryOpTraits<T, dynavig::solver::Jet<T, N>, BinaryOp> {
  using ReturnType = dynavig::solver::Jet<T, N>;
};
}  // namespace Eigen
