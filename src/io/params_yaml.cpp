#include "quadjoule/io/params_yaml.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <set>

#include "quadjoule/io/error.hpp"
#include "quadjoule/io/output.hpp"
#include "yaml_util.hpp"

namespace quadjoule {

using yamlio::MapReader;
using yamlio::non_negative;
using yamlio::positive;

namespace {

// The battery numbers a pack can have: far wider than any real pack, but narrow enough that a slip is no
// pack (a capacity of 1e-300 mAh printed a 390-character percentage in the battery line, a cell of 1e300 V
// a 300-digit voltage, and a cell of 1e-300 V collapsed under any load).
constexpr double kCapacityMin = 10.0, kCapacityMax = 1e6;        // mAh: 0.01 to 1000 Ah
constexpr double kCellVoltageMin = 0.5, kCellVoltageMax = 100.0;  // V of one cell, resting or under load
constexpr double kPackResistanceMax = 10.0;                       // ohm, the whole pack


Params read(const YAML::Node& root, const std::string& origin, const Params& base) {
  Params p = base;
  MapReader top(root, "", origin);
  if (auto m = top.map("vehicle")) {
    VehicleParams& v = p.vehicle;
    m->number("mass", v.mass, positive());
    m->number("Ix", v.Ix, positive());
    m->number("Iy", v.Iy, positive());
    m->number("Iz", v.Iz, positive());
    m->number("Jtp", v.Jtp, non_negative());
    m->number("cT", v.cT, positive());
    m->number("cQ", v.cQ, positive());
    m->number("arm_length", v.arm_length, positive());
    m->number("rotor_speed_min", v.rotor_speed_min, non_negative());
    m->number("rotor_speed_max", v.rotor_speed_max, positive());
    m->number("gravity", v.gravity, positive());
    m->number("speed_max", v.speed_max, non_negative());
    if (v.rotor_speed_min >= v.rotor_speed_max) {
      const std::string key = m->has("rotor_speed_min") ? "rotor_speed_min" : "rotor_speed_max";
      m->fail(key, fmt::format("rotor_speed_min {} must be below rotor_speed_max {}", v.rotor_speed_min,
                               v.rotor_speed_max));
    }
    const double hover = std::sqrt(v.mass * v.gravity / (4.0 * v.cT));
    if (hover <= v.rotor_speed_min || hover >= v.rotor_speed_max) {
      const std::string key = m->has("mass") ? "mass" : (m->has("cT") ? "cT" : "rotor_speed_max");
      m->fail(key, fmt::format("hover speed {:.1f} rad/s lies outside the rotor-speed range [{:.1f}, {:.1f}]",
                               hover, v.rotor_speed_min, v.rotor_speed_max));
    }
    m->finish();
  }
  if (auto m = top.map("motor")) {
    MotorParams& mo = p.motor;
    m->number("resistance", mo.resistance, positive());
    m->number("kv", mo.kv, positive());
    m->number("friction_torque", mo.friction_torque, non_negative());
    m->number("viscous_damping", mo.viscous_damping, non_negative());
    double kt0 = 0.0;
    if (m->number("load_torque_coeff", kt0, non_negative())) mo.load_torque_coeff = kt0;
    m->number("shaft_inertia", mo.shaft_inertia, non_negative());
    m->finish();
  }
  if (auto m = top.map("actuator")) {
    std::string model;
    if (m->text("model", model, {"lag", "ideal"}))
      p.actuator.model = model == "lag" ? ActuatorModel::Lag : ActuatorModel::Ideal;
    m->number("time_constant", p.actuator.time_constant, positive());
    m->number("accel_max", p.actuator.accel_max, positive());
    m->finish();
  }
  if (auto m = top.map("aero")) {
    std::vector<double> d;
    if (m->numbers("linear_drag", d, 3)) {
      for (int i = 0; i < 3; ++i)
        if (d[i] < 0.0) m->fail("linear_drag", fmt::format("component {} is {}; drag coefficients must be >= 0", i + 1, d[i]));
      p.aero.linear_drag = {d[0], d[1], d[2]};
    }
    m->number("quadratic_drag", p.aero.quadratic_drag, non_negative());
    m->finish();
  }
  if (auto m = top.map("battery")) {
    BatteryParams& b = p.battery;
    m->integer("cells", b.cells, 1, 24);
    m->number("capacity", b.capacity, yamlio::in_range(kCapacityMin, kCapacityMax, "mAh"));
    m->number("internal_resistance", b.internal_resistance, yamlio::in_range(0.0, kPackResistanceMax, "ohm"));
    std::vector<double> curve;
    if (m->numbers("ocv_curve", curve, b.ocv_curve.size())) {
      for (std::size_t i = 0; i < curve.size(); ++i)
        if (!(curve[i] >= kCellVoltageMin && curve[i] <= kCellVoltageMax) || (i > 0 && !(curve[i] > curve[i - 1])))
          m->fail("ocv_curve", fmt::format("value {} at {} %: the voltages must be in [{}, {}] V and increasing", curve[i],
                                           10 * i, kCellVoltageMin, kCellVoltageMax));
      std::copy(curve.begin(), curve.end(), b.ocv_curve.begin());
    }
    m->number("cutoff_voltage", b.cutoff_voltage, yamlio::in_range(kCellVoltageMin, kCellVoltageMax, "V"));
    if (b.cutoff_voltage >= b.ocv_curve.back())
      m->fail(m->has("cutoff_voltage") ? "cutoff_voltage" : "ocv_curve",
              fmt::format("cut-off {} V must be below the full cell's {} V", b.cutoff_voltage, b.ocv_curve.back()));
    m->number("reserve", b.reserve, yamlio::in_range(0.0, 100.0));
    m->finish();
  }
  top.finish();
  validate_params(p, origin);
  return p;
}

}  // namespace

Params parse_params(const std::string& yaml_text, const std::string& origin, const Params& base) {
  return read(yamlio::load_string(yaml_text, origin), origin, base);
}

Params load_params(const std::string& path, const Params& base) {
  return read(yamlio::load_file(path), path, base);
}

void validate_params(const Params& p, const std::string& origin) {
  const auto bad = [&](const char* key, double value, const std::string& what) {
    throw InputError(fmt::format("{}: {}: value {} {}", origin, key, value, what));
  };
  const VehicleParams& v = p.vehicle;
  const double fields[] = {v.mass, v.Ix, v.Iy, v.Iz, v.Jtp, v.cT, v.cQ, v.arm_length, v.rotor_speed_min,
                           v.rotor_speed_max, v.gravity, p.motor.resistance, p.motor.kv, p.motor.friction_torque,
                           p.motor.viscous_damping, p.load_torque_coeff(), p.motor.shaft_inertia,
                           p.actuator.time_constant, p.actuator.accel_max, v.speed_max, p.aero.linear_drag[0],
                           p.aero.linear_drag[1], p.aero.linear_drag[2], p.aero.quadratic_drag};
  for (double f : fields)
    if (!std::isfinite(f)) bad("(parameter)", f, "is not finite");
  if (!(v.mass > 0)) bad("vehicle.mass", v.mass, "must be > 0");
  if (!(v.Ix > 0)) bad("vehicle.Ix", v.Ix, "must be > 0");
  if (!(v.Iy > 0)) bad("vehicle.Iy", v.Iy, "must be > 0");
  if (!(v.Iz > 0)) bad("vehicle.Iz", v.Iz, "must be > 0");
  if (!(v.cT > 0)) bad("vehicle.cT", v.cT, "must be > 0");
  if (!(v.cQ > 0)) bad("vehicle.cQ", v.cQ, "must be > 0");
  if (!(v.rotor_speed_min < v.rotor_speed_max)) bad("vehicle.rotor_speed_min", v.rotor_speed_min, "must be below rotor_speed_max");
  if (!(v.speed_max >= 0)) bad("vehicle.speed_max", v.speed_max, "must be >= 0 (0: no bound)");
  for (int i = 0; i < 3; ++i)
    if (!(p.aero.linear_drag[i] >= 0)) bad("aero.linear_drag", p.aero.linear_drag[i], "must be >= 0");
  if (!(p.aero.quadratic_drag >= 0)) bad("aero.quadratic_drag", p.aero.quadratic_drag, "must be >= 0");
  if (!(p.actuator.time_constant > 0)) bad("actuator.time_constant", p.actuator.time_constant, "must be > 0");
  const BatteryParams& b = p.battery;
  if (b.cells < 1 || b.cells > 24) bad("battery.cells", b.cells, "must be in [1, 24]");
  const auto outside = [](double x, double lo, double hi) { return !(x >= lo && x <= hi); };
  if (outside(b.capacity, kCapacityMin, kCapacityMax))
    bad("battery.capacity", b.capacity, fmt::format("must be in [{}, {}] mAh", kCapacityMin, kCapacityMax));
  if (outside(b.internal_resistance, 0.0, kPackResistanceMax))
    bad("battery.internal_resistance", b.internal_resistance, fmt::format("must be in [0, {}] ohm", kPackResistanceMax));
  for (std::size_t i = 0; i < b.ocv_curve.size(); ++i)
    if (outside(b.ocv_curve[i], kCellVoltageMin, kCellVoltageMax) || (i > 0 && !(b.ocv_curve[i] > b.ocv_curve[i - 1])))
      bad("battery.ocv_curve", b.ocv_curve[i], fmt::format("must be in [{}, {}] V and increasing", kCellVoltageMin, kCellVoltageMax));
  if (outside(b.cutoff_voltage, kCellVoltageMin, kCellVoltageMax) || !(b.cutoff_voltage < b.ocv_curve.back()))
    bad("battery.cutoff_voltage", b.cutoff_voltage,
        fmt::format("must be in [{}, {}] V, below the full cell's voltage", kCellVoltageMin, kCellVoltageMax));
  if (!(b.reserve >= 0 && b.reserve <= 100)) bad("battery.reserve", b.reserve, "must be in [0, 100]");
  // Finite inputs can still overflow the motor power polynomial (kv 1e300 makes 1/KT^2 infinite); the
  // planner would then minimise an infinite energy.
  const EnergyCoefficients k = p.energy_coefficients();
  std::string what;
  for (std::size_t i = 0; i < k.c.size() && what.empty(); ++i)
    if (!std::isfinite(k.c[i])) what = fmt::format("power coefficient c{} = {}", i + 1, k.c[i]);
  if (what.empty() && !std::isfinite(p.hover_power())) what = fmt::format("hover power {} W", p.hover_power());
  if (!what.empty()) {
    const MotorParams& m = p.motor;
    throw InputError(fmt::format("{}: motor: {} is not finite (resistance {}, kv {}, friction_torque {}, viscous_damping "
                                 "{}, load_torque_coeff {}, shaft_inertia {})", origin, what, m.resistance, m.kv,
                                 m.friction_torque, m.viscous_damping, p.load_torque_coeff(), m.shaft_inertia));
  }
}

std::string params_to_yaml(const Params& p) {
  const VehicleParams& v = p.vehicle;
  const MotorParams& m = p.motor;
  const EnergyCoefficients k = p.energy_coefficients();
  std::string s;
  s += "# quadjoule effective parameters (SI units; kv in rpm/V)\n";
  s += "vehicle:\n";
  s += fmt::format("  mass: {:.10g}             # kg\n", v.mass);
  s += fmt::format("  Ix: {:.10g}               # kg m^2\n", v.Ix);
  s += fmt::format("  Iy: {:.10g}               # kg m^2\n", v.Iy);
  s += fmt::format("  Iz: {:.10g}               # kg m^2\n", v.Iz);
  s += fmt::format("  Jtp: {:.10g}              # N m s^2\n", v.Jtp);
  s += fmt::format("  cT: {:.10g}               # N s^2\n", v.cT);
  s += fmt::format("  cQ: {:.10g}               # N m s^2\n", v.cQ);
  s += fmt::format("  arm_length: {:.10g}       # m\n", v.arm_length);
  s += fmt::format("  rotor_speed_min: {:.10g}  # rad/s\n", v.rotor_speed_min);
  s += fmt::format("  rotor_speed_max: {:.10g}  # rad/s\n", v.rotor_speed_max);
  s += fmt::format("  gravity: {:.10g}          # m/s^2\n", v.gravity);
  s += fmt::format("  speed_max: {:.10g}        # m/s, inertial speed bound of the planner (0: none)\n", v.speed_max);
  s += "motor:\n";
  s += fmt::format("  resistance: {:.10g}       # ohm\n", m.resistance);
  s += fmt::format("  kv: {:.10g}               # rpm/V (KT = KE = {:.6g} V s/rad)\n", m.kv, m.torque_constant());
  s += fmt::format("  friction_torque: {:.10g}  # N m\n", m.friction_torque);
  s += fmt::format("  viscous_damping: {:.10g}  # N m s/rad\n", m.viscous_damping);
  s += fmt::format("  load_torque_coeff: {:.10g} # N m s^2{}\n", p.load_torque_coeff(),
                   m.load_torque_coeff ? "" : " (defaults to vehicle.cQ)");
  s += fmt::format("  shaft_inertia: {:.10g}    # kg m^2\n", m.shaft_inertia);
  s += "actuator:\n";
  s += fmt::format("  model: {}\n", p.actuator.model == ActuatorModel::Lag ? "lag" : "ideal");
  s += fmt::format("  time_constant: {:.10g}    # s\n", p.actuator.time_constant);
  s += fmt::format("  accel_max: {:.10g}        # rad/s^2\n", p.actuator.accel_max);
  s += "aero:\n";
  s += fmt::format("  linear_drag: [{:.10g}, {:.10g}, {:.10g}]   # N s/m, F = -D (v - w) - c |v - w| (v - w)\n",
                   p.aero.linear_drag[0], p.aero.linear_drag[1], p.aero.linear_drag[2]);
  s += fmt::format("  quadratic_drag: {:.10g}   # N s^2/m^2\n", p.aero.quadratic_drag);
  const BatteryParams& b = p.battery;
  s += "battery:\n";
  s += fmt::format("  cells: {}                 # in series\n", b.cells);
  s += fmt::format("  capacity: {:.10g}         # mAh\n", b.capacity);
  s += fmt::format("  internal_resistance: {:.10g} # ohm, the pack's\n", b.internal_resistance);
  std::string curve;
  for (const double volts : b.ocv_curve) curve += fmt::format("{}{:.10g}", curve.empty() ? "" : ", ", volts);
  s += fmt::format("  ocv_curve: [{}]   # V per cell at state of charge 0, 10, ..., 100 %\n", curve);
  s += fmt::format("  cutoff_voltage: {:.10g}   # V per cell, under load\n", b.cutoff_voltage);
  s += fmt::format("  reserve: {:.10g}          # % of the capacity\n", b.reserve);
  s += "# derived (not read back):\n";
  s += fmt::format("#   c1..c6 = {:.4e} W, {:.4e} W s, {:.4e} W s^2, {:.4e} W s^3, {:.4e} W s^4, {:.4e} W s^4\n",
                   k.c[0], k.c[1], k.c[2], k.c[3], k.c[4], k.c[5]);
  s += fmt::format("#   hover speed = {:.2f} rad/s, hover power = {:.1f} W ({:.2f} W per rotor)\n",
                   p.hover_speed(), p.hover_power(), p.hover_power() / 4.0);
  return s;
}

nlohmann::json params_to_json(const Params& p) {
  const VehicleParams& v = p.vehicle;
  const MotorParams& m = p.motor;
  const BatteryParams& b = p.battery;
  nlohmann::json j;
  j["vehicle"] = {{"mass", v.mass}, {"Ix", v.Ix}, {"Iy", v.Iy}, {"Iz", v.Iz}, {"Jtp", v.Jtp}, {"cT", v.cT}, {"cQ", v.cQ},
                  {"arm_length", v.arm_length}, {"rotor_speed_min", v.rotor_speed_min}, {"rotor_speed_max", v.rotor_speed_max},
                  {"gravity", v.gravity}, {"speed_max", v.speed_max}};
  j["motor"] = {{"resistance", m.resistance}, {"kv", m.kv}, {"friction_torque", m.friction_torque},
                {"viscous_damping", m.viscous_damping}, {"shaft_inertia", m.shaft_inertia}};
  if (m.load_torque_coeff) j["motor"]["load_torque_coeff"] = *m.load_torque_coeff;  // unset: vehicle.cQ
  j["actuator"] = {{"model", p.actuator.model == ActuatorModel::Lag ? "lag" : "ideal"}, {"time_constant", p.actuator.time_constant},
                   {"accel_max", p.actuator.accel_max}};
  j["aero"] = {{"linear_drag", p.aero.linear_drag}, {"quadratic_drag", p.aero.quadratic_drag}};
  j["battery"] = {{"cells", b.cells}, {"capacity", b.capacity}, {"internal_resistance", b.internal_resistance},
                  {"ocv_curve", b.ocv_curve}, {"cutoff_voltage", b.cutoff_voltage}, {"reserve", b.reserve}};
  return j;
}

Params params_from_json(const nlohmann::json& j, const std::string& origin) {
  if (!j.is_object()) throw InputError(fmt::format("{}: params: expected an object of parameter sections", origin));
  return parse_params(j.dump(), origin + ": params");
}

std::string params_fnv1a64(const Params& p) { return fnv1a64_hex(params_to_json(p).dump()); }

std::vector<std::string> params_differences(const nlohmann::json& a, const nlohmann::json& b) {
  // Compared leaf by leaf ("/vehicle/mass"); a list (aero.linear_drag) is named once, with both lists.
  const auto leaf_owner = [](const std::string& pointer) {
    const auto slash = pointer.find_last_of('/');
    const bool index = slash + 1 < pointer.size() && std::isdigit(static_cast<unsigned char>(pointer[slash + 1]));
    return index ? pointer.substr(0, slash) : pointer;
  };
  std::set<std::string> owners;
  for (const nlohmann::json* side : {&a, &b}) {
    const nlohmann::json leaves = side->flatten();  // kept: items() refers to it
    for (const auto& [pointer, value] : leaves.items()) owners.insert(leaf_owner(pointer));
  }
  const auto shown = [](const nlohmann::json& side, const nlohmann::json::json_pointer& ptr) {
    return side.contains(ptr) ? side[ptr].dump() : std::string("unset");
  };
  std::vector<std::string> out;
  for (const std::string& pointer : owners) {
    const nlohmann::json::json_pointer ptr(pointer);
    if (a.contains(ptr) && b.contains(ptr) && a[ptr] == b[ptr]) continue;
    std::string key = pointer.substr(1);
    std::replace(key.begin(), key.end(), '/', '.');
    out.push_back(fmt::format("{}: {} vs {}", key, shown(a, ptr), shown(b, ptr)));
  }
  return out;
}

}  // namespace quadjoule
