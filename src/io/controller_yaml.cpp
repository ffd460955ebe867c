#include "quadjoule/io/controller_yaml.hpp"

#include <fmt/format.h>

#include "quadjoule/io/error.hpp"
#include "yaml_util.hpp"

namespace quadjoule {

using yamlio::MapReader;

namespace {
void read_vec3(MapReader& m, const std::string& key, Vec3& out, bool positive, bool negative) {
  std::vector<double> v;
  if (!m.numbers(key, v, 3)) return;
  // Weights span twelve decades (the default yaw terminal weight is 6e5); beyond them the QP's numbers
  // overflow or vanish (Q 1e300: 51 QP failures in one flight, flown to the end). Poles past -1000 1/s
  // are faster than any loop here runs.
  for (double x : v) {
    if (positive && !(x >= 1e-6 && x <= 1e9)) m.fail(key, fmt::format("value {} must be in [1e-06, 1e+09]", x));
    if (negative && !(x < 0.0 && x >= -1000.0)) m.fail(key, fmt::format("value {} must be in [-1000, 0) 1/s (a stable pole)", x));
  }
  out = Vec3(v[0], v[1], v[2]);
}

ControllerSettings read(const YAML::Node& root, const std::string& origin, ControllerSettings s) {
  MapReader top(root, "", origin);
  std::string name;
  if (top.text("preset", name, {"default", "seed"})) {
    s = name == "seed" ? seed_preset() : default_preset();
  }
  if (top.has("name")) {
    top.text("name", s.name);
    // Printed in tables and written back to controller.yaml: a carriage return or NUL in it does not survive.
    for (const char c : s.name)
      if (static_cast<unsigned char>(c) < 0x20 || c == 0x7f) top.fail("name", "must be one line of printable text");
  }
  top.number("Ts", s.Ts, yamlio::in_range(1e-4, 1.0));
  top.integer("outer_every", s.outer_every, 1, 1000);
  top.integer("horizon", s.horizon, 1, 60);
  read_vec3(top, "Q", s.Q, true, false);
  read_vec3(top, "S", s.S, true, false);
  read_vec3(top, "R", s.R, true, false);
  read_vec3(top, "pole1", s.pole1, false, true);
  read_vec3(top, "pole2", s.pole2, false, true);
  top.number("position_integral_gain", s.position_integral_gain, yamlio::non_negative());
  top.number("disturbance_observer_time", s.disturbance_observer_time, yamlio::in_range(0.0, 100.0));
  top.boolean("accel_feedforward", s.accel_feedforward);
  top.boolean("preview", s.preview);
  top.boolean("plan_feedforward", s.plan_feedforward);
  top.boolean("schedule_on_attitude", s.schedule_on_attitude);
  top.boolean("lag_compensation", s.lag_compensation);
  top.boolean("realized_moments", s.realized_moments);
  top.boolean("rotor_accel_limit", s.rotor_accel_limit);
  top.number("actuator_time_constant", s.actuator_time_constant, yamlio::in_range(1e-5, 1.0));
  top.number("du_max", s.du_max, yamlio::non_negative());
  top.number("thrust_headroom", s.thrust_headroom, yamlio::in_range(0.0, 0.5));
  top.number("offset_rate_max", s.offset_rate_max, yamlio::in_range(0.0, 1000.0));
  top.number("offset_rate_growth", s.offset_rate_growth, yamlio::in_range(0.0, 1e6));
  top.number("offset_rate_hover_max", s.offset_rate_hover_max, yamlio::in_range(0.0, 1000.0));
  top.number("hover_tilt_limit", s.hover_tilt_limit, yamlio::in_range(0.0, 1.2));
  // 0 (linear) or at least 10: the square-root law's demand falls with sqrt(jerk), so a small bound is
  // almost no feedback at all (in the 5 m/s unknown-wind case, 200 flights: 1 m/s^3 left 111 never
  // completed, 5 left 8; 10 and above fly as the default 40).
  const auto jerk_bound = [](double v) {
    return v == 0.0 || (v >= 10.0 && v <= 10000.0) ? std::string() : std::string("must be 0 (linear) or in [10, 10000]");
  };
  top.number("hover_jerk_max", s.hover_jerk_max, jerk_bound);
  top.number("plan_jerk_max", s.plan_jerk_max, jerk_bound);
  top.integer("qp_max_iterations", s.qp_max_iterations, 0, 100000);
  top.boolean("warm_start", s.warm_start);
  if (auto rm = top.map("recovery")) {
    RecoverySettings& r = s.recovery;
    rm->boolean("enabled", r.enabled);
    rm->number("attitude_error_max", r.attitude_error_max, yamlio::positive());
    rm->number("tilt_max", r.tilt_max, yamlio::in_range(0.01, 1.56));
    rm->number("rate_max", r.rate_max, yamlio::positive());
    rm->number("tilt_lookahead", r.tilt_lookahead, yamlio::in_range(0.0, 1.0));
    rm->number("unhealthy_time", r.unhealthy_time, yamlio::positive());
    rm->number("tilt_limit", r.tilt_limit, yamlio::in_range(0.01, 1.2));
    rm->number("level_time", r.level_time, yamlio::in_range(0.0, 60.0));
    rm->number("hold_tilt_limit", r.hold_tilt_limit, yamlio::in_range(0.01, 1.2));
    Vec3 pole = r.pole;
    read_vec3(*rm, "pole", pole, false, true);
    r.pole = pole;
    rm->number("attitude_frequency", r.attitude_frequency, yamlio::in_range(0.1, 100.0));
    rm->number("yaw_frequency", r.yaw_frequency, yamlio::in_range(0.1, 100.0));
    rm->number("damping", r.damping, yamlio::in_range(0.05, 5.0));
    rm->number("exit_attitude_error", r.exit_attitude_error, yamlio::positive());
    rm->number("exit_rate", r.exit_rate, yamlio::positive());
    rm->number("exit_speed", r.exit_speed, yamlio::positive());
    rm->number("exit_dwell", r.exit_dwell, yamlio::in_range(0.0, 60.0));
    rm->number("rejoin_accel", r.rejoin_accel, yamlio::positive());
    rm->integer("max_entries", r.max_entries, 1, 1000);
    rm->boolean("resume", r.resume);
    rm->finish();
  }
  top.finish();
  return s;
}
}  // namespace

ControllerSettings load_controller(const std::string& path, const ControllerSettings& base) {
  return read(yamlio::load_file(path), path, base);
}
ControllerSettings parse_controller(const std::string& text, const std::string& origin, const ControllerSettings& base) {
  return read(yamlio::load_string(text, origin), origin, base);
}

std::string controller_to_yaml(const ControllerSettings& s) {
  const auto v3 = [](const Vec3& v) { return fmt::format("[{:.10g}, {:.10g}, {:.10g}]", v(0), v(1), v(2)); };
  std::string out = "# quadjoule controller settings\n";
  YAML::Emitter name;  // quoted and escaped where the name would not read back as itself ("a: b", "", "~")
  name << s.name;
  out += fmt::format("name: {}\n", name.c_str());
  out += fmt::format("Ts: {:.10g}                  # inner sample time [s]\n", s.Ts);
  out += fmt::format("outer_every: {}               # position loop every k inner steps\n", s.outer_every);
  out += fmt::format("horizon: {}                  # MPC horizon [steps]\n", s.horizon);
  out += fmt::format("Q: {}   # roll, pitch, yaw error weights [1/rad^2]\n", v3(s.Q));
  out += fmt::format("S: {}   # terminal weights\n", v3(s.S));
  out += fmt::format("R: {}   # moment-increment weights [1/(N m)^2]\n", v3(s.R));
  out += fmt::format("pole1: {}   # position-loop poles x, y, z [1/s]\n", v3(s.pole1));
  out += fmt::format("pole2: {}\n", v3(s.pole2));
  out += fmt::format("position_integral_gain: {:.10g}   # [1/s^3], 0 = off\n", s.position_integral_gain);
  out += fmt::format("disturbance_observer_time: {:.10g}   # [s], 0 = off\n", s.disturbance_observer_time);
  out += fmt::format("accel_feedforward: {}\n", s.accel_feedforward);
  out += fmt::format("preview: {}\n", s.preview);
  out += fmt::format("plan_feedforward: {}\n", s.plan_feedforward);
  out += fmt::format("schedule_on_attitude: {}\n", s.schedule_on_attitude);
  out += fmt::format("lag_compensation: {}\n", s.lag_compensation);
  out += fmt::format("realized_moments: {}         # start each MPC solve from the measured rotors' moments\n", s.realized_moments);
  out += fmt::format("rotor_accel_limit: {}        # moments within the rotors' one-step reach\n", s.rotor_accel_limit);
  out += fmt::format("actuator_time_constant: {:.10g}   # [s]\n", s.actuator_time_constant);
  out += fmt::format("du_max: {:.10g}                # [N m] per step, 0 = none\n", s.du_max);
  out += fmt::format("thrust_headroom: {:.10g}       # share of the collective range 4 cT O_max^2 kept for roll / pitch\n", s.thrust_headroom);
  out += fmt::format("offset_rate_max: {:.10g}       # [rad/s] slew bound on the position loop's roll / pitch correction to the plan, 0 = none\n", s.offset_rate_max);
  out += fmt::format("offset_rate_growth: {:.10g}    # [rad/s^2] growth of that bound past the plan's end\n", s.offset_rate_growth);
  out += fmt::format("offset_rate_hover_max: {:.10g} # [rad/s] the bound past the plan's end grows up to this, 0 = no limit\n", s.offset_rate_hover_max);
  out += fmt::format("hover_tilt_limit: {:.10g}      # [rad] bound on the tilt reference past the plan's end (the hover at the goal), 0 = none\n", s.hover_tilt_limit);
  out += fmt::format("hover_jerk_max: {:.10g}      # [m/s^3] square-root shaping of the horizontal feedback past the plan's end, 0 = linear\n", s.hover_jerk_max);
  out += fmt::format("plan_jerk_max: {:.10g}       # [m/s^3] the same while the plan is flown, 0 = linear\n", s.plan_jerk_max);
  out += fmt::format("qp_max_iterations: {}\n", s.qp_max_iterations);
  out += fmt::format("warm_start: {}\n", s.warm_start);
  const RecoverySettings& r = s.recovery;
  out += "recovery:                      # docs/tracker.md, \"Recovery\"\n";
  out += fmt::format("  enabled: {}\n", r.enabled);
  out += fmt::format("  attitude_error_max: {:.10g}   # enter beyond this roll / pitch error [rad]\n", r.attitude_error_max);
  out += fmt::format("  tilt_max: {:.10g}             # ... this tilt [rad]\n", r.tilt_max);
  out += fmt::format("  tilt_lookahead: {:.10g}       # ... now or this far ahead at the body rates [s]\n", r.tilt_lookahead);
  out += fmt::format("  rate_max: {:.10g}             # ... this roll / pitch body rate [rad/s]\n", r.rate_max);
  out += fmt::format("  unhealthy_time: {:.10g}       # ... navigation unhealthy this long [s]\n", r.unhealthy_time);
  out += fmt::format("  tilt_limit: {:.10g}           # tilt reference bound while recovering [rad] ...\n", r.tilt_limit);
  out += fmt::format("  level_time: {:.10g}           # ... this long after the entry [s], then ...\n", r.level_time);
  out += fmt::format("  hold_tilt_limit: {:.10g}      # ... this one [rad]\n", r.hold_tilt_limit);
  out += fmt::format("  pole: {}   # position-loop double pole while recovering [1/s]\n", v3(r.pole));
  out += fmt::format("  attitude_frequency: {:.10g}   # geometric attitude law: roll / pitch [rad/s]\n", r.attitude_frequency);
  out += fmt::format("  yaw_frequency: {:.10g}        # ... yaw [rad/s]\n", r.yaw_frequency);
  out += fmt::format("  damping: {:.10g}              # ... damping ratio\n", r.damping);
  out += fmt::format("  exit_attitude_error: {:.10g}  # leave below this attitude error [rad], ...\n", r.exit_attitude_error);
  out += fmt::format("  exit_rate: {:.10g}            # ... body rates [rad/s], ...\n", r.exit_rate);
  out += fmt::format("  exit_speed: {:.10g}           # ... speed [m/s] ...\n", r.exit_speed);
  out += fmt::format("  exit_dwell: {:.10g}           # ... held this long [s]\n", r.exit_dwell);
  out += fmt::format("  rejoin_accel: {:.10g}         # acceleration budget of the blend back into the plan [m/s^2]\n", r.rejoin_accel);
  out += fmt::format("  max_entries: {}\n", r.max_entries);
  out += fmt::format("  resume: {}                 # false: hold the hover after a recovery\n", r.resume);
  return out;
}

}  // namespace quadjoule
