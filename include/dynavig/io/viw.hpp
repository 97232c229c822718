#pragma once
// Reader of VIW 1 files: one visual-inertial-GNSS sliding-window problem in plain text, with the costs
// and times its peers (GTSAM, Ceres) reached on it (../shared/data/windows/README.md is the format's
// reference; this header follows its section 1).
//
// Layout: line 1 `VIW 1`, then the sections in a fixed order, each a header `NAME N` and exactly N data
// lines of space-separated tokens, and `END 0` last:
//   CAMERA 1 (fx fy cx cy width height), T_BC 1 (tx ty tz qx qy qz qw, camera -> body), IMU_NOISE 1,
//   IMU_INTEGRATION 1 (sample_period integration_sigma), GRAVITY 1, KEYFRAMES n (index t), IMU m
//   (t wx wy wz ax ay az), GNSS g (keyframe px py pz sigma), OBSERVATIONS o (keyframe landmark u v sigma),
//   PRIOR 1 (keyframe + 16-value state), PRIOR_SIGMA 1 (15), INITIAL n, LANDMARKS_INITIAL L, TRUTH n,
//   LANDMARKS_TRUTH L, REFERENCE r (kind labels... values...), END 0.
// The 16-value state is [p(3), q(x, y, z, w)(4), v(3), bg(3), ba(3)]: the NavState ambient layout.
//
// Every problem (bad magic, a section out of order or missing, a wrong count, a wrong token count, a
// non-number, NaN or inf, an index out of range, a non-unit quaternion, non-increasing times, a
// non-positive sigma, a truncated file, data after END) gives "FILE:LINE: problem" (result.hpp).

#include <array>
#include <cmath>
#include <cstdlib>
#include <string>
#include <utility>
#include <vector>

#include "dynavig/io/result.hpp"

namespace dynavig::io {

using ViwState = std::array<double, 16>;  // [p, q(x, y, z, w), v, bg, ba]

struct ViwCamera {
  double fx = 0, fy = 0, cx = 0, cy = 0;
  int width = 0, height = 0;
};

struct ViwImuSample {
  double t = 0;
  std::array<double, 3> gyro{}, acc{};  // rad/s, m/s^2 (specific force), body frame
};

struct ViwGnss {
  int keyframe = 0;
  std::array<double, 3> position{};  // world frame, m
  double sigma = 0;                  // isotropic, m
};

struct ViwObservation {
  int keyframe = 0;
  int landmark = 0;
  double u = 0, v = 0;  // px
  double sigma = 0;     // px
};

// A REFERENCE record: `kind`, its labels (term_truth: convention and term; other kinds: one name) and
// its numbers, e.g. {"term_truth", {"Ceres", "Imu"}, {9, 29.825...}} or {"cost_truth", {"Ceres"}, {6774.89...}}.
struct ViwReference {
  std::string kind;
  std::vector<std::string> labels;
  std::vector<double> values;
};

struct ViwWindow {
  std::string path;
  ViwCamera camera;
  std::array<double, 7> T_BC{};  // tx ty tz qx qy qz qw: P_B = R_BC P_C + t_BC
  double gyro_noise = 0, accel_noise = 0, gyro_bias_walk = 0, accel_bias_walk = 0;  // continuous-time densities
  double sample_period = 0, integration_sigma = 0;
  std::array<double, 3> gravity{};
  std::vector<double> keyframe_times;
  std::vector<ViwImuSample> imu;
  std::vector<ViwGnss> gnss;
  std::vector<ViwObservation> observations;
  int prior_keyframe = 0;
  ViwState prior_mean{};
  std::array<double, 15> prior_sigma{};
  std::vector<ViwState> initial, truth;
  std::vector<std::array<double, 3>> landmarks_initial, landmarks_truth;
  std::vector<ViwReference> reference;

  int num_keyframes() const { return int(keyframe_times.size()); }
  int num_landmarks() const { return int(landmarks_initial.size()); }

  // The first REFERENCE record of `kind` whose labels start with `labels`; null if none.
  const ViwReference* find_reference(const std::string& kind, const std::vector<std::string>& labels) const {
    for (const ViwReference& r : reference) {
      if (r.kind != kind || r.labels.size() < labels.size()) continue;
      bool match = true;
      for (std::size_t i = 0; i < labels.size(); ++i) match = match && r.labels[i] == labels[i];
      if (match) return &r;
    }
    return nullptr;
  }
  // The last value of that record (the cost, for cost_* and term_truth), or NaN if absent.
  double reference_value(const std::string& kind, const std::vector<std::string>& labels) const {
    const ViwReference* r = find_reference(kind, labels);
    return r && !r->values.empty() ? r->values.back() : std::nan("");
  }
};

namespace viw_detail {

class Parser {
 public:
  Parser(std::string path, std::vector<std::string> lines) : path_(std::move(path)), lines_(std::move(lines)) {}

