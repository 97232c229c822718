// report.png and the overlay frames (system/report.hpp): drawn where the layout says, in the documented
// colours, from a synthetic circle track whose geometry and error are known; bad inputs degrade gracefully.
#include <doctest/doctest.h>

#include <cmath>
#include <filesystem>
#include <limits>

#include <opencv2/imgcodecs.hpp>

#include "dynavig/system/report.hpp"
#include "support/scratch_dir.hpp"

using namespace dynavig;

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
const Eigen::Vector2d kCentre(100.0, -20.0);
constexpr double kRadius = 50.0;
constexpr int kSamples = 201;  // t = 0 .. 20 s, one full turn

double error_at(double t) { return 2.0 + 0.5 * t; }  // 2 .. 12 m

// Camera GT on a circle; the estimate pushed out radially by error_at(t), so its position error is exactly
// error_at(t); GNSS fixes at 1 Hz on the GT; one object driving across the circle (estimate 1 m north of
// it, scale converging from 1.3 to 1.05) and one parked with no scale.
system::ReportData circle_data() {
  system::ReportData d;
  d.title = "synthetic circle";
  for (int i = 0; i < kSamples; ++i) {
    const double t = 0.1 * i, a = 2.0 * kPi * t / 20.0;
    const Eigen::Vector2d dir(std::cos(a), std::sin(a));
    const Eigen::Vector2d gt = kCentre + kRadius * dir, est = kCentre + (kRadius + error_at(t)) * dir;
    d.camera_gt.t.push_back(t);
    d.camera_gt.p.emplace_back(gt.x(), gt.y(), 1.0);
    d.camera_est.t.push_back(t);
    d.camera_est.p.emplace_back(est.x(), est.y(), 1.0);
    d.error_t.push_back(t);
    d.camera_error_m.push_back(error_at(t));
    if (i % 10 == 0) {
      d.gnss_t.push_back(t);
      d.gnss_p.emplace_back(gt.x(), gt.y(), 1.0);
    }
  }
  system::ReportObject car;
  car.id = 3;
  car.label = "Car";
  for (int i = 0; i < 100; ++i) {
    const double t = 5.0 + 0.1 * i;
    const Eigen::Vector3d p(80.0 + 0.4 * i, -30.0 + 0.2 * i, 0.5);
    car.gt.t.push_back(t);
    car.gt.p.push_back(p);
    car.est.t.push_back(t);
    car.est.p.push_back(p + Eigen::Vector3d(0, 1.0, 0));
    car.scale_t.push_back(t);
    car.scale.push_back(1.05 + 0.25 * std::exp(-0.5 * (t - 5.0)));
  }
  system::ReportObject parked;
  parked.id = 4;
  parked.label = "Van";
  parked.gt.t = {0.0, 20.0};
  parked.gt.p = {Eigen::Vector3d(110, 0, 0.5), Eigen::Vector3d(110, 0, 0.5)};
  d.objects = {car, parked};
  return d;
}

cv::Vec3b bgr(const cv::Scalar& c) {
  return cv::Vec3b(static_cast<uchar>(c[0]), static_cast<uchar>(c[1]), static_cast<uchar>(c[2]));
}

bool colour_near(const cv::Mat& img, cv::Point p, const cv::Scalar& c, int radius) {
  for (int dv = -radius; dv <= radius; ++dv) {
    for (int du = -radius; du <= radius; ++du) {
      const cv::Point q = p + cv::Point(du, dv);
      if (q.x >= 0 && q.y >= 0 && q.x < img.cols && q.y < img.rows && img.at<cv::Vec3b>(q) == bgr(c)) return true;
    }
  }
  return false;
}

// Dark (text) pixels in the middle third of an area: where "no data" is written.
int dark_pixels_in_middle(const cv::Mat& img, const cv::Rect& a) {
  const cv::Rect mid(a.x + a.width / 3, a.y + a.height / 3, a.width / 3, a.height / 3);
  int n = 0;
  for (int v = mid.y; v < mid.y + mid.height; ++v) {
    for (int u = mid.x; u < mid.x + mid.width; ++u) {
      const cv::Vec3b p = img.at<cv::Vec3b>(v, u);
      n += p[0] < 128 && p[1] < 128 && p[2] < 128;
    }
  }
  return n;
}

}  // namespace

