// `quadjoule track`: fly a plan (a plan output directory, or the default mission planned first) in closed
// loop with the MPC cascade on the simulated plant.
#include <fmt/format.h>

#include <fstream>
#include <iostream>

#include "commands.hpp"
#include "quadjoule/io/controller_yaml.hpp"
#include "quadjoule/io/error.hpp"
#include "quadjoule/io/params_yaml.hpp"
#include "quadjoule/plan/plan_io.hpp"
#include "quadjoule/plan/planner.hpp"
#include "quadjoule/replan/replan.hpp"
#include "quadjoule/sim/closed_loop.hpp"

namespace quadjoule::cli {

namespace {
struct TrackCliOptions {
  std::string plan_dir, preset = "default", controller_file, actuator, mission_file, turbulence = "none";
  std::vector<double> wind;
  unsigned long wind_seed = 1;
  TrackOptions track;
  SensorOptions sensors;
  ReplanOptions replan;
  double rotor_accel_weight = 0.0;  // W s^4/rad^4, of the plan made here and of the re-plans
};

/// The plans of a re-planning flight sampled every 20 ms: replan_plans.csv.
std::string plans_csv(const std::vector<std::pair<double, std::shared_ptr<const Trajectory>>>& plans) {
  std::string out = "# quadjoule track --replan: every plan flown, sampled every 20 ms on the flight's clock\n";
  out += "plan,t_start_s,t_s,x_m,y_m,z_m,vx_mps,vy_mps,vz_mps\n";
  for (std::size_t i = 0; i < plans.size(); ++i) {
    const auto& [t0, plan] = plans[i];
    const int n = static_cast<int>(std::ceil(plan->duration() / 0.02));
    for (int k = 0; k <= n; ++k) {
      const double t = std::min(plan->duration(), 0.02 * k);
      const OcpState x = plan->state(t);
      out += fmt::format("{},{:.4f},{:.4f},{:.6f},{:.6f},{:.6f},{:.6f},{:.6f},{:.6f}\n", i, t0, t0 + t, x(os::x), x(os::y), x(os::z),
                         x(os::vx), x(os::vy), x(os::vz));
    }
  }
  return out;
}

/// The one flight's summary on stdout (without --json).
void print_track_summary(const TrackResult& r, const ControllerSettings& s, const Params& plant) {
  const TrackMetrics& m = r.metrics;
  const std::string vs_plan = m.energy_plan > 0 ? fmt::format("{:+.2f}% vs plan", 100 * (m.energy / m.energy_plan - 1.0)) : "the plan's energy unknown: no plan.json";
  std::cout << fmt::format("track ({}): {}  completion {} (plan tf {:.3f} s)  RMS {:.3f} cm  max {:.3f} cm over [0, tf]  energy {:.1f} J ({})  saturation {:.1f}%  QP median {:.1f} us, failures {}\n",
                           s.name, m.diverged ? "DIVERGED" : (m.completion_time >= 0 ? "completed" : "not completed"),
                           m.completion_time >= 0 ? fmt::format("{:.3f} s", m.completion_time) : std::string("-"), m.tf_plan,
                           100 * m.rms_pos_err, 100 * m.max_pos_err, m.energy, vs_plan,
                           100 * m.saturation_fraction, m.qp_median_us, m.qp_failures);
  if (m.recovery_entries > 0)
    std::cout << fmt::format("recovery: {} entr{}, {:.2f} s in the recovery mode (the plan's clock held){}\n", m.recovery_entries,
                             m.recovery_entries == 1 ? "y" : "ies", m.recovery_time, m.recovering_at_end ? ", still recovering at the end" : "");
  if (m.estimation.used)
    std::cout << fmt::format("estimation: RMS position {:.2f} cm, velocity {:.2f} cm/s, attitude {:.3f} deg; mean NIS {:.2f} (4 if consistent); {} fixes fused, {} refused, {} IMU samples refused\n",
                             100 * m.estimation.rms_position_error, 100 * m.estimation.rms_velocity_error,
                             m.estimation.rms_attitude_error * 180 / 3.141592653589793, m.estimation.nis_mean,
                             m.estimation.fixes_fused, m.estimation.fixes_refused, m.estimation.imu_refused);
  std::cout << deviation_line(r.metrics) << "\n";
  std::cout << battery_line(discharge(plant.battery, r.series, plant.battery.reserve)) << "\n";
}

int run_track(const Common& common, TrackCliOptions& o) {
  const Params p = flight_params(common.params_file, o.plan_dir);
  ControllerSettings s = preset(o.preset);
  if (!o.controller_file.empty()) s = load_controller(o.controller_file, s);
  check_sample_time(s, o.track.plant_dt, o.controller_file);
  const Params plant = flight_plant(p, s, o.actuator);
  TrackOptions topt = o.track;
  if (const SensorSettings* ss = o.sensors.get()) topt.sensors = *ss;
  if (!o.wind.empty() || o.turbulence != "none") {
    WindSettings w;
    if (!o.wind.empty()) w.steady = Vec3(o.wind[0], o.wind[1], o.wind[2]);
    w.turbulence = parse_turbulence(o.turbulence);
    w.seed = o.wind_seed;
    topt.wind = w;
    warn_wind_without_drag(plant, "track", o.turbulence == "none" ? "--wind" : o.wind.empty() ? "--turbulence" : "--wind and --turbulence");
  }
  // Ctrl-C stops the planning or the flight at its next step; nothing is written (exit 130).
  const StopOnSigint on_sigint;
  topt.stop = &interrupted();
  const auto stopped = [] {
    std::cerr << "quadjoule track: interrupted; nothing written\n";
    return interrupted_exit_code();
  };
  const std::optional<Mission> given = load_flight_mission(o.mission_file, p, "track");
  if (events_refused(given, p, o.mission_file, "track")) return static_cast<int>(ExitCode::SolverFailed);
  const FlightPlan fp = plan_for_flight(p, o.plan_dir, "track", given, o.mission_file, o.rotor_accel_weight);
  if (interrupted().load()) return stopped();
  if (!fp.ok) return static_cast<int>(ExitCode::SolverFailed);
  const Mission mission = flight_mission(given, o.mission_file, o.plan_dir, fp.trajectory, o.replan.enabled);
  check_event_times(mission, o.mission_file, fp.trajectory.duration(), topt.max_extra_time);
  check_csv_rows(std::floor((fp.trajectory.duration() + topt.max_extra_time) / s.Ts) + 2, "track.csv",
                 fmt::format("Ts {:g} s over the plan's {:.3f} s and --max-extra-time {:g} s", s.Ts, fp.trajectory.duration(), topt.max_extra_time));
  const std::optional<GeoPoint> origin = o.mission_file.empty() ? plan_origin(o.plan_dir) : mission.origin;
  if (o.replan.enabled) {
    ReplanSettings rs = o.replan.get();
    rs.planner.stop = &interrupted();
    rs.planner.rotor_accel_weight = o.rotor_accel_weight;
    // The plan made once, flown the same way: what re-planning is measured against.
    const TrackResult once = track_plan(plant, p, s, fp.trajectory, fp.energy, [&] { TrackOptions t = topt; t.record = false; return t; }());
    const auto plan = std::make_shared<const Trajectory>(fp.trajectory);
    const ReplanFlight f = track_replan(plant, p, s, plan, mission, fp.energy, topt, rs);
    if (interrupted().load()) return stopped();
    nlohmann::json replan = f.replan.to_json();
    replan["once"] = {{"completion_time_s", once.metrics.completion_time},
                      {"energy_at_completion_J", once.metrics.energy_at_completion},
                      {"energy_to_completion_J", once.metrics.energy_to_completion},
                      {"rms_pos_err_m", once.metrics.rms_pos_err},
                      {"diverged", once.metrics.diverged}};
    const nlohmann::json j = write_track_outputs(common.out_dir, f.track, s, plant, "track", {{"replan", std::move(replan)}},
                                                 {{"replan_plans.csv", plans_csv(f.plans)}}, origin);
    const TrackMetrics& m = f.track.metrics;
    const ReplanMetrics& r = f.replan;
    if (common.json) {
      std::cout << j.dump(2) << "\n";
    } else {
      std::cout << fmt::format("track --replan ({}): {}  completion {}  RMS {:.3f} cm over [0, tf]  energy to completion {:.1f} J\n", s.name,
                               m.diverged ? "DIVERGED" : (m.completion_time >= 0 ? "completed" : "not completed"),
                               m.completion_time >= 0 ? fmt::format("{:.3f} s", m.completion_time) : std::string("-"), 100 * m.rms_pos_err,
                               m.energy_at_completion);
      std::cout << fmt::format("re-plans: {} requested, {} switched, {} failed, {} late, {} dropped; latency p50 {:.0f} ms, p95 {:.0f} ms, max {:.0f} ms\n",
                               r.requested, r.switched, r.failed, r.late, r.dropped, 1e3 * r.latency_p50, 1e3 * r.latency_p95, 1e3 * r.latency_max);
      for (const ReplanRecord& rec : r.records)
        std::cout << fmt::format("  {:>14} at {:.3f} s -> switch {:.3f} s: {} ({:.0f} ms{})\n", to_string(rec.trigger), rec.t_request, rec.t_switch,
                                 rec.outcome, 1e3 * rec.latency,
                                 rec.outcome == "switched" ? fmt::format(", tf {:.3f} s, {:.1f} J", rec.tf, rec.energy) : std::string());
      std::cout << fmt::format("the plan made once, flown the same way: {}  completion {}  energy to completion {:.1f} J ({:+.2f}% with re-planning)\n",
                               once.metrics.diverged ? "DIVERGED" : (once.metrics.completion_time >= 0 ? "completed" : "not completed"),
                               once.metrics.completion_time >= 0 ? fmt::format("{:.3f} s", once.metrics.completion_time) : std::string("-"),
                               once.metrics.energy_at_completion, 100 * (m.energy_at_completion / once.metrics.energy_at_completion - 1.0));
      std::cout << deviation_line(m) << "\n";
      std::cout << fmt::format("wrote {0}/track.json, {0}/track.csv, {0}/replan_plans.csv, {0}/controller.yaml\n", common.out_dir);
    }
    warn_deviation(m, "track");
    if (m.diverged || m.completion_time < 0) return static_cast<int>(ExitCode::TrackFailed);
    return 0;
  }
  const TrackResult r = track_plan(plant, p, s, fp.trajectory, fp.energy, topt);
  if (r.metrics.interrupted) return stopped();
  const nlohmann::json j = write_track_outputs(common.out_dir, r, s, plant, "track", nlohmann::json::object(), {}, origin);
  if (common.json) {
    std::cout << j.dump(2) << "\n";
  } else {
    print_track_summary(r, s, plant);
    std::cout << fmt::format("wrote {0}/track.json, {0}/track.csv, {0}/battery.csv, {0}/controller.yaml\n", common.out_dir);
  }
  warn_deviation(r.metrics, "track");
  if (r.metrics.diverged || r.metrics.completion_time < 0) return static_cast<int>(ExitCode::TrackFailed);
  return 0;
}
}  // namespace

Params flight_plant(const Params& params, const ControllerSettings& settings, const std::string& actuator) {
  Params plant = params;
  if (actuator == "ideal" || (actuator.empty() && settings.name == "seed")) plant.actuator.model = ActuatorModel::Ideal;
  if (actuator == "lag") plant.actuator.model = ActuatorModel::Lag;
  return plant;
}

nlohmann::json write_track_outputs(const std::filesystem::path& dir, const TrackResult& result,
                                   const ControllerSettings& settings, const Params& plant, const std::string& command,
                                   const nlohmann::json& extra, const std::vector<std::pair<std::string, std::string>>& extra_files,
                                   const std::optional<GeoPoint>& origin) {
  nlohmann::json j = result.metrics.to_json();
  if (!command.empty()) j["command"] = command;
  j["preset"] = settings.name;
  j["plant_actuator"] = plant.actuator.model == ActuatorModel::Lag ? "lag" : "ideal";
  j.update(extra);
  const BatteryResult battery = discharge(plant.battery, result.series, plant.battery.reserve);
  j["battery"] = battery_json(battery, plant.battery);
  if (origin) j["origin"] = {{"lat_deg", origin->lat_deg}, {"lon_deg", origin->lon_deg}, {"alt_m", origin->alt_m}};
  OutputSet files(dir);
  files.add("track.csv", (origin ? with_geodetic_columns(result.series, *origin) : result.series).to_csv());
  files.add("battery.csv", battery.series.to_csv());
  files.add("track.json", j.dump(2) + "\n");
  for (const auto& [name, contents] : extra_files) files.add(name, contents);
  files.add("controller.yaml", controller_to_yaml(settings));
  files.commit();
  return j;
}

void add_track_command(CLI::App& app, Common& common, Runner& run) {
  static TrackCliOptions o;
  CLI::App* cmd = app.add_subcommand("track", "fly a plan in closed loop with the MPC cascade");
  cmd->add_option("--params", common.params_file, "YAML file overriding vehicle/motor/actuator parameters")->check(CLI::ExistingFile);
  std::string& out = out_option(cmd, "quadjoule-out/track");
  cmd->add_flag("--json", common.json, "print the summary JSON on stdout");
  cmd->add_option("--plan", o.plan_dir, "a `quadjoule plan` output directory (default: plan the default mission first)")->check(CLI::ExistingDirectory);
  cmd->add_option("--preset", o.preset, "controller preset: default (tuned) or seed (the original study)")->capture_default_str()->check(CLI::IsMember({"default", "seed"}));
  cmd->add_option("--controller", o.controller_file, "controller YAML overriding the preset (docs/tracker.md)")->check(CLI::ExistingFile);
  cmd->add_option("--actuator", o.actuator, "plant actuators: lag or ideal (default: lag; ideal for --preset seed)")->check(CLI::IsMember({"lag", "ideal"}));
  cmd->add_option("--plant-dt", o.track.plant_dt, "plant RK4 step [s]")->capture_default_str()->check(CLI::Range(1e-5, 0.1));
  cmd->add_option("--deviation-limit", o.track.deviation_limit, "a flight farther than this from its plan at any time is reported as straying (a warning on stderr; docs/tracker.md) [m]")->capture_default_str()->check(CLI::Range(0.001, 1000.0));
  cmd->add_option("--max-extra-time", o.track.max_extra_time, "fly at most this long past the end of the plan flown (a re-plan's, where one switched) waiting for completion [s]")->capture_default_str()->check(CLI::Range(0.0, 600.0));
  cmd->add_option("--mission", o.mission_file, "mission file (YAML or a QGroundControl plan, docs/qgc.md): planned first unless --plan is given (then the plan must be its); "
                  "its events happen in flight with --replan")->check(CLI::ExistingFile);
  cmd->add_option("--wind", o.wind, "steady wind on the plant that the plan does not know, VX VY VZ [m/s]")->expected(3)->check(CLI::Range(-30.0, 30.0));
  cmd->add_option("--turbulence", o.turbulence, "Dryden turbulence: none, light, moderate, severe")->capture_default_str()->check(CLI::IsMember({"none", "light", "moderate", "severe"}));
  cmd->add_option("--wind-seed", o.wind_seed, "seed of the turbulence")->capture_default_str();
  add_sensor_options(cmd, o.sensors, true);
  add_replan_options(cmd, o.replan, "; also flies the plan made once, for comparison");
  add_rotor_accel_weight_option(cmd, o.rotor_accel_weight);
  cmd->callback([&common, &run, &out] {
    common.out_dir = out;
    run = [&common] { return run_track(common, o); };
  });
}

}  // namespace quadjoule::cli
