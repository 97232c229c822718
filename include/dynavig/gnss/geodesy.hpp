#pragma once
// WGS-84 geodesy: geodetic (lat, lon, alt) <-> ECEF <-> local ENU tangent plane (DESIGN §3: N = ENU).
//
// Ellipsoid (NIMA TR8350.2, 3rd ed., table 3.1): a = 6378137 m, 1/f = 298.257223563,
// e^2 = f (2 - f), b = a (1 - f), e'^2 = e^2 / (1 - e^2).
//
// geodetic -> ECEF (TR8350.2 eq. 4-14):  N(lat) = a / sqrt(1 - e^2 sin^2 lat),
//   x = (N + h) cos lat cos lon,  y = (N + h) cos lat sin lon,  z = (N (1 - e^2) + h) sin lat.
// ECEF -> geodetic: Bowring's iteration on the parametric (reduced) latitude beta
//   (Bowring 1976, "Transformation from spatial to geographical coordinates", Survey Review 23):
//   tan beta = (1 - f) tan lat,  tan lat = (z + e'^2 b sin^3 beta) / (p - e^2 a cos^3 beta),  p = |(x, y)|.
//   Starting from beta0 = atan2(z, (1 - f) p), one step is accurate to ~1e-10 rad for |h| < 10 km, two
//   to the double rounding floor; three are taken so that |h| up to GNSS-orbit heights also converges.
//   Domain: points farther than ~43 km (e^2 a) from the Earth's centre, i.e. anything near the surface or
//   above it; inside the ellipsoid's evolute the geodetic latitude is not unique.
//   Height h = p cos lat + z sin lat - a sqrt(1 - e^2 sin^2 lat), which has no 1/cos lat and so stays
//   exact at the poles (Jekeli, "Geometric Reference Systems in Geodesy", 2006, eq. 2.99 rearranged).
// ENU (Hofmann-Wellenhof et al., "GNSS", 2008, eq. 10.12): with origin (lat0, lon0),
//   R_ecef_enu = [e n u] columns, e = (-sin lon0, cos lon0, 0), n = (-sin lat0 cos lon0,
//   -sin lat0 sin lon0, cos lat0), u = (cos lat0 cos lon0, cos lat0 sin lon0, sin lat0),
//   P_enu = R_ecef_enu^T (P_ecef - O_ecef).
//
// Everything is Scalar-templated; the double names required by the rest of the project are
// `Geodetic`, `LocalTangentPlane`, `geodetic_to_ecef`, `ecef_to_geodetic`. In float the ECEF coordinates
// (~6.4e6 m) carry only ~0.5 m of resolution: use double for geodesy, float at most for ENU offsets.
// No exceptions, no allocation: safe for the firmware profile.

#include <Eigen/Core>

#include <cmath>