  bool failed() const { return !error_.empty(); }
  const std::string& error() const { return error_; }
  std::size_t line_number() const { return next_; }  // 1-based number of the last line taken

  bool fail(std::size_t line, const std::string& problem) {
    if (error_.empty()) error_ = where(path_, line) + problem;
    return false;
  }

  // Takes the next line and splits it on single spaces; false at the end of the file.
  bool take(std::vector<std::string>* tokens, const std::string& expecting) {
    if (next_ >= lines_.size()) {
      return fail(lines_.size(), "unexpected end of file: expected " + expecting);
    }
    const std::string& line = lines_[next_++];
    tokens->clear();
    if (line.empty()) return fail(next_, "empty line: expected " + expecting);
    std::size_t begin = 0;
    while (true) {
      const std::size_t end = line.find(' ', begin);
      tokens->push_back(line.substr(begin, end == std::string::npos ? std::string::npos : end - begin));
      if (tokens->back().empty()) return fail(next_, "empty token (tokens are separated by one space)");
      if (end == std::string::npos) break;
      begin = end + 1;
    }
    return true;
  }

  // Header `NAME N`; returns N (or -1 after a failure). `exact` >= 0 demands that count.
  int section(const std::string& name, int exact = -1) {
    std::vector<std::string> t;
    if (!take(&t, "section header '" + name + " N'")) return -1;
    if (t.size() != 2 || t[0] != name) {
      fail(next_, "expected section header '" + name + " N', found '" + join(t) + "'");
      return -1;
    }
    int n = 0;
    if (!integer(t[1], &n) || n < 0) {
      fail(next_, "section " + name + ": count '" + t[1] + "' is not a non-negative integer");
      return -1;
    }
    if (exact >= 0 && n != exact) {
      fail(next_, "section " + name + " must have " + std::to_string(exact) + " line(s), has " + std::to_string(n));
      return -1;
    }
    return n;
  }

  // A data line of `section` with exactly `count` tokens (count < 0: at least -count).
  bool data(const std::string& section, int count, std::vector<std::string>* tokens) {
    if (!take(tokens, "a data line of section " + section)) return false;
    const int n = int(tokens->size());
    if ((count >= 0 && n != count) || (count < 0 && n < -count)) {
      return fail(next_, "section " + section + ": expected " + (count < 0 ? "at least " : "") +
                             std::to_string(count < 0 ? -count : count) + " fields, found " + std::to_string(n));
    }
    return true;
  }

  bool number(const std::string& tok, double* out) {
    std::string problem;
    if (!text::to_double(tok, out, &problem)) return fail(next_, problem);
    return true;
  }
  template <std::size_t N>
  bool numbers(const std::vector<std::string>& t, std::size_t first, std::array<double, N>* out) {
    for (std::size_t i = 0; i < N; ++i) {
      if (!number(t[first + i], &(*out)[i])) return false;
    }
    return true;
  }
  static bool integer(const std::string& tok, int* out) {
    if (tok.empty() || tok.size() > 9) return false;
    for (char c : tok) {
      if (c < '0' || c > '9') return false;
    }
    *out = std::atoi(tok.c_str());
    return true;
  }
  bool index(const std::string& tok, int limit, const char* what, int* out) {
    if (!integer(tok, out)) return fail(next_, std::string(what) + " '" + tok + "' is not a non-negative integer");
    if (*out >= limit) {
      return fail(next_, std::string(what) + " " + tok + " out of range [0, " + std::to_string(limit) + ")");
    }
    return true;
  }
  bool positive(double v, const char* what) {
    if (!(v > 0)) return fail(next_, std::string(what) + " must be positive");
    return true;
  }
  // A unit quaternion (x, y, z, w) at s[first..first+3]: |q| within 1e-9 of 1 (the file prints %.17g).
  bool unit_quaternion(const double* q) {
    const double norm = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
    if (!(std::abs(norm - 1.0) <= 1e-9)) {
      return fail(next_, "quaternion (qx qy qz qw) has norm " + std::to_string(norm) + ", not 1");
    }
    return true;
  }
  bool state(const std::vector<std::string>& t, std::size_t first, ViwState* s) {
    return numbers(t, first, s) && unit_quaternion(s->data() + 3);
  }

  bool at_end() const { return next_ >= lines_.size(); }

  static std::string join(const std::vector<std::string>& t) {
    std::string s;
    for (std::size_t i = 0; i < t.size(); ++i) s += (i ? " " : "") + t[i];
    return s;
  }

