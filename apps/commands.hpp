#pragma once
// The CLI's commands: each parses nothing itself (main does), calls the library, writes, prints.

#include <CLI/CLI.hpp>
#include <atomic>
#include <string>
#include <vector>

#include <filesystem>
#include <nlohmann/json.hpp>

#include "quadjoule/io/output.hpp"
#include "quadjoule/model/battery.hpp"
#include "quadjoule/plan/mission.hpp"
#include "quadjoule/plan/trajectory.hpp"
#include "quadjoule/replan/replan.hpp"
#include "quadjoule/sim/closed_loop.hpp"

namespace quadjoule::cli {

/// Options every command shares.
struct Common {
  std::string params_file;  ///< --params
  std::string out_dir;      ///< --out (default quadjoule-out/COMMAND)
  bool json = false;        ///< --json: print the summary JSON on stdout
  std::vector<std::string> args;  ///< the command line as given (`tune` hands it to quadjoule-tune)
};

/// InputError "FLAGS: FILE would have N rows, more than the 1000000 a CSV may have" when `rows` exceeds it.
void check_csv_rows(double rows, const std::string& file, const std::string& flags);

/// The controller's inner sample time must be a whole number of plant steps: an InputError naming the
/// controller file (or the preset) and the key, before anything runs.
void check_sample_time(const ControllerSettings& settings, double plant_dt, const std::string& controller_file);

/// Adds `--out` to `cmd` with its own default; the command's callback copies it into common.out_dir
/// (one shared variable with per-command defaults would keep only the last command's default).
std::string& out_option(CLI::App* cmd, const std::string& default_dir, const std::string& help = "output directory");

/// The plan a flight command flies: loaded from a plan output directory, or the default mission planned
/// now. On a planning failure, prints the reason (prefixed by `command`) and leaves `ok` false.
struct FlightPlan {
  bool ok = false;
  Trajectory trajectory;
  double energy = 0.0;  ///< E* [J]
  double margin_wind = 0.0;  ///< the plan's margin for an unknown wind [m/s] (plan.json `margin`; 0: none)
};
/// The plan a flight command flies: --plan's files, else --mission planned first, else the default mission
/// (planned with PlannerSettings::rotor_accel_weight `rotor_accel_weight`, 0: the exact problem).
/// `mission` is --mission's, read once (load_flight_mission; none without --mission), `mission_file` its name.
FlightPlan plan_for_flight(const Params& params, const std::string& plan_dir, const std::string& command,
                           const std::optional<Mission>& mission = std::nullopt, const std::string& mission_file = "",
                           double rotor_accel_weight = 0.0);
/// --mission's mission for track and mc, read once (a pipe or /dev/stdin can be read only once), with its
/// notes and warnings on stderr; none when `mission_file` is empty.
std::optional<Mission> load_flight_mission(const std::string& mission_file, const Params& params, const std::string& command);
/// A mission's events checked before any solve (event_refusal): when one cannot be flown, prints
/// `quadjoule COMMAND: planning FILE failed: infeasible: REASON` and returns true (the command exits 3).
bool events_refused(const std::optional<Mission>& mission, const Params& params, const std::string& mission_file, const std::string& command);
/// "maximum deviation from the plan: 0.123 m at t = 3.810 s (limit 1 m)", for the summaries of track and mc --replay.
std::string deviation_line(const TrackMetrics& m);
/// One stderr warning line when the flight strayed beyond its deviation limit (docs/tracker.md); nothing otherwise.
void warn_deviation(const TrackMetrics& m, const char* command);
/// An event after the end of the flight (the plan's `tf` plus `max_extra_time`) would hover until then:
/// an InputError naming it.
void check_event_times(const Mission& mission, const std::string& mission_file, double tf, double max_extra_time);
/// One line on stderr, `quadjoule COMMAND: warning: WHAT ...`, when wind is given to a model without drag
/// (aero.linear_drag and aero.quadratic_drag all zero), on which it changes neither plan nor flight.
void warn_wind_without_drag(const Params& params, const std::string& command, const std::string& what);
/// The parameters a flight command flies on: --params's (`params_file`, empty: none), or, with --plan, the
/// ones the plan records (plan_params: a --params that differs from them is an InputError naming the keys).
Params flight_params(const std::string& params_file, const std::string& plan_dir);
/// `--rotor-accel-weight` for track and mc: the weight of the plan they make and of their re-plans.
void add_rotor_accel_weight_option(CLI::App* cmd, double& weight);

/// Loads a mission file (YAML or a QGroundControl plan) and prints its notes (what a QGC plan's loader
/// skipped or approximated, docs/qgc.md) on stderr as `quadjoule COMMAND: note: ...`.
Mission load_mission_noted(const std::string& path, const Params& params, const std::string& command);
/// The battery over a plan's rows (t_s, power_W), checked against the mission's bounds.battery_reserve or,
/// without one, the parameters' battery.reserve (docs/battery.md).
BatteryResult plan_battery(const Params& params, const Mission& mission, const Table& rows);
/// Why a plan is refused for its battery (the mission's bounds.battery_reserve set and not kept), or empty.
std::string battery_refusal(const Mission& mission, const BatteryResult& battery);
/// What a plan directory holds beside write_plan's files: battery.csv, the battery (and the mission's
/// origin) in plan.json, and with an origin plan.csv with its lat_deg, lon_deg, alt_m columns.
void add_plan_extras(OutputSet& files, const Mission& mission, const Table& rows, const BatteryResult& battery, const BatteryParams& pack);
/// The origin a plan directory's plan.json records (none for a mission without one, or no plan.json).
std::optional<GeoPoint> plan_origin(const std::string& plan_dir);

/// The plant a flight uses: `params` with actuators "lag" or "ideal", or, when `actuator` is empty, ideal for
/// the seed preset (the original study's plant) and lag otherwise.
Params flight_plant(const Params& params, const ControllerSettings& settings, const std::string& actuator = "");
/// Writes track.csv, track.json and controller.yaml into `dir`, with `extra` merged into track.json and
/// `extra_files` (name, contents) beside them, as one output set; returns the track.json summary (with a
/// "command" key when `command` is not empty). The flight's battery (the plant's pack) goes into track.json
/// and battery.csv; with an `origin`, track.csv gets lat_deg, lon_deg and alt_m columns.
nlohmann::json write_track_outputs(const std::filesystem::path& dir, const TrackResult& result,
                                   const ControllerSettings& settings, const Params& plant, const std::string& command = "",
                                   const nlohmann::json& extra = nlohmann::json::object(),
                                   const std::vector<std::pair<std::string, std::string>>& extra_files = {},
                                   const std::optional<GeoPoint>& origin = std::nullopt);

/// Simulated sensors and the Kalman filter for a flight command (docs/estimation.md). `--sensors` turns them
/// on with their defaults; giving any sensor figure turns them on too.
struct SensorOptions {
  bool enabled = false;
  SensorSettings settings;
  double imu_noise_scale = 1.0;  ///< scales every IMU noise density, bias walk and turn-on bias
  /// The settings to fly with, or null when the flight measures the true state.
  [[nodiscard]] const SensorSettings* get();
};
void add_sensor_options(CLI::App* cmd, SensorOptions& o, bool with_seed);

/// Re-planning in flight for track and mc (docs/replan.md): `--replan` and its triggers.
struct ReplanOptions {
  bool enabled = false;
  ReplanSettings settings;
  double tolerance = ReplanSettings::default_planner().mesh_tolerance;
  std::string solver = "ipopt";  ///< the re-plans' NLP backend (PlannerSettings::solver)
  /// The settings to fly with (the tolerance and the solver applied).
  [[nodiscard]] ReplanSettings get() const {
    ReplanSettings s = settings;
    s.planner.mesh_tolerance = tolerance;
    s.planner.solver = solver == "riccati" ? PlanSolver::Riccati : PlanSolver::Ipopt;
    return s;
  }
};
void add_replan_options(CLI::App* cmd, ReplanOptions& o, const std::string& what_else);
/// The mission a re-planning flight flies: --mission's, or the built-in one; with --plan the plan must
/// be the mission's (its ends on its start and goal), and --replan with --plan needs --mission (the plan
/// files do not hold the waypoints). InputError otherwise.
Mission flight_mission(const std::optional<Mission>& mission, const std::string& mission_file, const std::string& plan_dir,
                       const Trajectory& plan, bool replan);

/// Ctrl-C for the long commands (plan, mc, tune, compare): between catch_sigint() and release_sigint(), SIGINT
/// or SIGTERM raises interrupted() instead of ending the process, and the command stops at its next step;
/// a second signal ends the process. One flag for the process (one command runs per process).
const std::atomic<bool>& interrupted();
void catch_sigint();
void release_sigint();
/// The exit code of a command stopped before it wrote anything: 130 after SIGINT, 143 after SIGTERM.
int interrupted_exit_code();
/// catch_sigint() for as long as it lives.
struct StopOnSigint {
  StopOnSigint() { catch_sigint(); }
  ~StopOnSigint() { release_sigint(); }
  StopOnSigint(const StopOnSigint&) = delete;
  StopOnSigint& operator=(const StopOnSigint&) = delete;
};

/// Adds a subcommand to `app`; the returned callback runs it and returns its exit code.
using Runner = std::function<int()>;
void add_params_command(CLI::App& app, Common& common, Runner& run);
void add_sim_command(CLI::App& app, Common& common, Runner& run);
void add_plan_command(CLI::App& app, Common& common, Runner& run);
void add_track_command(CLI::App& app, Common& common, Runner& run);
void add_run_command(CLI::App& app, Common& common, Runner& run);
void add_report_command(CLI::App& app, Common& common, Runner& run);
void add_mc_command(CLI::App& app, Common& common, Runner& run);
void add_compare_command(CLI::App& app, Common& common, Runner& run);
/// `quadjoule settings`: the settings reference (docs/settings.md).
void add_settings_command(CLI::App& app, Common& common, Runner& run);
/// Every command above, in the order `quadjoule --help` lists them (apps/quadjoule.cpp).
void add_commands(CLI::App& app, Common& common, Runner& run);

}  // namespace quadjoule::cli
