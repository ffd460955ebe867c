#include "quadjoule/plan/trajectory_io.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <sstream>

#include "quadjoule/io/error.hpp"

namespace quadjoule {

namespace {
// The widest value a column of `states` or `controls` can take in any flight, far beyond a real vehicle,
// so that only a damaged or hand-edited file meets it: a state of 1e308 is finite, so it was read, and
// `track` wrote inf and -nan into track.csv. The rotor speeds' floor sits a thousandth below zero for the
// solver's relaxed bound (1e-8 below it) when vehicle.rotor_speed_min is 0.
struct FlightRange {
  const char* name;
  double lo, hi;
  const char* shown;  // the range with its unit, for the message
};

FlightRange state_range(int column) {
  static const char* const names[] = {"x", "y", "z", "xdot", "ydot", "zdot", "phi", "theta", "psi",
                                      "p", "q", "r", "O1", "O2", "O3", "O4"};
  if (column < 3) return {names[column], -1e6, 1e6, "[-1e6, 1e6] m"};
  if (column < 6) return {names[column], -1e4, 1e4, "[-1e4, 1e4] m/s"};
  if (column < 9) return {names[column], -1e4, 1e4, "[-1e4, 1e4] rad"};
  if (column < 12) return {names[column], -1e4, 1e4, "[-1e4, 1e4] rad/s"};
  return {names[column], -1e-3, 1e5, "[-0.001, 1e5] rad/s"};
}

FlightRange control_range(int column) {
  static const char* const names[] = {"alpha1", "alpha2", "alpha3", "alpha4"};
  return {names[column], -1e7, 1e7, "[-1e7, 1e7] rad/s^2"};
}

/// Throws InputError naming `key[row][column]`, the column and the value for a value no flight can have.
void check_flight_values(const Eigen::MatrixXd& m, FlightRange (*range)(int), const std::string& key,
                         const std::string& origin) {
  for (Eigen::Index r = 0; r < m.rows(); ++r)
    for (Eigen::Index c = 0; c < m.cols(); ++c) {
      const FlightRange f = range(static_cast<int>(c));
      if (!(m(r, c) >= f.lo && m(r, c) <= f.hi))
        throw InputError(fmt::format("{}: {}[{}][{}]: {} = {} is beyond any flight; it must lie in {}", origin, key, r, c,
                                     f.name, m(r, c), f.shown));
    }
}
}  // namespace

std::vector<std::string> plan_columns() {
  return {"t_s",       "x_m",        "y_m",        "z_m",        "xdot_mps",   "ydot_mps",   "zdot_mps",
          "phi_rad",   "theta_rad",  "psi_rad",    "p_radps",    "q_radps",    "r_radps",    "O1_radps",
          "O2_radps",  "O3_radps",   "O4_radps",   "alpha1_radps2", "alpha2_radps2", "alpha3_radps2",
          "alpha4_radps2", "U1_N",   "U2_Nm",      "U3_Nm",      "U4_Nm",      "power_W"};
}

Table plan_table(const Trajectory& trajectory, double dt) {
  Table t(plan_columns());
  const double T = trajectory.duration();
  const long n = static_cast<long>(std::floor(T / dt + 1e-9));
  std::vector<double> row(plan_columns().size());
  for (long k = 0; k <= n + 1; ++k) {
    double time = std::min(T, static_cast<double>(k) * dt);
    if (k == n + 1 && (T - static_cast<double>(n) * dt) < 1e-9) break;
    const TrajectorySample s = trajectory.sample(time);
    row[0] = time;
    for (int i = 0; i < kOcpStates; ++i) row[1 + i] = s.state(i);
    for (int i = 0; i < kOcpControls; ++i) row[17 + i] = s.control(i);
    for (int i = 0; i < 4; ++i) row[21 + i] = s.wrench(i);
    row[25] = s.power;
    t.add_row(row);
  }
  return t;
}

nlohmann::json trajectory_to_json(const Trajectory& trajectory) {
  nlohmann::json ivs = nlohmann::json::array();
  const auto vec = [](const Eigen::VectorXd& v) { return std::vector<double>(v.data(), v.data() + v.size()); };
  const auto mat = [](const Eigen::MatrixXd& m) {
    nlohmann::json rows = nlohmann::json::array();
    for (Eigen::Index r = 0; r < m.rows(); ++r) {
      std::vector<double> row(m.cols());
      for (Eigen::Index c = 0; c < m.cols(); ++c) row[c] = m(r, c);
      rows.push_back(row);
    }
    return rows;
  };
  for (const auto& iv : trajectory.intervals())
    ivs.push_back({{"t0_s", iv.t0}, {"t1_s", iv.t1}, {"state_tau", vec(iv.state_tau)}, {"states", mat(iv.states)},
                   {"control_tau", vec(iv.control_tau)}, {"controls", mat(iv.controls)}});
  return {{"format", "quadjoule-trajectory-1"},
          {"control_limit_radps2", trajectory.control_limit()},
          {"wind_mps", {trajectory.wind().x(), trajectory.wind().y(), trajectory.wind().z()}},
          {"state_order", "x y z xdot ydot zdot phi theta psi p q r O1 O2 O3 O4 [SI]"},
          {"control_order", "alpha1..alpha4 [rad/s^2]"},
          {"intervals", ivs}};
}

Trajectory trajectory_from_json(const nlohmann::json& j, const Params& params, const std::string& origin) {
  // Every field is checked for its type and value, and a message names it (intervals[3].t1_s) and the value.
  // Intervals must tile [0, tf] in order (sample() finds one by binary search) and each polynomial needs
  // distinct support points in [-1, 1]: a damaged or hand-edited file is rejected here, not sampled as NaN.
  const auto fail = [&](const std::string& key, const std::string& what) {
    return InputError(fmt::format("{}: {}: {}", origin, key, what));
  };
  const auto shown = [](const nlohmann::json& v) { return input_excerpt(v.dump()); };
  const auto field = [&](const nlohmann::json& obj, const char* name, const std::string& key) -> const nlohmann::json& {
    const auto it = obj.find(name);
    if (it == obj.end()) throw fail(key, "is missing");
    return *it;
  };
  const auto number = [&](const nlohmann::json& v, const std::string& key) {
    if (!v.is_number()) throw fail(key, fmt::format("expected a number, got {}", shown(v)));
    const double x = v.get<double>();
    if (!std::isfinite(x)) throw fail(key, fmt::format("value {} is not finite", x));  // 1e999 reads as inf
    return x;
  };
  const auto vector = [&](const nlohmann::json& v, const std::string& key) {
    if (!v.is_array()) throw fail(key, fmt::format("expected a list of numbers, got {}", shown(v)));
    Eigen::VectorXd out(static_cast<Eigen::Index>(v.size()));
    for (std::size_t i = 0; i < v.size(); ++i) out(static_cast<Eigen::Index>(i)) = number(v[i], fmt::format("{}[{}]", key, i));
    return out;
  };
  const auto matrix = [&](const nlohmann::json& v, int cols, const std::string& key) {
    if (!v.is_array()) throw fail(key, fmt::format("expected a list of rows of {} numbers, got {}", cols, shown(v)));
    Eigen::MatrixXd m(static_cast<Eigen::Index>(v.size()), cols);
    for (std::size_t r = 0; r < v.size(); ++r) {
      const std::string row_key = fmt::format("{}[{}]", key, r);
      const Eigen::VectorXd row = vector(v[r], row_key);
      if (row.size() != cols) throw fail(row_key, fmt::format("expected {} numbers, got {}", cols, row.size()));
      m.row(static_cast<Eigen::Index>(r)) = row.transpose();
    }
    return m;
  };
  const auto support = [&](const Eigen::VectorXd& tau, Eigen::Index min_points, const std::string& key) {
    if (tau.size() < min_points) throw fail(key, fmt::format("needs at least {} points, has {}", min_points, tau.size()));
    for (Eigen::Index i = 0; i < tau.size(); ++i)
      if (!(tau(i) >= -1.0 && tau(i) <= 1.0) || (i > 0 && !(tau(i) > tau(i - 1))))
        throw fail(fmt::format("{}[{}]", key, i), fmt::format("value {} must lie in [-1, 1] above the point before it", tau(i)));
  };

  if (!j.is_object()) throw InputError(fmt::format("{}: expected a JSON object, got {}", origin, shown(j)));
  const nlohmann::json& format = field(j, "format", "format");
  if (format != "quadjoule-trajectory-1")
    throw InputError(fmt::format("{}: unknown trajectory format '{}'", origin,
                                 format.is_string() ? input_excerpt(format.get<std::string>()) : shown(format)));
  double control_limit = 1e300;
  if (j.contains("control_limit_radps2")) {
    control_limit = number(j["control_limit_radps2"], "control_limit_radps2");
    if (!(control_limit > 0.0)) throw fail("control_limit_radps2", fmt::format("value {} must be > 0", control_limit));
  }
  const nlohmann::json& intervals = field(j, "intervals", "intervals");
  if (!intervals.is_array()) throw fail("intervals", fmt::format("expected a list, got {}", shown(intervals)));
  if (intervals.empty()) throw InputError(fmt::format("{}: trajectory has no intervals", origin));
  std::vector<TrajectoryInterval> out;
  for (std::size_t k = 0; k < intervals.size(); ++k) {
    const std::string at = fmt::format("intervals[{}]", k);
    const nlohmann::json& iv = intervals[k];
    if (!iv.is_object()) throw fail(at, fmt::format("expected an object, got {}", shown(iv)));
    TrajectoryInterval ti;
    ti.t0 = number(field(iv, "t0_s", at + ".t0_s"), at + ".t0_s");
    ti.t1 = number(field(iv, "t1_s", at + ".t1_s"), at + ".t1_s");
    const double start = out.empty() ? 0.0 : out.back().t1;
    if (!(std::abs(ti.t0 - start) <= 1e-9 * std::max(1.0, start)))
      throw fail(at + ".t0_s", fmt::format("value {} must be {} (0 first, then the previous t1_s)", ti.t0, start));
    if (!(ti.t1 > ti.t0)) throw fail(at + ".t1_s", fmt::format("value {} must exceed t0_s {}", ti.t1, ti.t0));
    // The planner's own cap on the final time: a longer reference is no plan of ours (and its tables,
    // sampled every control step, would take gigabytes).
    if (ti.t1 > 3600.0) throw fail(at + ".t1_s", fmt::format("value {} s is beyond the longest plan, 3600 s", ti.t1));
    ti.state_tau = vector(field(iv, "state_tau", at + ".state_tau"), at + ".state_tau");
    ti.control_tau = vector(field(iv, "control_tau", at + ".control_tau"), at + ".control_tau");
    support(ti.state_tau, 2, at + ".state_tau");
    support(ti.control_tau, 1, at + ".control_tau");
    ti.states = matrix(field(iv, "states", at + ".states"), kOcpStates, at + ".states");
    ti.controls = matrix(field(iv, "controls", at + ".controls"), kOcpControls, at + ".controls");
    check_flight_values(ti.states, state_range, at + ".states", origin);
    check_flight_values(ti.controls, control_range, at + ".controls", origin);
    if (ti.states.rows() != ti.state_tau.size())
      throw fail(at + ".states", fmt::format("{} rows for {} state_tau points", ti.states.rows(), ti.state_tau.size()));
    if (ti.controls.rows() != ti.control_tau.size())
      throw fail(at + ".controls", fmt::format("{} rows for {} control_tau points", ti.controls.rows(), ti.control_tau.size()));
    ti.state_bary = barycentric_weights(ti.state_tau);
    ti.control_bary = barycentric_weights(ti.control_tau);
    out.push_back(std::move(ti));
  }
  Vec3 wind = Vec3::Zero();
  if (j.contains("wind_mps")) {
    const Eigen::VectorXd w = vector(j["wind_mps"], "wind_mps");
    if (w.size() != 3) throw fail("wind_mps", fmt::format("expected 3 numbers, got {}", w.size()));
    // The mission's own bound on the wind (docs/mission.md): 1e6 m/s flew into NaN.
    if (w.norm() > 30.0) throw fail("wind_mps", fmt::format("|wind| = {:g} m/s; at most 30 m/s", w.norm()));
    wind = w;
  }
  return Trajectory(params, std::move(out), control_limit, wind);
}

std::string read_plan_text(const std::filesystem::path& dir) {
  const auto path = dir / "plan_trajectory.json";
  if (!std::ifstream(path)) throw InputError(fmt::format("{}: cannot open (is {} a plan output directory?)", path.string(), dir.string()));
  return read_text_file(path.string());
}

Trajectory load_plan(const std::filesystem::path& dir, const Params& params) {
  return parse_plan(read_plan_text(dir), params, (dir / "plan_trajectory.json").string());
}

Trajectory parse_plan(std::string_view json_text, const Params& params, const std::string& origin) {
  return trajectory_from_json(parse_json(json_text, origin), params, origin);
}

}  // namespace quadjoule
