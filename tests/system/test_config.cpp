// The YAML configuration (system/config.hpp): config/default.yaml is the defaults, every member is read and
// written, each kind of bad input gives a message with the file and the key path.
#include "dynavig/system/config.hpp"

#include <doctest/doctest.h>

#include <fstream>
#include <map>
#include <sstream>
#include <type_traits>

#include "support/scratch_dir.hpp"

// A namespace per file: the system tests build as one translation unit (tests/system/CMakeLists.txt).
namespace test_config {

using namespace dynavig;
using system::SystemConfig;

namespace {

// Number of members of an aggregate: the most initialisers T{...} takes (AnyField converts to any member
// type, so no brace elision happens for members that are not arrays).
struct AnyField {
  template <typename T>
  operator T() const;
};
// Fewer initialisers than members is the point of the probe, in an unevaluated context; clang warns anyway.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmissing-field-initializers"
template <typename T, typename... A>
auto braces(int) -> decltype(T{std::declval<A>()...}, std::true_type{});
#pragma GCC diagnostic pop
template <typename T, typename...>
std::false_type braces(...);
template <typename T, typename... A>
constexpr std::size_t field_count() {
  if constexpr (decltype(braces<T, A..., AnyField>(0))::value) {
    return field_count<T, A..., AnyField>();
  } else {
    return sizeof...(A);
  }
}

// Every visited member as (key path, exact text), in visit order.
struct Flatten {
  std::vector<std::pair<std::string, std::string>> entries;
  std::vector<std::string> path;
  std::map<std::string, int> members;  // group path -> entries directly in it

