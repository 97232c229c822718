// VIW reader (io/viw.hpp): a small hand-made window parses to the right values; each kind of malformed
// file gives "FILE:LINE: problem" naming the right line; the shared window10.viw (when present) has the
// README's structure, counts, unit quaternions and REFERENCE records.
#include <doctest/doctest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "dynavig/io/viw.hpp"

using namespace dynavig::io;

namespace {

bool contains(const std::string& s, const std::string& what) { return s.find(what) != std::string::npos; }

// A valid two-keyframe window, one line per entry (line i + 1 of the file is lines[i]).
std::vector<std::string> small_window() {
  return {
      "VIW 1",
      "CAMERA 1",
      "700 700 600 180 1242 375",
      "T_BC 1",
      "1 0 0.8 -0.5 0.5 -0.5 0.5",
      "IMU_NOISE 1",
      "0.00017 0.002 1.9e-05 0.003",
      "IMU_INTEGRATION 1",
      "0.01 0.0001",
      "GRAVITY 1",
      "0 0 -9.81",
      "KEYFRAMES 2",
      "0 3",
      "1 3.1000000000000001",
      "IMU 2",
      "3.0049999999999999 0 0 0.01 0.1 0 9.81",
      "3.0150000000000001 0 0 0.01 0.1 0 9.81",
      "GNSS 1",
      "1 1 2 3 0.5",
      "OBSERVATIONS 2",
      "0 0 600 180 1",
      "1 1 610.5 181.25 1",
      "PRIOR 1",
      "0 0 0 0 0 0 0 1 10 0 0 0 0 0 0 0 0",
      "PRIOR_SIGMA 1",
      "0.1 0.1 0.1 0.01 0.01 0.01 0.1 0.1 0.1 0.001 0.001 0.001 0.01 0.01 0.01",
      "INITIAL 2",
      "0 0 0 0 0 0 1 10 0 0 0 0 0 0 0 0",
      "1 0 0 0 0 0.70710678118654757 0.70710678118654757 10 0 0 0 0 0 0 0 0",
      "LANDMARKS_INITIAL 2",
      "20 1 0",
      "25 -2 1",
      "TRUTH 2",
      "0 0 0 0 0 0 1 10 0 0 0.003 -0.002 0.004 0.08 -0.05 0.12",
      "1 0 0 0 0 0 1 10 0 0 0.003 -0.002 0.004 0.08 -0.05 0.12",
      "LANDMARKS_TRUTH 2",
      "20 1 0",
      "25 -2 1",
      "REFERENCE 3",
      "cost_truth Ceres 12.5",
      "term_truth Ceres Imu 1 1.25",
      "solver Ceres_DENSE_SCHUR_tol=0 4501.8 10 48.8 10 48.2 49.9 10 4501.9",
      "END 0",
  };
}

Result<ViwWindow> parse(std::vector<std::string> lines) { return parse_viw("w.viw", std::move(lines)); }

// Replaces line `number` (1-based) and parses.
Result<ViwWindow> with_line(int number, const std::string& text) {
  auto lines = small_window();
  lines[std::size_t(number - 1)] = text;
  return parse(lines);
}

}  // namespace

TEST_CASE("VIW: a small valid window parses to its values") {
  const auto r = parse(small_window());
  REQUIRE_MESSAGE(r.ok(), r.error);
  const ViwWindow& w = r.value;
  CHECK(w.path == "w.viw");
  CHECK(w.camera.fx == 700);
  CHECK(w.camera.cy == 180);
  CHECK(w.camera.width == 1242);
  CHECK(w.camera.height == 375);
  CHECK(w.T_BC[2] == 0.8);
  CHECK(w.T_BC[6] == 0.5);
  CHECK(w.gyro_noise == 0.00017);
  CHECK(w.accel_bias_walk == 0.003);
  CHECK(w.sample_period == 0.01);
  CHECK(w.integration_sigma == 0.0001);
  CHECK(w.gravity[2] == -9.81);
  REQUIRE(w.num_keyframes() == 2);
  CHECK(w.keyframe_times[1] == 3.1000000000000001);
  REQUIRE(w.imu.size() == 2);
  CHECK(w.imu[1].t == 3.0150000000000001);
  CHECK(w.imu[0].gyro[2] == 0.01);
  CHECK(w.imu[0].acc[2] == 9.81);
  REQUIRE(w.gnss.size() == 1);
  CHECK(w.gnss[0].keyframe == 1);
  CHECK(w.gnss[0].position[2] == 3);
  CHECK(w.gnss[0].sigma == 0.5);
  REQUIRE(w.observations.size() == 2);
  CHECK(w.observations[1].keyframe == 1);
  CHECK(w.observations[1].landmark == 1);
  CHECK(w.observations[1].u == 610.5);
  CHECK(w.observations[1].v == 181.25);
  CHECK(w.prior_keyframe == 0);
  CHECK(w.prior_mean[6] == 1);
  CHECK(w.prior_mean[7] == 10);
  CHECK(w.prior_sigma[14] == 0.01);
  REQUIRE(w.initial.size() == 2);
  CHECK(w.initial[1][5] == 0.70710678118654757);
  REQUIRE(w.truth.size() == 2);
  CHECK(w.truth[0][10] == 0.003);  // gyro bias first
  CHECK(w.truth[0][13] == 0.08);
  REQUIRE(w.num_landmarks() == 2);
  CHECK(w.landmarks_truth[1][1] == -2);
  REQUIRE(w.reference.size() == 3);
  CHECK(w.reference_value("cost_truth", {"Ceres"}) == 12.5);
  CHECK(w.reference_value("term_truth", {"Ceres", "Imu"}) == 1.25);
  const ViwReference* term = w.find_reference("term_truth", {"Ceres", "Imu"});
  REQUIRE(term);
  CHECK(term->values.size() == 2);
  CHECK(term->values[0] == 1);
  const ViwReference* solver = w.find_reference("solver", {"Ceres_DENSE_SCHUR_tol=0"});
  REQUIRE(solver);
  CHECK(solver->values.size() == 8);
  CHECK(std::isnan(w.reference_value("cost_truth", {"GTSAM"})));
}

