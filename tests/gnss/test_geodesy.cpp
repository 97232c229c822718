// WGS-84 geodesy: published reference conversions, round trips everywhere on Earth (poles and
// antimeridian included), the ENU frame's axes.
#include <doctest/doctest.h>

#include <Eigen/LU>

#include <cmath>
#include <vector>

#include "dynavig/gnss/geodesy.hpp"

using namespace dynavig::gnss;

namespace {
constexpr double kDeg = M_PI / 180.0;
Geodetic deg(double lat, double lon, double alt) { return Geodetic{lat * kDeg, lon * kDeg, alt}; }
}  // namespace

// References: GeographicLib CartConvert(1) examples (https://geographiclib.sourceforge.io/C++/doc/CartConvert.1.html)
// and GeographicLib's example-Geocentric.cpp (Mt Everest), both printed to 0.01 m, so the tolerance is the
// half-unit of the last printed digit, 0.005 m (plus 1e-6 m of double rounding at 6.4e6 m).
TEST_CASE("geodetic_to_ecef matches published GeographicLib conversions") {
  const double tol = 0.005 + 1e-6;
  const Eigen::Vector3d a = geodetic_to_ecef(deg(33.3, 44.4, 6000));
  CHECK(std::abs(a.x() - 3816209.60) <= tol);
  CHECK(std::abs(a.y() - 3737108.55) <= tol);
  CHECK(std::abs(a.z() - 3485109.57) <= tol);
  const Eigen::Vector3d e = geodetic_to_ecef(deg(27.99, 86.93, 8820));
  CHECK(std::abs(e.x() - 302271.43) <= tol);
  CHECK(std::abs(e.y() - 5635928.37) <= tol);
  CHECK(std::abs(e.z() - 2979666.13) <= tol);
  // Exact by construction: equator/prime meridian -> (a, 0, 0); north pole -> (0, 0, b).
  const Eigen::Vector3d eq = geodetic_to_ecef(deg(0, 0, 0));
  CHECK(std::abs(eq.x() - 6378137.0) < 1e-9);
  const Eigen::Vector3d np = geodetic_to_ecef(deg(90, 0, 0));
  CHECK(std::abs(np.z() - 6356752.314245) < 1e-6);
  CHECK(std::abs(np.x()) < 1e-6);
}

TEST_CASE("ecef_to_geodetic and the local tangent plane match published GeographicLib conversions") {
  // (CartConvert's third example, -r 30000 30000 0, lies 42 km from the Earth's centre, inside the evolute of
  // the ellipsoid where the geodetic latitude is not unique; it is outside this header's domain, see geodesy.hpp.)
  // CartConvert -l 33 44 20: 33.3 44.4 6000 -> ENU 37288.97 33374.29 5783.64.
  const LocalTangentPlane ltp(deg(33, 44, 20));
  const Eigen::Vector3d enu = ltp.enu_from_geodetic(deg(33.3, 44.4, 6000));
  // The page's three numbers are consistent with truncation (not rounding) to 0.01 m: the closed forms,
  // recomputed independently in Python, give 37288.9732, 33374.2949, 5783.6466. So each value must lie in
  // [published, published + 0.01).
  CHECK(enu.x() - 37288.97 >= -1e-6);
  CHECK(enu.x() - 37288.97 < 0.01);
  CHECK(enu.y() - 33374.29 >= -1e-6);
  CHECK(enu.y() - 33374.29 < 0.01);
  CHECK(enu.z() - 5783.64 >= -1e-6);
  CHECK(enu.z() - 5783.64 < 0.01);
  const Geodetic back = ecef_to_geodetic(Eigen::Vector3d(3816209.60, 3737108.55, 3485109.57));
  CHECK(std::abs(back.lat / kDeg - 33.3) < 1e-7);  // 0.005 m of input rounding is < 1e-7 deg
  CHECK(std::abs(back.lon / kDeg - 44.4) < 1e-7);
  CHECK(std::abs(back.alt - 6000) < 0.01);
}