TEST_CASE("report: a circle track is drawn where the layout puts it, at equal scale") {
  test::ScratchDir scratch("report");
  const system::ReportData data = circle_data();
  const std::string path = scratch.path("report.png");
  const auto written = system::write_report(path, data);
  REQUIRE_MESSAGE(written.ok(), written.error);
  REQUIRE(std::filesystem::exists(path));
  const cv::Mat img = cv::imread(path, cv::IMREAD_COLOR);
  REQUIRE(!img.empty());
  CHECK(img.cols == system::kReportWidth);
  CHECK(img.rows == system::kReportHeight);
  CHECK(img.cols == 1600);
  CHECK(img.rows == 1000);

  const system::ReportLayout L = system::report_layout(data);
  const system::PlotAxes& tv = L.top_view;
  REQUIRE(tv.has_data);
  // Equal axis scale, and the tighter axis filled but for the 6 % padding: metres per pixel are those of the
  // axis whose padded data span needs more of them.
  const double mpp_x = (tv.x1 - tv.x0) / tv.area.width, mpp_y = (tv.y1 - tv.y0) / tv.area.height;
  CHECK(mpp_x == doctest::Approx(mpp_y).epsilon(1e-12));
  Eigen::Array2d lo = Eigen::Array2d::Constant(1e9), hi = -lo;
  auto extend = [&](const std::vector<Eigen::Vector3d>& ps) {
    for (const auto& p : ps) lo = lo.min(p.head<2>().array()), hi = hi.max(p.head<2>().array());
  };
  extend(data.camera_gt.p), extend(data.camera_est.p), extend(data.gnss_p);
  for (const auto& o : data.objects) extend(o.gt.p), extend(o.est.p);
  const double needed = std::max((hi.x() - lo.x()) / tv.area.width, (hi.y() - lo.y()) / tv.area.height) * 1.06;
  CHECK(mpp_x == doctest::Approx(needed).epsilon(1e-9));
  CHECK(tv.x0 < lo.x());
  CHECK(tv.x1 > hi.x());
  CHECK(tv.y0 < lo.y());
  CHECK(tv.y1 > hi.y());
  const double ppm = 1.0 / mpp_x;
  // East right, north up: samples 0, 50, 100, 150 are the circle's east, north, west and south points.
  const auto& g = data.camera_gt.p;
  CHECK(tv.pixel(g[0].x(), g[0].y()).x - tv.pixel(g[100].x(), g[100].y()).x == doctest::Approx(2 * kRadius * ppm).epsilon(0.01));
  CHECK(tv.pixel(g[150].x(), g[150].y()).y - tv.pixel(g[50].x(), g[50].y()).y == doctest::Approx(2 * kRadius * ppm).epsilon(0.01));

  // Every GT sample's pixel has the GT colour (pure black, drawn by nothing else in the plot area).
  for (std::size_t i = 0; i < data.camera_gt.p.size(); ++i) {
    const cv::Point q = tv.pixel(data.camera_gt.p[i].x(), data.camera_gt.p[i].y());
    REQUIRE(tv.area.contains(q));
    CHECK_MESSAGE(img.at<cv::Vec3b>(q) == bgr(system::report_gt_colour()), "GT sample " << i);
  }
  // Independently of the samples: the black pixels form a ring of radius kRadius * ppm around the centre.
  const cv::Point2d centre = tv.to_px(kCentre.x(), kCentre.y());
  double su = 0, sv = 0, worst = 0;
  int black = 0;
  for (int v = tv.area.y + 1; v < tv.area.y + tv.area.height - 1; ++v) {
    for (int u = tv.area.x + 1; u < tv.area.x + tv.area.width - 1; ++u) {
      if (img.at<cv::Vec3b>(v, u) != bgr(system::report_gt_colour())) continue;
      ++black, su += u, sv += v;
      worst = std::max(worst, std::abs(std::hypot(u - centre.x, v - centre.y) - kRadius * ppm));
    }
  }
  REQUIRE(black > 0);
  CHECK(black > 2.0 * kPi * kRadius * ppm);  // a 2 px wide line all round
  CHECK(su / black == doctest::Approx(centre.x).epsilon(0.002));
  CHECK(sv / black == doctest::Approx(centre.y).epsilon(0.002));
  // Half the 2 px line width, plus up to 1 px from rasterising the thick segment and 0.5 px from rounding
  // its end points to pixels (the chords' sagitta is 0.04 px here).
  CHECK(worst < 2.5);

  // The estimate and the GNSS fixes in their colours; objects' GT and estimate in the object's colour.
  for (std::size_t i = 0; i < data.camera_est.p.size(); i += 7) {
    CHECK(colour_near(img, tv.pixel(data.camera_est.p[i].x(), data.camera_est.p[i].y()), system::report_est_colour(), 0));
  }
  const cv::Point fix = tv.pixel(data.gnss_p[5].x(), data.gnss_p[5].y());
  CHECK(colour_near(img, fix + cv::Point(0, 3), system::report_gnss_colour(), 1));  // beside the 2 px GT line
  const auto& car = data.objects[0];
  for (std::size_t i = 5; i < 80; i += 10) {  // clear of the id label at the end
    CHECK(colour_near(img, tv.pixel(car.gt.p[i].x(), car.gt.p[i].y()), system::object_colour(car.id), 0));
    CHECK(colour_near(img, tv.pixel(car.est.p[i].x(), car.est.p[i].y()), system::object_colour(car.id), 0));
  }

  // Error panel: y from 0, the curve at error_at(t) in each column (mean row of the curve's pixels).
  const system::PlotAxes& er = L.error;
  REQUIRE(er.has_data);
  CHECK(er.y0 == 0.0);
  CHECK(er.y1 >= error_at(20.0));
  CHECK(er.x0 <= 0.0);
  CHECK(er.x1 >= 20.0);
  for (double t = 1.0; t < 20.0; t += 1.5) {
    const cv::Point q = er.pixel(t, error_at(t));
    double rows = 0;
    int n = 0;
    for (int v = er.area.y; v < er.area.y + er.area.height; ++v) {
      if (img.at<cv::Vec3b>(v, q.x) == bgr(system::report_est_colour())) rows += v, ++n;
    }
    REQUIRE_MESSAGE(n > 0, "no curve at t = " << t);
    CHECK_MESSAGE(std::abs(rows / n - q.y) < 1.5, "t = " << t << ": curve at row " << rows / n << ", expected " << q.y);
  }

  // Scale panel: the car's curve in its colour and the dashed line at 1.0 over about half the width.
  const system::PlotAxes& sc = L.scale;
  REQUIRE(sc.has_data);
  CHECK(sc.y0 < 1.0);
  CHECK(sc.y1 > 1.3);
  CHECK(sc.x0 == er.x0);  // one time axis for both panels
  CHECK(sc.x1 == er.x1);
  for (std::size_t i = 0; i < 80; i += 10) {
    CHECK(colour_near(img, sc.pixel(car.scale_t[i], car.scale[i]), system::object_colour(car.id), 0));
  }
  const int v1 = sc.pixel(0.0, 1.0).y;
  int dashed = 0;
  for (int u = sc.area.x + 1; u < sc.area.x + sc.area.width - 1; ++u) {
    dashed += img.at<cv::Vec3b>(v1, u) == bgr(system::report_detail::kFrame);
  }
  CHECK(dashed > 0.4 * sc.area.width);
  CHECK(dashed < 0.7 * sc.area.width);
}