TEST_CASE("VIW: malformed files give FILE:LINE: problem") {
  struct Case {
    int line;  // the line replaced (0: see `lines`)
    std::string text;
    int error_line;
    std::string problem;
  };
  const std::vector<Case> cases = {
      {1, "VIX 1", 1, "not a VIW file"},
      {1, "VIW 2", 1, "unsupported VIW version"},
      {2, "T_BC 1", 2, "expected section header 'CAMERA N'"},
      {2, "CAMERA 2", 2, "must have 1 line"},
      {3, "700 700 600 180 1242", 3, "expected 6 fields, found 5"},
      {3, "700 700 600 18x0 1242 375", 3, "not a number: '18x0'"},
      {3, "700 nan 600 180 1242 375", 3, "non-finite value 'nan'"},
      {3, "700 700 600 180 1242.5 375", 3, "width and height"},
      {3, "700  700 600 180 1242 375", 3, "empty token"},
      {5, "1 0 0.8 -0.5 0.5 -0.5 0.6", 5, "quaternion"},
      {9, "0 0.0001", 9, "sample_period must be positive"},
      {12, "KEYFRAMES x", 12, "not a non-negative integer"},
      {14, "1 2.9", 14, "times must increase"},
      {14, "0 3.1", 14, "index 0 where 1 was expected"},
      {17, "3.0049999999999999 0 0 0.01 0.1 0 9.81", 17, "IMU: time stamps must increase"},
      {17, "3.015 0 0 0.01 0.1 0 inf", 17, "non-finite"},
      {19, "2 1 2 3 0.5", 19, "GNSS keyframe index 2 out of range [0, 2)"},
      {19, "1 1 2 3 0", 19, "GNSS sigma must be positive"},
      {22, "1 2 610.5 181.25 1", 22, "landmark index 2 out of range [0, 2)"},
      {22, "1 -1 610.5 181.25 1", 22, "landmark index '-1'"},
      {22, "1 1 610.5 181.25 -1", 22, "sigma_px must be positive"},
      {24, "0 0 0 0 0 0 0 1 10 0 0 0 0 0 0 0", 24, "expected 17 fields, found 16"},
      {26, "0.1 0.1 0.1 0.01 0.01 0.01 0.1 0.1 0.1 0.001 0.001 0 0.01 0.01 0.01", 26, "PRIOR_SIGMA must be positive"},
      {27, "INITIAL 3", 27, "must have 2 line(s), has 3"},
      {29, "1 0 0 0 0 0.7 0.7 10 0 0 0 0 0 0 0 0", 29, "norm"},
      {36, "LANDMARKS_TRUTH 1", 36, "must have 2 line(s), has 1"},
      {40, "cost_truth Ceres", 40, "at least 3 fields"},
      {41, "term_truth Ceres Imu", 41, "expected 2 label(s) and at least one value"},
      {43, "END 1", 43, "must have 0 line(s)"},
      {43, "", 43, "empty line"},
  };
  for (const Case& c : cases) {
    CAPTURE(c.text);
    const auto r = with_line(c.line, c.text);
    REQUIRE_FALSE(r.ok());
    CHECK_MESSAGE(contains(r.error, "w.viw:" + std::to_string(c.error_line) + ": "), r.error);
    CHECK_MESSAGE(contains(r.error, c.problem), r.error);
  }

  SUBCASE("truncated file") {
    auto lines = small_window();
    lines.resize(21);  // ends inside OBSERVATIONS
    const auto r = parse(lines);
    REQUIRE_FALSE(r.ok());
    CHECK_MESSAGE(contains(r.error, "w.viw:21: unexpected end of file: expected a data line of section OBSERVATIONS"),
                  r.error);
  }
  SUBCASE("data after END") {
    auto lines = small_window();
    lines.push_back("extra");
    const auto r = parse(lines);
    REQUIRE_FALSE(r.ok());
    CHECK_MESSAGE(contains(r.error, "w.viw:44: data after 'END 0'"), r.error);
  }
  SUBCASE("missing file") {
    const auto r = read_viw("/nonexistent/window.viw");
    REQUIRE_FALSE(r.ok());
    CHECK(contains(r.error, "/nonexistent/window.viw:0: cannot open file"));
  }
  SUBCASE("CRLF line ends are accepted, as the other readers do") {
    const std::filesystem::path path = std::filesystem::temp_directory_path() / "dynavig_test_viw_crlf.viw";
    {
      std::ofstream out(path, std::ios::binary);
      for (const std::string& line : small_window()) out << line << "\r\n";
    }
    const auto r = read_viw(path.string());
    CHECK_MESSAGE(r.ok(), r.error);
    std::filesystem::remove(path);
  }
}

