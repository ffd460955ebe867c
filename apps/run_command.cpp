// `quadjoule run`: the main job. Plans the default mission (or --mission), flies the plan with the tuned
// default preset and with the original study's seed preset, writes everything under --out and prints a
// summary table.
#include <fmt/format.h>

#include <iostream>

#include "commands.hpp"
#include "quadjoule/compare/compare.hpp"
#include "quadjoule/io/error.hpp"
#include "quadjoule/io/controller_yaml.hpp"
#include "quadjoule/io/output.hpp"
#include "quadjoule/io/params_yaml.hpp"
#include "quadjoule/plan/plan_io.hpp"
#include "quadjoule/report/report.hpp"
#include "quadjoule/sim/closed_loop.hpp"

namespace quadjoule::cli {

namespace {

struct RunCliOptions {
  std::string mission_file;
  PlannerSettings settings;
  bool compare = true;
};

int stopped() {
  std::cerr << "quadjoule run: interrupted; nothing written\n";
  return interrupted_exit_code();
}

/// The plan flown with the default preset, the seed preset (on the original study's ideal plant) and the
/// default preset on the default sensors (seed 1); each flight's files under out/track-NAME. False when
/// interrupted.
bool fly_presets(const Params& p, const PlanResult& plan, const std::filesystem::path& out, nlohmann::json& summary,
                 std::vector<std::pair<std::string, TrackMetrics>>& rows) {
  const SensorSettings sensors;
  for (const std::string name : {"default", "seed", "sensors"}) {
    const ControllerSettings s = preset(name == "sensors" ? "default" : name);
    const Params plant = flight_plant(p, s);
    TrackOptions opt;
    if (name == "sensors") opt.sensors = sensors;
    opt.stop = &interrupted();
    const TrackResult r = track_plan(plant, p, s, plan.trajectory, plan.info.energy, opt);
    if (r.metrics.interrupted) return false;
    summary["track"][name] = write_track_outputs(out / ("track-" + name), r, s, plant);
    rows.emplace_back(name == "sensors" ? "default+KF" : name, r.metrics);
  }
  return true;
}

/// The baselines beside the plan (docs/compare.md), smaller than `quadjoule compare`'s defaults:
/// least-energy rows to 1e-5, 5 points on the front, 10 disturbed flights per row. False when interrupted.
bool compare_stage(const Params& p, const Mission& m, const PlannerSettings& settings, const std::filesystem::path& out,
                   nlohmann::json& summary) {
  CompareSettings cs;
  cs.planner.mesh_tolerance = std::max(1e-5, settings.mesh_tolerance);
  cs.front_points = 5;
  cs.mc_runs = 10;
  cs.robustness = robustness_case(1);
  cs.stop = &interrupted();
  const CompareResult cr = compare_planners(p, preset("default"), m, cs);
  if (cr.interrupted) return false;
  OutputSet files(out / "compare");
  add_compare_outputs(files, cr);
  files.commit();
  summary["compare"] = {{"savings", cr.savings()}, {"wall_time_s", cr.wall_time}};
  return true;
}

/// The mission in one line: which one, its ends, and whether its final time is free.
std::string mission_line(const RunCliOptions& o, const Mission& m) {
  return fmt::format("{} ({:g}, {:g}, {:g}) -> ({:g}, {:g}, {:g}) m{}, least energy, {}\n",
                     o.mission_file.empty() ? "Default mission" : "Mission " + o.mission_file, m.start.x(), m.start.y(), m.start.z(),
                     m.goal.x(), m.goal.y(), m.goal.z(),
                     m.waypoints.empty() ? std::string() : fmt::format(" through {} waypoint{}", m.waypoints.size(), m.waypoints.size() == 1 ? "" : "s"),
                     m.final_time ? fmt::format("final time {:g} s", *m.final_time) : std::string("free final time"));
}

void print_run_summary(const RunCliOptions& o, const Mission& m, const PlanResult& plan, const nlohmann::json& summary,
                       const std::vector<std::pair<std::string, TrackMetrics>>& rows, const std::string& dir, const std::string& index) {
  std::cout << mission_line(o, m);
  std::cout << fmt::format("plan: tf* = {:.4f} s, E* = {:.2f} J, {} nodes, mesh error {:.1e}, solved in {:.2f} s\n\n",
                           plan.info.tf, plan.info.energy, plan.info.nodes, plan.info.mesh_error, plan.info.solve_time);
  std::cout << fmt::format("{:<10} {:>9} {:>14} {:>13} {:>13} {:>12} {:>10} {:>11}\n", "preset", "result", "completion [s]",
                           "RMS err [cm]", "max err [cm]", "energy [J]", "vs E* [%]", "QP med [us]");
  for (const auto& [name, mt] : rows)
    std::cout << fmt::format("{:<10} {:>9} {:>14} {:>13.3f} {:>13.3f} {:>12.1f} {:>+10.2f} {:>11.1f}\n", name,
                             mt.diverged ? "diverged" : (mt.completion_time >= 0 ? "completed" : "late"),
                             mt.completion_time >= 0 ? fmt::format("{:.3f}", mt.completion_time) : std::string("-"),
                             100 * mt.rms_pos_err, 100 * mt.max_pos_err, mt.energy, 100 * (mt.energy / mt.energy_plan - 1.0),
                             mt.qp_median_us);
  if (summary.contains("compare")) {
    const nlohmann::json& sv = summary["compare"]["savings"];
    const auto line = [&](const char* key, const char* what) {
      if (!sv.contains(key)) return;
      const nlohmann::json& e = sv[key];
      std::cout << fmt::format("least energy saves {:.1f} % planned, {} flown, over {}\n", e["planned_saving_pct"].get<double>(),
                               e["flown_saving_pct"].is_number() ? fmt::format("{:.1f} %", e["flown_saving_pct"].get<double>()) : std::string("-"), what);
    };
    std::cout << "\n";
    line("min_snap_free_time", "minimum snap at a 5 m/s mean speed");
    line("trapezoid_free_time", "a 5 m/s trapezoid (2 m/s^2)");
    line("min_snap", "minimum snap of the same duration");
    std::cout << fmt::format("(compare/: {} s; all rows in compare.json, docs/compare.md)\n", fmt::format("{:.1f}", summary["compare"]["wall_time_s"].get<double>()));
  }
  std::cout << fmt::format("\n(errors and energy over [0, tf*]; seed = the original study's settings on ideal actuators;\n default+KF = the default preset on 2 cm position fixes and a MEMS IMU through the Kalman filter)\nwrote {}/; figures: {}\n", dir, index);
}

int run_main(const Common& common, RunCliOptions& o) {
  const Params p = common.params_file.empty() ? Params{} : load_params(common.params_file);
  const Mission m = o.mission_file.empty() ? Mission{} : load_mission_noted(o.mission_file, p, "run");
  if (o.compare && m.route_length() < 1e-2)  // compare/'s baselines have no route to fly: said before the plan is solved
    throw InputError(fmt::format("{}: goal: the route from the start has no length ({:.3g} m); run's compare/ needs one to fly (or run --no-compare)",
                                 o.mission_file.empty() ? std::string("mission") : o.mission_file, m.route_length()));
  // Made whole in a staging directory below --out and published at the end: a run that fails or is
  // stopped leaves --out as it was, and a finished one replaces every entry an earlier run wrote.
  OutputTree tree(common.out_dir);
  for (const char* entry : {"plan", "track-default", "track-seed", "track-sensors", "compare", "report", "run.json"}) tree.remove(entry);
  const std::filesystem::path out = std::filesystem::absolute(tree.staging());
  // Ctrl-C stops the stage in progress at its next step; --out keeps what it had (exit 130).
  const StopOnSigint on_sigint;
  o.settings.stop = &interrupted();
  const PlanResult plan = plan_mission(p, m, o.settings);
  if (interrupted().load()) return stopped();
  std::string refused;
  {
    OutputSet files(out / "plan");
    write_plan(files, plan, m, o.settings, p);
    if (succeeded(plan.info.status)) {
      const Table rows = plan_table(plan.trajectory, 0.01);
      const BatteryResult battery = plan_battery(p, m, rows);
      add_plan_extras(files, m, rows, battery, p.battery);
      refused = battery_refusal(m, battery);
    }
    files.commit();
  }
  if (!refused.empty()) {
    tree.commit();
    std::cerr << fmt::format("quadjoule run: planning failed: {}\n", refused);
    return static_cast<int>(ExitCode::SolverFailed);
  }
  if (!succeeded(plan.info.status)) {
    tree.commit();  // the failed plan, and nothing of an earlier run beside it
    std::cerr << fmt::format("quadjoule run: planning failed: {}: {}\n", to_string(plan.info.status), plan.info.message);
    return static_cast<int>(ExitCode::SolverFailed);
  }
  nlohmann::json summary;
  summary["command"] = "run";
  summary["plan"] = plan_summary(plan.info, m, o.settings);
  summary["plan"].erase("mesh_history");
  std::vector<std::pair<std::string, TrackMetrics>> rows;
  if (!fly_presets(p, plan, out, summary, rows)) return stopped();
  if (o.compare && !compare_stage(p, m, o.settings, out, summary)) return stopped();
  write_file_atomic(out / "run.json", summary.dump(2) + "\n");
  const ReportResult report = [&] {
    try {
      return write_report(out, out / "report", std::filesystem::absolute(tree.dir()));
    } catch (const IoError&) {
      if (interrupted().load()) return ReportResult{};  // gnuplot took the Ctrl-C too
      throw;
    }
  }();
  if (interrupted().load()) return stopped();
  tree.commit();
  if (common.json)
    std::cout << summary.dump(2) << "\n";
  else
    print_run_summary(o, m, plan, summary, rows, tree.dir().string(), report.index.string());
  const TrackMetrics& def = rows.front().second;
  return (def.diverged || def.completion_time < 0) ? static_cast<int>(ExitCode::TrackFailed) : 0;
}

}  // namespace

void add_run_command(CLI::App& app, Common& common, Runner& run) {
  static RunCliOptions o;
  CLI::App* cmd = app.add_subcommand("run", "plan the default mission and fly it with the default and seed presets");
  cmd->add_option("--params", common.params_file, "YAML file overriding vehicle/motor/actuator parameters")->check(CLI::ExistingFile);
  std::string& out_dir = out_option(cmd, "quadjoule-out/run", "output directory (plan/, track-default/, track-seed/, track-sensors/, compare/, report/, run.json)");
  cmd->add_flag("--json", common.json, "print the summary JSON on stdout");
  cmd->add_option("--mission", o.mission_file, "mission file: YAML or a QGroundControl plan (docs/qgc.md) (default: the built-in mission)")->check(CLI::ExistingFile);
  cmd->add_option("--tolerance", o.settings.mesh_tolerance, "planner mesh tolerance")->capture_default_str()->check(CLI::Range(1e-12, 1.0));
  cmd->add_flag("!--no-compare", o.compare, "leave out compare/: the plan beside minimum time, minimum snap and a trapezoid, flown (docs/compare.md)");
  cmd->callback([&common, &run, &out_dir] {
    common.out_dir = out_dir;
    run = [&common] { return run_main(common, o); };
  });
}

}  // namespace quadjoule::cli
