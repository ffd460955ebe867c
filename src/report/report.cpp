#include "quadjoule/report/report.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <optional>
#include <set>
#include <cstdlib>
#include <tuple>
#include <type_traits>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "quadjoule/io/error.hpp"
#include "quadjoule/io/geodetic.hpp"
#include "quadjoule/io/output.hpp"
#include "quadjoule/io/params_yaml.hpp"
#include "quadjoule/model/params.hpp"

namespace quadjoule {

namespace fs = std::filesystem;

namespace {

struct Flight {
  std::string label;
  fs::path csv;
  nlohmann::json summary;
};

struct Inputs {
  fs::path plan_csv, sweep_csv, convergence_csv, mc_csv, envelope_csv;
  fs::path compare_dir;  ///< where compare.json and its CSVs are (`compare` output, or run's compare/)
  fs::path replan_csv;   ///< replan_plans.csv of a `track --replan` output
  nlohmann::json replan_summary;  ///< its track.json's `replan`
  nlohmann::json tune_summary, mc_summary, envelope_summary, compare_summary;
  nlohmann::json plan_summary;
  std::vector<Flight> flights;
};

nlohmann::json read_json(const fs::path& p) {
  if (!std::ifstream(p)) return nlohmann::json::object();
  const std::string text = read_text_file(p.string());
  check_in_set(p, text);
  nlohmann::json j = parse_json(text, p.string());
  if (!j.is_object()) throw InputError(fmt::format("{}: not a quadjoule summary: expected a JSON object", p.string()));
  return j;
}

/// Text from an input (a flight's directory name, a swept axis's name) as it goes into a gnuplot string
/// and the page: printable ASCII without quotes or backslashes (a quote or a newline would end gnuplot's
/// string and let the rest run as commands).
std::string flight_label(std::string name) {
  for (char& c : name)
    if (static_cast<unsigned char>(c) < 0x20 || static_cast<unsigned char>(c) > 0x7e || c == '\'' || c == '"' || c == '\\') c = '_';
  return name;
}

/// A CSV the report draws, read whole before any figure is made: a table, every row as wide as its
/// header, that ends with a row's end. A file cut short (its writer killed, a full disk) ends inside a
/// row, and gnuplot would draw what is there without a word.
void check_complete_csv(const fs::path& csv) {
  const std::string text = read_text_file(csv.string());
  if (!text.empty() && text.back() != '\n') {
    const auto line = std::count(text.begin(), text.end(), '\n') + 1;
    throw InputError(fmt::format("{}:{}: the last row does not end: the file was cut short", csv.string(), line));
  }
  (void)parse_csv(text, csv.string());
  check_in_set(csv, text);  // of the set its directory's manifest lists, not beside another run's files
}

Inputs discover(const fs::path& dir) {
  Inputs in;
  // A run tree (`run --out`): the plan, the flights and the comparison must all be the last run's.
  check_tree(dir, [](const std::string& name) { return name == "plan" || name == "compare" || name.rfind("track", 0) == 0; });
  for (const fs::path& d : {dir, dir / "plan"}) {
    if (in.plan_csv.empty() && fs::exists(d / "plan.csv")) {
      in.plan_csv = fs::absolute(d / "plan.csv");
      in.plan_summary = read_json(d / "plan.json");
    }
    if (in.sweep_csv.empty() && fs::exists(d / "sweep.csv")) in.sweep_csv = fs::absolute(d / "sweep.csv");
  }
  if (fs::exists(dir / "mc.csv")) {
    in.mc_csv = fs::absolute(dir / "mc.csv");
    in.mc_summary = read_json(dir / "mc.json");
  }
  if (fs::exists(dir / "mc_sweep.csv")) {
    in.envelope_csv = fs::absolute(dir / "mc_sweep.csv");
    in.envelope_summary = read_json(dir / "mc_sweep.json");
  }
  for (const fs::path& d : {dir, dir / "compare"})
    if (in.compare_dir.empty() && fs::exists(d / "compare.json") && fs::exists(d / "compare.csv")) {
      in.compare_dir = fs::absolute(d);
      in.compare_summary = read_json(d / "compare.json");
    }
  if (fs::exists(dir / "convergence.csv")) {
    in.convergence_csv = fs::absolute(dir / "convergence.csv");
    in.tune_summary = read_json(dir / "tune.json");
  }
  if (fs::exists(dir / "track.csv")) in.flights.push_back({"flown", fs::absolute(dir / "track.csv"), read_json(dir / "track.json")});
  if (!in.flights.empty() && fs::exists(dir / "replan_plans.csv") && in.flights.front().summary.contains("replan")) {
    in.replan_csv = fs::absolute(dir / "replan_plans.csv");
    in.replan_summary = in.flights.front().summary["replan"];
  }
  if (fs::is_directory(dir)) {
    std::vector<fs::path> subs;
    for (const auto& e : fs::directory_iterator(dir))
      if (e.is_directory() && e.path().filename().string().rfind("track", 0) == 0 && fs::exists(e.path() / "track.csv"))
        subs.push_back(e.path());
    std::sort(subs.begin(), subs.end());
    for (const auto& s : subs) {
      std::string label = s.filename().string();
      if (label.rfind("track-", 0) == 0) label = label.substr(6);
      in.flights.push_back({flight_label(label), fs::absolute(s / "track.csv"), read_json(s / "track.json")});
    }
  }
  if (in.plan_csv.empty() && in.flights.empty() && in.sweep_csv.empty() && in.convergence_csv.empty() && in.mc_csv.empty() &&
      in.envelope_csv.empty() && in.compare_dir.empty())
    throw InputError(fmt::format("{}: no plan.csv, track.csv, sweep.csv, convergence.csv, mc.csv, mc_sweep.csv or compare.json here or in plan/, track-*/, compare/", dir.string()));
  return in;
}

// Cumulative energy of the plan (trapezoid on its power column), for the energy figure.
void write_plan_energy(const fs::path& plan_csv, const fs::path& out) {
  const Table t = read_csv(plan_csv.string());
  std::size_t ct = 0, cp = 0;
  for (std::size_t c = 0; c < t.columns().size(); ++c) {
    if (t.columns()[c] == "t_s") ct = c;
    if (t.columns()[c] == "power_W") cp = c;
  }
  Table e({"t_s", "energy_J"});
  double E = 0.0;
  for (std::size_t r = 0; r < t.rows(); ++r) {
    if (r > 0) E += 0.5 * (t.at(r, cp) + t.at(r - 1, cp)) * (t.at(r, ct) - t.at(r - 1, ct));
    e.add_row({t.at(r, ct), E});
  }
  write_file_atomic(out, e.to_csv());
}

// A gnuplot single-quoted string (a quote inside is doubled; a control character is an InputError).
std::string q(const fs::path& p) {
  std::string s = "'";
  for (char c : p.string()) {
    // A newline would end gnuplot's string and run the rest as commands: such a name is not plotted.
    if (static_cast<unsigned char>(c) < 0x20 || c == 0x7f)
      throw InputError(fmt::format("{}: a name with a control character cannot go into a figure; rename it", input_excerpt(p.string(), 200)));
    s += c == '\'' ? std::string("''") : std::string(1, c);
  }
  return s + "'";
}

// A key of the type asked for, else `fallback`: the summaries are read as they come (a key of another
// type, from another tool or a hand edit, is shown as missing instead of ending the report).
template <typename T>
T get_or(const nlohmann::json& j, const char* key, T fallback) {
  if (!j.is_object()) return fallback;
  const auto it = j.find(key);
  if (it == j.end()) return fallback;
  if constexpr (std::is_same_v<T, bool>) {
    return it->is_boolean() ? it->template get<bool>() : fallback;
  } else if constexpr (std::is_same_v<T, std::string>) {
    return it->is_string() ? it->template get<std::string>() : fallback;
  } else if constexpr (std::is_same_v<T, nlohmann::json>) {
    return it->is_object() ? *it : fallback;
  } else {
    static_assert(std::is_integral_v<T>);
    if (!it->is_number_integer()) return fallback;
    const auto v = it->template get<long long>();
    return v < static_cast<long long>(std::numeric_limits<T>::min()) || v > static_cast<long long>(std::numeric_limits<T>::max()) ? fallback : static_cast<T>(v);
  }
}

const char* kColors[] = {"#d62728", "#1f77b4", "#2ca02c", "#9467bd", "#ff7f0e"};

struct Figure {
  std::string name, title, body;  ///< body: gnuplot commands after the terminal is set
};

// Multiplot panels sharing time on x: for each panel, plan column and flight column (with optional
// reference column from the flight).
std::string panels(const Inputs& in, const std::vector<std::tuple<std::string, std::string, std::string, std::string, double>>& spec,
                   bool flight_ref) {
  std::string s = fmt::format("set multiplot layout {},1 title TITLE\nunset title\nset key outside right top\nset xlabel 't [s]'\n", spec.size());
  for (const auto& [ylabel, plan_col, flight_col, ref_col, scale] : spec) {
    s += fmt::format("set ylabel '{}'\nplot ", ylabel);
    std::vector<std::string> items;
    if (!in.plan_csv.empty() && !plan_col.empty())
      items.push_back(fmt::format("{} using \"t_s\":(column(\"{}\")*{}) with lines lw 3 lc rgb '#888888' title 'plan'", q(in.plan_csv), plan_col, scale));
    for (std::size_t f = 0; f < in.flights.size(); ++f) {
      const auto& fl = in.flights[f];
      if (flight_ref && !ref_col.empty())
        items.push_back(fmt::format("{} using \"t_s\":(column(\"{}\")*{}) with lines dt 2 lw 1.5 lc rgb '{}' title '{} ref'", q(fl.csv), ref_col, scale, kColors[f % 5], fl.label));
      if (!flight_col.empty())
        items.push_back(fmt::format("{} using \"t_s\":(column(\"{}\")*{}) with lines lw 1.5 lc rgb '{}' title '{}'", q(fl.csv), flight_col, scale, kColors[f % 5], fl.label));
    }
    for (std::size_t i = 0; i < items.size(); ++i) s += (i ? ", \\\n     " : "") + items[i];
    s += "\n";
  }
  return s + "unset multiplot\n";
}

double num(const nlohmann::json& j, const char* key, double fallback);

const char* const palette[] = {"#d62728", "#1f77b4", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#e377c2", "#17becf"};

// One function per figure family; each returns the figures its inputs allow (none without them).

std::vector<Figure> path_figure(const Inputs& in) {
  std::vector<Figure> figs;
  std::string s = "set xlabel 'x [m]'\nset ylabel 'y [m]'\nset zlabel 'z [m]'\nset view 60, 30\nset ticslevel 0\nsplot ";
  std::vector<std::string> items;
  if (!in.plan_csv.empty()) items.push_back(fmt::format("{} using \"x_m\":\"y_m\":\"z_m\" with lines lw 4 lc rgb '#888888' title 'plan'", q(in.plan_csv)));
  for (std::size_t f = 0; f < in.flights.size(); ++f)
    items.push_back(fmt::format("{} using \"x_m\":\"y_m\":\"z_m\" with lines lw 2 lc rgb '{}' title '{}'", q(in.flights[f].csv), kColors[f % 5], in.flights[f].label));
  for (std::size_t i = 0; i < items.size(); ++i) s += (i ? ", \\\n      " : "") + items[i];
  figs.push_back({"path3d", "3D path, planned and flown", s + "\n"});
  return figs;
}

std::vector<Figure> time_series_figures(const Inputs& in) {
  std::vector<Figure> figs;
  const double rad2deg = 180.0 / 3.14159265358979323846;
  figs.push_back({"position", "Position, reference and actual",
                  panels(in, {{"x [m]", "x_m", "x_m", "x_ref_m", 1.0}, {"y [m]", "y_m", "y_m", "y_ref_m", 1.0}, {"z [m]", "z_m", "z_m", "z_ref_m", 1.0}}, true)});
  figs.push_back({"velocity", "Inertial velocity, reference and actual",
                  panels(in, {{"vx [m/s]", "xdot_mps", "vx_mps", "vx_ref_mps", 1.0}, {"vy [m/s]", "ydot_mps", "vy_mps", "vy_ref_mps", 1.0}, {"vz [m/s]", "zdot_mps", "vz_mps", "vz_ref_mps", 1.0}}, true)});
  figs.push_back({"attitude", "Attitude: plan, controller reference (dashed) and actual",
                  panels(in, {{"roll [deg]", "phi_rad", "phi_rad", "phi_ref_rad", rad2deg}, {"pitch [deg]", "theta_rad", "theta_rad", "theta_ref_rad", rad2deg}, {"yaw [deg]", "psi_rad", "psi_rad", "psi_ref_rad", rad2deg}}, true)});
  figs.push_back({"wrench", "Thrust U1 and moments U2..U4",
                  panels(in, {{"U1 [N]", "U1_N", "U1_N", "", 1.0}, {"U2 [N m]", "U2_Nm", "U2_Nm", "", 1.0}, {"U3 [N m]", "U3_Nm", "U3_Nm", "", 1.0}, {"U4 [N m]", "U4_Nm", "U4_Nm", "", 1.0}}, false)});
  return figs;
}

std::vector<Figure> rotor_speed_figure(const Inputs& in) {
  std::vector<Figure> figs;
  // The bounds drawn are those of the parameters the plan was solved on (plan.json's `params`), else the defaults.
  Params p;
  if (in.plan_summary.contains("params")) p = params_from_json(in.plan_summary["params"], (in.plan_csv.parent_path() / "plan.json").string());
  std::string rotors = panels(in, {{"O1 [rad/s]", "O1_radps", "O1_radps", "", 1.0}, {"O2 [rad/s]", "O2_radps", "O2_radps", "", 1.0}, {"O3 [rad/s]", "O3_radps", "O3_radps", "", 1.0}, {"O4 [rad/s]", "O4_radps", "O4_radps", "", 1.0}}, false);
  const std::string bounds = fmt::format(
      "set arrow 1 from graph 0, first {0} to graph 1, first {0} nohead lc rgb 'black' lw 1.5\n"
      "set arrow 2 from graph 0, first {1} to graph 1, first {1} nohead lc rgb 'black' lw 1.5\n"
      "set arrow 3 from graph 0, first {2} to graph 1, first {2} nohead lc rgb 'black' dt 3\n"
      "set arrow 4 from graph 0, first {3} to graph 1, first {3} nohead lc rgb 'black' dt 3\n"
      "set yrange [{4}:{5}]\n",
      p.vehicle.rotor_speed_min, p.vehicle.rotor_speed_max, 1.1 * p.vehicle.rotor_speed_min, 0.9 * p.vehicle.rotor_speed_max,
      p.vehicle.rotor_speed_min - 50.0, p.vehicle.rotor_speed_max + 50.0);
  figs.push_back({"rotor_speeds", "Rotor speeds with the physical bounds (solid) and the planner's margins (dotted)", bounds + rotors});
  return figs;
}

std::vector<Figure> power_energy_figure(const Inputs& in, const fs::path& out) {
  std::vector<Figure> figs;
  std::string e = "set multiplot layout 2,1 title TITLE\nunset title\nset key outside right top\nset xlabel 't [s]'\nset ylabel 'power [W]'\nplot ";
  std::vector<std::string> pw, en;
  if (!in.plan_csv.empty()) {
    write_plan_energy(in.plan_csv, out / "plan_energy.csv");
    pw.push_back(fmt::format("{} using \"t_s\":\"power_W\" with lines lw 3 lc rgb '#888888' title 'plan'", q(in.plan_csv)));
    en.push_back(fmt::format("{} using \"t_s\":\"energy_J\" with lines lw 3 lc rgb '#888888' title 'plan'", q(out / "plan_energy.csv")));
  }
  for (std::size_t f = 0; f < in.flights.size(); ++f) {
    pw.push_back(fmt::format("{} using \"t_s\":\"power_W\" with lines lw 1.5 lc rgb '{}' title '{}'", q(in.flights[f].csv), kColors[f % 5], in.flights[f].label));
    en.push_back(fmt::format("{} using \"t_s\":\"energy_J\" with lines lw 1.5 lc rgb '{}' title '{}'", q(in.flights[f].csv), kColors[f % 5], in.flights[f].label));
  }
  for (std::size_t i = 0; i < pw.size(); ++i) e += (i ? ", \\\n     " : "") + pw[i];
  e += "\nset ylabel 'cumulative energy [J]'\nplot ";
  for (std::size_t i = 0; i < en.size(); ++i) e += (i ? ", \\\n     " : "") + en[i];
  figs.push_back({"power_energy", "Motor power and cumulative energy, planned and flown", e + "\nunset multiplot\n"});
  return figs;
}

/// battery.csv beside plan.csv and each track.csv (docs/battery.md).
std::vector<std::pair<std::string, fs::path>> battery_files(const Inputs& in) {
  std::vector<std::pair<std::string, fs::path>> files;
  if (!in.plan_csv.empty() && fs::exists(in.plan_csv.parent_path() / "battery.csv")) files.emplace_back("plan", in.plan_csv.parent_path() / "battery.csv");
  for (const Flight& f : in.flights)
    if (fs::exists(f.csv.parent_path() / "battery.csv")) files.emplace_back(f.label, f.csv.parent_path() / "battery.csv");
  return files;
}

std::vector<Figure> battery_figure(const Inputs& in) {
  const auto files = battery_files(in);
  if (files.empty()) return {};
  std::string s = "set multiplot layout 2,1 title TITLE\nunset title\nset key outside right top noenhanced\nset xlabel 't [s]'\n";
  for (const auto& [ylabel, column] : {std::pair<const char*, const char*>{"state of charge [%]", "soc_pct"}, {"voltage under load [V]", "voltage_V"}}) {
    s += fmt::format("set ylabel '{}'\nplot ", ylabel);
    for (std::size_t i = 0; i < files.size(); ++i)
      s += fmt::format("{}{} using \"t_s\":\"{}\" with lines lw {} lc rgb '{}' title '{}'", i ? ", \\\n     " : "", q(files[i].second), column,
                       files[i].first == "plan" ? 3 : 1.5, files[i].first == "plan" ? "#888888" : kColors[(i - (files[0].first == "plan")) % 5],
                       files[i].first);
    s += "\n";
  }
  return {{"battery", "Battery: state of charge and voltage under load, planned and flown", s + "unset multiplot\n"}};
}

/// The mission's geodetic origin, from plan.json or a track.json ("origin": lat_deg, lon_deg, alt_m).
std::optional<GeoPoint> origin_of(const Inputs& in) {
  std::vector<nlohmann::json> summaries = {in.plan_summary};
  for (const Flight& f : in.flights) summaries.push_back(f.summary);
  for (const nlohmann::json& j : summaries) {
    const nlohmann::json o = get_or(j, "origin", nlohmann::json());
    if (o.is_object() && o.contains("lat_deg") && o["lat_deg"].is_number() && o.contains("lon_deg") && o["lon_deg"].is_number())
      return GeoPoint{o["lat_deg"].get<double>(), o["lon_deg"].get<double>(), 0.0};
  }
  return std::nullopt;
}

/// The path seen from above; with a geodetic origin the top and right axes give longitude and latitude
/// (linear in x and y at the origin: within 1e-7 deg over a few kilometres).
std::vector<Figure> top_view_figure(const Inputs& in) {
  std::string s = "set xlabel 'x, east [m]'\nset ylabel 'y, north [m]'\nset size ratio -1\nset key outside right top noenhanced\n";
  if (const std::optional<GeoPoint> o = origin_of(in)) {
    const GeoFrame frame(*o);
    const double lon_per_m = (frame.to_geodetic(Vec3(1000.0, 0.0, 0.0)).lon_deg - o->lon_deg) / 1000.0;
    const double lat_per_m = (frame.to_geodetic(Vec3(0.0, 1000.0, 0.0)).lat_deg - o->lat_deg) / 1000.0;
    s += fmt::format("set x2label 'longitude [deg]'\nset y2label 'latitude [deg]'\nset x2tics format '%.5f'\nset y2tics format '%.5f'\n"
                     "set xtics nomirror\nset ytics nomirror\n"
                     "set link x2 via {0:.12f} + x * {1:.12e} inverse (x - {0:.12f}) / {1:.12e}\n"
                     "set link y2 via {2:.12f} + y * {3:.12e} inverse (y - {2:.12f}) / {3:.12e}\n",
                     o->lon_deg, lon_per_m, o->lat_deg, lat_per_m);
  }
  s += "plot ";
  std::vector<std::string> items;
  if (!in.plan_csv.empty()) items.push_back(fmt::format("{} using \"x_m\":\"y_m\" with lines lw 4 lc rgb '#888888' title 'plan'", q(in.plan_csv)));
  for (std::size_t f = 0; f < in.flights.size(); ++f)
    items.push_back(fmt::format("{} using \"x_m\":\"y_m\" with lines lw 2 lc rgb '{}' title '{}'", q(in.flights[f].csv), kColors[f % 5], in.flights[f].label));
  for (std::size_t i = 0; i < items.size(); ++i) s += (i ? ", \\\n     " : "") + items[i];
  return {{"top_view", "Top view, planned and flown", s + "\n"}};
}

std::vector<Figure> sweep_figure(const Inputs& in) {
  return {{"sweep", "Least energy against the fixed final time (its minimum is the free-time optimum)",
           fmt::format("set xlabel 'final time [s]'\nset ylabel 'energy [J]'\nplot {} using \"tf_s\":\"energy_J\" with linespoints lw 2 pt 7 lc rgb '#1f77b4' title 'fixed-tf optimum'\n", q(in.sweep_csv))}};
}

std::vector<Figure> energy_per_metre_figure(const Inputs& in) {
  std::vector<Figure> figs;
  // Energy per metre against the mean speed of each fixed-time plan, the least-energy speed marked.
  const Table t = read_csv(in.sweep_csv.string());
  const auto& cols = t.columns();
  const auto col = [&](const char* n) { return static_cast<std::size_t>(std::find(cols.begin(), cols.end(), n) - cols.begin()); };
  const std::size_t vc = col("mean_speed_mps"), ec = col("energy_per_m_Jpm");
  double best_v = 0.0, best_e = 1e300, lo_v = 1e300, hi_v = -1e300;
  for (std::size_t r = 0; vc < cols.size() && ec < cols.size() && r < t.rows(); ++r) {
    lo_v = std::min(lo_v, t.at(r, vc));
    hi_v = std::max(hi_v, t.at(r, vc));
    if (std::isfinite(t.at(r, ec)) && t.at(r, ec) < best_e) {
      best_e = t.at(r, ec);
      best_v = t.at(r, vc);
    }
  }
  // The label on the side of the marker with more room.
  const bool label_left = best_v > 0.5 * (lo_v + hi_v);
  if (best_e < 1e300)
    figs.push_back({"energy_per_metre", "Energy per metre against the mean speed of the route (one least-energy plan per fixed final time)",
                    fmt::format("set xlabel 'mean speed [m/s]'\nset ylabel 'energy per metre [J/m]'\n"
                                "set arrow 1 from first {0}, graph 0 to first {0}, graph 1 nohead lc rgb '#d62728' dt 2\n"
                                "set label 1 sprintf('least energy: %.2f m/s, %.1f J/m', {0}, {1}) at first {0}, graph 0.92 {3} tc rgb '#d62728'\n"
                                "set key top center\n"
                                "plot {2} using \"mean_speed_mps\":\"energy_per_m_Jpm\" with linespoints lw 2 pt 7 lc rgb '#1f77b4' title 'plans'\n"
                                "unset arrow 1\nunset label 1\n", best_v, best_e, q(in.sweep_csv), label_left ? "right offset -1,0" : "left offset 1,0")});
  return figs;
}

std::vector<Figure> mc_histogram_figure(const Inputs& in) {
  std::vector<Figure> figs;
  // Histograms of the Monte Carlo measures, 20 bins between each column's min and max; the maximum
  // deviation from the plan (the safety measure) with its 0.25 / 0.5 / 1 m levels, where mc.csv has it.
  const Table t = read_csv(in.mc_csv.string());
  const auto column = [&t](const std::string& name) {
    std::size_t c = 0;
    while (c < t.columns().size() && t.columns()[c] != name) ++c;
    return c;
  };
  const bool deviation = column("max_deviation_m") < t.columns().size();
  std::vector<std::tuple<std::string, std::string, double>> panels = {
      {"rms_pos_err_m", "RMS position error [cm]", 100.0}, {"completion_time_s", "completion time [s]", 1.0}, {"energy_J", "energy [J]", 1.0}};
  if (deviation) {
    const auto m = in.mc_summary.find("margin_wind_mps");
    const double margin = m != in.mc_summary.end() && m->is_number() ? m->get<double>() : 0.0;
    panels.emplace_back("max_deviation_m", fmt::format("maximum deviation from the plan [m] (dashed: 0.25, 0.5, 1 m; plan margin for unknown wind: {:g} m/s)", margin), 1.0);
  }
  std::string body = fmt::format("set multiplot layout {},1 title TITLE\nunset title\nset style fill solid 0.6 border -1\nset ylabel 'runs'\n", panels.size());
  for (const auto& [col, label, scale] : panels) {
    const std::size_t c = column(col);
    double lo = 1e300, hi = -1e300;
    for (std::size_t r = 0; r < t.rows(); ++r)
      if (c < t.columns().size() && t.at(r, c) >= 0.0) {
        lo = std::min(lo, t.at(r, c) * scale);
        hi = std::max(hi, t.at(r, c) * scale);
      }
    if (!(hi > lo)) hi = lo + 1.0;
    const double width = (hi - lo) / 20.0;
    const bool levels = col == "max_deviation_m";
    if (levels)
      for (const double level : {0.25, 0.5, 1.0})  // McTally's counts
        body += fmt::format("set arrow {0} from first {1}, graph 0 to first {1}, graph 1 nohead dt 2 lc rgb '#d62728'\n",
                            level == 0.25 ? 10 : level == 0.5 ? 11 : 12, level);
    // A run without the value (a completion time of -1) counts 0 in the first bin: a NaN there would
    // split the data, and gnuplot's smooth frequency sums each piece apart (overlaid bars, wrong counts).
    body += fmt::format("set xlabel '{0}'\nset boxwidth {1}\nplot {2} using (column(\"{3}\") < 0 ? {5}+{6}/2 : floor((column(\"{3}\")*{4}-{5})/{6})*{6}+{5}+{6}/2):(column(\"{3}\") < 0 ? 0.0 : 1.0) smooth frequency with boxes lc rgb '#1f77b4' title 'runs'\n",
                        label, 0.9 * width, q(in.mc_csv), col, scale, lo, width);
    if (levels) body += "unset arrow 10\nunset arrow 11\nunset arrow 12\n";
  }
  figs.push_back({"mc_histograms", deviation ? "Monte Carlo: RMS position error, completion time (runs that never completed left out), energy, maximum deviation"
                                             : "Monte Carlo: RMS position error, completion time (runs that never completed left out) and energy",
                  body + "unset multiplot\n"});
  // Each run's maximum deviation against the fastest wind it met, where mc.csv has both: which winds the
  // plan and the cascade hold, the runs that needed the recovery apart.
  if (deviation && column("wind_peak_mps") < t.columns().size() && column("recovery_entries") < t.columns().size())
    figs.push_back({"mc_deviation_wind", "Monte Carlo: each run's maximum deviation from the plan against the fastest wind it met (dashed: 0.25, 0.5, 1 m)",
                    fmt::format("set xlabel 'fastest wind met [m/s]'\nset ylabel 'maximum deviation from the plan [m]'\nset logscale y\n"
                                "set key top left\n"
                                "set arrow 10 from graph 0, first 0.25 to graph 1, first 0.25 nohead dt 2 lc rgb '#d62728'\n"
                                "set arrow 11 from graph 0, first 0.5 to graph 1, first 0.5 nohead dt 2 lc rgb '#d62728'\n"
                                "set arrow 12 from graph 0, first 1 to graph 1, first 1 nohead dt 2 lc rgb '#d62728'\n"
                                "plot {0} using \"wind_peak_mps\":(column(\"recovery_entries\") > 0 ? NaN : column(\"max_deviation_m\")) "
                                "with points pt 7 ps 0.5 lc rgb '#1f77b4' title 'runs', \\\n"
                                "     {0} using \"wind_peak_mps\":(column(\"recovery_entries\") > 0 ? column(\"max_deviation_m\") : NaN) "
                                "with points pt 6 ps 0.8 lc rgb '#d62728' title 'runs that needed the recovery'\n"
                                "unset arrow 10\nunset arrow 11\nunset arrow 12\nunset logscale y\n",
                                q(in.mc_csv))});
  return figs;
}

std::vector<Figure> envelope_figure(const Inputs& in) {
  std::vector<Figure> figs;
  // The robustness envelope: divergence rate with its 95 % interval, and the tracking error, against
  // the swept disturbance (its column is the first).
  const Table t = read_csv(in.envelope_csv.string());
  const std::string axis = t.columns().empty() ? std::string("value") : t.columns()[0];
  if (axis.find_first_not_of("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_") != std::string::npos)
    throw InputError(fmt::format("{}: first column {}: not a swept value's name (letters, digits, _)", in.envelope_csv.string(), input_excerpt(axis)));
  const std::string unit = get_or(in.envelope_summary, "unit", std::string(""));
  const std::string xlabel = flight_label(fmt::format("{}{}", get_or(in.envelope_summary, "axis", axis), unit.empty() || unit == "1" ? "" : " [" + unit + "]"));
  figs.push_back({"robustness_envelope", "Robustness envelope: divergence rate (95 % Wilson interval) and RMS position error against the swept disturbance",
                  fmt::format("set multiplot layout 2,1 title TITLE\nunset title\nset xlabel '{1}'\nset ylabel 'divergences [%]'\nset yrange [0:*]\n"
                              "set offsets graph 0.03, graph 0.03, 0, 0\n"
                              "set key top left\n"
                              "plot {0} using \"{2}\":(100*column(\"divergence_rate\")):(100*column(\"divergence_rate_lo95\")):(100*column(\"divergence_rate_hi95\")) "
                              "with yerrorlines lw 2 pt 7 lc rgb '#d62728' title 'divergence rate', \\\n"
                              "     {0} using \"{2}\":(100*column(\"runs_with_recovery\")/column(\"runs\")) with linespoints lw 1.5 pt 6 dt 2 lc rgb '#ff7f0e' title 'flights with a recovery'\n"
                              "set ylabel 'RMS position error [cm]'\n"
                              "plot {0} using \"{2}\":(100*column(\"rms_pos_err_p50_m\")) with linespoints lw 2 pt 7 lc rgb '#1f77b4' title 'p50', \\\n"
                              "     {0} using \"{2}\":(100*column(\"rms_pos_err_p95_m\")) with linespoints lw 2 pt 5 lc rgb '#2ca02c' title 'p95'\n"
                              "unset multiplot\nset yrange [*:*]\nset offsets 0, 0, 0, 0\n",
                              q(in.envelope_csv), xlabel, axis)});
  return figs;
}

/// Rows of compare.json that were planned, by name (in the order of compare.csv) with their plan summary.
std::vector<std::pair<std::string, nlohmann::json>> compared_rows(const Inputs& in) {
  std::vector<std::pair<std::string, nlohmann::json>> rows;
  if (in.compare_summary.contains("rows") && in.compare_summary["rows"].is_array())
    for (const auto& r : in.compare_summary["rows"])
      if (r.is_object() && get_or(r, "planned", false) && r.contains("plan") && r["plan"].is_object()) {
        // The name picks the file compare_NAME.csv beside compare.json: letters, digits, - and _ only.
        const std::string name = get_or(r, "name", std::string());
        if (name.empty() || name.size() > 64 ||
            name.find_first_not_of("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_-") != std::string::npos)
          throw InputError(fmt::format("{}: rows[].name: {} is not a compared trajectory's name", (in.compare_dir / "compare.json").string(),
                                       input_excerpt(name)));
        rows.emplace_back(name, r["plan"]);
      }
  return rows;
}

/// Every CSV that discover() found and the figures read, the compared rows' own series among them (by
/// their names in compare.json, as the figures name them: a stray file beside them is not read).
void check_inputs(const Inputs& in) {
  for (const fs::path& p : {in.plan_csv, in.sweep_csv, in.convergence_csv, in.mc_csv, in.envelope_csv, in.replan_csv})
    if (!p.empty()) check_complete_csv(p);
  for (const auto& f : in.flights) check_complete_csv(f.csv);
  if (in.compare_dir.empty()) return;
  check_complete_csv(in.compare_dir / "compare.csv");
  if (fs::exists(in.compare_dir / "compare_front.csv")) check_complete_csv(in.compare_dir / "compare_front.csv");
  for (const auto& [name, plan] : compared_rows(in)) check_complete_csv(in.compare_dir / ("compare_" + name + ".csv"));
}

std::vector<Figure> compare_front_figure(const Inputs& in, const std::vector<std::pair<std::string, nlohmann::json>>& rows) {
  std::vector<Figure> figs;
  const fs::path table = in.compare_dir / "compare.csv", front = in.compare_dir / "compare_front.csv";
  // Axes on the planned points (a flight that settled far later, or used far more, is off the chart and in
  // the table); least-energy labels below left, the baselines' above right, so rows of one duration part.
  double t_max = 0.0, e_max = 0.0, e_min = 1e300;
  for (const auto& [name, plan] : rows) {
    t_max = std::max(t_max, num(plan, "duration_s", 0.0));
    e_max = std::max(e_max, num(plan, "energy_J", 0.0));
    e_min = std::min(e_min, num(plan, "energy_J", 0.0));
  }
  std::string body = fmt::format("set xlabel 'duration; flown: time to completion [s]'\nset ylabel 'energy [J]'\nset key top left\n"
                                 "set xrange [0:{:.3f}]\nset yrange [{:.3f}:{:.3f}]\n", 1.25 * t_max, rows.empty() ? 0.0 : 0.8 * e_min, 1.3 * e_max);
  for (std::size_t i = 0; i < rows.size(); ++i) {
    const bool ours = rows[i].first.rfind("least_energy", 0) == 0;
    body += fmt::format("set label {} {} at first {}, first {} {} font ',8' noenhanced\n", i + 1, q(rows[i].first),
                        num(rows[i].second, "duration_s", 0.0), num(rows[i].second, "energy_J", 0.0),
                        ours ? "right offset -0.8,-0.9" : "left offset 0.8,0.9");
  }
  std::vector<std::string> items;
  if (fs::exists(front))
    items.push_back(fmt::format("{} using \"tf_s\":\"energy_J\" with linespoints lw 2 pt 7 ps 0.6 lc rgb '#888888' title 'least energy at a fixed final time'", q(front)));
  items.push_back(fmt::format("{} using \"duration_s\":(column(\"planned\") > 0 ? column(\"planned_energy_J\") : NaN) with points pt 5 ps 1.4 lc rgb '#1f77b4' title 'planned'", q(table)));
  items.push_back(fmt::format("{} using \"completion_time_s\":(column(\"completed\") > 0 ? column(\"flown_energy_J\") : NaN) with points pt 6 ps 1.8 lw 2 lc rgb '#d62728' title 'flown, to completion'", q(table)));
  body += "plot ";
  for (std::size_t i = 0; i < items.size(); ++i) body += (i ? ", \\\n     " : "") + items[i];
  figs.push_back({"compare_front", "Energy against duration: the least-energy front and each compared trajectory, planned and flown", body + "\n"});
  return figs;
}

std::vector<Figure> compare_series_figures(const Inputs& in, const std::vector<std::pair<std::string, nlohmann::json>>& rows) {
  std::vector<Figure> figs;
  std::string power = "set xlabel 't [s]'\nset ylabel 'power [W]'\nset key outside right top noenhanced\nplot ";
  std::string paths = "set xlabel 'x [m]'\nset ylabel 'y [m]'\nset zlabel 'z [m]'\nset view 60, 30\nset ticslevel 0\nset key outside right top noenhanced\nsplot ";
  for (std::size_t i = 0; i < rows.size(); ++i) {
    const fs::path series = in.compare_dir / ("compare_" + rows[i].first + ".csv");
    const std::string style = fmt::format("lw {} lc rgb '{}' dt {}", rows[i].first.rfind("least_energy", 0) == 0 ? 2.5 : 1.5, palette[i % 8], 1 + static_cast<int>(i / 8));
    power += fmt::format("{}{} using \"t_s\":\"power_W\" with lines {} title {}", i ? ", \\\n     " : "", q(series), style, q(rows[i].first));
    paths += fmt::format("{}{} using \"x_m\":\"y_m\":\"z_m\" with lines {} title {}", i ? ", \\\n      " : "", q(series), style, q(rows[i].first));
  }
  if (!rows.empty()) {
    figs.push_back({"compare_power", "Planned motor power of each compared trajectory", power + "\n"});
    figs.push_back({"compare_paths", "Paths of the compared trajectories", paths + "\n"});
  }
  return figs;
}

std::vector<Figure> replan_figures(const Inputs& in, const fs::path& out) {
  std::vector<Figure> figs;
  // Re-planning in flight: every plan flown (the part of it flown solid) and the flown path; the solve
  // latency of each re-plan against the time it was asked for.
  const int plans = 1 + static_cast<int>(num(in.replan_summary, "switched", 0.0));
  std::string paths = "set multiplot layout 3,1 title TITLE\nunset title\nset key outside right top noenhanced\nset xlabel 't [s]'\n";
  for (const char* axis : {"x", "y", "z"}) {
    paths += fmt::format("set ylabel '{} [m]'\nplot ", axis);
    for (int i = 0; i < plans; ++i)
      paths += fmt::format("{}{} using \"t_s\":(column(\"plan\") == {} ? column(\"{}_m\") : NaN) with lines lw 2 lc rgb '{}' dt {} title '{}'",
                           i ? ", \\\n     " : "", q(in.replan_csv), i, axis, palette[i % 8], i == 0 ? 1 : 2,
                           i == 0 ? std::string("first plan") : fmt::format("re-plan {}", i));
    paths += fmt::format(", \\\n     {} using \"t_s\":\"{}_m\" with lines lw 1.5 lc rgb 'black' title 'flown'\n", q(in.flights.front().csv), axis);
  }
  paths += "unset multiplot\n";
  figs.push_back({"replan_paths", "Re-planning in flight: position against time, the first plan, each re-plan from where the vehicle was, and the flown path", paths});
  std::string lat = "t_request_s,latency_ms,switched\n";
  if (in.replan_summary.contains("records"))
    for (const auto& r : in.replan_summary["records"])
      lat += fmt::format("{},{},{}\n", num(r, "t_request_s", 0.0), 1e3 * num(r, "latency_s", 0.0),
                         get_or(r, "outcome", std::string()) == "switched" ? 1 : 0);
  write_file_atomic(out / "replan_latency.csv", lat);
  figs.push_back({"replan_latency", "Re-plan solve latency (wall time) against the flight time it was asked at; filled: switched, open: dropped",
                  fmt::format("set xlabel 'flight time of the request [s]'\nset ylabel 'latency [ms]'\nset yrange [0:*]\nset key top left\n"
                              "plot {0} using \"t_request_s\":(column(\"switched\") > 0 ? column(\"latency_ms\") : NaN) with points pt 7 ps 1.5 lc rgb '#1f77b4' title 'switched', \\\n"
                              "     {0} using \"t_request_s\":(column(\"switched\") > 0 ? NaN : column(\"latency_ms\")) with points pt 6 ps 1.5 lw 2 lc rgb '#d62728' title 'failed, late or dropped'\n",
                              q(out / "replan_latency.csv"))});
  return figs;
}

std::vector<Figure> tune_convergence_figure(const Inputs& in) {
  if (read_csv(in.convergence_csv.string()).rows() == 0) return {};  // a run stopped before its first generation has none
  return {{"tune_convergence", "Tuner convergence: best objective against evaluations",
           fmt::format("set xlabel 'objective evaluations'\nset ylabel 'objective'\nset logscale y\n"
                       "plot {0} using \"evaluations\":\"best_objective\" with steps lw 2 lc rgb '#d62728' title 'best so far', \\\n"
                       "     {0} using \"evaluations\":\"generation_best_objective\" with points pt 7 ps 0.5 lc rgb '#1f77b4' title 'generation best'\n",
                       q(in.convergence_csv))}};
}

std::vector<Figure> figures(const Inputs& in, const fs::path& out) {
  std::vector<Figure> figs;
  const auto add = [&figs](std::vector<Figure> more) {
    for (Figure& f : more) figs.push_back(std::move(f));
  };
  if (!in.plan_csv.empty() || !in.flights.empty()) {
    add(path_figure(in));
    add(top_view_figure(in));
    add(time_series_figures(in));
    add(rotor_speed_figure(in));
    add(power_energy_figure(in, out));
    add(battery_figure(in));
  }
  if (!in.sweep_csv.empty()) {
    add(sweep_figure(in));
    add(energy_per_metre_figure(in));
  }
  if (!in.mc_csv.empty()) add(mc_histogram_figure(in));
  if (!in.envelope_csv.empty()) add(envelope_figure(in));
  if (!in.compare_dir.empty()) {
    const auto rows = compared_rows(in);
    add(compare_front_figure(in, rows));
    add(compare_series_figures(in, rows));
  }
  if (!in.replan_csv.empty()) add(replan_figures(in, out));
  if (!in.convergence_csv.empty()) add(tune_convergence_figure(in));
  return figs;
}

/// Runs the staged script; a failure names the report's input directory and gnuplot's last line, with
/// the staged script (removed when the report fails) named as figures.gp.
void run_gnuplot(const fs::path& script, const fs::path& dir) {
  const std::string cmd = fmt::format("gnuplot {} 2>&1", q(script));
  std::string output;
  FILE* pipe = ::popen(cmd.c_str(), "r");
  if (!pipe) throw IoError("report: cannot start gnuplot");
  char buf[512];
  while (std::fgets(buf, sizeof buf, pipe)) output += buf;
  const int status = ::pclose(pipe);
  if (status != 0) {
    if (output.find("not found") != std::string::npos)
      throw IoError("report: gnuplot is not installed (Debian package gnuplot-nox; scripts/setup.sh installs it)");
    std::istringstream ss(output);
    std::string line, last;
    while (std::getline(ss, line))
      if (line.find_first_not_of(" ^") != std::string::npos) last = line;
    for (std::size_t at = last.find(script.string()); at != std::string::npos; at = last.find(script.string()))
      last.replace(at, script.string().size(), "figures.gp");
    throw IoError(fmt::format("report {}: gnuplot failed on the figures of its inputs: {}", dir.string(), last));
  }
}

std::string html_escape(const std::string& s) {
  std::string o;
  for (char c : s) {
    if (c == '<') o += "&lt;";
    else if (c == '>') o += "&gt;";
    else if (c == '&') o += "&amp;";
    else if (c == '\'') o += "&#39;";
    else if (c == '"') o += "&quot;";
    else o += c;
  }
  return o;
}

std::string value_cell(const nlohmann::json& v) {
  if (v.is_number_float()) return fmt::format("{:.6g}", v.get<double>());
  if (v.is_null()) return "-";
  if (v.is_string()) return html_escape(v.get<std::string>());
  return html_escape(v.dump());
}

/// Every key of a JSON summary as a two-column table, inside a collapsed <details> (the "details" part).
std::string details_table(const std::string& title, const nlohmann::json& j) {
  std::string s = fmt::format("<details><summary>{}</summary>\n<div class='scroll'><table>\n", html_escape(title));
  for (const auto& [k, v] : j.items()) {
    if (v.is_array() && !v.empty() && v.front().is_object()) continue;  // histories: too long for a table
    if (v.is_object()) {
      for (const auto& [k2, v2] : v.items()) s += fmt::format("<tr><th>{}.{}</th><td>{}</td></tr>\n", html_escape(k), html_escape(k2), value_cell(v2));
      continue;
    }
    s += fmt::format("<tr><th>{}</th><td>{}</td></tr>\n", html_escape(k), value_cell(v));
  }
  return s + "</table></div></details>\n";
}

double num(const nlohmann::json& j, const char* key, double fallback = std::nan("")) {
  if (!j.is_object()) return fallback;
  const auto it = j.find(key);
  return it != j.end() && it->is_number() ? it->get<double>() : fallback;
}
std::string vec3_text(const nlohmann::json& j, const char* key, const char* unit) {
  const auto it = j.find(key);
  if (!j.is_object() || it == j.end() || !it->is_array() || it->size() != 3 || !(*it)[0].is_number() || !(*it)[1].is_number() ||
      !(*it)[2].is_number())
    return "-";
  return fmt::format("({:g}, {:g}, {:g}) {}", (*it)[0].get<double>(), (*it)[1].get<double>(), (*it)[2].get<double>(), unit);
}
std::string signed_percent(double ratio) { return std::isfinite(ratio) ? fmt::format("{:+.2f} %", 100.0 * (ratio - 1.0)) : "-"; }

/// The plan in one paragraph: mission, status, energy and time.
std::string plan_summary_html(const nlohmann::json& p) {
  std::string s = "<h2>Plan</h2>\n<table class='summary'>\n";
  const nlohmann::json m = get_or(p, "mission", nlohmann::json::object());
  const auto row = [&s](const std::string& k, const std::string& v) { s += fmt::format("<tr><th>{}</th><td>{}</td></tr>\n", k, v); };
  row("mission", fmt::format("from {} to {}{}", vec3_text(m, "start_m", "m"), vec3_text(m, "goal_m", "m"),
                             get_or(m, "waypoints", 0) > 0 ? fmt::format(" through {} waypoints", get_or(m, "waypoints", 0)) : std::string()));
  if (m.contains("wind_mps")) row("steady wind", vec3_text(m, "wind_mps", "m/s"));
  const std::string status = get_or(p, "status", std::string("?"));
  row("status", html_escape(status == "solved" ? "solved to the mesh tolerance" : status + (get_or(p, "message", std::string()).empty() ? "" : ": " + get_or(p, "message", std::string()))));
  row("energy", fmt::format("{:.2f} J", num(p, "energy_J")));
  row("flight time", fmt::format("{:.3f} s ({})", num(p, "tf_s"), get_or(p, "free_final_time", true) ? "free final time" : "fixed final time"));
  row("accuracy", fmt::format("mesh error {:.1e} (tolerance {:.0e}), {} collocation points", num(p, "mesh_error"), num(p, "mesh_tolerance"), get_or(p, "nodes", 0)));
  row("solve time", fmt::format("{:.2f} s", num(p, "solve_time_s")));
  return s + "</table>\n";
}

/// One row per flight: how it went against the plan.
std::string flights_summary_html(const std::vector<Flight>& flights) {
  std::string s = "<h2>Flights against the plan</h2>\n<div class='scroll'><table class='summary flights'>\n"
                  "<tr><th>flight</th><th>result</th><th>finished</th><th>RMS error</th><th>max error</th>"
                  "<th>energy</th><th>vs plan</th><th>rotors at a bound</th></tr>\n";
  for (const Flight& f : flights) {
    const nlohmann::json& j = f.summary;
    if (j.empty()) continue;
    const bool diverged = get_or(j, "diverged", false), completed = get_or(j, "completed", false);
    const std::string result = diverged ? "<span class='bad'>lost (diverged)</span>"
                               : completed ? "<span class='good'>completed</span>"
                                           : "<span class='bad'>never settled at the goal</span>";
    const double excess = num(j, "completion_excess_s");
    const std::string finished = completed ? fmt::format("{:.3f} s ({:+.3f} s)", num(j, "completion_time_s"), excess) : "-";
    s += fmt::format("<tr><td>{}</td><td>{}</td><td>{}</td><td>{:.2f} cm</td><td>{:.2f} cm</td><td>{:.1f} J</td><td>{}</td><td>{:.1f} %</td></tr>\n",
                     html_escape(f.label), result, finished, 100.0 * num(j, "rms_pos_err_m"), 100.0 * num(j, "max_pos_err_m"),
                     num(j, "energy_J"), signed_percent(num(j, "energy_ratio")), 100.0 * num(j, "saturation_fraction", 0.0));
  }
  return s + "</table></div>\n<p class='note'>Errors are the true position against the plan's, over the plan's "
             "duration; energy is what the motors drew over the same time; \"finished\" is when the vehicle had "
             "settled at the goal (in brackets: later than the plan's end).</p>\n";
}

std::string mc_summary_html(const nlohmann::json& j) {
  const auto pct = [&j](const char* key, double scale, const char* fmtu) {
    const auto it = j.find(key);
    if (it == j.end() || !it->is_object()) return std::string("-");
    return fmt::format(fmt::runtime(fmtu), scale * num(*it, "p50"), scale * num(*it, "p95"), scale * num(*it, "max"));
  };
  std::string s = "<h2>Monte Carlo</h2>\n<table class='summary'>\n";
  s += fmt::format("<tr><th>flights</th><td>{} ({} did not complete, {} lost)</td></tr>\n", get_or(j, "runs", 0), get_or(j, "failures", 0), get_or(j, "divergences", 0));
  s += fmt::format("<tr><th>RMS error, median / 95 % / worst</th><td>{}</td></tr>\n", pct("rms_pos_err_m", 100.0, "{:.2f} / {:.2f} / {:.2f} cm"));
  s += fmt::format("<tr><th>maximum deviation from the plan, median / 95 % / worst</th><td>{}</td></tr>\n", pct("max_deviation_m", 1.0, "{:.3f} / {:.3f} / {:.3f} m"));
  if (const auto d = j.find("max_deviation_over"); d != j.end() && d->is_object())
    s += fmt::format("<tr><th>flights farther than 0.25 / 0.5 / 1 m from the plan</th><td>{} / {} / {}</td></tr>\n", get_or(*d, "0.25_m", 0),
                     get_or(*d, "0.5_m", 0), get_or(*d, "1_m", 0));
  s += fmt::format("<tr><th>finished at, median / 95 % / worst</th><td>{}</td></tr>\n", pct("completion_time_s", 1.0, "{:.3f} / {:.3f} / {:.3f} s"));
  s += fmt::format("<tr><th>energy, median / 95 % / worst</th><td>{} (plan {:.1f} J)</td></tr>\n", pct("energy_J", 1.0, "{:.1f} / {:.1f} / {:.1f} J"), num(j, "energy_plan_J"));
  return s + "</table>\n";
}

std::string tune_summary_html(const nlohmann::json& j) {
  std::string s = "<h2>Tuner</h2>\n<table class='summary'>\n";
  s += fmt::format("<tr><th>best objective</th><td>{:.4g} (1 per term at the tracker's targets)</td></tr>\n", num(j, "best_objective"));
  s += fmt::format("<tr><th>search</th><td>{} evaluations in {} generations, {:.1f} s; stopped by {}</td></tr>\n", get_or(j, "evaluations", 0L),
                   get_or(j, "generations", 0L), num(j, "wall_time_s"), html_escape(get_or(j, "stop_reason", std::string("?"))));
  return s + "</table>\n";
}

std::string compare_summary_html(const nlohmann::json& j) {
  std::string s = "<h2>Least energy against the baselines</h2>\n<table class='summary'>\n";
  s += "<tr><th>trajectory</th><td>duration, planned energy; flown by the controller to completion</td></tr>\n";
  if (j.contains("rows") && j["rows"].is_array())
    for (const auto& r : j["rows"]) {
      if (!r.is_object()) continue;
      std::string text = get_or(r, "planned", false) && r.contains("plan") ? fmt::format("{:.2f} s, {:.1f} J", num(r["plan"], "duration_s"), num(r["plan"], "energy_J")) : "not planned";
      if (r.contains("nominal") && r["nominal"].is_object())
        text += get_or(r["nominal"], "completed", false) ? fmt::format("; flown {:.1f} J, done at {:.2f} s", num(r["nominal"], "energy_at_completion_J"), num(r["nominal"], "completion_time_s"))
                                                       : std::string("; flown, never settled at the goal");
      if (!get_or(r, "note", std::string()).empty()) text += "; " + get_or(r, "note", std::string());
      s += fmt::format("<tr><th>{}</th><td>{}</td></tr>\n", html_escape(get_or(r, "name", std::string("?"))), html_escape(text));
    }
  // The savings are labelled by the table's row names, as compare prints them ("least_energy vs
  // min_snap_at_T_star"), and a baseline that breaks the mission's bounds is said to.
  std::set<std::string> breaking;
  if (j.contains("rows") && j["rows"].is_array())
    for (const auto& r : j["rows"])
      if (r.is_object() && !get_or(r, "breaks", std::string()).empty()) breaking.insert(get_or(r, "name", std::string()));
  if (j.contains("savings") && j["savings"].is_object())
    for (const auto& [key, e] : j["savings"].items())
      if (e.is_object()) {
        const std::string ours = get_or(e, "least_energy_row", std::string("least_energy")), base = get_or(e, "baseline_row", key);
        std::string text = fmt::format("{:.2f} % planned, {}", num(e, "planned_saving_pct"),
                                       e.contains("flown_saving_pct") && e["flown_saving_pct"].is_number() ? fmt::format("{:.2f} % flown", e["flown_saving_pct"].get<double>()) : std::string("not compared flown"));
        if (breaking.count(base)) text += fmt::format(" ({} breaks the bounds)", base);
        s += fmt::format("<tr><th>{} vs {}</th><td>{}</td></tr>\n", html_escape(ours), html_escape(base), html_escape(text));
      }
  return s + "</table>\n";
}

/// Every column a figure plots must be in the header of the CSV it plots from: a CSV without them (another
/// tool's file, an old format) is an InputError naming the file and the column, before gnuplot runs (it
/// used to be gnuplot's error about line 13 of the generated figures.gp, which was left behind).
void check_plotted_columns(const std::vector<Figure>& figs) {
  std::map<std::string, std::vector<std::string>> headers;
  for (const Figure& f : figs) {
    const std::string& b = f.body;
    for (std::size_t at = b.find(" using "); at != std::string::npos; at = b.find(" using ", at + 1)) {
      // The file is the quoted string just before " using ", the columns the quoted names after it.
      if (at < 2 || b[at - 1] != '\'') continue;
      std::size_t open = b.rfind('\'', at - 2);
      while (open != std::string::npos && open >= 2 && b[open - 1] == '\'') open = b.rfind('\'', open - 2);  // doubled quotes
      if (open != std::string::npos && open < 2 && open > 0 && b[open - 1] == '\'') open = std::string::npos;
      if (open == std::string::npos) continue;
      std::string file;
      for (std::size_t i = open + 1; i + 1 < at; ++i) {
        file += b[i];
        if (b[i] == '\'') ++i;
      }
      if (file.size() < 4 || file.compare(file.size() - 4, 4, ".csv") != 0) continue;
      std::size_t end = std::min({b.find(" with ", at), b.find(" smooth ", at), b.find('\n', at)});
      if (end == std::string::npos) end = b.size();
      if (!headers.count(file)) {
        std::ifstream in(file);
        std::string line;
        while (std::getline(in, line) && !line.empty() && line[0] == '#') {
        }
        std::vector<std::string> cols;
        std::stringstream ss(line);
        for (std::string c; std::getline(ss, c, ',');) cols.push_back(c);
        headers[file] = cols;
      }
      const auto& cols = headers[file];
      for (std::size_t s = b.find('"', at); s != std::string::npos && s < end; s = b.find('"', s + 1)) {
        const std::size_t e = b.find('"', s + 1);
        if (e == std::string::npos || e > end) break;
        const std::string name = b.substr(s + 1, e - s - 1);
        if (std::find(cols.begin(), cols.end(), name) == cols.end())
          throw InputError(fmt::format("{}: no column {} (figure '{}' plots it): not a quadjoule output of the expected kind", file,
                                       input_excerpt(name), f.name));
        s = e;
      }
    }
  }
}

}  // namespace

namespace {

/// `p` absolute, without a trailing separator, as the text gnuplot's script holds it (quotes doubled).
std::string script_prefix(const fs::path& p) {
  std::string s = q(fs::absolute(p)).substr(1);
  s.pop_back();
  while (s.size() > 1 && s.back() == '/') s.pop_back();
  return s + "/";
}

void replace_all(std::string& s, const std::string& from, const std::string& to) {
  for (std::size_t at = s.find(from); at != std::string::npos; at = s.find(from, at + to.size())) s.replace(at, from.size(), to);
}

}  // namespace

std::string report_summary_html(const std::string& file_name, std::string_view text, const std::string& origin) {
  const nlohmann::json j = parse_json(text, origin);
  if (!j.is_object()) throw InputError(fmt::format("{}: not a quadjoule summary: expected a JSON object", origin));
  std::string html;
  if (file_name == "plan.json") html = plan_summary_html(j);
  else if (file_name == "track.json") html = flights_summary_html({Flight{"flown", fs::path(), j}});
  else if (file_name == "mc.json") html = mc_summary_html(j);
  else if (file_name == "tune.json") html = tune_summary_html(j);
  else if (file_name == "compare.json") html = compare_summary_html(j);
  else if (file_name != "mc_sweep.json") throw InputError(fmt::format("{}: no summary of a file called {}", origin, input_excerpt(file_name)));
  return html + details_table(file_name, j);
}

namespace {
/// The report's directory must not be its input or above it (the published tree, its manifest first,
/// would replace the outputs it reads: a run tree then read as mixed), nor a directory of another
/// command's outputs (`--out DIR/plan` would replace the plan set).
void check_report_out(const fs::path& dir, const fs::path& out) {
  std::error_code ec;
  const fs::path d = fs::weakly_canonical(dir, ec), o = fs::weakly_canonical(out, ec);
  if (std::mismatch(o.begin(), o.end(), d.begin(), d.end()).first == o.end())  // o is d or above it
    throw InputError(fmt::format("report {}: --out {} is {}: the report would replace the outputs it reads; name a directory of its own (default {}/report)",
                                 dir.string(), out.string(), o == d ? "its input" : "above its input", dir.string()));
  for (const char* own : {"plan.json", "track.json", "compare.json", "mc.json", "run.json", "sim.json", "tune.json", "checkpoint.json"})
    if (fs::exists(o / own, ec))
      throw InputError(fmt::format("report {}: --out {} holds another command's outputs ({}), which the report would replace; name a directory of its own",
                                   dir.string(), out.string(), own));
}

ReportResult write_report_whole(const fs::path& dir, const fs::path& out, const fs::path& published_dir) {
  check_report_out(dir, out);
  const Inputs in = discover(dir);
  check_inputs(in);
  // Everything is made in the tree's staging directory and published at the end: a failed or stopped
  // report leaves the output directory as it was, and a second report on it is refused while one runs.
  OutputTree tree(out);
  const fs::path work = fs::absolute(tree.staging());
  ReportResult result;
  const auto figs = figures(in, work);
  check_plotted_columns(figs);
  std::string script = "set datafile separator ','\nset key autotitle columnhead\nset grid\nset key box opaque\n";
  for (const Figure& f : figs) {
    for (const char* ext : {"png", "svg"}) {
      const bool png = std::string(ext) == "png";
      script += png ? fmt::format("set terminal pngcairo size {},{} enhanced font 'sans,11'\n", kFigureWidth, kFigureHeight)
                    : fmt::format("set terminal svg size {},{} enhanced font 'sans,11'\n", kFigureWidth, kFigureHeight);
      std::string body = f.body;
      for (std::size_t at = body.find("TITLE"); at != std::string::npos; at = body.find("TITLE")) body.replace(at, 5, q(f.title));
      script += fmt::format("set output {}\nset title {}\n{}\nset output\nreset\nset datafile separator ','\nset key autotitle columnhead\nset grid\nset key box opaque\n",
                            q(work / (f.name + "." + ext)), q(f.title), body);
    }
    result.figures.push_back(f.name);
  }
  const fs::path script_path = work / "figures.gp";
  write_file_atomic(script_path, script);
  run_gnuplot(script_path, dir);
  // The published figures.gp names the files where they will be, so that it can be run again.
  const fs::path final_dir = published_dir.empty() ? dir : published_dir;
  const fs::path final_out = published_dir.empty() ? out : published_dir / out.lexically_relative(dir);
  replace_all(script, script_prefix(work), script_prefix(final_out));
  if (!published_dir.empty()) replace_all(script, script_prefix(dir), script_prefix(published_dir));
  write_file_atomic(script_path, script);

  std::string html =
      "<!DOCTYPE html>\n<html lang='en'><head><meta charset='utf-8'>\n"
      "<meta name='viewport' content='width=device-width, initial-scale=1'>\n<title>quadjoule report</title>\n"
      "<style>body{font-family:sans-serif;max-width:1250px;margin:auto;padding:0 12px;line-height:1.4}"
      " table{border-collapse:collapse;margin-bottom:1em} th,td{border:1px solid #ccc;padding:3px 8px;text-align:left}"
      " th{background:#f4f4f4} table.flights td{white-space:nowrap} .scroll{overflow-x:auto}"
      " img{width:100%;height:auto} .good{color:#1a7f37;font-weight:bold} .bad{color:#c62828;font-weight:bold}"
      " .note{color:#555;font-size:90%} details{margin:.5em 0} summary{cursor:pointer;font-weight:bold}"
      " nav a{margin-right:1em}</style></head><body>\n";
  html += fmt::format("<h1>quadjoule report: {}</h1>\n", html_escape(fs::absolute(final_dir).lexically_normal().filename().string()));
  // Summary first: the plan, each flight against it, then the Monte Carlo and the tuner.
  if (!in.plan_summary.empty()) html += plan_summary_html(in.plan_summary);
  if (!in.flights.empty()) html += flights_summary_html(in.flights);
  if (!in.mc_summary.empty()) html += mc_summary_html(in.mc_summary);
  if (!in.tune_summary.empty()) html += tune_summary_html(in.tune_summary);
  if (!in.compare_summary.empty()) html += compare_summary_html(in.compare_summary);
  if (!figs.empty()) {
    html += "<h2>Figures</h2>\n<nav>";
    for (const Figure& f : figs) {
      std::string label = f.name == "path3d" ? "path" : f.name == "wrench" ? "thrust and moments" : f.name;
      std::replace(label.begin(), label.end(), '_', ' ');
      html += fmt::format("<a href='#{}'>{}</a> ", f.name, label);
    }
    html += "</nav>\n";
  }
  for (const Figure& f : figs)
    html += fmt::format("<h3 id='{0}'>{1}</h3>\n<a href='{0}.svg'><img src='{0}.png' alt='{1}'></a>\n", f.name, html_escape(f.title));
  // Details: every key of every summary file.
  html += "<h2>Details</h2>\n";
  if (!in.plan_summary.empty()) html += details_table("plan.json", in.plan_summary);
  for (const auto& f : in.flights)
    if (!f.summary.empty()) html += details_table("track.json: " + f.label, f.summary);
  if (!in.mc_summary.empty()) html += details_table("mc.json", in.mc_summary);
  if (!in.envelope_summary.empty()) html += details_table("mc_sweep.json", in.envelope_summary);
  if (!in.tune_summary.empty()) html += details_table("tune.json", in.tune_summary);
  if (!in.compare_summary.empty()) html += details_table("compare.json", in.compare_summary);
  html += "</body></html>\n";
  write_file_atomic(work / "index.html", html);
  tree.commit();
  result.index = final_out / "index.html";
  return result;
}
}  // namespace

ReportResult write_report(const fs::path& dir, const fs::path& out, const fs::path& published_dir) {
  try {
    return write_report_whole(dir, out, published_dir);
  } catch (const nlohmann::json::exception& e) {  // a summary value the readers above did not expect
    throw InputError(fmt::format("{}: a summary file holds a value of an unexpected kind: {}", dir.string(), input_excerpt(e.what(), 160)));
  }
}

}  // namespace quadjoule