  std::string at(const char* key) const {
    std::string s;
    for (const auto& p : path) s += p + ".";
    return s + key;
  }
  std::string here() const {
    std::string s;
    for (const auto& p : path) s += (s.empty() ? "" : ".") + p;
    return s;
  }
  static std::string text(double x) {
    char buf[40];
    std::snprintf(buf, sizeof buf, "%.17g", x);
    return buf;
  }
  static std::string text(int x) { return "int " + std::to_string(x); }
  static std::string text(bool x) { return x ? "true" : "false"; }
  template <typename T>
  void value(const char* key, const T& x, const system::config_detail::Bound&, const char*) {
    ++members[here()];
    entries.emplace_back(at(key), text(x));
  }
  template <int N>
  void value(const char* key, const Eigen::Matrix<double, N, 1>& x, const system::config_detail::Bound&, const char*) {
    ++members[here()];
    for (int i = 0; i < N; ++i) entries.emplace_back(at(key) + "[" + std::to_string(i) + "]", text(x(i)));
  }
  template <typename E, std::size_t K>
  void choice(const char* key, const E& x, const system::config_detail::Names<E, K>&, const char*) {
    ++members[here()];
    entries.emplace_back(at(key), "enum " + std::to_string(int(x)));
  }
  template <typename Body>
  void group(const char* key, const char*, Body&& body) {
    ++members[here()];
    path.push_back(key);
    members[here()];
    body();
    path.pop_back();
  }
  void check(bool, const char*, const std::string&) {}
};

std::vector<std::pair<std::string, std::string>> flatten(SystemConfig c) {
  Flatten f;
  system::visit_config(f, c);
  return f.entries;
}

// Moves every member to another value its bound allows.
struct Perturb {
  static double moved(double x, const system::config_detail::Bound& b) {
    for (double y : {x + 0.5 * (1 + std::abs(x)), 0.5 * (x + b.hi), 0.5 * (x + b.lo)}) {
      if (std::isfinite(y) && y != x && b.holds(y)) return y;
    }
    FAIL("no other value in the bound for " << x);
    return x;
  }
  void value(const char*, double& x, const system::config_detail::Bound& b, const char*) { x = moved(x, b); }
  void value(const char*, int& x, const system::config_detail::Bound& b, const char*) { x = b.holds(x + 1) ? x + 1 : x - 1; }
  void value(const char*, bool& x, const system::config_detail::Bound&, const char*) { x = !x; }
  template <int N>
  void value(const char*, Eigen::Matrix<double, N, 1>& x, const system::config_detail::Bound& b, const char*) {
    for (int i = 0; i < N; ++i) x(i) = moved(x(i), b);
  }
  template <typename E, std::size_t K>
  void choice(const char*, E& x, const system::config_detail::Names<E, K>& names, const char*) {
    for (std::size_t i = 0; i < K; ++i) {
      if (names[i].second == x) {
        x = names[(i + 1) % K].second;
        return;
      }
    }
  }
  template <typename Body>
  void group(const char*, const char*, Body&& body) {
    body();
  }
  void check(bool, const char*, const std::string&) {}
};

SystemConfig perturbed() {
  SystemConfig c;
  Perturb p;
  system::visit_config(p, c);
  return c;
}

std::string read_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

const std::string kDefaultYaml = std::string(DYNAVIG_SOURCE_DIR) + "/config/default.yaml";

io::Result<SystemConfig> parse(const std::string& text) { return system::parse_config("my.yaml", text, SystemConfig{}); }

// The failure of `text`, which must fail.
std::string error_of(const std::string& text) {
  const auto r = parse(text);
  CHECK_FALSE(r.ok());
  return r.error;
}

}  // namespace

TEST_CASE("every member of the option structs is configured") {
  Flatten f;
  SystemConfig c;
  system::visit_config(f, c);
  // Not configured: camera and T_BC (estimator), camera, width and height (frontend): from the calibration.
  CHECK(f.members[""] == field_count<SystemConfig>());
  CHECK(f.members["estimator"] == field_count<system::EstimatorOptions>() - 2);
  CHECK(f.members["estimator.imu_noise"] == field_count<imu::ImuNoise<double>>());
  CHECK(f.members["estimator.motion_noise"] == field_count<motion::ConstantVelocityNoise<double>>());
  CHECK(f.members["frontend"] == field_count<frontend::FrontendConfig>() - 3);
  CHECK(f.members["objects"] == field_count<system::ObjectTrackerOptions>());
  CHECK(f.members["objects.motion_state"] == field_count<object::MotionStateOptions<double>>());
  CHECK(f.members["objects.priors"] == object::kNumObjectClasses);
  for (const char* cls : system::config_detail::kClassKeys) {
    CHECK(f.members[std::string("objects.priors.") + cls] == field_count<object::ClassPrior<double>>());
  }
  // PriorHeights is its class array alone.
  CHECK(sizeof(object::PriorHeights<double>) == object::kNumObjectClasses * sizeof(object::ClassPrior<double>));
}

TEST_CASE("field_count counts the members of an aggregate with the option structs' kinds of members") {
  struct Probe {
    int a = 1;
    double b = 2, c = 3;
    bool d = true;
    Eigen::Vector3d e = Eigen::Vector3d::Zero();
    SE3d f;
    imu::ImuNoise<double> g;
    system::ObjectMotionModel h = system::ObjectMotionModel::kCtrv;
  };
  CHECK(field_count<Probe>() == 8);
}

TEST_CASE("config/default.yaml holds exactly the struct defaults, documented") {
  const std::string text = read_file(kDefaultYaml);
  REQUIRE_MESSAGE(!text.empty(), kDefaultYaml << " is missing or empty");
  // Read over perturbed values: every member must be in the file, with the struct's default.
  const auto r = system::parse_config(kDefaultYaml, text, perturbed());
  REQUIRE_MESSAGE(r.ok(), r.error);
  CHECK(flatten(r.value) == flatten(SystemConfig{}));
  // The file is config_text(defaults): its comments are the visitor's documentation of each member.
  const std::string expected = system::config_text(SystemConfig{});
  if (text != expected) {
    std::ofstream("default.yaml.generated") << expected;
    FAIL_CHECK("config/default.yaml differs from config_text(SystemConfig{}); after a change of the options, "
               "copy the generated default.yaml.generated (in the test's working directory) over it");
  }
}

TEST_CASE("write_config and read_config round trip every member") {
  const SystemConfig changed = perturbed();
  const auto before = flatten(SystemConfig{}), after = flatten(changed);
  REQUIRE(before.size() == after.size());
  for (std::size_t i = 0; i < before.size(); ++i) {
    INFO(before[i].first);
    CHECK(before[i].second != after[i].second);  // Perturb moved every member
  }
  test::ScratchDir dir("config");
  const std::string path = dir.path("changed.yaml");
  std::string error;
  REQUIRE(system::write_config(path, changed, &error));
  const auto r = system::read_config(path, SystemConfig{});
  REQUIRE_MESSAGE(r.ok(), r.error);
  CHECK(flatten(r.value) == after);
  CHECK(r.value.objects.model == system::ObjectMotionModel::kConstantVelocity);

  CHECK_FALSE(system::write_config(dir.path("no/such/dir/x.yaml"), changed, &error));
  CHECK(error.find("no/such/dir/x.yaml: cannot write") != std::string::npos);
}

TEST_CASE("only the keys given override the defaults") {
  const auto r = parse(
      "estimator:\n"
      "  window_size: 7\n"
      "  use_gnss: false   # VIO\n"
      "  gravity: [0, 0, -9.80665]\n"
      "  imu_noise:\n"
      "    gyro_noise: 2.5e-4\n"
      "frontend: { max_features: 400, min_score: 0.5 }\n"
      "objects:\n"
      "  model: ctrv   # trailing comments after strings are comments\n"
      "  priors:\n"
      "    truck: { height: 3.5 }\n"
      "  motion_state:\n"
      "    min_pairs: 3\n"
      "  sigma_velocity: [0.1, 1, 1, 0.1]\n");
  REQUIRE_MESSAGE(r.ok(), r.error);
  SystemConfig expected;
  expected.estimator.window_size = 7;
  expected.estimator.use_gnss = false;
  expected.estimator.gravity = Eigen::Vector3d(0, 0, -9.80665);
  expected.estimator.imu_noise.gyro_noise = 2.5e-4;
  expected.frontend.max_features = 400;
  expected.frontend.min_score = 0.5;
  expected.objects.model = system::ObjectMotionModel::kCtrv;
  expected.objects.priors.classes[int(object::ObjectClass::kTruck)].height = 3.5;
  expected.objects.motion_state.min_pairs = 3;
  expected.objects.sigma_velocity = Eigen::Vector4d(0.1, 1, 1, 0.1);
  CHECK(flatten(r.value) == flatten(expected));
  // Not the struct defaults but the given ones stay where no key is.
  SystemConfig base = perturbed();
  const auto over = system::parse_config("x.yaml", "frontend:\n  max_features: 400\n", base);
  REQUIRE(over.ok());
  base.frontend.max_features = 400;
  CHECK(flatten(over.value) == flatten(base));
}

TEST_CASE("an empty file, comments only, or only the directive: the defaults") {
  for (const std::string text : {"", "\n\n", "# nothing here\n  # indented\n", "%YAML:1.0\n", "%YAML:1.0\n---\n"}) {
    INFO(text);
    const auto r = parse(text);
    REQUIRE_MESSAGE(r.ok(), r.error);
    CHECK(flatten(r.value) == flatten(SystemConfig{}));
  }
}

TEST_CASE("unknown sections and keys are errors, with their path") {
  CHECK(error_of("estimatr:\n  window_size: 3\n").find("my.yaml: unknown section 'estimatr' (sections: estimator, "
                                                        "frontend, objects)") == 0);
  CHECK(error_of("estimator:\n  window_sise: 3\n").find("my.yaml: estimator.window_sise: unknown key (keys of "
                                                         "estimator: window_size, use_gnss") == 0);
  CHECK(error_of("objects:\n  priors:\n    bus: { height: 3 }\n").find("my.yaml: objects.priors.bus: unknown key") == 0);
  CHECK(error_of("objects:\n  priors:\n    car: { heigth: 3 }\n").find("my.yaml: objects.priors.car.heigth: unknown key") ==
        0);
  // The struct members that come from the calibration are not keys.
  CHECK(error_of("estimator:\n  T_BC: [0, 0, 0]\n").find("my.yaml: estimator.T_BC: unknown key") == 0);
  CHECK(error_of("frontend:\n  width: 1242\n").find("my.yaml: frontend.width: unknown key") == 0);
  // An unknown key is reported before a bad value that follows it.
  CHECK(error_of("estimator:\n  windw: 1\n  window_size: 1\n").find("my.yaml: estimator.windw: unknown key") == 0);
  CHECK(error_of("estimator:\n  window_size: 3\n  window_size: 4\n") == "my.yaml: estimator.window_size: duplicate key");
  CHECK(error_of("frontend: {}\nfrontend: {}\n") == "my.yaml: frontend: duplicate key");
}

TEST_CASE("wrong types are errors") {
  CHECK(error_of("estimator:\n  window_size: ten\n") ==
        "my.yaml: estimator.window_size: expected an integer, got the string 'ten'");
  CHECK(error_of("estimator:\n  window_size: 10.5\n") ==
        "my.yaml: estimator.window_size: expected an integer, got the number 10.5");
  CHECK(error_of("estimator:\n  pixel_sigma: [1]\n") == "my.yaml: estimator.pixel_sigma: expected a number, got a sequence");
  CHECK(error_of("estimator:\n  pixel_sigma: \"1\"\n") ==
        "my.yaml: estimator.pixel_sigma: expected a number, got the string '1'");
  CHECK(error_of("estimator:\n  use_gnss: 1\n") == "my.yaml: estimator.use_gnss: expected true or false, got the integer 1");
  CHECK(error_of("estimator:\n  use_gnss: yes\n") ==
        "my.yaml: estimator.use_gnss: expected true or false, got the string 'yes'");
  CHECK(error_of("estimator: 3\n") == "my.yaml: estimator: expected a map of keys, got the integer 3");
  CHECK(error_of("estimator:\n  imu_noise: 0.1\n") ==
        "my.yaml: estimator.imu_noise: expected a map of keys, got the number 0.1");
  CHECK(error_of("objects:\n  model: kalman\n") ==
        "my.yaml: objects.model: expected one of dynamics, constant_velocity, ctrv, got 'kalman'");
  CHECK(error_of("objects:\n  model: 2\n") ==
        "my.yaml: objects.model: expected one of dynamics, constant_velocity, ctrv, got the integer 2");
  CHECK(error_of("- 1\n- 2\n") == "my.yaml:1: the top level is a sequence, not a map of sections (estimator, frontend, objects)");
  CHECK(error_of("[1, 2]\n") == "my.yaml:1: the top level is a sequence, not a map of sections (estimator, frontend, objects)");
}

TEST_CASE("sequences must have the member's length") {
  CHECK(error_of("estimator:\n  gravity: [0, -9.81]\n") ==
        "my.yaml: estimator.gravity: expected a sequence of 3 numbers, got 2 elements");
  CHECK(error_of("objects:\n  k_O: [0, 0, 0, 0, 0]\n") ==
        "my.yaml: objects.k_O: expected a sequence of 4 numbers, got 5 elements");
  CHECK(error_of("objects:\n  k_O: 0.1\n") == "my.yaml: objects.k_O: expected a sequence of 4 numbers, got the number 0.1");
  CHECK(error_of("estimator:\n  gravity: [0, zero, -9.81]\n") ==
        "my.yaml: estimator.gravity[1]: expected a number, got the string 'zero'");
}

TEST_CASE("non-finite and out-of-range values are errors") {
  CHECK(error_of("estimator:\n  pixel_sigma: .nan\n").find("my.yaml: estimator.pixel_sigma: non-finite value") == 0);
  CHECK(error_of("estimator:\n  max_depth: .inf\n").find("my.yaml: estimator.max_depth: non-finite value") == 0);
  CHECK(error_of("estimator:\n  max_depth: 1e999\n").find("my.yaml: estimator.max_depth: non-finite value") == 0);
  CHECK(error_of("estimator:\n  gravity: [0, 0, .nan]\n").find("my.yaml: estimator.gravity[2]: non-finite value") == 0);
  CHECK(error_of("estimator:\n  window_size: 1\n") == "my.yaml: estimator.window_size: must be >= 2, got 1");
  CHECK(error_of("estimator:\n  pixel_sigma: -1\n") == "my.yaml: estimator.pixel_sigma: must be > 0, got -1");
  CHECK(error_of("estimator:\n  pixel_sigma: 0\n") == "my.yaml: estimator.pixel_sigma: must be > 0, got 0");
  CHECK(error_of("estimator:\n  imu_noise: { accel_noise: -2e-3 }\n") ==
        "my.yaml: estimator.imu_noise.accel_noise: must be > 0, got -0.002");
  CHECK(error_of("estimator:\n  init_fixes: 2\n") == "my.yaml: estimator.init_fixes: must be >= 3, got 2");
  CHECK(error_of("frontend:\n  ransac_confidence: 1\n") == "my.yaml: frontend.ransac_confidence: must be in (0, 1), got 1");
  CHECK(error_of("frontend:\n  max_hamming: 300\n") == "my.yaml: frontend.max_hamming: must be in [0, 256], got 300");
  CHECK(error_of("frontend:\n  lk_window: 2\n") == "my.yaml: frontend.lk_window: must be in [3, 201], got 2");
  CHECK(error_of("objects:\n  sigma_velocity: [0.05, 0.5, -0.5, 0.05]\n") ==
        "my.yaml: objects.sigma_velocity[2]: must be > 0, got -0.5");
  CHECK(error_of("objects:\n  priors:\n    van: { sigma_scale: 0 }\n") ==
        "my.yaml: objects.priors.van.sigma_scale: must be > 0, got 0");
  CHECK(error_of("objects:\n  motion_state: { min_pairs: 1 }\n") ==
        "my.yaml: objects.motion_state.min_pairs: must be >= 2, got 1");
  // Conditions across members.
  CHECK(error_of("estimator:\n  min_depth: 50\n  max_depth: 40\n") ==
        "my.yaml: estimator.max_depth: must be greater than min_depth");
  CHECK(error_of("estimator:\n  gravity: [0, 0, 0]\n").find("my.yaml: estimator.gravity: must not be the zero vector") == 0);
  // A class can be switched off with height 0 (PriorHeights::find then skips it).
  const auto off = parse("objects:\n  priors:\n    pedestrian: { height: 0 }\n");
  REQUIRE_MESSAGE(off.ok(), off.error);
  CHECK(off.value.objects.priors.find(object::ObjectClass::kPedestrian) == nullptr);
}

TEST_CASE("integers beyond int are refused (OpenCV would truncate them)") {
  CHECK(error_of("frontend:\n  max_features: 99999999999\n") == "my.yaml:2: integer 99999999999 out of range (int)");
  CHECK(error_of("frontend:\n  border: -2147483649\n") == "my.yaml:2: integer -2147483649 out of range (int)");
  CHECK(error_of("frontend:\n  max_features: 0x1ffffffff\n") == "my.yaml:2: integer 0x1ffffffff out of range (int)");
  const auto edge = parse("estimator:\n  max_buffered_frames: 2147483647\n  initial_trust_region_radius: 99999999999.0\n");
  REQUIRE_MESSAGE(edge.ok(), edge.error);
  CHECK(edge.value.estimator.max_buffered_frames == 2147483647);
  CHECK(edge.value.estimator.initial_trust_region_radius == 99999999999.0);
  // Digits in comments and strings are not numbers.
  CHECK(parse("# 99999999999\nobjects:\n  model: \"ctrv\" # 12345678901234\n").ok());
}

TEST_CASE("YAML syntax errors keep OpenCV's message and line") {
  CHECK(error_of("estimator:\n  window_size: 3\n   use_gnss: true\n") == "my.yaml:3: Incorrect indentation (YAML)");
  CHECK(error_of("%YAML:1.0\nestimator:\n  window_size: 3\n   use_gnss: true\n") ==
        "my.yaml:4: Incorrect indentation (YAML)");
  CHECK(error_of("estimator:\n  gravity: [0, 0, -9.81\n  window_size: 3\n").find("my.yaml:") == 0);
  CHECK(error_of("estimator:\n  pixel_sigma: 1.5.3\n") == "my.yaml:2: Incorrect indentation (YAML)");
  // A key with no value is a syntax error for OpenCV's parser too.
  CHECK(error_of("estimator:\n  window_size:\n  use_gnss: true\n").find("my.yaml:") == 0);
}

TEST_CASE("an indented top level is refused (OpenCV drops the keys after it, or hangs)") {
  // fuzz_config finding: OpenCV 4.6's parser loops forever on this input (a timeout, not a crash).
  CHECK(error_of("%YAML:1.\n s:5\nont-\n2") == "my.yaml:2: the first key is indented (the top level starts in column 1)");
  // fuzz_config finding: a top-level sequence OpenCV loops on.
  CHECK(error_of("----)\n----\n2") == "my.yaml:1: the top level is a sequence, not a map of sections (estimator, frontend, objects)");
  // Document markers are fine.
  CHECK(parse("---\nestimator: { window_size: 3 }\n").ok());
  CHECK(parse("%YAML:1.0\n--- # c\nestimator: { window_size: 3 }\n").ok());
  // Read by OpenCV as {estimator: {...}} alone: the frontend section would be ignored without a word.
  CHECK(error_of("# c\n\n estimator:\n   window_size: 3\nfrontend:\n  max_features: 1\n") ==
        "my.yaml:3: the first key is indented (the top level starts in column 1)");
}

TEST_CASE("a file that is not YAML is an error, not a crash") {
  CHECK(error_of("just some words\n") == "my.yaml:1: Only collections as YAML streams are supported by this parser (YAML)");
  CHECK(error_of("<?xml version=\"1.0\"?>\n<opencv_storage><a>1</a></opencv_storage>\n").find("my.yaml:1: ") == 0);
  CHECK(error_of(std::string("\x89PNG\r\n\x1a\n\0\0\0", 11)) == "my.yaml:2: control character 0x1a (not a YAML text file)");
  CHECK(error_of("{\"estimator\": {\"window_size\": 3}}\n").find("my.yaml: unknown section '\"estimator\"'") == 0);
  // Tags are refused before OpenCV sees them: its base64 decoder hangs on this one (fuzz_config finding).
  CHECK(error_of("estimator:\n  a: !!binary 12\n") == "my.yaml:2: a YAML tag ('!'), not used in a configuration file");
  CHECK(error_of("t: !!binary \xce\xce\xce\xce" "0x1p3\xce\xce\xce\xce)\xce\xce" "7pi\xff }\n") ==
        "my.yaml:1: a YAML tag ('!'), not used in a configuration file");
  CHECK(parse("objects:\n  model: \"ctrv\"  # no tags here!\n").ok());
  const std::string big(system::kMaxConfigBytes + 1, '#');
  CHECK(error_of(big) == "my.yaml: 1048577 bytes, more than a configuration file's 1048576");
}

TEST_CASE("read_config names the file") {
  const auto missing = system::read_config("/no/such/config.yaml", SystemConfig{});
  CHECK(missing.error == "/no/such/config.yaml: cannot open file");
  test::ScratchDir dir("config_read");
  const auto bad = system::read_config(dir.write("bad.yaml", "objects:\n  huber: -1\n"), SystemConfig{});
  CHECK(bad.error == dir.path("bad.yaml") + ": objects.huber: must be > 0, got -1");
  const auto empty = system::read_config(dir.write("empty.yaml", ""), SystemConfig{});
  REQUIRE_MESSAGE(empty.ok(), empty.error);
  CHECK(flatten(empty.value) == flatten(SystemConfig{}));
}

}  // namespace test_config
