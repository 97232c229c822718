// Prior height initialiser: depth, points, centre, velocity and heading against exact geometry.
#include <doctest/doctest.h>

#include <cmath>
#include <limits>
#include <type_traits>

#include "dynavig/object/prior_height.hpp"

using namespace dynavig;

namespace {

// Camera at c looking along heading `yaw` in N (C's z = forward, x = right, y = down).
template <typename S>
SE3<S> camera_pose(const Eigen::Matrix<S, 3, 1>& c, S yaw) {
  Eigen::Matrix<S, 3, 3> R;
  R << S(0), S(0), S(1), S(-1), S(0), S(0), S(0), S(-1), S(0);
  return SE3<S>(SO3<S>::rot_z(yaw) * SO3<S>(R), c);
}

// Normalised box of the 8 corners of a box (l, w, h) centred at centre_N with heading psi.
template <typename S>
object::NormalizedBox<S> project(const SE3<S>& T_NC, const Eigen::Matrix<S, 3, 1>& centre_N, S psi, S l, S w, S h) {
  object::NormalizedBox<S> b;
  b.x1 = b.y1 = S(1e9);
  b.x2 = b.y2 = S(-1e9);
  const Pose4<S> T_NO(centre_N, psi);
  for (int sx = -1; sx <= 1; sx += 2)
    for (int sy = -1; sy <= 1; sy += 2)
      for (int sz = -1; sz <= 1; sz += 2) {
        const Eigen::Matrix<S, 3, 1> P_C = T_NC.inverse() * (T_NO * Eigen::Matrix<S, 3, 1>(S(sx) * l / 2, S(sy) * w / 2, S(sz) * h / 2));
        b.x1 = std::min(b.x1, P_C.x() / P_C.z()), b.x2 = std::max(b.x2, P_C.x() / P_C.z());
        b.y1 = std::min(b.y1, P_C.y() / P_C.z()), b.y2 = std::max(b.y2, P_C.y() / P_C.z());
      }
  return b;
}

}  // namespace

TEST_CASE("class names and default priors") {
  CHECK(object::object_class_from_name("Car") == object::ObjectClass::kCar);
  CHECK(object::object_class_from_name("Truck") == object::ObjectClass::kTruck);
  CHECK(object::object_class_from_name("Cyclist") == object::ObjectClass::kCyclist);
  CHECK(object::object_class_from_name("Tram") == object::ObjectClass::kUnknown);
  CHECK(object::object_class_from_name(nullptr) == object::ObjectClass::kUnknown);
  const object::PriorHeights<double> priors;
  REQUIRE(priors.find(object::ObjectClass::kCar));
  CHECK(priors.find(object::ObjectClass::kCar)->height == doctest::Approx(1.52));
  CHECK(priors.find(object::ObjectClass::kPedestrian)->height == doctest::Approx(1.74));
  CHECK(priors.find(object::ObjectClass::kUnknown) == nullptr);
  object::PriorHeights<double> custom;
  custom.classes[int(object::ObjectClass::kVan)].height = 0.0;  // switched off
  CHECK(custom.find(object::ObjectClass::kVan) == nullptr);
}

TEST_CASE_TEMPLATE("prior depth of an upright plate is exact; of a car, between its near and centre depths", S, double, float) {
  using Vector3 = Eigen::Matrix<S, 3, 1>;
  const SE3<S> T_NC = camera_pose<S>(Vector3(S(0), S(0), S(1.65)), S(0.3));
  // An upright plate of height 1.52 m (zero length, normal along the optical axis) 18 m ahead:
  // y2 - y1 = h / d exactly.
  const Vector3 ahead = T_NC * Vector3(S(1), S(0.2), S(18));
  const auto plate = project<S>(T_NC, ahead, S(0.3), S(0), S(1.62), S(1.52));
  S d(0);
  REQUIRE(object::prior_depth(plate, S(1.52), &d));
  CHECK(d == doctest::Approx(S(18)).epsilon(1e-4));
  // A car seen from behind: the box height comes from its near part, so d lies in [d_centre - l/2, d_centre]
  // (here exactly the rear face: its top is above the camera, its bottom below).
  const auto car = project<S>(T_NC, ahead, S(0.3), S(3.91), S(1.62), S(1.52));
  REQUIRE(object::prior_depth(car, S(1.52), &d));
  CHECK(d > S(18 - 3.91 / 2) - S(1e-3));
  CHECK(d < S(18));
  // Invalid boxes and heights.
  object::NormalizedBox<S> flipped = car;
  std::swap(flipped.y1, flipped.y2);
  CHECK_FALSE(object::prior_depth(flipped, S(1.52), &d));
  CHECK_FALSE(object::prior_depth(car, S(0), &d));
  object::NormalizedBox<S> nan_box = car;
  nan_box.x1 = std::numeric_limits<S>::quiet_NaN();
  CHECK_FALSE(object::prior_depth(nan_box, S(1.52), &d));
}

