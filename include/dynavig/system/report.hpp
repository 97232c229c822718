#pragma once
// The replay's pictures (issue 8): report.png (top view of the camera and object tracks, object scale and
// camera position error against time) and the --overlay frames (static features green, each object's
// features and box in its colour with "id speed km/h state", as the DynaVIG paper's Fig. 4).
// Drawn with OpenCV's primitives only (no plotting library); OpenCV is allowed here (system/ is not core).
//
// The data types are plain (times in s, positions in N = ENU metres) so the caller fills them from the
// estimator, the ground truth or files alike. Graceful degradation (DESIGN §7): non-finite values, and
// values beyond kMaxReportValue in magnitude, are skipped (a track breaks there); a panel without data
// says "no data"; empty inputs still give an image. Only a file that cannot be written is an error.

#include <Eigen/Core>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>
#include <string>
#include <vector>

#include "dynavig/frontend/frame.hpp"
#include "dynavig/io/result.hpp"

namespace dynavig::system {

// One track: t[i] and p[i] belong together (a length mismatch uses the common prefix).
struct ReportSeries {
  std::vector<double> t;
  std::vector<Eigen::Vector3d> p;  // in N, m
};

struct ReportObject {
  int id = -1;
  std::string label;  // class name, printed after the id ("3 Car"); may be empty
  ReportSeries gt, est;
  std::vector<double> scale_t, scale;  // estimated scale s against time; may be empty
};

struct ReportData {
  std::string title;
  ReportSeries camera_gt, camera_est;
  std::vector<ReportObject> objects;
  std::vector<double> error_t, camera_error_m;  // per-frame camera position error after alignment, m
  std::vector<double> gnss_t;                   // optional GNSS fixes (positions in N)
  std::vector<Eigen::Vector3d> gnss_p;
};

// |value| above this (1000 km) is treated as non-finite: a diverged estimate would otherwise squeeze every
// other track into one pixel and overflow pixel coordinates.
constexpr double kMaxReportValue = 1e6;

inline bool report_value_ok(double v) { return std::isfinite(v) && std::abs(v) <= kMaxReportValue; }

// Colours (BGR). Pure black is the ground-truth camera track only (text is dark grey), so the track can be
// found in the image; object colours avoid black, red (the estimated camera) and green (static features).
inline cv::Scalar report_gt_colour() { return {0, 0, 0}; }
inline cv::Scalar report_est_colour() { return {40, 39, 214}; }
inline cv::Scalar report_gnss_colour() { return {0, 200, 255}; }
inline cv::Scalar overlay_static_colour() { return {0, 255, 0}; }
inline cv::Scalar object_colour(int id) {
  // Bright enough to read on dark images, dark enough on white.
  static const cv::Scalar palette[] = {{180, 119, 31}, {14, 127, 255}, {189, 103, 148}, {250, 170, 90},
                                       {194, 119, 227}, {34, 189, 188}, {207, 190, 23}, {255, 0, 255}};
  constexpr int n = sizeof(palette) / sizeof(palette[0]);
  return palette[((id % n) + n) % n];
}

// A panel's plot area and the data range it shows: x0..x1 maps to the area's left..right edge, y0..y1 to
// its bottom..top edge. has_data is false when nothing finite was there to plot.
struct PlotAxes {
  cv::Rect area;
  double x0 = 0, x1 = 1, y0 = 0, y1 = 1;
  bool has_data = false;
  cv::Point2d to_px(double x, double y) const {
    return {area.x + (x - x0) / (x1 - x0) * area.width, area.y + area.height - (y - y0) / (y1 - y0) * area.height};
  }
  cv::Point pixel(double x, double y) const {
    const cv::Point2d q = to_px(x, y);
    return {cvRound(q.x), cvRound(q.y)};
  }
};

// Where report.png puts things (kReportWidth x kReportHeight): the top view (east right, north up, equal
// metres per pixel on both axes) on the left, object scale (top) and camera error (bottom, y from 0) on the
// right, both over the same time range.
struct ReportLayout {
  PlotAxes top_view, scale, error;
};

constexpr int kReportWidth = 1600, kReportHeight = 1000;

namespace report_detail {

struct Range {
  double lo = std::numeric_limits<double>::infinity(), hi = -std::numeric_limits<double>::infinity();
  void add(double v) {
    if (!report_value_ok(v)) return;
    lo = std::min(lo, v);
    hi = std::max(hi, v);
  }
  bool empty() const { return !(lo <= hi); }
};

// Pads a range by `pad` of its width (at least min_half each side of its centre when it is narrower).
inline void pad_range(Range* r, double pad, double min_half) {
  const double c = 0.5 * (r->lo + r->hi), half = std::max(0.5 * (r->hi - r->lo) * (1.0 + pad), min_half);
  r->lo = c - half;
  r->hi = c + half;
}

inline std::size_t common_size(const ReportSeries& s) { return std::min(s.t.size(), s.p.size()); }

inline bool point_ok(const Eigen::Vector3d& p) { return report_value_ok(p.x()) && report_value_ok(p.y()); }

// 1, 2 or 5 times a power of ten giving about 4 to 10 ticks over `span`.
inline double tick_step(double span) {
  const double raw = span / 6.0, mag = std::pow(10.0, std::floor(std::log10(raw))), n = raw / mag;
  return (n < 1.5 ? 1.0 : n < 3.5 ? 2.0 : n < 7.5 ? 5.0 : 10.0) * mag;
}

inline std::string tick_label(double v, double step) {
  const int decimals = step >= 1.0 ? 0 : std::min(6, static_cast<int>(std::ceil(-std::log10(step) - 1e-9)));
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%.*f", decimals, std::abs(v) < 0.5 * step ? 0.0 : v);
  return buf;
}

const cv::Scalar kText(40, 40, 40), kGrid(225, 225, 225), kFrame(110, 110, 110);
constexpr int kFont = cv::FONT_HERSHEY_SIMPLEX;

inline void text(cv::Mat& img, const std::string& s, cv::Point at, double size, const cv::Scalar& c = kText,
                 int thickness = 1) {
  cv::putText(img, s, at, kFont, size, c, thickness, cv::LINE_AA);
}

inline void text_centred(cv::Mat& img, const std::string& s, cv::Point centre, double size) {
  int base = 0;
  const cv::Size sz = cv::getTextSize(s, kFont, size, 1, &base);
  text(img, s, {centre.x - sz.width / 2, centre.y + sz.height / 2}, size);
}

// Grid with labelled ticks, the frame and the title (which names the axes); "no data" when there is none.
inline void draw_axes(cv::Mat& img, const PlotAxes& ax, const std::string& title) {
  const cv::Rect& a = ax.area;
  text(img, title, {a.x, a.y - 32}, 0.5);
  if (ax.has_data) {
    const double sx = tick_step(ax.x1 - ax.x0), sy = tick_step(ax.y1 - ax.y0);
    for (double x = std::ceil(ax.x0 / sx) * sx; x <= ax.x1; x += sx) {
      const int u = ax.pixel(x, ax.y0).x;
      cv::line(img, {u, a.y}, {u, a.y + a.height}, kGrid, 1, cv::LINE_8);
      int base = 0;
      const std::string s = tick_label(x, sx);
      const cv::Size sz = cv::getTextSize(s, kFont, 0.4, 1, &base);
      text(img, s, {u - sz.width / 2, a.y + a.height + 16}, 0.4);
    }
    for (double y = std::ceil(ax.y0 / sy) * sy; y <= ax.y1; y += sy) {
      const int v = ax.pixel(ax.x0, y).y;
      cv::line(img, {a.x, v}, {a.x + a.width, v}, kGrid, 1, cv::LINE_8);
      int base = 0;
      const std::string s = tick_label(y, sy);
      const cv::Size sz = cv::getTextSize(s, kFont, 0.4, 1, &base);
      text(img, s, {a.x - sz.width - 6, v + sz.height / 2}, 0.4);
    }
  } else {
    text_centred(img, "no data", {a.x + a.width / 2, a.y + a.height / 2}, 0.8);
  }
  cv::rectangle(img, a, kFrame, 1, cv::LINE_8);
}

// A polyline over the valid points, broken where a point is invalid. LINE_8 keeps the colour exact.
template <typename Valid, typename Point>
void draw_track(cv::Mat& img, std::size_t n, Valid valid, Point point, const cv::Scalar& c, int thickness) {
  bool have_prev = false;
  cv::Point prev;
  for (std::size_t i = 0; i < n; ++i) {
    if (!valid(i)) {
      have_prev = false;
      continue;
    }
    const cv::Point q = point(i);
    if (have_prev) cv::line(img, prev, q, c, thickness, cv::LINE_8);
    else cv::circle(img, q, thickness / 2, c, cv::FILLED, cv::LINE_8);  // an isolated point still shows
    prev = q;
    have_prev = true;
  }
}

inline void draw_series_en(cv::Mat& img, const PlotAxes& ax, const ReportSeries& s, const cv::Scalar& c,
                           int thickness) {
  draw_track(
      img, common_size(s), [&](std::size_t i) { return point_ok(s.p[i]); },
      [&](std::size_t i) { return ax.pixel(s.p[i].x(), s.p[i].y()); }, c, thickness);
}

inline void draw_series_t(cv::Mat& img, const PlotAxes& ax, const std::vector<double>& t,
                          const std::vector<double>& y, const cv::Scalar& c, int thickness) {
  draw_track(
      img, std::min(t.size(), y.size()), [&](std::size_t i) { return report_value_ok(t[i]) && report_value_ok(y[i]); },
      [&](std::size_t i) { return ax.pixel(t[i], y[i]); }, c, thickness);
}

// Last valid point of a track, for its label; false when there is none.
inline bool last_point(const ReportSeries& s, Eigen::Vector3d* p) {
  for (std::size_t i = common_size(s); i-- > 0;) {
    if (point_ok(s.p[i])) {
      *p = s.p[i];
      return true;
    }
  }
  return false;
}

inline std::string object_name(const ReportObject& o) {
  return std::to_string(o.id) + (o.label.empty() ? "" : " " + o.label);
}

inline void legend_entry(cv::Mat& img, cv::Point* at, const std::string& name, const cv::Scalar& c, bool dot) {
  if (dot) cv::circle(img, {at->x + 12, at->y - 5}, 4, c, cv::FILLED, cv::LINE_8);
  else cv::line(img, {at->x, at->y - 5}, {at->x + 24, at->y - 5}, c, 2, cv::LINE_8);
  text(img, name, {at->x + 30, at->y}, 0.45);
  int base = 0;
  at->x += 30 + cv::getTextSize(name, kFont, 0.45, 1, &base).width + 24;
}

}  // namespace report_detail

// The plot areas and data ranges write_report uses for `data` (exposed so tests and callers can find
// where a value is drawn).
inline ReportLayout report_layout(const ReportData& data) {
  using namespace report_detail;
  ReportLayout L;
  L.top_view.area = cv::Rect(80, 120, 860, 830);
  L.scale.area = cv::Rect(1040, 90, 530, 380);
  L.error.area = cv::Rect(1040, 570, 530, 380);

  Range e, n;
  auto add_series = [&](const ReportSeries& s) {
    for (std::size_t i = 0; i < common_size(s); ++i) {
      if (!point_ok(s.p[i])) continue;
      e.add(s.p[i].x());
      n.add(s.p[i].y());
    }
  };
  add_series(data.camera_gt);
  add_series(data.camera_est);
  for (const auto& p : data.gnss_p) {
    if (!point_ok(p)) continue;
    e.add(p.x());
    n.add(p.y());
  }
  for (const auto& o : data.objects) {
    add_series(o.gt);
    add_series(o.est);
  }
  if (!e.empty()) {
    // Equal scale: metres per pixel from the tighter axis, the other axis widened around its centre.
    pad_range(&e, 0.06, 1.0);
    pad_range(&n, 0.06, 1.0);
    const cv::Rect& a = L.top_view.area;
    const double mpp = std::max((e.hi - e.lo) / a.width, (n.hi - n.lo) / a.height);
    const double ce = 0.5 * (e.lo + e.hi), cn = 0.5 * (n.lo + n.hi);
    L.top_view.x0 = ce - 0.5 * mpp * a.width, L.top_view.x1 = ce + 0.5 * mpp * a.width;
    L.top_view.y0 = cn - 0.5 * mpp * a.height, L.top_view.y1 = cn + 0.5 * mpp * a.height;
    L.top_view.has_data = true;
  }

  Range t, s, err;
  for (const auto& o : data.objects) {
    for (std::size_t i = 0; i < std::min(o.scale_t.size(), o.scale.size()); ++i) {
      if (!report_value_ok(o.scale_t[i]) || !report_value_ok(o.scale[i])) continue;
      t.add(o.scale_t[i]);
      s.add(o.scale[i]);
    }
  }
  for (std::size_t i = 0; i < std::min(data.error_t.size(), data.camera_error_m.size()); ++i) {
    if (!report_value_ok(data.error_t[i]) || !report_value_ok(data.camera_error_m[i])) continue;
    t.add(data.error_t[i]);
    err.add(data.camera_error_m[i]);
  }
  if (!t.empty()) pad_range(&t, 0.02, 0.5);
  if (!s.empty()) {
    s.add(1.0);
    pad_range(&s, 0.15, 0.05);
    L.scale = PlotAxes{L.scale.area, t.lo, t.hi, s.lo, s.hi, true};
  }
  if (!err.empty()) {
    // Errors are >= 0: the axis starts at 0 and ends 10 % above the largest (at least 1 cm).
    L.error = PlotAxes{L.error.area, t.lo, t.hi, 0.0, std::max(1.1 * std::max(err.hi, 0.0), 0.01), true};
  }
  return L;
}

// The report as an image (kReportWidth x kReportHeight, 8-bit BGR).
inline cv::Mat render_report(const ReportData& data) {
  using namespace report_detail;
  const ReportLayout L = report_layout(data);
  cv::Mat img(kReportHeight, kReportWidth, CV_8UC3, cv::Scalar(255, 255, 255));
  text(img, data.title.empty() ? std::string("DynaVIG report") : data.title, {20, 34}, 0.8, kText, 2);

  // Top view.
  const PlotAxes& tv = L.top_view;
  draw_axes(img, tv, "top view in N: east [m] right, north [m] up");
  {
    cv::Point at(tv.area.x, tv.area.y - 8);
    legend_entry(img, &at, "camera GT", report_gt_colour(), false);
    legend_entry(img, &at, "camera estimate", report_est_colour(), false);
    legend_entry(img, &at, "GNSS fixes", report_gnss_colour(), true);
    if (!data.objects.empty()) text(img, "objects: GT thin, estimate thick, one colour per id", at, 0.45);
  }
  if (tv.has_data) {
    cv::Mat plot = img(tv.area);  // drawing clips at the plot area (dots and labels at its edge)
    PlotAxes local = tv;
    local.area = cv::Rect(0, 0, tv.area.width, tv.area.height);
    for (const auto& p : data.gnss_p) {
      if (point_ok(p)) cv::circle(plot, local.pixel(p.x(), p.y()), 4, report_gnss_colour(), cv::FILLED, cv::LINE_8);
    }
    draw_series_en(plot, local, data.camera_gt, report_gt_colour(), 2);
    draw_series_en(plot, local, data.camera_est, report_est_colour(), 2);
    for (const auto& o : data.objects) {
      draw_series_en(plot, local, o.gt, object_colour(o.id), 1);
      draw_series_en(plot, local, o.est, object_colour(o.id), 3);
    }
    for (const auto& o : data.objects) {
      Eigen::Vector3d p;
      if (last_point(o.est, &p) || last_point(o.gt, &p)) {  // a dot at the last position carries the label
        const cv::Point q = local.pixel(p.x(), p.y());
        cv::circle(plot, q, 4, object_colour(o.id), cv::FILLED, cv::LINE_8);
        text(plot, object_name(o), q + cv::Point(7, -7), 0.45, object_colour(o.id), 1);
      }
    }
  }

  // Object scale against time, a dashed line at the prior's 1.0.
  const PlotAxes& sc = L.scale;
  draw_axes(img, sc, "object scale s against t [s] (dashed: 1)");
  if (sc.has_data) {
    cv::Mat plot = img(sc.area);
    PlotAxes local = sc;
    local.area = cv::Rect(0, 0, sc.area.width, sc.area.height);
    const int v1 = local.pixel(0, 1.0).y;
    for (int u = 0; u < local.area.width; u += 12) cv::line(plot, {u, v1}, {u + 6, v1}, kFrame, 1, cv::LINE_8);
    for (const auto& o : data.objects) draw_series_t(plot, local, o.scale_t, o.scale, object_colour(o.id), 2);
    for (const auto& o : data.objects) {
      for (std::size_t i = std::min(o.scale_t.size(), o.scale.size()); i-- > 0;) {
        if (report_value_ok(o.scale_t[i]) && report_value_ok(o.scale[i])) {
          text(plot, std::to_string(o.id), local.pixel(o.scale_t[i], o.scale[i]) + cv::Point(-20, -6), 0.4,
               object_colour(o.id));
          break;
        }
      }
    }
  }

  // Camera position error against time, its RMSE and maximum in the title.
  const PlotAxes& er = L.error;
  std::string title = "camera position error [m] against t [s]";
  if (er.has_data) {
    double sum2 = 0, max_e = 0;
    int n = 0;
    for (std::size_t i = 0; i < std::min(data.error_t.size(), data.camera_error_m.size()); ++i) {
      const double e = data.camera_error_m[i];
      if (!report_value_ok(data.error_t[i]) || !report_value_ok(e)) continue;
      sum2 += e * e, max_e = std::max(max_e, std::abs(e)), ++n;
    }
    char buf[96];
    std::snprintf(buf, sizeof(buf), ": RMSE %.3f, max %.3f", std::sqrt(sum2 / n), max_e);
    title += buf;
  }
  draw_axes(img, er, title);
  if (er.has_data) {
    cv::Mat plot = img(er.area);
    PlotAxes local = er;
    local.area = cv::Rect(0, 0, er.area.width, er.area.height);
    draw_series_t(plot, local, data.error_t, data.camera_error_m, report_est_colour(), 2);
  }
  return img;
}

// Writes the report as a PNG (whatever the name's extension) to `path`. Error: "PATH:0: problem".
inline io::Result<bool> write_report(const std::string& path, const ReportData& data) {
  std::vector<uchar> png;
  try {
    if (!cv::imencode(".png", render_report(data), png)) return io::Result<bool>::failure(io::where(path, 0) + "PNG encoding failed");
  } catch (const cv::Exception& e) {
    return io::Result<bool>::failure(io::where(path, 0) + "PNG encoding failed: " + e.what());
  }
  std::ofstream out(path, std::ios::binary);
  if (!out) return io::Result<bool>::failure(io::where(path, 0) + "cannot open for writing");
  out.write(reinterpret_cast<const char*>(png.data()), static_cast<std::streamsize>(png.size()));
  out.close();
  if (!out) return io::Result<bool>::failure(io::where(path, 0) + "write failed");
  return io::Result<bool>::success(true);
}

// ---- Overlay ----

// The back-end's view of one object in the frame: speed |v_NO| in m/s (NaN when the back-end has none) and
// motion state.
struct OverlayObject {
  int id = -1;
  double speed_mps = std::numeric_limits<double>::quiet_NaN();
  frontend::MotionState motion = frontend::MotionState::kUnknown;
};

// "id speed km/h state": speed and state from `back` when given (speed left out when not finite), else
// the front-end's motion state alone.
inline std::string overlay_label(const frontend::FrameObject& o, const OverlayObject* back) {
  std::string s = std::to_string(o.id);
  if (back && std::isfinite(back->speed_mps) && std::abs(back->speed_mps) < 1e4) {
    char buf[32];
    std::snprintf(buf, sizeof(buf), " %.1f km/h", 3.6 * back->speed_mps);
    s += buf;
  }
  return s + " " + object::to_string(back ? back->motion : o.motion);
}

// The frame's image (8-bit gray, BGR or BGRA; other depths are scaled to 0..255) annotated: static features
// (object_id -1, which includes the features of objects the front-end classified static) as green dots, object features as dots in their object's colour, each object's box in its colour with
// overlay_label above it (inside when the box touches the top). Objects of the frame missing from `objects`
// are drawn with the front-end's motion state and no speed. An empty image gives an empty Mat.
inline cv::Mat draw_overlay(const cv::Mat& image, const frontend::FrontendFrame& frame,
                            const std::vector<OverlayObject>& objects) {
  if (image.empty()) return {};
  cv::Mat img8 = image;
  if (image.depth() != CV_8U) cv::normalize(image, img8, 0, 255, cv::NORM_MINMAX, CV_8U);
  cv::Mat out;
  if (img8.channels() == 1) cv::cvtColor(img8, out, cv::COLOR_GRAY2BGR);
  else if (img8.channels() == 4) cv::cvtColor(img8, out, cv::COLOR_BGRA2BGR);
  else out = img8.clone();
  if (out.channels() != 3) return {};

  // Coordinates clamped to a band around the image so that cvRound stays in range.
  const double W = out.cols, H = out.rows;
  auto px = [&](double u, double v) {
    return cv::Point(cvRound(std::clamp(u, -W, 2 * W)), cvRound(std::clamp(v, -H, 2 * H)));
  };
  auto finite_box = [](const frontend::FrameObject& o) {
    return std::isfinite(o.x1) && std::isfinite(o.y1) && std::isfinite(o.x2) && std::isfinite(o.y2);
  };
  for (const auto& o : frame.objects) {
    if (finite_box(o)) cv::rectangle(out, px(o.x1, o.y1), px(o.x2, o.y2), object_colour(o.id), 2, cv::LINE_8);
  }
  for (const auto& f : frame.features) {
    if (!std::isfinite(f.pixel.x()) || !std::isfinite(f.pixel.y())) continue;
    const cv::Scalar c = f.object_id < 0 ? overlay_static_colour() : object_colour(f.object_id);
    cv::circle(out, px(f.pixel.x(), f.pixel.y()), 3, c, cv::FILLED, cv::LINE_8);
  }
  for (const auto& o : frame.objects) {
    if (!finite_box(o)) continue;
    const OverlayObject* back = nullptr;
    for (const auto& b : objects) {
      if (b.id == o.id) back = &b;
    }
    const std::string label = overlay_label(o, back);
    int base = 0;
    const cv::Size sz = cv::getTextSize(label, report_detail::kFont, 0.5, 1, &base);
    const cv::Point tl = px(std::min(o.x1, o.x2), std::min(o.y1, o.y2));
    const int top = tl.y - sz.height - base - 4 >= 0 ? tl.y - sz.height - base - 4 : tl.y;  // inside at the top
    const cv::Rect bg(tl.x - 1, top, sz.width + 6, sz.height + base + 4);
    cv::rectangle(out, bg, object_colour(o.id), cv::FILLED, cv::LINE_8);
    cv::putText(out, label, {tl.x + 2, top + sz.height + 2}, report_detail::kFont, 0.5, cv::Scalar(255, 255, 255), 1,
                cv::LINE_AA);
  }
  return out;
}

}  // namespace dynavig::system
