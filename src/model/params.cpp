#include "quadjoule/model/params.hpp"

#include <cmath>

namespace quadjoule {

EnergyCoefficients Params::energy_coefficients() const {
  // docs/model.md, motor energy model, with KE = KT for an ideal brushless motor.
  const double R = motor.resistance;
  const double KT = motor.torque_constant();
  const double KE = KT;
  const double Tf = motor.friction_torque;
  const double Df = motor.viscous_damping;
  const double kt0 = load_torque_coeff();
  const double J = motor.shaft_inertia;
  EnergyCoefficients k;
  k.c[0] = R * Tf * Tf / (KT * KT);
  k.c[1] = Tf / KT * (2.0 * R * Df / KT + KE);
  k.c[2] = Df / KT * (R * Df / KT + KE) + 2.0 * R * Tf * kt0 / (KT * KT);
  k.c[3] = kt0 / KT * (2.0 * R * Df / KT + KE);
  k.c[4] = R * kt0 * kt0 / (KT * KT);
  k.c[5] = R * J * J / (KT * KT);
  return k;
}

double Params::hover_speed() const {
  return rotor_speed_for(vehicle.mass * vehicle.gravity);
}

double Params::hover_power() const {
  return 4.0 * motor_power(energy_coefficients(), hover_speed(), 0.0);
}

}  // namespace quadjoule