namespace dynavig::gnss {

struct Wgs84 {
  static constexpr double a = 6378137.0;
  static constexpr double f = 1.0 / 298.257223563;
  static constexpr double b = a * (1.0 - f);
  static constexpr double e2 = f * (2.0 - f);
  static constexpr double ep2 = e2 / (1.0 - e2);
};

// Latitude and longitude in radians, altitude above the ellipsoid in metres.
template <typename Scalar>
struct GeodeticT {
  Scalar lat = Scalar(0);
  Scalar lon = Scalar(0);
  Scalar alt = Scalar(0);
};
using Geodetic = GeodeticT<double>;

template <typename Scalar>
Eigen::Matrix<Scalar, 3, 1> geodetic_to_ecef(const GeodeticT<Scalar>& g) {
  using std::cos;
  using std::sin;
  using std::sqrt;
  using W = Wgs84;
  const Scalar sl = sin(g.lat), cl = cos(g.lat);
  const Scalar N = Scalar(W::a) / sqrt(Scalar(1) - Scalar(W::e2) * sl * sl);
  return Eigen::Matrix<Scalar, 3, 1>((N + g.alt) * cl * cos(g.lon), (N + g.alt) * cl * sin(g.lon),
                                     (N * (Scalar(1) - Scalar(W::e2)) + g.alt) * sl);
}

template <typename Scalar>
GeodeticT<Scalar> ecef_to_geodetic(const Eigen::Matrix<Scalar, 3, 1>& x) {
  using std::atan2;
  using std::cos;
  using std::sin;
  using std::sqrt;
  using W = Wgs84;
  const Scalar a = Scalar(W::a), b = Scalar(W::b), e2 = Scalar(W::e2), ep2 = Scalar(W::ep2);
  const Scalar one_minus_f = Scalar(1) - Scalar(W::f);
  const Scalar p = sqrt(x.x() * x.x() + x.y() * x.y());
  GeodeticT<Scalar> g;
  // atan2(0, 0) = 0: on the polar axis the longitude is arbitrary and 0 is returned.
  g.lon = atan2(x.y(), x.x());
  Scalar beta = atan2(x.z(), one_minus_f * p);
  Scalar lat = beta;
  for (int it = 0; it < 3; ++it) {
    const Scalar sb = sin(beta), cb = cos(beta);
    lat = atan2(x.z() + ep2 * b * sb * sb * sb, p - e2 * a * cb * cb * cb);
    beta = atan2(one_minus_f * sin(lat), cos(lat));
  }
  g.lat = lat;
  const Scalar sl = sin(lat), cl = cos(lat);
  g.alt = p * cl + x.z() * sl - a * sqrt(Scalar(1) - e2 * sl * sl);
  return g;
}

// Rotation whose columns are the east, north and up axes at (lat, lon), in ECEF: P_ecef = R P_enu.
template <typename Scalar>
Eigen::Matrix<Scalar, 3, 3> rotation_ecef_enu(const Scalar& lat, const Scalar& lon) {
  using std::cos;
  using std::sin;
  const Scalar sl = sin(lat), cl = cos(lat), so = sin(lon), co = cos(lon);
  Eigen::Matrix<Scalar, 3, 3> R;
  R << -so, -sl * co, cl * co,  //
      co, -sl * so, cl * so,    //
      Scalar(0), cl, sl;
  return R;
}

// A local east-north-up frame N with its origin at a caller-chosen geodetic point.
template <typename Scalar>
class LocalTangentPlaneT {
 public:
  using Vector3 = Eigen::Matrix<Scalar, 3, 1>;
  using Matrix3 = Eigen::Matrix<Scalar, 3, 3>;

  explicit LocalTangentPlaneT(const GeodeticT<Scalar>& origin)
      : origin_(origin), origin_ecef_(geodetic_to_ecef(origin)), R_ecef_enu_(rotation_ecef_enu(origin.lat, origin.lon)) {}

  Vector3 enu_from_ecef(const Vector3& p_ecef) const { return R_ecef_enu_.transpose() * (p_ecef - origin_ecef_); }
  Vector3 ecef_from_enu(const Vector3& p_enu) const { return R_ecef_enu_ * p_enu + origin_ecef_; }
  Vector3 enu_from_geodetic(const GeodeticT<Scalar>& g) const { return enu_from_ecef(geodetic_to_ecef(g)); }
  GeodeticT<Scalar> geodetic_from_enu(const Vector3& p_enu) const { return ecef_to_geodetic(ecef_from_enu(p_enu)); }

  // Columns: the east, north, up axes of this plane in ECEF.
  Matrix3 R_ecef_enu() const { return R_ecef_enu_; }
  const GeodeticT<Scalar>& origin() const { return origin_; }
  const Vector3& origin_ecef() const { return origin_ecef_; }

 private:
  GeodeticT<Scalar> origin_;
  Vector3 origin_ecef_;
  Matrix3 R_ecef_enu_;
};
using LocalTangentPlane = LocalTangentPlaneT<double>;

}  // namespace dynavig::gnss