TEST_CASE("VIW: the shared window10.viw has the README's structure") {
  const std::string path = std::string(DYNAVIG_SHARED_DATA) + "/windows/window10.viw";
  if (!std::filesystem::exists(path)) {
    WARN_MESSAGE(false, "SKIPPED: " << path << " is missing (../shared/data beside the clone); the VIW file test did not run");
    return;
  }
  const auto r = read_viw(path);
  REQUIRE_MESSAGE(r.ok(), r.error);
  const ViwWindow& w = r.value;
  CHECK(w.num_keyframes() == 10);
  CHECK(w.imu.size() == 90);
  CHECK(w.gnss.size() == 10);
  CHECK(w.num_landmarks() == 1500);
  CHECK(w.observations.size() == 6801);
  CHECK(w.reference.size() == 48);
  CHECK(w.prior_keyframe == 0);
  CHECK(w.camera.width == 1242);
  CHECK(w.camera.height == 375);
  CHECK(w.gravity[2] == -9.81);
  CHECK(w.sample_period == 0.01);
  CHECK(w.integration_sigma == 1e-4);
  // T_BC: t = (1, 0, 0.8), q = (-0.5, 0.5, -0.5, 0.5) (README §2).
  const std::array<double, 7> T_BC = {1, 0, 0.8, -0.5, 0.5, -0.5, 0.5};
  for (int i = 0; i < 7; ++i) CHECK(w.T_BC[std::size_t(i)] == T_BC[std::size_t(i)]);
  // Keyframes at 3.0 + 0.1 k; 10 IMU samples strictly inside each interval.
  for (int k = 0; k < 10; ++k) CHECK(std::abs(w.keyframe_times[std::size_t(k)] - (3.0 + 0.1 * k)) < 1e-12);
  for (int k = 0; k + 1 < 10; ++k) {
    int inside = 0;
    for (const ViwImuSample& s : w.imu) inside += s.t > w.keyframe_times[std::size_t(k)] && s.t < w.keyframe_times[std::size_t(k) + 1];
    CHECK(inside == 10);
  }
  // Unit quaternions with qw >= 0, and INITIAL biases zero.
  for (const auto* states : {&w.initial, &w.truth}) {
    for (const ViwState& s : *states) {
      CHECK(std::abs(std::sqrt(s[3] * s[3] + s[4] * s[4] + s[5] * s[5] + s[6] * s[6]) - 1) < 1e-12);
      CHECK(s[6] >= 0);
    }
  }
  for (const ViwState& s : w.initial) {
    for (int i = 10; i < 16; ++i) CHECK(s[std::size_t(i)] == 0);
  }
  // Observations sorted by keyframe; every landmark seen 2-10 times.
  std::vector<int> seen(1500, 0);
  for (std::size_t i = 0; i < w.observations.size(); ++i) {
    if (i > 0) CHECK(w.observations[i].keyframe >= w.observations[i - 1].keyframe);
    ++seen[std::size_t(w.observations[i].landmark)];
  }
  for (int n : seen) CHECK((n >= 2 && n <= 10));
  CHECK(w.reference_value("cost_truth", {"Ceres"}) == doctest::Approx(6774.893164).epsilon(1e-9));
  CHECK(w.reference_value("cost_initial", {"Ceres"}) == doctest::Approx(14309967.8164).epsilon(1e-9));
  CHECK(w.reference_value("cost_optimum", {"Ceres"}) == doctest::Approx(4498.93658436).epsilon(1e-9));
  CHECK(w.reference_value("term_truth", {"Ceres", "Imu"}) == doctest::Approx(29.825356).epsilon(1e-7));
  CHECK(w.reference_value("term_truth", {"Ceres", "Reprojection"}) == doctest::Approx(6684.651016).epsilon(1e-9));
}