TEST_CASE("report: empty and non-finite inputs still give an image") {
  test::ScratchDir scratch("report_bad");
  SUBCASE("empty: every panel says no data") {
    const system::ReportData empty;
    const auto L = system::report_layout(empty);
    CHECK(!L.top_view.has_data);
    CHECK(!L.scale.has_data);
    CHECK(!L.error.has_data);
    const std::string path = scratch.path("empty.png");
    const auto written = system::write_report(path, empty);
    REQUIRE_MESSAGE(written.ok(), written.error);
    const cv::Mat img = cv::imread(path, cv::IMREAD_COLOR);
    REQUIRE(img.cols == system::kReportWidth);
    REQUIRE(img.rows == system::kReportHeight);
    CHECK(dark_pixels_in_middle(img, L.top_view.area) > 50);
    CHECK(dark_pixels_in_middle(img, L.scale.area) > 50);
    CHECK(dark_pixels_in_middle(img, L.error.area) > 50);
    // With data the middle of the error panel holds no text.
    const system::ReportData full = circle_data();
    const cv::Mat with_data = system::render_report(full);
    CHECK(dark_pixels_in_middle(with_data, system::report_layout(full).error.area) == 0);
  }
  SUBCASE("NaN, inf, huge values and length mismatches are skipped") {
    const system::ReportData clean = circle_data();
    system::ReportData bad = clean;
    const double huge = 1e300, inf = std::numeric_limits<double>::infinity();
    auto& gt = bad.camera_gt;
    gt.p[10].x() = kNaN;
    gt.p[20].y() = inf;
    gt.p[30].x() = huge;
    gt.t.push_back(21.0);  // one time more than positions
    bad.camera_est.p[40] = Eigen::Vector3d::Constant(kNaN);
    bad.gnss_p.emplace_back(kNaN, 0.0, 0.0);
    bad.gnss_p.emplace_back(-huge, huge, 0.0);
    bad.camera_error_m[50] = kNaN;
    bad.error_t[60] = inf;
    bad.camera_error_m.push_back(huge);  // one error more than times
    bad.objects[0].scale[3] = kNaN;
    bad.objects[0].scale_t[4] = -inf;
    system::ReportObject lost;
    lost.id = 9;
    lost.est.t = {1.0, 2.0};
    lost.est.p = {Eigen::Vector3d::Constant(kNaN), Eigen::Vector3d::Constant(inf)};
    lost.scale_t = {kNaN};
    lost.scale = {1.0};
    bad.objects.push_back(lost);

    // The layout is that of the valid values alone: the clean data minus the spoiled samples, whose
    // removal changes no extreme (they are interior samples of the circle).
    const auto Lc = system::report_layout(clean), Lb = system::report_layout(bad);
    CHECK(Lb.top_view.x0 == doctest::Approx(Lc.top_view.x0));
    CHECK(Lb.top_view.x1 == doctest::Approx(Lc.top_view.x1));
    CHECK(Lb.top_view.y0 == doctest::Approx(Lc.top_view.y0));
    CHECK(Lb.top_view.y1 == doctest::Approx(Lc.top_view.y1));
    CHECK(Lb.error.y1 == doctest::Approx(Lc.error.y1));
    CHECK(Lb.scale.y1 == doctest::Approx(Lc.scale.y1));

    const std::string path = scratch.path("bad.png");
    const auto written = system::write_report(path, bad);
    REQUIRE_MESSAGE(written.ok(), written.error);
    const cv::Mat img = cv::imread(path, cv::IMREAD_COLOR);
    REQUIRE(img.cols == system::kReportWidth);
    REQUIRE(img.rows == system::kReportHeight);
    for (std::size_t i : {5u, 15u, 25u, 100u}) {  // valid samples still drawn
      CHECK(img.at<cv::Vec3b>(Lb.top_view.pixel(gt.p[i].x(), gt.p[i].y())) == bgr(system::report_gt_colour()));
    }
  }
  SUBCASE("only invalid values: no data, no crash") {
    system::ReportData d;
    d.camera_gt.t = {0.0, kNaN};
    d.camera_gt.p = {Eigen::Vector3d::Constant(kNaN), Eigen::Vector3d::Zero()};  // second has NaN time: kept
    d.error_t = {kNaN};
    d.camera_error_m = {1.0};
    const auto L = system::report_layout(d);
    CHECK(L.top_view.has_data);  // positions do not need a finite time to be drawn in the top view
    CHECK(!L.error.has_data);
    CHECK(system::render_report(d).size() == cv::Size(system::kReportWidth, system::kReportHeight));
  }
}