TEST_CASE_TEMPLATE("box centre: where the class's 3-D box projects onto the 2-D box, not at h / (y2 - y1)", S, double, float) {
  using Vector3 = Eigen::Matrix<S, 3, 1>;
  const object::PriorHeights<S> priors;
  const auto& car = *priors.find(object::ObjectClass::kCar);
  // Camera 1.65 m above the road (KITTI), cars on the road (centre h/2 up) at 10-60 m, 2 m left of the
  // optical axis, seen from behind, obliquely and from the side; the 2-D box of the prior's size, exact.
  const SE3<S> T_NC = camera_pose<S>(Vector3(S(3), S(-1), S(1.65)), S(0.4));
  for (const S range : {S(10), S(31), S(60)}) {
    for (const S heading : {S(0), S(0.7), S(1.5707963)}) {
      const Vector3 ahead = T_NC * Vector3(S(-2), S(0), range);
      const Vector3 centre(ahead.x(), ahead.y(), S(0.5) * car.height);
      const S psi = S(0.4) + heading;
      const auto box = project<S>(T_NC, centre, psi, car.length, car.width, car.height);
      Vector3 c_C;
      REQUIRE(object::box_centre(T_NC, box, car, psi, &c_C));
      // Exact up to the solver's tolerance (float: its rounding, ~1e-6 of the range in each residual).
      CHECK((T_NC * c_C - centre).norm() < S(1e-3) * range);
      // The prior-height start it replaces, d + along / 2 on the box centre's ray, sits near: for a car seen
      // from behind its box top comes from the far top corners (roof below the camera).
      S d(0);
      REQUIRE(object::prior_depth(box, car.height, &d));
      if (heading == S(0) && range == S(31)) CHECK((T_NC.inverse() * centre).z() - (d + S(0.5) * car.length) > S(0.25));
    }
  }
  // A box the class's box cannot produce in front of the camera (taller than it can ever appear): false.
  object::NormalizedBox<S> tall;
  tall.x1 = S(-0.1), tall.x2 = S(0.1), tall.y1 = S(-30), tall.y2 = S(30);
  Vector3 c_C(S(7), S(7), S(7));
  CHECK_FALSE(object::box_centre(T_NC, tall, car, S(0.4), &c_C));
  CHECK(c_C == Vector3(S(7), S(7), S(7)));
}

TEST_CASE_TEMPLATE("prior height view: points, centre; velocity fit and headings", S, double, float) {
  using Vector3 = Eigen::Matrix<S, 3, 1>;
  const object::PriorHeights<S> priors;
  const auto& car = *priors.find(object::ObjectClass::kCar);
  const SE3<S> T_NC = camera_pose<S>(Vector3(S(5), S(2), S(1.65)), S(0));
  const Vector3 centre = T_NC * Vector3(S(-2), S(0.9), S(20));
  const auto box = project<S>(T_NC, centre, S(0), car.length, car.width, car.height);
  const std::vector<Eigen::Matrix<S, 2, 1>> xy = {box.centre(), Eigen::Matrix<S, 2, 1>(box.x1, box.y1)};
  object::PriorHeightView<S> view;
  REQUIRE(object::prior_height_view(T_NC, box, car, S(0), xy, &view));
  // The points sit at depth d in C, on their rays.
  for (std::size_t k = 0; k < xy.size(); ++k) {
    const Vector3 P_C = T_NC.inverse() * view.points_N[k];
    CHECK(P_C.z() == doctest::Approx(view.depth).epsilon(1e-5));
    CHECK(P_C.x() / P_C.z() == doctest::Approx(xy[k].x()).epsilon(1e-5));
  }
  // The centre: on the box centre's ray at the depth where the 3-D box of the class's size projects with the
  // observed height; with the true size that is the truth up to the ray through the 2-D box's centre
  // missing the projected 3-D centre (1-2 cm here at 20 m).
  CHECK((view.centre_N - centre).norm() < S(0.05));
  // Non-finite feature.
  const std::vector<Eigen::Matrix<S, 2, 1>> bad = {Eigen::Matrix<S, 2, 1>(std::numeric_limits<S>::quiet_NaN(), S(0))};
  CHECK_FALSE(object::prior_height_view(T_NC, box, car, S(0), bad, &view));

  // Velocity fit: exact on a line, heading atan2(v_n, v_e); slow objects keep the fallback.
  std::vector<Vector3> positions;
  std::vector<S> times;
  for (int k = 0; k < 4; ++k) {
    times.push_back(S(0.1 * k));
    positions.push_back(Vector3(S(1 + 3 * 0.1 * k), S(2 + 4 * 0.1 * k), S(0.8)));
  }
  Vector3 v;
  REQUIRE(object::fit_velocity(positions, times, &v));
  CHECK((v - Vector3(S(3), S(4), S(0))).norm() < S(1e-4));
  CHECK(object::yaw_from_velocity(v, S(1), S(9)) == doctest::Approx(std::atan2(4.0, 3.0)).epsilon(1e-5));
  CHECK(object::yaw_from_velocity(Vector3(S(0.1), S(0.2), S(0)), S(1), S(9)) == S(9));
  CHECK_FALSE(object::fit_velocity(std::vector<Vector3>(1, v), std::vector<S>(1, S(0)), &v));
  CHECK_FALSE(object::fit_velocity(std::vector<Vector3>(2, v), std::vector<S>(2, S(0)), &v));

  // Heading from the box of a still object: along the camera's ground direction for a car seen from behind,
  // across it for a car crossing 20 m ahead (the box aspect, l / h = 2.6 vs w / h = 1.1, decides).
  for (const S psi_true : {S(0), S(1.5707963)}) {
    const Vector3 centre_ahead = T_NC * Vector3(S(0.5), S(0.9), S(20));
    const auto still = project<S>(T_NC, centre_ahead, psi_true, car.length, car.width, car.height);
    const S psi = object::yaw_from_box(T_NC, still, car);
    CHECK(std::abs(std::sin(psi - psi_true)) < S(1e-4));
  }
}
