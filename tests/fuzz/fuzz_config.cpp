// libFuzzer target: the YAML configuration (system/config.hpp, through cv::FileStorage). Properties: a
// failure is "NAME: ..." or "NAME:LINE: ..." with LINE within the file; a success holds finite numbers
// only and writes out to a text that reads back to the same configuration.
#include "dynavig/system/config.hpp"
#include "fuzz_common.hpp"

using namespace dynavig;

namespace {

// Every value as text, in visit order (what the round trip compares).
struct Values {
  std::string text;
  template <typename T>
  void value(const char*, const T& x, const system::config_detail::Bound&, const char*) {
    fuzz::require_finite(double(x), "a configured value");
    text += system::config_detail::number_text(double(x)) + " ";
  }
  template <int N>
  void value(const char*, const Eigen::Matrix<double, N, 1>& x, const system::config_detail::Bound&, const char*) {
    fuzz::require_finite(x, "a configured vector");
    for (int i = 0; i < N; ++i) text += system::config_detail::number_text(x(i)) + " ";
  }
  template <typename E, std::size_t K>
  void choice(const char*, const E& x, const system::config_detail::Names<E, K>&, const char*) {
    text += std::to_string(int(x)) + " ";
  }
  template <typename Body>
  void group(const char*, const char*, Body&& body) {
    body();
  }
  void check(bool, const char*, const std::string&) {}
};

std::string values_of(system::SystemConfig c) {
  Values v;
  system::visit_config(v, c);
  return v.text;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text = fuzz::bytes(data, size);
  const auto r = system::parse_config(fuzz::kName, text, system::SystemConfig{});
  if (!r) {
    const std::string& e = r.error;
    fuzz::require(e.compare(0, fuzz::kName.size() + 1, fuzz::kName + ":") == 0, "the message starts with the file name", e);
    if (e.size() > fuzz::kName.size() + 1 && e[fuzz::kName.size() + 1] != ' ') {
      fuzz::check_error(e, fuzz::kName, std::max<std::size_t>(fuzz::lines(data, size).size(), 1));
    }
    return 0;
  }
  const std::string written = system::config_text(r.value);
  const auto again = system::parse_config("written.yaml", written, system::SystemConfig{});
  fuzz::require(again.ok(), "a configuration read back from its own text", again.error);
  fuzz::require(values_of(again.value) == values_of(r.value), "write and read give the same values");
  return 0;
}
