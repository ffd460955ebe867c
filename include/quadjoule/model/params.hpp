#pragma once
// Vehicle, motor and actuator parameters with the defaults of docs/model.md (AscTec Hummingbird) built in.
// Units are SI unless a field says otherwise. Every field can be overridden from YAML (io/params_yaml.hpp).

#include <array>
#include <cmath>
#include <numbers>
#include <optional>

namespace quadjoule {

inline constexpr double kRpmToRadPerS = 2.0 * std::numbers::pi / 60.0;

/// Rigid body, rotor aerodynamics and rotor-speed range.
struct VehicleParams {
  double mass = 0.698;                                    ///< m [kg]
  double Ix = 0.0034;                                     ///< roll inertia [kg m^2]
  double Iy = 0.0034;                                     ///< pitch inertia [kg m^2]
  double Iz = 0.006;                                      ///< yaw inertia [kg m^2]
  double Jtp = 1.302e-6;                                  ///< rotor + propeller inertia about its axis [N m s^2]
  double cT = 7.6184e-8 / (kRpmToRadPerS * kRpmToRadPerS); ///< thrust coefficient [N s^2] (7.6184e-8 N/rpm^2)
  double cQ = 2.6839e-9 / (kRpmToRadPerS * kRpmToRadPerS); ///< drag-torque coefficient [N m s^2]
  double arm_length = 0.171;                              ///< l, centre to rotor axis [m]
  double rotor_speed_min = 110.0 * std::numbers::pi / 3.0; ///< O_min [rad/s] (1100 rpm)
  double rotor_speed_max = 860.0 * std::numbers::pi / 3.0; ///< O_max [rad/s] (8600 rpm)
  double gravity = 9.81;                                  ///< g [m/s^2]
  /// Inertial speed the planner never exceeds [m/s] (the Hummingbird's rated top speed); infinity: none.
  double speed_max = 15.0;
};

/// Aerodynamic force on the airframe, inertial frame, air velocity v - w (docs/model.md):
///   F_aero = -D (v - w) - c |v - w| (v - w),  D = diag(linear_drag).
/// One definition for the planner and the simulator (model/aero.hpp). Built in: none (the seed model, on
/// which the tuned controller and the references were made); presets/drag_model.yaml has D = 0.1 N s/m
/// and c = 0.03 N s^2/m^2, a least-energy level cruise of about 13 m/s at 45 deg tilt
/// (docs/robustness.md, "On the drag model").
struct AeroParams {
  std::array<double, 3> linear_drag{0.0, 0.0, 0.0};  ///< D [N s/m] per inertial axis (rotor drag)
  double quadratic_drag = 0.0;                       ///< c [N s^2/m^2] (0.5 rho Cd A of the airframe)
  [[nodiscard]] bool none() const {
    return linear_drag[0] == 0.0 && linear_drag[1] == 0.0 && linear_drag[2] == 0.0 && quadratic_drag == 0.0;
  }
};

/// Brushless DC motor (docs/model.md, motor energy model). KT = KE = 60/(2 pi KV) [V s/rad].
struct MotorParams {
  double resistance = 0.2;          ///< winding resistance R [ohm]
  double kv = 920.0;                ///< speed constant [rpm/V]
  double friction_torque = 4e-2;    ///< Coulomb friction Tf [N m]
  double viscous_damping = 2e-4;    ///< viscous damping Df [N m s/rad]
  std::optional<double> load_torque_coeff; ///< kt0 in T_L = kt0 O^2 [N m s^2]; unset means vehicle cQ
  double shaft_inertia = 3.9454e-5; ///< J, motor + propeller [kg m^2]

  [[nodiscard]] double torque_constant() const { return 60.0 / (2.0 * std::numbers::pi * kv); }
};

/// How rotor speeds follow their commands in the simulated plant.
enum class ActuatorModel {
  Lag,   ///< first-order lag with rate limit: O' = clip((O_cmd - O)/tau, +-accel_max) (nominal plant)
  Ideal, ///< rotor speeds jump to their (clipped) command, as in the original study
};

struct ActuatorParams {
  ActuatorModel model = ActuatorModel::Lag;
  double time_constant = 0.0125; ///< tau_m [s]
  double accel_max = 5000.0;     ///< alpha_max, rotor-acceleration limit [rad/s^2]
};

/// The battery pack the motors draw from (model/battery.hpp, docs/battery.md). Defaults: a 4-cell 5000 mAh
/// LiPo, sized for this model's power (692 W in hover, about 2 kW at the plans' peaks) rather than for the
/// Hummingbird's own 3-cell 2100 mAh pack, which would sag below its cut-off at those peaks. It hovers for
/// about 6 minutes.
struct BatteryParams {
  int cells = 4;                      ///< cells in series
  double capacity = 5000.0;           ///< [mAh]
  double internal_resistance = 0.012; ///< of the whole pack, cells and leads [ohm] (3 mOhm a cell)
  /// Resting (open-circuit) voltage of one cell at state of charge 0, 10, ..., 100 % [V], linear between:
  /// the resting-voltage chart commonly published for LiPo cells (docs/battery.md).
  std::array<double, 11> ocv_curve{3.27, 3.69, 3.73, 3.77, 3.80, 3.84, 3.87, 3.95, 4.02, 4.11, 4.20};
  double cutoff_voltage = 3.0;        ///< lowest voltage of one cell under load [V]
  double reserve = 20.0;              ///< charge a flight should leave, % of the capacity
};

/// P_i = c1 + c2 O + c3 O^2 + c4 O^3 + c5 O^4 + c6 (O')^2 [W], per motor (docs/model.md, motor energy model).
struct EnergyCoefficients {
  std::array<double, 6> c{};  ///< c1..c6 stored as c[0]..c[5]
};

struct Params {
  VehicleParams vehicle;
  MotorParams motor;
  ActuatorParams actuator;
  AeroParams aero;
  BatteryParams battery;

  /// kt0, defaulting to the vehicle's drag coefficient.
  [[nodiscard]] double load_torque_coeff() const { return motor.load_torque_coeff.value_or(vehicle.cQ); }
  [[nodiscard]] EnergyCoefficients energy_coefficients() const;
  /// Rotor speed at which four equal rotors give `thrust` [N]: sqrt(thrust / (4 cT)) [rad/s].
  [[nodiscard]] double rotor_speed_for(double thrust) const { return std::sqrt(thrust / (4.0 * vehicle.cT)); }
  /// Rotor speed at which the four rotors carry the weight: rotor_speed_for(m g) [rad/s].
  [[nodiscard]] double hover_speed() const;
  /// Electrical power of all four motors in hover [W].
  [[nodiscard]] double hover_power() const;
};

/// Power of one motor at rotor speed `omega` [rad/s] and rotor acceleration `omega_dot` [rad/s^2], in W.
template <typename Scalar>
Scalar motor_power(const EnergyCoefficients& k, const Scalar& omega, const Scalar& omega_dot) {
  const auto& c = k.c;
  return c[0] + omega * (c[1] + omega * (c[2] + omega * (c[3] + omega * c[4]))) + c[5] * omega_dot * omega_dot;
}

}  // namespace quadjoule
