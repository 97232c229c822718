// The road model under objects (object/road_surface.hpp): exact on a tilted plane, within its deviation over
// dynavig-sim's hill, and bad samples ignored.
#include <doctest/doctest.h>

#include <cmath>
#include <limits>
#include <type_traits>

#include "dynavig/object/road_surface.hpp"
#include "dynavig/sim/trajectory.hpp"

using namespace dynavig;

namespace {

// A body standing on `terrain` at xy: its up axis the terrain's normal, body_height above the contact point.
template <typename S>
void add_on_terrain(const sim::Terrain& terrain, const Eigen::Vector2d& xy, double body_height, object::RoadSurface<S>* road) {
  const Eigen::Vector2d g = terrain.gradient(xy);
  const Eigen::Vector3d n = Eigen::Vector3d(-g.x(), -g.y(), 1.0).normalized();
  const Eigen::Vector3d p = Eigen::Vector3d(xy.x(), xy.y(), terrain.height(xy)) + body_height * n;
  road->add(p.cast<S>(), n.cast<S>());
}

}  // namespace

TEST_CASE_TEMPLATE("road surface: a tilted plane is extrapolated exactly, the deviation grows as documented", S, double, float) {
  using Vector2 = Eigen::Matrix<S, 2, 1>;
  object::RoadSurfaceOptions<S> options;
  object::RoadSurface<S> road(options);
  S z = 0, sigma = 0;
  CHECK_FALSE(road.height_at(Vector2(S(0), S(0)), &z, &sigma));  // no sample yet
  // z = 2 + 0.04 x - 0.02 y: a grade of 4% and a crossfall of 2%.
  const Eigen::Vector3d n = Eigen::Vector3d(-0.04, 0.02, 1.0).normalized();
  auto plane = [](double x, double y) { return 2.0 + 0.04 * x - 0.02 * y; };
  for (int i = 0; i < 10; ++i) {
    const double x = 2.0 * i;
    road.add((Eigen::Vector3d(x, 0.0, plane(x, 0.0)) + 0.93 * n).template cast<S>(), n.template cast<S>());
  }
  REQUIRE(road.size() == 10);
  const double tol = std::is_same<S, double>::value ? 1e-12 : 2e-5;
  for (const auto& q : {Eigen::Vector2d(5.0, 3.0), Eigen::Vector2d(38.0, -3.5), Eigen::Vector2d(-20.0, 10.0)}) {
    REQUIRE(road.height_at(q.template cast<S>(), &z, &sigma));
    CHECK(std::abs(double(z) - plane(q.x(), q.y())) <= tol * 10);
  }
  // The nearest sample of (38, -3.5) is (18, 0): d = hypot(20, 3.5).
  REQUIRE(road.height_at(Vector2(S(38), S(-3.5)), &z, &sigma));
  const double d = std::hypot(20.0, 3.5), slope = 0.01 * d + 0.5 * 0.0015 * d * d;
  CHECK(std::abs(double(sigma) - std::hypot(0.05, slope)) <= tol);
  CHECK_FALSE(road.height_at(Vector2(S(200), S(0)), &z, &sigma));  // beyond max_distance of every sample
}

TEST_CASE("road surface: over dynavig-sim's hill the error stays within the stated deviation") {
  // The urban scenario's hill: 3 m over tanh(x / 30 m), grade up to 5%, bend up to 0.0013 / m (the default
  // curvature is 0.0015). The ego has driven x = -50 .. X; the road under points 0-40 m ahead and 0-5 m to the
  // side is within 1 sigma (the curvature term bounds the plane's error, 0.5 kappa d^2), and the deviation is
  // not vacuous: below 0.2 m within 10 m.
  sim::Terrain terrain;
  terrain.amplitude = 3.0, terrain.s0 = 0.0, terrain.length = 30.0;
  for (double X = -40.0; X <= 60.0; X += 5.0) {
    object::RoadSurface<double> road;
    for (double x = -50.0; x <= X; x += 1.0) add_on_terrain(terrain, Eigen::Vector2d(x, 0.0), 0.93, &road);
    for (double ahead = 0.0; ahead <= 40.0; ahead += 2.5) {
      for (double side : {0.0, 2.0, 5.0}) {
        const Eigen::Vector2d q(X + ahead, side);
        double z = 0, sigma = 0;
        REQUIRE(road.height_at(q, &z, &sigma));
        const double error = std::abs(z - terrain.height(q));
        CHECK_MESSAGE(error <= sigma, "X ", X, " ahead ", ahead, " side ", side, ": error ", error, " sigma ", sigma);
        if (std::hypot(ahead, side) <= 10.0) CHECK(sigma < 0.2);
      }
    }
  }
}

TEST_CASE("road surface: non-finite and overturned samples are ignored, the oldest dropped beyond max_samples") {
  object::RoadSurfaceOptions<double> options;
  options.max_samples = 3;
  object::RoadSurface<double> road(options);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  road.add(Eigen::Vector3d(nan, 0, 0), Eigen::Vector3d::UnitZ());
  road.add(Eigen::Vector3d(0, 0, 1), Eigen::Vector3d(nan, 0, 1));
  road.add(Eigen::Vector3d(0, 0, 1), Eigen::Vector3d::Zero());
  road.add(Eigen::Vector3d(0, 0, 1), Eigen::Vector3d(1, 0, 0.2));  // tilted 79 degrees
  CHECK(road.size() == 0);
  for (int i = 0; i < 5; ++i) road.add(Eigen::Vector3d(10.0 * i, 0, 0.93 + i), Eigen::Vector3d::UnitZ());
  CHECK(road.size() == 3);
  double z = 0, sigma = 0;
  REQUIRE(road.height_at(Eigen::Vector2d(0, 0), &z, &sigma));
  CHECK(z == doctest::Approx(2.0));  // samples at x = 0 and 10 dropped: the nearest left is x = 20
  CHECK(std::isfinite(sigma));
}