TEST_CASE("report: a path that cannot be written is an error naming it") {
  test::ScratchDir scratch("report_path");
  const system::ReportData data = circle_data();
  const std::string missing_dir = scratch.path("no_such_dir/report.png");
  const auto r = system::write_report(missing_dir, data);
  CHECK(!r.ok());
  CHECK(r.error.rfind(missing_dir + ":0: ", 0) == 0);
  const auto d = system::write_report(scratch.dir.string(), data);  // a directory
  CHECK(!d.ok());
  CHECK(d.error.find(scratch.dir.string()) != std::string::npos);
}

TEST_CASE("overlay: static features green, object features and boxes in the object's colour") {
  const cv::Mat gray(150, 300, CV_8UC1, cv::Scalar(100));
  frontend::FrontendFrame frame;
  frontend::FrameFeature f;
  f.pixel = {40, 100};  // static
  frame.features.push_back(f);
  f.pixel = {200, 90};
  f.object_id = 7;
  frame.features.push_back(f);
  f.pixel = {kNaN, 20};
  f.object_id = -1;
  frame.features.push_back(f);  // skipped
  frontend::FrameObject moving;
  moving.id = 7;
  moving.x1 = 150, moving.y1 = 50, moving.x2 = 260, moving.y2 = 130;
  moving.motion = frontend::MotionState::kUnknown;  // the back-end's state wins
  frontend::FrameObject parked;
  parked.id = 2;
  parked.x1 = 20, parked.y1 = 5, parked.x2 = 80, parked.y2 = 60;  // touches the top: label inside
  parked.motion = frontend::MotionState::kStatic;
  frontend::FrameObject broken;
  broken.id = 5;
  broken.x1 = kNaN, broken.x2 = 1e300;
  frame.objects = {moving, parked, broken};
  const std::vector<system::OverlayObject> back = {{7, 10.0, frontend::MotionState::kMoving}};

  const cv::Mat out = system::draw_overlay(gray, frame, back);
  REQUIRE(out.size() == gray.size());
  REQUIRE(out.type() == CV_8UC3);
  CHECK(out.at<cv::Vec3b>(100, 40) == bgr(system::overlay_static_colour()));
  CHECK(out.at<cv::Vec3b>(90, 200) == bgr(system::object_colour(7)));
  for (const cv::Point p : {cv::Point(150, 90), cv::Point(260, 90), cv::Point(205, 130)}) {
    CHECK(out.at<cv::Vec3b>(p) == bgr(system::object_colour(7)));
  }
  for (const cv::Point p : {cv::Point(20, 40), cv::Point(80, 40), cv::Point(50, 60)}) {
    CHECK(out.at<cv::Vec3b>(p) == bgr(system::object_colour(2)));
  }
  CHECK(out.at<cv::Vec3b>(140, 290) == cv::Vec3b(100, 100, 100));  // untouched elsewhere
  CHECK(out.at<cv::Vec3b>(100, 120) == cv::Vec3b(100, 100, 100));

  CHECK(system::overlay_label(moving, &back[0]) == "7 36.0 km/h moving");
  CHECK(system::overlay_label(parked, nullptr) == "2 static");  // no back-end entry: no speed
  const system::OverlayObject no_speed{7, kNaN, frontend::MotionState::kStatic};
  CHECK(system::overlay_label(moving, &no_speed) == "7 static");

  CHECK(system::draw_overlay(cv::Mat(), frame, back).empty());
  const cv::Mat colour(150, 300, CV_8UC3, cv::Scalar(10, 20, 30));
  CHECK(system::draw_overlay(colour, frame, back).at<cv::Vec3b>(140, 290) == cv::Vec3b(10, 20, 30));
}

TEST_CASE("overlay and report colours: objects distinct from each other and the reserved colours") {
  for (int a = 0; a < 8; ++a) {
    const cv::Scalar c = system::object_colour(a);
    CHECK(c != system::overlay_static_colour());
    CHECK(c != system::report_gt_colour());
    CHECK(c != system::report_est_colour());
    for (int b = a + 1; b < 8; ++b) CHECK(c != system::object_colour(b));
  }
  CHECK(system::object_colour(-1) == system::object_colour(7));
}