// Round trips: the issue asks for < 1 mm anywhere on Earth. Double rounding at |x| ~ 6.4e6 m is
// ~1e-9 m per operation, so 1 mm leaves six orders of margin; we check the ECEF distance (well defined at the
// poles where longitude is not) and the altitude and the latitude arc separately.
TEST_CASE("geodetic <-> ECEF <-> ENU round trips below 1 mm everywhere, poles and antimeridian included") {
  std::vector<double> lats = {-90, -89.9999999, -89.5, -60, -33.3, -1e-9, 0, 1e-9, 12.5, 49.011, 75, 89.9999, 90};
  std::vector<double> lons = {-180, -179.9999999, -120, -0.5, 0, 8.4, 90, 179.9999999, 180};
  std::vector<double> alts = {-500, 0, 115, 8848, 4e5, 2.02e7};
  double worst_ecef = 0, worst_alt = 0, worst_lat_arc = 0, worst_enu = 0;
  for (double lat : lats)
    for (double lon : lons)
      for (double alt : alts) {
        const Geodetic g = deg(lat, lon, alt);
        const Eigen::Vector3d x = geodetic_to_ecef(g);
        const Geodetic r = ecef_to_geodetic(x);
        worst_ecef = std::max(worst_ecef, (geodetic_to_ecef(r) - x).norm());
        worst_alt = std::max(worst_alt, std::abs(r.alt - g.alt));
        worst_lat_arc = std::max(worst_lat_arc, std::abs(r.lat - g.lat) * 6378137.0);
        // ENU around this point and a point 2 km away (crossing the antimeridian / the pole when near it).
        const LocalTangentPlane ltp(g);
        const Eigen::Vector3d p(1500.0, -1300.0, 25.0);
        const Eigen::Vector3d back = ltp.enu_from_geodetic(ltp.geodetic_from_enu(p));
        worst_enu = std::max(worst_enu, (back - p).norm());
      }
  MESSAGE("round trip worst: ecef " << worst_ecef << " m, alt " << worst_alt << " m, lat arc " << worst_lat_arc
                                    << " m, enu " << worst_enu << " m");
  CHECK(worst_ecef < 1e-3);
  CHECK(worst_alt < 1e-3);
  CHECK(worst_lat_arc < 1e-3);
  CHECK(worst_enu < 1e-3);
}

TEST_CASE("ENU axes: orthonormal, up along the ellipsoid normal, east along increasing longitude") {
  for (double lat : {-90.0, -45.0, 0.0, 49.0, 90.0}) {
    for (double lon : {-180.0, 0.0, 8.4, 180.0}) {
      const LocalTangentPlane ltp(deg(lat, lon, 100));
      const Eigen::Matrix3d R = ltp.R_ecef_enu();
      CHECK((R.transpose() * R - Eigen::Matrix3d::Identity()).norm() < 1e-14);
      CHECK(std::abs(R.determinant() - 1.0) < 1e-14);
      // Up: a 1 m altitude change moves the point by (0, 0, 1) in ENU.
      const Eigen::Vector3d up = ltp.enu_from_geodetic(deg(lat, lon, 101));
      CHECK((up - Eigen::Vector3d(0, 0, 1)).norm() < 1e-6);
      if (std::abs(lat) < 89) {
        const Eigen::Vector3d east = ltp.enu_from_geodetic(deg(lat, lon + 1e-5, 100));
        CHECK(east.x() > 0);
        CHECK(std::abs(east.y()) < 1e-3 * east.x() + 1e-6);
        const Eigen::Vector3d north = ltp.enu_from_geodetic(deg(lat + 1e-5, lon, 100));
        CHECK(north.y() > 0);
        CHECK(std::abs(north.x()) < 1e-6);
      }
    }
  }
}

TEST_CASE("geodesy compiles and runs in float (resolution ~0.5 m at ECEF scale)") {
  const GeodeticT<float> g{float(49.0 * kDeg), float(8.4 * kDeg), 115.0f};
  const Eigen::Vector3f x = geodetic_to_ecef(g);
  const GeodeticT<float> r = ecef_to_geodetic(x);
  // float eps 6e-8 at 6.4e6 m is 0.38 m per rounding; a few roundings stay below 4 m.
  CHECK(std::abs(r.alt - g.alt) < 4.0f);
  const LocalTangentPlaneT<float> ltp(g);
  CHECK(ltp.enu_from_ecef(ltp.ecef_from_enu(Eigen::Vector3f(10, 20, 3))).norm() < 1e3f);
}
