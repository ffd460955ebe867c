#include "commands.hpp"

#include <fmt/format.h>

#include <csignal>
#include <fstream>
#include <iostream>
#include <list>
#include <nlohmann/json.hpp>

#include "quadjoule/io/error.hpp"
#include "quadjoule/io/output.hpp"
#include "quadjoule/io/params_yaml.hpp"
#include "quadjoule/io/qgc_plan.hpp"
#include "quadjoule/plan/plan_io.hpp"
#include "quadjoule/sim/open_loop.hpp"
#include <nlohmann/json.hpp>

namespace quadjoule::cli {

namespace {
std::atomic<bool> g_interrupted{false};
std::atomic<int> g_signal{0};
/// The first SIGINT or SIGTERM raises the stop flag; a second one (the command did not stop soon
/// enough for whoever sent it) ends the process as the signal's default would.
extern "C" void on_stop_signal(int sig) {
  if (g_interrupted.load()) {
    std::signal(sig, SIG_DFL);
    std::raise(sig);
    return;
  }
  g_signal.store(sig);
  g_interrupted.store(true);
}
}  // namespace

const std::atomic<bool>& interrupted() { return g_interrupted; }
void catch_sigint() {
  std::signal(SIGINT, on_stop_signal);
  std::signal(SIGTERM, on_stop_signal);
}
void release_sigint() {
  std::signal(SIGINT, SIG_DFL);
  std::signal(SIGTERM, SIG_DFL);
}
int interrupted_exit_code() {
  return static_cast<int>(g_signal.load() == SIGTERM ? ExitCode::Terminated : ExitCode::Interrupted);
}

std::string& out_option(CLI::App* cmd, const std::string& default_dir, const std::string& help) {
  static std::list<std::string> storage;  // one per command, alive as long as the app
  std::string& out = storage.emplace_back(default_dir);
  cmd->add_option("--out", out, help)->capture_default_str();
  return out;
}

void check_csv_rows(double rows, const std::string& file, const std::string& flags) {
  if (rows > kMaxCsvRows)
    throw InputError(fmt::format("{}: {} would have {:.0f} rows, more than the {:.0f} a CSV may have; sample it more coarsely", flags, file, rows, kMaxCsvRows));
}

void check_sample_time(const ControllerSettings& settings, double plant_dt, const std::string& controller_file) {
  const long ratio = std::lround(settings.Ts / plant_dt);
  if (ratio >= 1 && std::abs(static_cast<double>(ratio) * plant_dt - settings.Ts) <= 1e-9) return;
  throw InputError(fmt::format("{}: Ts: {:g} s is not a whole number of plant steps of {:g} s (track --plant-dt); give a Ts that is, or a finer --plant-dt",
                               controller_file.empty() ? "preset " + settings.name : controller_file, settings.Ts, plant_dt));
}

void add_rotor_accel_weight_option(CLI::App* cmd, double& weight) {
  cmd->add_option("--rotor-accel-weight", weight, "W s^4/rad^4: PlannerSettings::rotor_accel_weight of the plan made here (not of --plan's) "
                  "and of the re-plans; an opt-in setting, smoother rotor commands for a slightly dearer plan (docs/planner.md); 0: the exact problem")
      ->capture_default_str()->check(CLI::Range(0.0, 1.0));
}

void add_replan_options(CLI::App* cmd, ReplanOptions& o, const std::string& what_else) {
  ReplanSettings& rs = o.settings;
  cmd->add_flag("--replan", o.enabled, "re-plan in flight (docs/replan.md)" + what_else);
  cmd->add_option("--replan-lead", rs.lead, "a re-plan starts this long after its request [s]")->capture_default_str()->check(CLI::Range(0.015, 5.0));
  cmd->add_option("--replan-period", rs.period, "re-plan every this many seconds [s]; 0: never")->capture_default_str()->check(CLI::Range(0.0, 600.0));
  cmd->add_option("--replan-wind", rs.wind_threshold, "re-plan when the estimated wind departs this far from the plan's [m/s]; 0: never")->capture_default_str()->check(CLI::Range(0.0, 30.0));
  cmd->add_option("--replan-wind-settled", rs.wind_settled, "a wind re-plan waits until the wind estimate agrees with its slower "
                  "low-pass within this [m/s] (the estimate has settled)")
      ->capture_default_str()->check(CLI::Range(0.01, 30.0));
  cmd->add_option("--replan-wind-dwell", rs.wind_dwell, "a wind re-plan waits until the settled departure has lasted this long [s]")->capture_default_str()->check(CLI::Range(0.0, 60.0));
  cmd->add_option("--replan-error", rs.error_threshold, "re-plan when the position error exceeds this [m]; 0: never")->capture_default_str()->check(CLI::Range(0.0, 100.0));
  cmd->add_option("--replan-tolerance", o.tolerance, "mesh tolerance of a re-plan")->capture_default_str()->check(CLI::Range(1e-9, 1e-1));
  cmd->add_option("--replan-solver", o.solver, "NLP solver of a re-plan's meshes: ipopt, or riccati (quadjoule's own interior point, "
                  "as plan --solver; docs/solver.md)")
      ->capture_default_str()->check(CLI::IsMember({"ipopt", "riccati"}));
  cmd->add_flag("--replan-after-recovery", rs.after_recovery, "after a recovery, hold the hover and re-plan the rest of the flight from there, "
                "roll and pitch within --replan-recovery-angle (default: blend back into the old plan)");
  cmd->add_option("--replan-recovery-angle", rs.recovery_angle_max_deg, "roll and pitch bound of the plans after a recovery [deg]")
      ->capture_default_str()->check(CLI::Range(5.0, 60.0));
  cmd->add_option("--replan-wind-angle", rs.wind_angle_max_deg, "roll and pitch bound of the re-plans made in a new wind estimate "
                  "(at least the tilt at the switch + 5) [deg]; 0: the mission's")
      ->capture_default_str()->check(CLI::Range(0.0, 60.0));
  cmd->add_option("--replan-rate-max", rs.rate_max, "body-rate bound of the re-plans for mission events and after a recovery (at least the rate at the switch + 0.5) [rad/s]; 0: the mission's")
      ->capture_default_str()->check(CLI::Range(0.0, 100.0));
  cmd->add_option("--replan-event-angle", rs.event_angle_max_deg, "roll and pitch bound of the re-plans for mission events and after a recovery (at least the tilt at the switch + 5) [deg]; 0: the mission's")
      ->capture_default_str()->check(CLI::Range(0.0, 89.0));
  cmd->add_option("--replan-rotor-floor", rs.rotor_floor, "rotor speeds of the re-plans for mission events and after a recovery at or above this share of the hover speed (at most the slowest rotor at the switch); 0: the mission's")
      ->capture_default_str()->check(CLI::Range(0.0, 1.0));
  cmd->add_flag("!--replan-predict-plan-change", rs.predict_loop, "predict a re-plan's start as the measured state moved on by the plan's own change over the lead (default: the plan there, off by the tracking error the position loop leaves)");
  cmd->add_option("--replan-start-error", rs.start_speed_error_max, "drop a re-plan whose start velocity is off the measured one by more "
                  "than this at the switch [m/s] (the old plan is kept); 0: never")
      ->capture_default_str()->check(CLI::Range(0.0, 100.0));
  cmd->add_option("--replan-min-remaining", rs.min_remaining, "no wind, tracking-error or periodic re-plan whose switch leaves the plan "
                  "less than this [s] (the final flip is not re-made; mission events and re-plans after a recovery exempt); 0: no cut-off")
      ->capture_default_str()->check(CLI::Range(0.0, 600.0));
  cmd->add_flag("--replan-wall-clock", rs.wall_clock, "drop a re-plan whose solve takes longer than the lead in wall time (machine-dependent); "
                "default: the flight waits for it, so seeded flights are the same everywhere");
}

Mission flight_mission(const std::optional<Mission>& given, const std::string& mission_file, const std::string& plan_dir,
                       const Trajectory& plan, bool replan) {
  if (replan && !plan_dir.empty() && !given)
    throw InputError("--replan with --plan needs --mission, the mission the plan was made for (the plan files do not hold its waypoints)");
  const Mission mission = given.value_or(Mission{});
  if (given && !plan_dir.empty()) {
    const Vec3 a = plan.state(0.0).segment<3>(os::x), b = plan.state(plan.duration()).segment<3>(os::x);
    if ((a - mission.start).norm() > 0.01 || (b - mission.goal).norm() > 0.01)
      throw InputError(fmt::format("--plan {}: the plan flies ({:.2f}, {:.2f}, {:.2f}) -> ({:.2f}, {:.2f}, {:.2f}) m, not the start and goal of --mission {}",
                                   plan_dir, a(0), a(1), a(2), b(0), b(1), b(2), mission_file));
  }
  return mission;
}

void add_sensor_options(CLI::App* cmd, SensorOptions& o, bool with_seed) {
  SensorSettings& s = o.settings;
  const auto on = [&o](const auto&) { o.enabled = true; };
  cmd->add_flag("--sensors", o.enabled, "fly on simulated sensors (MEMS IMU, position and heading fixes) through the Kalman filter");
  cmd->add_option("--position-noise", s.position_sigma, "position fix noise, 1 sigma per axis [m] (implies --sensors)")->capture_default_str()->check(CLI::Range(1e-3, 10.0))->each(on);
  cmd->add_option("--position-rate", s.position_rate, "position fixes per second [Hz] (implies --sensors)")->capture_default_str()->check(CLI::Range(0.1, 1000.0))->each(on);
  cmd->add_option("--position-delay", s.position_delay, "age of a position fix on arrival [s] (implies --sensors)")->capture_default_str()->check(CLI::Range(0.0, 0.5))->each(on);
  cmd->add_option("--yaw-noise", s.yaw_sigma, "heading fix noise, 1 sigma [rad] (implies --sensors)")->capture_default_str()->check(CLI::Range(1e-3, 1.0))->each(on);
  cmd->add_option("--imu-noise-scale", o.imu_noise_scale, "scale on every IMU noise density, bias walk and bias (implies --sensors)")->capture_default_str()->check(CLI::Range(0.0, 100.0))->each(on);
  cmd->add_option("--sensor-faults", s.fault_probability, "share of IMU outputs and fixes replaced by NaN (implies --sensors)")->capture_default_str()->check(CLI::Range(0.0, 1.0))->each(on);
  if (with_seed) cmd->add_option("--sensor-seed", s.seed, "seed of the sensor noise")->capture_default_str()->each(on);
}

const SensorSettings* SensorOptions::get() {
  if (!enabled) return nullptr;
  ImuNoise& n = settings.imu;
  const ImuNoise d;
  n.gyro_noise_density = d.gyro_noise_density * imu_noise_scale;
  n.gyro_bias_walk = d.gyro_bias_walk * imu_noise_scale;
  n.gyro_bias_sigma = d.gyro_bias_sigma * imu_noise_scale;
  n.accel_noise_density = d.accel_noise_density * imu_noise_scale;
  n.accel_bias_walk = d.accel_bias_walk * imu_noise_scale;
  n.accel_bias_sigma = d.accel_bias_sigma * imu_noise_scale;
  return &settings;
}

Mission load_mission_noted(const std::string& path, const Params& params, const std::string& command) {
  const Mission m = load_mission(path);
  for (const std::string& note : mission_notes(m, params)) std::cerr << fmt::format("quadjoule {}: note: {}\n", command, note);
  if (!m.wind.isZero()) warn_wind_without_drag(params, command, fmt::format("{}: wind [{:g}, {:g}, {:g}] m/s", path, m.wind.x(), m.wind.y(), m.wind.z()));
  return m;
}

std::optional<Mission> load_flight_mission(const std::string& mission_file, const Params& params, const std::string& command) {
  if (mission_file.empty()) return std::nullopt;
  return load_mission_noted(mission_file, params, command);
}

bool events_refused(const std::optional<Mission>& mission, const Params& params, const std::string& mission_file, const std::string& command) {
  if (!mission) return false;
  const std::string why = event_refusal(params, *mission);
  if (!why.empty()) std::cerr << fmt::format("quadjoule {}: planning {} failed: infeasible: {}\n", command, mission_file, why);
  return !why.empty();
}

std::string deviation_line(const TrackMetrics& m) {
  std::string s = fmt::format("maximum deviation from the plan: {:.3f} m at t = {:.3f} s (limit {:g} m)", m.max_deviation,
                              m.max_deviation_time, m.deviation_limit);
  if (m.wind_peak > 0.0) s += fmt::format("; fastest wind met {:.1f} m/s", m.wind_peak);
  return s;
}

void warn_deviation(const TrackMetrics& m, const char* command) {
  if (m.deviation_exceeded())
    std::cerr << fmt::format("quadjoule {}: warning: the flight strayed {:.2f} m from its plan at t = {:.2f} s, more than the deviation limit of {:g} m\n",
                             command, m.max_deviation, m.max_deviation_time, m.deviation_limit);
}

void check_event_times(const Mission& mission, const std::string& mission_file, double tf, double max_extra_time) {
  for (std::size_t i = 0; i < mission.events.size(); ++i)
    if (mission.events[i].t > tf + max_extra_time)
      throw InputError(fmt::format("{}{}: events[{}].t: {:g} s is after the end of the flight, the plan's {:.3f} s + {:g} s of extra time (track --max-extra-time)",
                                   mission_file, mission.events[i].line > 0 ? fmt::format(":{}", mission.events[i].line) : std::string(), i,
                                   mission.events[i].t, tf, max_extra_time));
}

void warn_wind_without_drag(const Params& params, const std::string& command, const std::string& what) {
  if (!params.aero.none()) return;
  std::cerr << fmt::format("quadjoule {}: warning: {} given to a model without drag (aero.linear_drag [0, 0, 0], aero.quadratic_drag 0): "
                           "it changes nothing; the drag model is --params presets/drag_model.yaml\n", command, what);
}

BatteryResult plan_battery(const Params& params, const Mission& mission, const Table& rows) {
  return discharge(params.battery, rows, mission.bounds.battery_reserve.value_or(params.battery.reserve));
}

std::string battery_refusal(const Mission& mission, const BatteryResult& battery) {
  if (!mission.bounds.battery_reserve || battery.fits) return {};
  return fmt::format("infeasible: battery (bounds.battery_reserve {:g} %): {}", *mission.bounds.battery_reserve, battery.reason);
}

void add_plan_extras(OutputSet& files, const Mission& mission, const Table& rows, const BatteryResult& battery, const BatteryParams& pack) {
  nlohmann::json j = nlohmann::json::parse(files.staged("plan.json"));
  j["battery"] = battery_json(battery, pack);
  if (mission.origin) {
    const GeoPoint& o = *mission.origin;
    j["origin"] = {{"lat_deg", o.lat_deg}, {"lon_deg", o.lon_deg}, {"alt_m", o.alt_m}};
    files.add("plan.csv", with_geodetic_columns(rows, o).to_csv());
  }
  files.add("plan.json", j.dump(2) + "\n");
  files.add("battery.csv", battery.series.to_csv());
}

std::optional<GeoPoint> plan_origin(const std::string& plan_dir) {
  const std::filesystem::path path = std::filesystem::path(plan_dir) / "plan.json";
  if (plan_dir.empty() || !std::filesystem::exists(path)) return std::nullopt;
  const nlohmann::json j = read_json_file(path.string());
  if (!j.is_object() || !j.contains("origin")) return std::nullopt;
  const nlohmann::json& o = j["origin"];
  try {
    GeoPoint p{o.at("lat_deg").get<double>(), o.at("lon_deg").get<double>(), o.at("alt_m").get<double>()};
    check_geo_point(p, path.string() + ": origin");
    return p;
  } catch (const nlohmann::json::exception&) {
    throw InputError(fmt::format("{}: origin: expected {{lat_deg, lon_deg, alt_m}}", path.string()));
  }
}

namespace {
/// The planner's settings for a flight's plan: the defaults, stopped by Ctrl-C where a command catches it.
PlannerSettings flight_planner(double rotor_accel_weight) {
  PlannerSettings s;
  s.stop = &interrupted();
  s.rotor_accel_weight = rotor_accel_weight;
  s.margin_cost = false;  // a flight needs the plan, not what its margin cost
  return s;
}

/// The margin for an unknown wind a plan directory's plan.json records [m/s] (0: none).
double plan_margin_wind(const std::string& plan_dir) {
  const std::filesystem::path path = std::filesystem::path(plan_dir) / "plan.json";
  if (!std::filesystem::exists(path)) return 0.0;
  const nlohmann::json j = read_json_file(path.string());
  if (!j.is_object() || !j.contains("margin") || !j["margin"].is_object() || !j["margin"].contains("wind_mps") || !j["margin"]["wind_mps"].is_number())
    return 0.0;
  return j["margin"]["wind_mps"].get<double>();
}
}  // namespace

Params flight_params(const std::string& params_file, const std::string& plan_dir) {
  std::optional<Params> given;
  if (!params_file.empty()) given = load_params(params_file);
  if (plan_dir.empty()) return given.value_or(Params{});
  return plan_params(plan_dir, given, "--params " + params_file);
}

FlightPlan plan_for_flight(const Params& params, const std::string& plan_dir, const std::string& command, const std::optional<Mission>& given,
                           const std::string& mission_file, double rotor_accel_weight) {
  FlightPlan f;
  if (plan_dir.empty() && given) {
    const Mission& mission = *given;
    const PlanResult r = plan_mission(params, mission, flight_planner(rotor_accel_weight));
    if (!succeeded(r.info.status)) {
      std::cerr << fmt::format("quadjoule {}: planning {} failed: {}: {}\n", command, mission_file, to_string(r.info.status), r.info.message);
      return f;
    }
    if (const std::string refused = battery_refusal(mission, plan_battery(params, mission, plan_table(r.trajectory, 0.01))); !refused.empty()) {
      std::cerr << fmt::format("quadjoule {}: planning {} failed: {}\n", command, mission_file, refused);
      return f;
    }
    f.trajectory = r.trajectory;
    f.energy = r.info.energy;
    f.margin_wind = r.info.margin ? r.info.margin->wind : 0.0;
    f.ok = true;
    return f;
  }
  if (!plan_dir.empty()) {
    PlanSet set = load_plan_set(plan_dir, params);
    f.trajectory = std::move(set.trajectory);
    f.energy = set.energy.value_or(f.energy);
    f.margin_wind = plan_margin_wind(plan_dir);
    f.ok = true;
    return f;
  }
  const PlanResult r = plan_mission(params, Mission{}, flight_planner(rotor_accel_weight));
  if (!succeeded(r.info.status)) {
    std::cerr << fmt::format("quadjoule {}: planning the default mission failed: {}: {}\n", command, to_string(r.info.status), r.info.message);
    return f;
  }
  f.trajectory = r.trajectory;
  f.energy = r.info.energy;
  f.ok = true;
  return f;
}

namespace {

void add_common(CLI::App* cmd, Common& c) {
  cmd->add_option("--params", c.params_file, "YAML file overriding vehicle/motor/actuator parameters")
      ->check(CLI::ExistingFile);
  cmd->add_flag("--json", c.json, "print the summary JSON on stdout");
}

Params effective_params(const Common& c) { return c.params_file.empty() ? Params{} : load_params(c.params_file); }

}  // namespace

void add_params_command(CLI::App& app, Common& common, Runner& run) {
  CLI::App* cmd = app.add_subcommand("params", "print the effective parameters (defaults plus --params overrides)");
  add_common(cmd, common);
  cmd->callback([&common, &run] {
    run = [&common] {
      const Params p = effective_params(common);
      if (common.json) {
        const EnergyCoefficients k = p.energy_coefficients();
        nlohmann::json j;
        j["vehicle"] = {{"mass_kg", p.vehicle.mass}, {"Ix_kgm2", p.vehicle.Ix}, {"Iy_kgm2", p.vehicle.Iy},
                        {"Iz_kgm2", p.vehicle.Iz}, {"Jtp_Nms2", p.vehicle.Jtp}, {"cT_Ns2", p.vehicle.cT},
                        {"cQ_Nms2", p.vehicle.cQ}, {"arm_length_m", p.vehicle.arm_length},
                        {"rotor_speed_min_radps", p.vehicle.rotor_speed_min},
                        {"rotor_speed_max_radps", p.vehicle.rotor_speed_max}, {"gravity_mps2", p.vehicle.gravity}};
        j["energy_coefficients"] = {k.c[0], k.c[1], k.c[2], k.c[3], k.c[4], k.c[5]};
        j["hover_speed_radps"] = p.hover_speed();
        j["hover_power_W"] = p.hover_power();
        std::cout << j.dump(2) << "\n";
      } else {
        std::cout << params_to_yaml(p);
      }
      return 0;
    };
  });
}

void add_sim_command(CLI::App& app, Common& common, Runner& run) {
  CLI::App* cmd = app.add_subcommand("sim", "fly the plant open loop on hover or a rotor-speed profile");
  add_common(cmd, common);
  std::string& out = out_option(cmd, "quadjoule-out/sim");
  static std::string profile_file;
  static OpenLoopOptions opt;
  cmd->add_option("--profile", profile_file, "CSV with columns t_s, O1..O4 [rad/s] (rotor-speed commands)")
      ->check(CLI::ExistingFile);
  cmd->add_option("--duration", opt.duration, "simulated time [s]")->capture_default_str()->check(CLI::Range(0.0, 3600.0));
  cmd->add_option("--dt", opt.dt, "plant RK4 step [s]")->capture_default_str()->check(CLI::Range(1e-6, 0.1));
  cmd->add_option("--record-period", opt.record_period, "time between CSV rows [s]")->capture_default_str()->check(CLI::Range(1e-6, 10.0));
  cmd->callback([&common, &run, &out] {
    common.out_dir = out;
    run = [&common] {
      const Params p = effective_params(common);
      check_csv_rows(std::floor(opt.duration / (opt.dt * std::max(1.0, std::round(opt.record_period / opt.dt)))) + 1, "sim.csv",
                     fmt::format("--duration {:g} --dt {:g} --record-period {:g}", opt.duration, opt.dt, opt.record_period));
      RotorProfile profile;
      if (!profile_file.empty()) profile = RotorProfile::from_table(read_csv(profile_file), profile_file);
      const OpenLoopResult r = simulate_open_loop(p, profile, opt);
      nlohmann::json j;
      j["command"] = "sim";
      j["profile"] = profile_file.empty() ? "hover" : profile_file;
      j["duration_s"] = r.duration;
      j["dt_s"] = opt.dt;
      j["energy_J"] = r.energy;
      j["mean_power_W"] = r.duration > 0 ? r.energy / r.duration : 0.0;
      j["final_position_m"] = {r.final_state(ps::x), r.final_state(ps::y), r.final_state(ps::z)};
      j["actuator"] = p.actuator.model == ActuatorModel::Lag ? "lag" : "ideal";
      OutputSet files(common.out_dir);
      files.add("sim.csv", r.series.to_csv());
      files.add("sim.json", j.dump(2) + "\n");
      files.commit();
      if (common.json) {
        std::cout << j.dump(2) << "\n";
      } else {
        std::cout << fmt::format("sim: {:.3f} s, energy {:.1f} J (mean {:.1f} W), final position ({:.3f}, {:.3f}, {:.3f}) m\n",
                                 r.duration, r.energy, j["mean_power_W"].get<double>(), r.final_state(ps::x),
                                 r.final_state(ps::y), r.final_state(ps::z));
        std::cout << fmt::format("wrote {}/sim.csv, {}/sim.json\n", common.out_dir, common.out_dir);
      }
      return 0;
    };
  });
}

}  // namespace quadjoule::cli
