// The settings reference (docs/settings.md). A YAML row's default is read from a YAML text of the default
// object: params_to_yaml(Params{}) and controller_to_yaml(default_preset()), the writers the files round-trip
// through, and for the mission and the tuner's search space (which have no writer) the two small writers
// below. A key the default object leaves unset (a fixed final time, a list item's required keys) takes
// the row's `absent` text. Units, ranges, levels and the one-line descriptions are this table's.
#include "quadjoule/io/settings_reference.hpp"

#include <fmt/format.h>
#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <numbers>
#include <sstream>
#include <utility>

#include "quadjoule/control/controller.hpp"
#include "quadjoule/io/controller_yaml.hpp"
#include "quadjoule/io/params_yaml.hpp"
#include "quadjoule/plan/mission.hpp"
#include "quadjoule/tune/tuner.hpp"

namespace quadjoule {

namespace {

constexpr SettingLevel B = SettingLevel::Basic;
constexpr SettingLevel A = SettingLevel::Advanced;

struct YamlSpec {
  std::string key, unit, range;
  SettingLevel level;
  std::string description;
  std::string absent = {};   ///< the default when the default object leaves the key unset
  std::string example = {};  ///< a value the reader accepts, where there is no default value
};

const std::string kBool = "true, false";

std::vector<YamlSpec> params_specs() {
  return {
      {"vehicle.mass", "kg", "> 0", B, "take-off mass; the hover speed sqrt(m g / (4 cT)) must lie inside the rotor-speed range"},
      {"vehicle.Ix", "kg m^2", "> 0", B, "roll moment of inertia"},
      {"vehicle.Iy", "kg m^2", "> 0", B, "pitch moment of inertia"},
      {"vehicle.Iz", "kg m^2", "> 0", B, "yaw moment of inertia"},
      {"vehicle.Jtp", "N m s^2", ">= 0", A, "rotor + propeller inertia of the gyroscopic term"},
      {"vehicle.cT", "N s^2", "> 0", B, "thrust coefficient: thrust per rotor = cT O^2"},
      {"vehicle.cQ", "N m s^2", "> 0", B, "drag-torque coefficient: torque per rotor = cQ O^2"},
      {"vehicle.arm_length", "m", "> 0", B, "rotor-to-centre distance l, the roll and pitch moment arm"},
      {"vehicle.rotor_speed_min", "rad/s", ">= 0", B, "lowest rotor speed (below rotor_speed_max); plans keep bounds.rotor_margin above it"},
      {"vehicle.rotor_speed_max", "rad/s", "> 0", B, "highest rotor speed; plans keep bounds.rotor_margin below it"},
      {"vehicle.gravity", "m/s^2", "> 0", A, "gravitational acceleration g"},
      {"vehicle.speed_max", "m/s", ">= 0", B, "inertial speed bound of the planner; 0: none"},
      {"motor.resistance", "ohm", "> 0", B, "winding resistance R, the copper loss of the energy model"},
      {"motor.kv", "rpm/V", "> 0", B, "speed constant; KT = KE = 60 / (2 pi kv) V s/rad"},
      {"motor.friction_torque", "N m", ">= 0", A, "Coulomb friction torque Tf of the motor"},
      {"motor.viscous_damping", "N m s/rad", ">= 0", A, "viscous damping Df of the motor"},
      {"motor.load_torque_coeff", "N m s^2", ">= 0", A, "kt0 of the propeller load T_L = kt0 O^2; unset, vehicle.cQ"},
      {"motor.shaft_inertia", "kg m^2", ">= 0", A, "motor + propeller inertia J that the motor accelerates"},
      {"actuator.model", "-", "{lag, ideal}", A, "lag: the rotor speed follows its command through a rate-limited first-order lag; ideal: it jumps to it"},
      {"actuator.time_constant", "s", "> 0", A, "rotor time constant tau_m of the lag model"},
      {"actuator.accel_max", "rad/s^2", "> 0", A, "rotor acceleration bound alpha_max of the lag model and of the plans"},
      {"aero.linear_drag", "N s/m", "each >= 0", B, "D per inertial axis x, y, z in the drag F = -D (v - w) - c |v - w| (v - w)"},
      {"aero.quadratic_drag", "N s^2/m^2", ">= 0", B, "c of that drag, the airframe's 0.5 rho Cd A"},
      {"battery.cells", "-", "[1, 24]", B, "cells in series of the pack the motors draw from (docs/battery.md)"},
      {"battery.capacity", "mAh", "[10, 1000000]", B, "the pack's capacity (0.01 to 1000 Ah)"},
      {"battery.internal_resistance", "ohm", "[0, 10]", B, "the whole pack's internal resistance, the sag under load"},
      {"battery.ocv_curve", "V", "11 numbers in [0.5, 100], increasing", A, "resting voltage of one cell at state of charge 0, 10, ..., 100 %, linear between"},
      {"battery.cutoff_voltage", "V", "[0.5, 100]", B, "lowest voltage of one cell under load, below the full cell's"},
      {"battery.reserve", "%", "[0, 100]", B, "charge a flight should leave; the battery line says whether it does (bounds.battery_reserve enforces one)"},
  };
}

std::vector<YamlSpec> mission_specs() {
  const std::string points = fmt::format("at most {} points [x, y, z]", kMaxWaypoints);
  return {
      {"start", "m", "3 numbers", B, "start position x, y, z, a level hover"},
      {"goal", "m", "3 numbers", B, "goal position x, y, z, a hover (in a mission wind, tilted into it)"},
      {"start_yaw_deg", "deg", "[-360, 360]", B, "heading at the start"},
      {"goal_yaw_deg", "deg", "[-360, 360]", B, "heading at the goal"},
      {"waypoints", "m", points, B, "points passed through in order; each ends a phase of the optimal-control problem"},
      {"final_time", "s", "[0.001, 3600]", B, "fixed final time; absent, the planner chooses it in [tf_min, tf_max]", "free", "5"},
      {"tf_min", "s", "[0.001, 3600]", A, "lower bound on the free final time, below tf_max"},
      {"tf_max", "s", "[0.001, 3600]", A, "upper bound on the free final time", "from the route: max(60 s, length / 1 m/s), at most 3600 s", "60"},
      {"wind", "m/s", "3 numbers, norm <= 30", B, "steady inertial wind the plan knows; every flight of the plan flies in it"},
      {"z_min", "m", "any", B, "altitude floor of the path"},
      {"origin", "deg, deg, m", "3 numbers: latitude [-90, 90], longitude [-180, 180], height", B,
       "WGS84 position of the frame's origin (x east, y north, z up): lat/lon/alt columns in plan.csv and track.csv, and plan --export-qgc (docs/qgc.md)",
       "none", "[47.3977, 8.5456, 488]"},
      {"geofence.min", "m", "3 numbers", B, "lower corner of the box the path stays in (no box unless geofence is given)"},
      {"geofence.max", "m", "each > geofence.min", B, "upper corner of that box"},
      {"spheres[].center", "m", "3 numbers", B, fmt::format("centre of a keep-out sphere (spheres: a list of at most {})", kMaxObstacles), "required", "[0, 0, -50]"},
      {"spheres[].radius", "m", "> 0", B, "radius of that sphere", "required", "1"},
      {"cylinders[].center", "m", "2 numbers [x, y]", B, fmt::format("axis of a keep-out vertical cylinder of infinite height (cylinders: at most {})", kMaxObstacles), "required", "[100, 100]"},
      {"cylinders[].radius", "m", "> 0", B, "radius of that cylinder", "required", "1"},
      {"events[].t", "s", "[0.001, 3600]", B, fmt::format("flight time of an in-flight change, increasing (events: at most {}; acted on by --replan)", kMaxEvents), "required", "1.5"},
      {"events[].goal", "m", "3 numbers", B, "the goal from then on (an event needs a goal, waypoints or both)", "unchanged", "[1, 2, 3]"},
      {"events[].waypoints", "m", points, B, "the waypoints still to pass from then on, replacing those left (may be empty)", "unchanged", "[[5, 5, 5]]"},
      {"bounds.rotor_margin", "-", "[0, 0.49]", B, "plan rotor speeds in [(1 + margin) O_min, (1 - margin) O_max], room for the tracker; 0: on the limits"},
      {"bounds.accel_fraction", "-", "[0.01, 1]", B, "plan rotor accelerations within this share of actuator.accel_max"},
      {"bounds.angle_max_deg", "deg", "[1, 89]", B, "bound on the planned roll and pitch"},
      {"bounds.rate_max", "rad/s", "[0.1, 100]", B, "bound on the planned body rates p, q, r", "free", "3"},
      {"bounds.rotor_speed_min", "rad/s", "[0, 10000]", A, "floor on the planned rotor speeds where above (1 + rotor_margin) O_min: thrust and room for moments kept in a descent", "(1 + rotor_margin) O_min", "250"},
      {"bounds.speed_max", "m/s", "[0.1, 100]", B, "bound on the planned inertial speed; it only tightens vehicle.speed_max", "vehicle.speed_max", "8"},
      {"bounds.yaw_deviation_deg", "deg", "[0, 180]", B, "hold the planned yaw within this of [min, max] of the start and goal yaw", "free", "1"},
      {"bounds.battery_reserve", "%", "[0, 100]", B, "a plan that leaves less of the battery than this is infeasible (exit 3; docs/battery.md)",
       "none: the battery is reported, not enforced", "20"},
      {"uncertainty.wind", "m/s", "[0, 20]", B, "margin for a wind the plan does not know, from any direction: the tilt and thrust its drag asks for stay inside the bounds, obstacles and the geofence keep the clearance (docs/ocp.md)"},
      {"uncertainty.clearance", "m", "[0, 100]", B, "obstacles grow and the geofence shrinks by this", "0.1 s x uncertainty.wind", "0"},
  };
}

std::vector<YamlSpec> controller_specs() {
  return {
      {"preset", "-", "{default, seed}", B, "settings the keys below override: default (tuned) or seed (the original study)", "the command's --preset", "default"},
      {"name", "-", "one line of printable text", A, "name printed in tables and written to controller.yaml"},
      {"Ts", "s", "[0.0001, 1]", B, "inner (attitude MPC) sample time, a multiple of the 1 ms plant step"},
      {"outer_every", "inner steps", "[1, 1000]", A, "position loop every k inner steps (2 costs about 5x in RMS error)"},
      {"horizon", "inner steps", "[1, 60]", B, "MPC horizon N; keep N Ts >= ~0.08 s unless S is large"},
      {"Q", "1/rad^2", "each in [1e-06, 1e+09]", B, "MPC weights on the roll, pitch and yaw errors"},
      {"S", "1/rad^2", "each in [1e-06, 1e+09]", B, "MPC terminal weights on the roll, pitch and yaw errors"},
      {"R", "1/(N m)^2", "each in [1e-06, 1e+09]", B, "MPC weights on the roll, pitch and yaw moment increments"},
      {"pole1", "1/s", "each in [-1000, 0)", B, "first position-loop pole per axis x, y, z"},
      {"pole2", "1/s", "each in [-1000, 0)", B, "second position-loop pole per axis x, y, z"},
      {"position_integral_gain", "1/s^3", ">= 0", A, "integral action Ki of the position loop against steady wind and mass error; 0: off"},
      {"disturbance_observer_time", "s", "[0, 100]", A, "time constant of the outer loop's disturbance observer; 0: off (the integral action alone)"},
      {"accel_feedforward", "-", kBool, A, "add the plan's acceleration to the position loop's virtual input"},
      {"preview", "-", kBool, A, "attitude reference over the horizon from the plan (false: held)"},
      {"plan_feedforward", "-", kBool, A, "the plan's moments as the nominal input, the MPC on deviations plus a model offset"},
      {"schedule_on_attitude", "-", kBool, A, "input matrix T(phi, theta) diag(1/I) (false: the original T = I)"},
      {"lag_compensation", "-", kBool, A, "invert the rotor lag over one step (with actuator_time_constant)"},
      {"realized_moments", "-", kBool, A, "start each MPC solve from the moments the measured rotor speeds give (anti-windup; needs lag_compensation)"},
      {"rotor_accel_limit", "-", kBool, A, "keep each step's moments within the rotors' one-step reach (needs lag_compensation)"},
      {"actuator_time_constant", "s", "[1e-05, 1]", A, "rotor time constant tau_m the controller assumes"},
      {"du_max", "N m", ">= 0", A, "bound on each moment increment per step; 0: none"},
      {"thrust_headroom", "-", "[0, 0.5]", A, "share of the collective thrust range 4 cT O_max^2 kept for roll and pitch; 0: none"},
      {"offset_rate_max", "rad/s", "[0, 1000]", A, "slew bound on the position loop's roll and pitch correction to the plan; 0: none"},
      {"offset_rate_growth", "rad/s^2", "[0, 1000000]", A, "growth of that bound past the plan's end"},
      {"offset_rate_hover_max", "rad/s", "[0, 1000]", A, "the bound past the plan's end grows up to this; 0: no limit"},
      {"hover_tilt_limit", "rad", "[0, 1.2]", A, "bound on the tilt reference past the plan's end (the hover at the goal); 0: none"},
      {"hover_jerk_max", "m/s^3", "0 or [10, 10000]", A, "square-root shaping of the horizontal feedback past the plan's end; 0: linear (below 10 the hover is lost in wind)"},
      {"plan_jerk_max", "m/s^3", "0 or [10, 10000]", A, "the same shaping while the plan is flown, so that a large error's demand stays within what the slew bound follows; 0: linear"},
      {"qp_max_iterations", "-", "[0, 100000]", A, "iteration cap of the MPC's QP; 0: the solver's default"},
      {"warm_start", "-", kBool, A, "warm-start the QP from the last active set"},
      {"recovery.enabled", "-", kBool, B, "recovery mode: level the vehicle and hold a hover when the attitude or navigation is lost"},
      {"recovery.attitude_error_max", "rad", "> 0", A, "enter when the roll or pitch error exceeds this, ..."},
      {"recovery.tilt_max", "rad", "[0.01, 1.56]", A, "... or the tilt, now or tilt_lookahead ahead at the body rates, exceeds this, ..."},
      {"recovery.tilt_lookahead", "s", "[0, 1]", A, "how far ahead tilt_max is checked at the body rates"},
      {"recovery.rate_max", "rad/s", "> 0", A, "... or the roll or pitch body rate exceeds this, ..."},
      {"recovery.unhealthy_time", "s", "> 0", A, "... or navigation has been unhealthy this long"},
      {"recovery.tilt_limit", "rad", "[0.01, 1.2]", A, "bound on the tilt reference while the recovery levels the vehicle"},
      {"recovery.level_time", "s", "[0, 60]", A, "how long after the entry tilt_limit holds, before hold_tilt_limit"},
      {"recovery.hold_tilt_limit", "rad", "[0.01, 1.2]", A, "bound on the tilt reference while the recovery holds the hover (never below tilt_limit)"},
      {"recovery.pole", "1/s", "each < 0", A, "position-loop double pole per axis x, y, z while recovering"},
      {"recovery.attitude_frequency", "rad/s", "[0.1, 100]", A, "natural frequency of the geometric roll and pitch law while recovering"},
      {"recovery.yaw_frequency", "rad/s", "[0.1, 100]", A, "natural frequency of its yaw law"},
      {"recovery.damping", "-", "[0.05, 5]", A, "damping ratio of that attitude law"},
      {"recovery.exit_attitude_error", "rad", "> 0", A, "leave when the attitude error, ..."},
      {"recovery.exit_rate", "rad/s", "> 0", A, "... the body rates ..."},
      {"recovery.exit_speed", "m/s", "> 0", A, "... and the speed have stayed below these, navigation healthy, ..."},
      {"recovery.exit_dwell", "s", "[0, 60]", A, "... for this long"},
      {"recovery.rejoin_accel", "m/s^2", "> 0", A, "acceleration budget of the blend back into the plan"},
      {"recovery.max_entries", "-", "[1, 1000]", A, "after this many entries the hover is held, not left"},
      {"recovery.resume", "-", kBool, A, "false: hold the hover after the first recovery"},
  };
}

std::vector<YamlSpec> tune_space_specs() {
  return {
      {"log10_Q", "log10(1/rad^2)", "[lo, hi] within [-6, 8]", B, "search bounds of the roll, pitch and yaw error weights Q"},
      {"log10_S", "log10(1/rad^2)", "[lo, hi] within [-6, 9]", B, "search bounds of the terminal weights S"},
      {"log10_R", "log10(1/(N m)^2)", "[lo, hi] within [-6, 8]", B, "search bounds of the moment-increment weight R (all three axes)"},
      {"horizon", "inner steps", "[lo, hi] within [1, 60]", B, "search bounds of the MPC horizon N"},
      {"Ts", "s", "[lo, hi] within [0.001, 0.2]", B, "search bounds of the inner sample time (rounded to the plant step)"},
      {"outer_every", "inner steps", "[lo, hi] within [1, 20]", A, "search bounds of the position loop's period in inner steps"},
      {"pole", "1/s", "[lo, hi] within [-50, -0.01]", A, "search bounds of the faster position pole p1 per axis group (xy, z)"},
      {"pole_ratio", "-", "[lo, hi] within [1, 10]", A, "search bounds of p1 / p2 (p2 the slower pole)"},
      {"search_switches", "-", kBool, A, "search the feed-forward and preview switches on and off"},
  };
}

std::string vec_text(const Vec3& v) { return fmt::format("[{:.10g}, {:.10g}, {:.10g}]", v(0), v(1), v(2)); }

/// The default mission as a mission file; unset keys are left out.
std::string mission_to_yaml(const Mission& m) {
  const double deg = 180.0 / std::numbers::pi;
  std::string s;
  s += fmt::format("start: {}\ngoal: {}\n", vec_text(m.start), vec_text(m.goal));
  s += fmt::format("start_yaw_deg: {:.10g}\ngoal_yaw_deg: {:.10g}\n", m.start_yaw * deg, m.goal_yaw * deg);
  std::string points;
  for (const Vec3& w : m.waypoints) points += (points.empty() ? "" : ", ") + vec_text(w);
  s += fmt::format("waypoints: [{}]\n", points);
  if (m.final_time) s += fmt::format("final_time: {:.10g}\n", *m.final_time);
  s += fmt::format("tf_min: {:.10g}\n", m.tf_min);
  if (m.tf_max > 0.0) s += fmt::format("tf_max: {:.10g}\n", m.tf_max);
  s += fmt::format("wind: {}\nz_min: {:.10g}\n", vec_text(m.wind), m.z_min);
  const Geofence fence = m.geofence.value_or(Geofence{});  // the corners a geofence map without them gets
  s += fmt::format("geofence:\n  min: {}\n  max: {}\n", vec_text(fence.min), vec_text(fence.max));
  const PlanBounds& b = m.bounds;
  s += fmt::format("bounds:\n  rotor_margin: {:.10g}\n  accel_fraction: {:.10g}\n  angle_max_deg: {:.10g}\n", b.rotor_margin,
                   b.accel_fraction, b.angle_max_deg);
  if (b.rate_max) s += fmt::format("  rate_max: {:.10g}\n", *b.rate_max);
  if (b.rotor_speed_min) s += fmt::format("  rotor_speed_min: {:.10g}\n", *b.rotor_speed_min);
  if (b.speed_max) s += fmt::format("  speed_max: {:.10g}\n", *b.speed_max);
  if (b.yaw_deviation_deg) s += fmt::format("  yaw_deviation_deg: {:.10g}\n", *b.yaw_deviation_deg);
  s += fmt::format("uncertainty:\n  wind: {:.10g}\n", m.uncertainty.wind);
  if (m.uncertainty.clearance) s += fmt::format("  clearance: {:.10g}\n", *m.uncertainty.clearance);
  return s;
}

/// The built-in search space as a `tune --space` file.
std::string tune_space_to_yaml(const TuneSpace& t) {
  const auto pair = [](const char* key, double lo, double hi) { return fmt::format("{}: [{:.10g}, {:.10g}]\n", key, lo, hi); };
  return pair("log10_Q", t.log_q_min, t.log_q_max) + pair("log10_S", t.log_s_min, t.log_s_max) +
         pair("log10_R", t.log_r_min, t.log_r_max) + pair("horizon", t.horizon_min, t.horizon_max) +
         pair("Ts", t.ts_min, t.ts_max) + pair("outer_every", t.outer_min, t.outer_max) + pair("pole", t.pole_min, t.pole_max) +
         pair("pole_ratio", t.ratio_min, t.ratio_max) + fmt::format("search_switches: {}\n", t.search_switches);
}

std::string node_text(const YAML::Node& n) {
  if (!n.IsSequence()) return n.Scalar();
  std::string s;
  for (const auto& e : n) s += (s.empty() ? "" : ", ") + node_text(e);
  return "[" + s + "]";
}

/// The value at a dotted key of `doc`, empty when the key is absent (or inside a list).
std::string value_at(const YAML::Node& doc, const std::string& key) {
  if (key.find("[]") != std::string::npos) return {};
  YAML::Node n = doc;
  std::istringstream parts(key);
  for (std::string part; std::getline(parts, part, '.');) {
    if (!n.IsMap()) return {};
    const YAML::Node child = std::as_const(n)[part];
    if (!child.IsDefined()) return {};
    n.reset(child);  // rebinds the handle (operator= would overwrite the node it refers to)
  }
  return node_text(n);
}

void add_rows(std::vector<SettingRow>& rows, SettingSource source, const std::vector<YamlSpec>& specs, const std::string& defaults) {
  const YAML::Node doc = YAML::Load(defaults);
  for (const YamlSpec& s : specs) {
    const std::string value = value_at(doc, s.key);
    rows.push_back({source, "", s.key, s.unit, value.empty() ? s.absent : value, s.range, s.level, s.description, s.example});
  }
}

/// The flags, by the commands that have them.
struct FlagSpec {
  std::string flag, commands, unit;
  SettingLevel level;
  std::string absent = {};  ///< what holds when the flag is not given, for flags whose command captures no default
};

std::vector<FlagSpec> flag_specs() {
  const std::string flights = "track mc";
  return {
      {"--params", "params sim plan track tune mc compare run", "path", B, "the built-in parameters (docs/parameters.md)"},
      {"--out", "sim plan track tune mc compare run", "path", B},
      {"--out", "report", "path", B, "DIR/report"},
      {"--json", "params sim plan track tune mc compare report run", "-", B},
      {"--profile", "sim", "path", B, "hover"},
      {"--duration", "sim", "s", B},
      {"--dt", "sim", "s", A},
      {"--record-period", "sim", "s", A},
      {"--mission", "plan track mc compare run", "path", B, "the built-in mission (0, 0, 0) -> (10, 25, 15) m"},
      {"--start", "plan", "m", B, "the mission's start"},
      {"--goal", "plan", "m", B, "the mission's goal"},
      {"--tf", "plan", "s", B, "free final time"},
      {"--sweep-tf", "plan", "s", A, "no sweep"},
      {"--export-qgc", "plan", "path", B, "no export"},
      {"--tolerance", "plan compare run", "-", B},
      {"--max-mesh-iterations", "plan", "-", A},
      {"--max-iterations", "plan", "-", A},
      {"--hessian", "plan", "-", A},
      {"--solver", "plan", "-", A},
      {"--objective", "plan", "-", A},
      {"--time-limit", "plan compare", "s", A},
      {"--time-limit", "tune", "s", B},
      {"--yaw-rate-weight", "plan", "W s^2/rad^2", A},
      {"--rotor-accel-weight", "plan " + flights, "W s^4/rad^4", A},
      {"--no-warm-start", "plan", "-", A},
      {"--csv-dt", "plan", "s", A},
      {"--print-level", "plan", "-", A},
      {"--plan", flights, "path", B, "plan the mission first"},
      {"--preset", flights + " compare", "-", B},
      {"--controller", flights + " compare", "path", B, "the preset's settings"},
      {"--actuator", "track", "-", A, "lag; ideal for --preset seed"},
      {"--plant-dt", "track", "s", A},
      {"--max-extra-time", "track", "s", A},
      {"--deviation-limit", "track mc", "m", A},
      {"--wind", flights, "m/s", B, "calm"},
      {"--turbulence", flights, "-", B},
      {"--wind-seed", "track", "-", A},
      {"--sensors", flights, "-", B},
      {"--position-noise", flights, "m", A},
      {"--position-rate", flights, "Hz", A},
      {"--position-delay", flights, "s", A},
      {"--yaw-noise", flights, "rad", A},
      {"--imu-noise-scale", flights, "-", A},
      {"--sensor-faults", flights, "-", A},
      {"--sensor-seed", "track", "-", A},
      {"--replan", flights, "-", B},
      {"--replan-lead", flights, "s", A},
      {"--replan-period", flights, "s", A},
      {"--replan-wind", flights, "m/s", A},
      {"--replan-wind-settled", flights, "m/s", A},
      {"--replan-wind-dwell", flights, "s", A},
      {"--replan-error", flights, "m", A},
      {"--replan-tolerance", flights, "-", A},
      {"--replan-solver", flights, "-", A},
      {"--replan-after-recovery", flights, "-", A},
      {"--replan-recovery-angle", flights, "deg", A},
      {"--replan-wind-angle", flights, "deg", A},
      {"--replan-rate-max", flights, "rad/s", A},
      {"--replan-rotor-floor", flights, "-", A},
      {"--replan-event-angle", flights, "deg", A},
      {"--replan-predict-plan-change", flights, "-", A, "the loop's prediction"},
      {"--replan-start-error", flights, "m/s", A},
      {"--replan-min-remaining", flights, "s", A},
      {"--replan-wall-clock", flights, "-", A},
      {"--from", "tune", "-", B},
      {"--evaluations", "tune", "-", B},
      {"--seed", "tune mc compare", "-", B},
      {"--threads", "plan tune mc", "-", A},
      {"--population", "tune", "-", A},
      {"--disturbed", "tune", "-", A},
      {"--random-missions", "tune", "-", A},
      {"--space", "tune", "path", A, "the built-in search space"},
      {"--resume", "tune", "-", A},
      {"--runs", "mc compare", "-", B},
      {"--gust", "mc", "m/s", B},
      {"--mass-scale", "mc", "-", A},
      {"--inertia-scale", "mc", "-", A},
      {"--cT-scale", "mc", "-", A},
      {"--cQ-scale", "mc", "-", A},
      {"--unmodelled-drag", "mc", "N s/m", A},
      {"--motor-lag", "mc", "s", A, "the nominal actuator.time_constant"},
      {"--sweep", "mc", "-", A, "no sweep"},
      {"--replay", "mc", "-", A, "every run"},
      {"--min-time-tolerance", "compare", "-", A},
      {"--mean-speed", "compare", "m/s", A},
      {"--cruise-speed", "compare", "m/s", A},
      {"--accel", "compare", "m/s^2", A},
      {"--front", "compare", "-", A},
      {"--yaw-deviation", "compare", "deg", A, "the mission's bounds.yaw_deviation_deg"},
      {"--quiet", "compare", "-", A},
      {"dir", "report", "path", B, "required"},
      {"--no-compare", "run", "-", A},
      {"--format", "settings", "-", B},
  };
}

std::string cell(const std::string& text) {
  std::string s;
  for (const char c : text) s += c == '|' ? std::string("\\|") : std::string(1, c);
  return s.empty() ? "-" : s;
}

std::string table(const std::vector<SettingRow>& rows, SettingSource source, const std::string& command) {
  std::string s = "| key | unit | default | range | level | what it does |\n|---|---|---|---|---|---|\n";
  for (const SettingRow& r : rows)
    if (r.source == source && r.command == command)
      s += fmt::format("| `{}` | {} | {} | {} | {} | {} |\n", r.key, cell(r.unit), cell(r.default_value), cell(r.range),
                       to_string(r.level), cell(r.description));
  return s;
}

}  // namespace

std::vector<SettingRow> yaml_settings() {
  std::vector<SettingRow> rows;
  add_rows(rows, SettingSource::Params, params_specs(), params_to_yaml(Params{}));
  add_rows(rows, SettingSource::Mission, mission_specs(), mission_to_yaml(Mission{}));
  add_rows(rows, SettingSource::Controller, controller_specs(), controller_to_yaml(default_preset()));
  add_rows(rows, SettingSource::TuneSpace, tune_space_specs(), tune_space_to_yaml(TuneSpace{}));
  return rows;
}

std::vector<SettingRow> command_settings() {
  std::vector<SettingRow> rows;
  for (const FlagSpec& f : flag_specs()) {
    std::istringstream commands(f.commands);
    for (std::string command; commands >> command;)
      rows.push_back({SettingSource::Command, command, f.flag, f.unit, f.absent, "", f.level, "", ""});
  }
  return rows;
}

std::string to_string(SettingSource source) {
  switch (source) {
    case SettingSource::Params: return "params";
    case SettingSource::Mission: return "mission";
    case SettingSource::Controller: return "controller";
    case SettingSource::TuneSpace: return "tune-space";
    case SettingSource::Command: return "command";
  }
  return "?";
}

std::string to_string(SettingLevel level) { return level == SettingLevel::Basic ? "basic" : "advanced"; }

std::string settings_markdown(const std::vector<SettingRow>& rows, const std::string& generated_by) {
  std::string s = fmt::format("<!-- Generated by `{}`; do not edit (src/io/settings_reference.cpp, the commands' flags). -->\n", generated_by);
  s += "# Settings reference\n\n"
       "Every key of the YAML files and every flag of every command, with its unit, its default, the values it\n"
       "accepts and what it does. **basic**: what a typical mission or flight sets; **advanced**: the rest, for\n"
       "studies and tuning. Units are SI unless the unit column says otherwise; `-` is dimensionless. Every key of\n"
       "a file is optional unless its default says `required`; an unknown key is an error (exit code 2).\n\n";
  const struct {
    SettingSource source;
    const char* title;
  } files[] = {
      {SettingSource::Params, "## Parameters (`--params FILE`, docs/parameters.md)\n\nDefaults: the built-in vehicle, as `quadjoule params` prints it.\n\n"},
      {SettingSource::Mission, "## Mission (`--mission FILE`, docs/mission.md)\n\nDefaults: the built-in mission.\n\n"},
      {SettingSource::Controller, "## Controller (`--controller FILE`, docs/tracker.md)\n\nDefaults: the default preset (the seed preset differs; `preset: seed` starts from it).\n\n"},
      {SettingSource::TuneSpace, "## Tuner search space (`tune --space FILE`, docs/tuner.md)\n\nDefaults: the built-in search space.\n\n"},
  };
  for (const auto& f : files) s += f.title + table(rows, f.source, "") + "\n";
  s += "## Command line (docs/cli.md)\n\nDescriptions, defaults and ranges are the commands' own (`quadjoule COMMAND --help`).\n";
  std::vector<std::string> commands;
  for (const SettingRow& r : rows)
    if (r.source == SettingSource::Command && std::find(commands.begin(), commands.end(), r.command) == commands.end())
      commands.push_back(r.command);
  for (const std::string& c : commands) s += fmt::format("\n### quadjoule {}\n\n", c) + table(rows, SettingSource::Command, c);
  return s;
}

nlohmann::json settings_json(const std::vector<SettingRow>& rows) {
  nlohmann::json j = nlohmann::json::array();
  for (const SettingRow& r : rows)
    j.push_back({{"source", to_string(r.source)}, {"command", r.command}, {"key", r.key}, {"unit", r.unit},
                 {"default", r.default_value}, {"range", r.range}, {"level", to_string(r.level)}, {"description", r.description}});
  return j;
}

}  // namespace quadjoule
