// `quadjoule compare`: the least-energy plan beside minimum snap, minimum time and a trapezoid, each flown
// by the same controller (docs/compare.md). Parses, calls compare_planners, writes, prints.
#include <fmt/format.h>

#include <iostream>

#include "commands.hpp"
#include "quadjoule/compare/compare.hpp"
#include "quadjoule/io/controller_yaml.hpp"
#include "quadjoule/io/error.hpp"
#include "quadjoule/io/params_yaml.hpp"

namespace quadjoule::cli {

namespace {

struct CompareOptions {
  std::string mission_file, preset = "default", controller_file;
  unsigned seed = 1;
  double yaw_deviation = -1.0;
  bool quiet = false;
  CompareSettings settings = [] {
    CompareSettings s;
    s.planner.mesh_tolerance = 1e-5;
    return s;
  }();
};

std::string energy_text(const CompareRow& r, double value) { return r.planned ? fmt::format("{:.1f}", value) : std::string("-"); }

void print_table(const CompareResult& res) {
  std::cout << fmt::format("{:<28} {:>8} {:>11} {:>9} {:>9} {:>10} {:>10} {:>11} {:>9} {:>9} {:>11}\n", "trajectory", "T [s]", "planned [J]",
                           "tilt [deg]", "v [m/s]", "rotors", "flown", "flown [J]", "RMS [cm]", "dev [cm]", "MC fail/n");
  for (const CompareRow& r : res.rows) {
    const ReferenceStats& st = r.stats;
    const bool done = r.flown && r.nominal.completion_time >= 0.0;
    std::cout << fmt::format("{:<28} {:>8} {:>11} {:>9} {:>9} {:>10} {:>10} {:>11} {:>9} {:>9} {:>11}\n", r.name,
                             r.planned ? fmt::format("{:.3f}", st.duration) : "-", energy_text(r, r.planned_energy),
                             r.planned ? fmt::format("{:.1f}", st.peak_tilt_deg) : "-", r.planned ? fmt::format("{:.2f}", st.peak_speed) : "-",
                             !r.planned ? "-" : st.within_rotor_limits() ? "ok" : fmt::format("over {:.0f}ms", 1e3 * st.rotor_violation_time),
                             !r.flown ? "-" : r.nominal.diverged ? "diverged" : done ? fmt::format("{:.2f}s", r.nominal.completion_time) : "late",
                             r.flown ? fmt::format("{:.1f}", r.flown_energy()) : "-", r.flown ? fmt::format("{:.2f}", 100 * r.nominal.rms_pos_err) : "-",
                             r.flown ? fmt::format("{:.1f}", 100 * r.nominal.max_deviation) : "-", r.mc.runs.empty() ? "-" : fmt::format("{}/{}", r.mc.failures, r.mc.runs.size()));
    if (!r.note.empty()) std::cout << "  note: " << r.note << "\n";
    if (!r.breaks.empty()) std::cout << "  breaks the mission's bounds: " << r.breaks << "\n";
  }
  const nlohmann::json sv = res.savings();
  std::cout << "\nleast energy's saving over each baseline, by the rows above (planned / flown to completion):\n";
  for (const auto& [key, e] : sv.items()) {
    const std::string base = e["baseline_row"].get<std::string>();
    const CompareRow* b = res.find(base);
    std::cout << fmt::format("  {:<28} vs {:<20} {:>7.2f} % / {}{}\n", e["least_energy_row"].get<std::string>(), base,
                             e["planned_saving_pct"].get<double>(),
                             e["flown_saving_pct"].is_null() ? std::string("-") : fmt::format("{:.2f} %", e["flown_saving_pct"].get<double>()),
                             b && !b->breaks.empty() ? fmt::format("  ({} breaks the bounds)", base) : std::string());
  }
}
}  // namespace

void add_compare_command(CLI::App& app, Common& common, Runner& run) {
  static CompareOptions o;
  CLI::App* cmd = app.add_subcommand("compare", "plan least energy, minimum time, minimum snap and a trapezoid; fly each; compare the joules");
  cmd->add_option("--params", common.params_file, "YAML file overriding vehicle/motor/actuator/aero parameters")->check(CLI::ExistingFile);
  std::string& out = out_option(cmd, "quadjoule-out/compare", "output directory (compare.json, compare.csv, compare_front.csv, compare_ROW.csv)");
  cmd->add_flag("--json", common.json, "print compare.json on stdout");
  cmd->add_option("--mission", o.mission_file, "mission file: YAML or a QGroundControl plan (docs/qgc.md) (default: the built-in mission)")->check(CLI::ExistingFile);
  cmd->add_option("--preset", o.preset, "controller preset that flies every row: default or seed")->capture_default_str()->check(CLI::IsMember({"default", "seed"}));
  cmd->add_option("--controller", o.controller_file, "controller YAML overriding the preset")->check(CLI::ExistingFile);
  cmd->add_option("--tolerance", o.settings.planner.mesh_tolerance, "mesh tolerance of the least-energy plans")->capture_default_str()->check(CLI::Range(1e-9, 1e-2));
  cmd->add_option("--min-time-tolerance", o.settings.min_time_tolerance, "mesh tolerance of the minimum-time plan and the front")->capture_default_str()->check(CLI::Range(1e-9, 1e-2));
  cmd->add_option("--mean-speed", o.settings.mean_speed, "minimum snap's natural time allocation: leg length / this [m/s]")->capture_default_str()->check(CLI::Range(0.1, 50.0));
  cmd->add_option("--cruise-speed", o.settings.cruise_speed, "the trapezoid's natural cruise speed [m/s]")->capture_default_str()->check(CLI::Range(0.1, 50.0));
  cmd->add_option("--accel", o.settings.acceleration, "the trapezoid's natural acceleration and braking [m/s^2]")->capture_default_str()->check(CLI::Range(0.1, 50.0));
  cmd->add_option("--front", o.settings.front_points, "fixed final times on the least-energy front (0: none)")->capture_default_str()->check(CLI::Range(0, 50));
  cmd->add_option("--runs", o.settings.mc_runs, "Monte Carlo flights per row in the robustness case (0: nominal only)")->capture_default_str()->check(CLI::Range(0, 100000));
  cmd->add_option("--seed", o.seed, "Monte Carlo seed")->capture_default_str();
  cmd->add_option("--time-limit", o.settings.planner.time_limit, "wall-time limit of each plan [s] (0: none)")->capture_default_str()->check(CLI::Range(0.0, 86400.0));
  cmd->add_option("--yaw-deviation", o.yaw_deviation, "hold the least-energy and minimum-time plans' yaw within this of the start and goal yaw [deg], as the baselines hold theirs (default: the mission's bounds.yaw_deviation_deg)")->check(CLI::Range(0.0, 180.0));
  cmd->add_flag("--quiet", o.quiet, "no progress lines on stderr");
  cmd->callback([&common, &run, &out] {
    common.out_dir = out;
    run = [&common] {
      const Params p = common.params_file.empty() ? Params{} : load_params(common.params_file);
      Mission m = o.mission_file.empty() ? Mission{} : load_mission_noted(o.mission_file, p, "compare");
      if (o.yaw_deviation >= 0.0) m.bounds.yaw_deviation_deg = o.yaw_deviation;
      if (m.route_length() < 1e-2)  // the baselines (minimum snap, the trapezoid) have no route to fly
        throw InputError(fmt::format("{}: goal: the route from the start has no length ({:.3g} m); compare needs one to fly",
                                     o.mission_file.empty() ? std::string("mission") : o.mission_file, m.route_length()));
      ControllerSettings cs = preset(o.preset);
      if (!o.controller_file.empty()) cs = load_controller(o.controller_file, cs);
      o.settings.robustness = robustness_case(o.seed);
      OutputSet files(common.out_dir);
      o.settings.stop = &interrupted();
      const CompareResult res = [&] {
        const StopOnSigint on_sigint;  // Ctrl-C: the solves and flights stop, nothing is written
        return compare_planners(p, cs, m, o.settings, [](const std::string& what) {
          if (!o.quiet) std::cerr << "compare: " << what << "\n";
        });
      }();
      if (res.interrupted) {
        std::cerr << "quadjoule compare: interrupted; nothing written\n";
        return interrupted_exit_code();
      }
      add_compare_outputs(files, res);
      files.commit();
      if (common.json) {
        std::cout << res.to_json().dump(2) << "\n";
      } else {
        print_table(res);
        std::cout << fmt::format("\n(planned energy metered on each reference; flown: the default preset on the nominal plant, energy until it\n"
                                 " settled at the goal; MC: {} flights of the robustness case per row; {:.1f} s)\nwrote {}/compare.json, {}/compare.csv and "
                                 "the rows' compare_ROW.csv\n",
                                 o.settings.mc_runs, res.wall_time, common.out_dir, common.out_dir);
      }
      return 0;
    };
  });
}

}  // namespace quadjoule::cli
