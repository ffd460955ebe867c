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
#include "quadjoule/sim/closed_loop.hpp"

namespace quadjoule::cli {

namespace {
struct TrackCliOptions {
  std::string plan_dir, preset = "default", controller_file, actuator;
  TrackOptions track;
  SensorOptions sensors;
};

int run_track(const Common& common, const std::string& plan_dir, const std::string& preset_name,
              const std::string& controller_file, const std::string& actuator, const TrackOptions& topt) {
  const Params p = common.params_file.empty() ? Params{} : load_params(common.params_file);
  ControllerSettings s = preset(preset_name);
  if (!controller_file.empty()) s = load_controller(controller_file, s);
  const Params plant = flight_plant(p, s, actuator);
  const FlightPlan fp = plan_for_flight(p, plan_dir, "track");
  if (!fp.ok) return static_cast<int>(ExitCode::SolverFailed);
  const TrackResult r = track_plan(plant, p, s, fp.trajectory, fp.energy, topt);
  const nlohmann::json j = write_track_outputs(common.out_dir, r, s, plant, "track");
  if (common.json) {
    std::cout << j.dump(2) << "\n";
  } else {
    const TrackMetrics& m = r.metrics;
    std::cout << fmt::format("track ({}): {}  completion {} (plan tf {:.3f} s)  RMS {:.3f} cm  max {:.3f} cm over [0, tf]  energy {:.1f} J ({:+.2f}% vs plan)  saturation {:.1f}%  QP median {:.1f} us, failures {}\n",
                             s.name, m.diverged ? "DIVERGED" : (m.completion_time >= 0 ? "completed" : "not completed"),
                             m.completion_time >= 0 ? fmt::format("{:.3f} s", m.completion_time) : std::string("-"), m.tf_plan,
                             100 * m.rms_pos_err, 100 * m.max_pos_err, m.energy, 100 * (m.energy / m.energy_plan - 1.0),
                             100 * m.saturation_fraction, m.qp_median_us, m.qp_failures);
    if (m.recovery_entries > 0)
      std::cout << fmt::format("recovery: {} entr{}, {:.2f} s in the recovery mode (the plan's clock held){}\n", m.recovery_entries,
                               m.recovery_entries == 1 ? "y" : "ies", m.recovery_time, m.recovering_at_end ? ", still recovering at the end" : "");
    if (m.estimation.used)
      std::cout << fmt::format("estimation: RMS position {:.2f} cm, velocity {:.2f} cm/s, attitude {:.3f} deg; mean NIS {:.2f} (4 if consistent); {} fixes fused, {} refused, {} IMU samples refused\n",
                               100 * m.estimation.rms_position_error, 100 * m.estimation.rms_velocity_error,
                               m.estimation.rms_attitude_error * 180 / 3.141592653589793, m.estimation.nis_mean,
                               m.estimation.fixes_fused, m.estimation.fixes_refused, m.estimation.imu_refused);
    std::cout << fmt::format("wrote {0}/track.json, {0}/track.csv, {0}/controller.yaml\n", common.out_dir);
  }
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
                                   const ControllerSettings& settings, const Params& plant, const std::string& command) {
  nlohmann::json j = result.metrics.to_json();
  if (!command.empty()) j["command"] = command;
  j["preset"] = settings.name;
  j["plant_actuator"] = plant.actuator.model == ActuatorModel::Lag ? "lag" : "ideal";
  OutputSet files(dir);
  files.add("track.csv", result.series.to_csv());
  files.add("track.json", j.dump(2) + "\n");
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
  cmd->add_option("--max-extra-time", o.track.max_extra_time, "fly at most tf + this long waiting for completion [s]")->capture_default_str()->check(CLI::Range(0.0, 600.0));
  add_sensor_options(cmd, o.sensors, true);
  cmd->callback([&common, &run, &out] {
    common.out_dir = out;
    run = [&common] {
      if (const SensorSettings* s = o.sensors.get()) o.track.sensors = *s;
      return run_track(common, o.plan_dir, o.preset, o.controller_file, o.actuator, o.track);
    };
  });
}

}  // namespace quadjoule::cli