 private:
  std::string path_;
  std::vector<std::string> lines_;
  std::size_t next_ = 0;
  std::string error_;
};

inline bool parse(Parser& p, ViwWindow* w) {
  std::vector<std::string> t;
  if (!p.take(&t, "'VIW 1'")) return false;
  if (t.size() != 2 || t[0] != "VIW") return p.fail(1, "not a VIW file: line 1 must be 'VIW 1'");
  if (t[1] != "1") return p.fail(1, "unsupported VIW version '" + t[1] + "' (this reader reads version 1)");

  if (p.section("CAMERA", 1) < 0 || !p.data("CAMERA", 6, &t)) return false;
  std::array<double, 4> K{};
  if (!p.numbers(t, 0, &K)) return false;
  w->camera.fx = K[0], w->camera.fy = K[1], w->camera.cx = K[2], w->camera.cy = K[3];
  if (!Parser::integer(t[4], &w->camera.width) || !Parser::integer(t[5], &w->camera.height)) {
    return p.fail(p.line_number(), "CAMERA: width and height must be non-negative integers");
  }
  if (!p.positive(K[0], "CAMERA fx") || !p.positive(K[1], "CAMERA fy")) return false;

  if (p.section("T_BC", 1) < 0 || !p.data("T_BC", 7, &t) || !p.numbers(t, 0, &w->T_BC) ||
      !p.unit_quaternion(w->T_BC.data() + 3)) {
    return false;
  }

  std::array<double, 4> noise{};
  if (p.section("IMU_NOISE", 1) < 0 || !p.data("IMU_NOISE", 4, &t) || !p.numbers(t, 0, &noise)) return false;
  for (double v : noise) {
    if (!(v >= 0)) return p.fail(p.line_number(), "IMU_NOISE densities must be non-negative");
  }
  w->gyro_noise = noise[0], w->accel_noise = noise[1], w->gyro_bias_walk = noise[2], w->accel_bias_walk = noise[3];

  std::array<double, 2> integration{};
  if (p.section("IMU_INTEGRATION", 1) < 0 || !p.data("IMU_INTEGRATION", 2, &t) || !p.numbers(t, 0, &integration) ||
      !p.positive(integration[0], "IMU_INTEGRATION sample_period")) {
    return false;
  }
  if (!(integration[1] >= 0)) return p.fail(p.line_number(), "IMU_INTEGRATION integration_sigma must be non-negative");
  w->sample_period = integration[0], w->integration_sigma = integration[1];

  if (p.section("GRAVITY", 1) < 0 || !p.data("GRAVITY", 3, &t) || !p.numbers(t, 0, &w->gravity)) return false;

  const int n = p.section("KEYFRAMES");
  if (n < 0) return false;
  if (n < 1) return p.fail(p.line_number(), "KEYFRAMES: a window needs at least one keyframe");
  for (int k = 0; k < n; ++k) {
    if (!p.data("KEYFRAMES", 2, &t)) return false;
    int index = 0;
    double time = 0;
    if (!p.index(t[0], n, "keyframe index", &index) || !p.number(t[1], &time)) return false;
    if (index != k) return p.fail(p.line_number(), "KEYFRAMES: index " + t[0] + " where " + std::to_string(k) + " was expected");
    if (k > 0 && !(time > w->keyframe_times.back())) return p.fail(p.line_number(), "KEYFRAMES: times must increase");
    w->keyframe_times.push_back(time);
  }

  const int m = p.section("IMU");
  if (m < 0) return false;
  for (int i = 0; i < m; ++i) {
    if (!p.data("IMU", 7, &t)) return false;
    std::array<double, 7> s{};
    if (!p.numbers(t, 0, &s)) return false;
    if (i > 0 && !(s[0] > w->imu.back().t)) return p.fail(p.line_number(), "IMU: time stamps must increase");
    w->imu.push_back({s[0], {s[1], s[2], s[3]}, {s[4], s[5], s[6]}});
  }

  const int g = p.section("GNSS");
  if (g < 0) return false;
  for (int i = 0; i < g; ++i) {
    if (!p.data("GNSS", 5, &t)) return false;
    ViwGnss fix;
    std::array<double, 4> v{};
    if (!p.index(t[0], n, "GNSS keyframe index", &fix.keyframe) || !p.numbers(t, 1, &v) ||
        !p.positive(v[3], "GNSS sigma")) {
      return false;
    }
    fix.position = {v[0], v[1], v[2]};
    fix.sigma = v[3];
    w->gnss.push_back(fix);
  }

  // Landmark indices are checked once L is known (LANDMARKS_INITIAL comes later).
  const int o = p.section("OBSERVATIONS");
  if (o < 0) return false;
  std::vector<std::size_t> observation_lines;
  for (int i = 0; i < o; ++i) {
    if (!p.data("OBSERVATIONS", 5, &t)) return false;
    ViwObservation obs;
    std::array<double, 3> v{};
    if (!p.index(t[0], n, "observation keyframe index", &obs.keyframe)) return false;
    if (!Parser::integer(t[1], &obs.landmark)) {
      return p.fail(p.line_number(), "landmark index '" + t[1] + "' is not a non-negative integer");
    }
    if (!p.numbers(t, 2, &v) || !p.positive(v[2], "observation sigma_px")) return false;
    obs.u = v[0], obs.v = v[1], obs.sigma = v[2];
    w->observations.push_back(obs);
    observation_lines.push_back(p.line_number());
  }

  if (p.section("PRIOR", 1) < 0 || !p.data("PRIOR", 17, &t) ||
      !p.index(t[0], n, "PRIOR keyframe index", &w->prior_keyframe) || !p.state(t, 1, &w->prior_mean)) {
    return false;
  }
  if (p.section("PRIOR_SIGMA", 1) < 0 || !p.data("PRIOR_SIGMA", 15, &t) || !p.numbers(t, 0, &w->prior_sigma)) {
    return false;
  }
  for (double s : w->prior_sigma) {
    if (!p.positive(s, "PRIOR_SIGMA")) return false;
  }

  auto states = [&](const char* name, std::vector<ViwState>* out) {
    const int count = p.section(name, n);
    if (count < 0) return false;
    for (int k = 0; k < count; ++k) {
      ViwState s{};
      if (!p.data(name, 16, &t) || !p.state(t, 0, &s)) return false;
      out->push_back(s);
    }
    return true;
  };
  auto points = [&](const char* name, int exact, std::vector<std::array<double, 3>>* out) {
    const int count = p.section(name, exact);
    if (count < 0) return -1;
    for (int j = 0; j < count; ++j) {
      std::array<double, 3> x{};
      if (!p.data(name, 3, &t) || !p.numbers(t, 0, &x)) return -1;
      out->push_back(x);
    }
    return count;
  };

  if (!states("INITIAL", &w->initial)) return false;
  const int L = points("LANDMARKS_INITIAL", -1, &w->landmarks_initial);
  if (L < 0) return false;
  for (std::size_t i = 0; i < w->observations.size(); ++i) {
    if (w->observations[i].landmark >= L) {
      return p.fail(observation_lines[i], "landmark index " + std::to_string(w->observations[i].landmark) +
                                              " out of range [0, " + std::to_string(L) + ") (LANDMARKS_INITIAL)");
    }
  }
  if (!states("TRUTH", &w->truth)) return false;
  if (points("LANDMARKS_TRUTH", L, &w->landmarks_truth) < 0) return false;

  const int r = p.section("REFERENCE");
  if (r < 0) return false;
  for (int i = 0; i < r; ++i) {
    if (!p.data("REFERENCE", -3, &t)) return false;
    ViwReference ref;
    ref.kind = t[0];
    const std::size_t num_labels = ref.kind == "term_truth" ? 2 : 1;
    if (t.size() < 1 + num_labels + 1) {
      return p.fail(p.line_number(), "REFERENCE " + ref.kind + ": expected " + std::to_string(num_labels) +
                                         " label(s) and at least one value");
    }
    for (std::size_t k = 1; k <= num_labels; ++k) ref.labels.push_back(t[k]);
    for (std::size_t k = 1 + num_labels; k < t.size(); ++k) {
      double v = 0;
      if (!p.number(t[k], &v)) return false;
      ref.values.push_back(v);
    }
    w->reference.push_back(std::move(ref));
  }

  if (p.section("END", 0) < 0) return false;
  if (!p.at_end()) return p.fail(p.line_number() + 1, "data after 'END 0'");
  return true;
}

}  // namespace viw_detail

// Parses VIW text; `path` names the source in messages.
inline Result<ViwWindow> parse_viw(const std::string& path, std::vector<std::string> lines) {
  viw_detail::Parser parser(path, std::move(lines));
  ViwWindow window;
  window.path = path;
  if (!viw_detail::parse(parser, &window)) return Result<ViwWindow>::failure(parser.error());
  return Result<ViwWindow>::success(std::move(window));
}

inline Result<ViwWindow> read_viw(const std::string& path) {
  std::vector<std::string> lines;
  std::string error;
  if (!text::read_lines(path, &lines, &error)) return Result<ViwWindow>::failure(error);
  return parse_viw(path, std::move(lines));
}

}  // namespace dynavig::io
