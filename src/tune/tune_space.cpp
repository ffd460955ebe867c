#include <fmt/format.h>

#include "quadjoule/io/error.hpp"
#include "quadjoule/tune/tuner.hpp"
#include "yaml_util.hpp"

namespace quadjoule {

namespace {
TuneSpace read(const YAML::Node& root, const std::string& origin) {
  TuneSpace s;
  yamlio::MapReader top(root, "", origin);
  const auto pair = [&](const char* key, double& lo, double& hi, double min_allowed, double max_allowed) {
    std::vector<double> v;
    if (!top.numbers(key, v, 2)) return;
    if (!(v[0] < v[1]) || v[0] < min_allowed || v[1] > max_allowed)
      top.fail(key, fmt::format("[{}, {}] must be increasing and within [{}, {}]", v[0], v[1], min_allowed, max_allowed));
    lo = v[0];
    hi = v[1];
  };
  pair("log10_Q", s.log_q_min, s.log_q_max, -6, 8);
  pair("log10_S", s.log_s_min, s.log_s_max, -6, 9);
  pair("log10_R", s.log_r_min, s.log_r_max, -6, 8);
  double hmin = s.horizon_min, hmax = s.horizon_max, omin = s.outer_min, omax = s.outer_max;
  pair("horizon", hmin, hmax, 1, 60);
  pair("Ts", s.ts_min, s.ts_max, 0.001, 0.2);
  pair("outer_every", omin, omax, 1, 20);
  pair("pole", s.pole_min, s.pole_max, -50, -0.01);
  pair("pole_ratio", s.ratio_min, s.ratio_max, 1.0, 10.0);
  s.horizon_min = static_cast<int>(hmin);
  s.horizon_max = static_cast<int>(hmax);
  s.outer_min = static_cast<int>(omin);
  s.outer_max = static_cast<int>(omax);
  top.boolean("search_switches", s.search_switches);
  top.finish();
  return s;
}
}  // namespace

TuneSpace load_tune_space(const std::string& path) { return read(yamlio::load_file(path), path); }
TuneSpace parse_tune_space(const std::string& text, const std::string& origin) {
  return read(yamlio::load_string(text, origin), origin);
}

}  // namespace quadjoule
