#include "quadjoule/model/plant.hpp"

#include <algorithm>
#include <cmath>

#include "quadjoule/model/dynamics.hpp"

namespace quadjoule {

Plant::Plant(const Params& params)
    : params_(params), energy_(params.energy_coefficients()), body_(params.vehicle),
      inv_tau_(1.0 / params.actuator.time_constant) {}

Vec4 Plant::clip_speeds(const Vec4& speeds) const {
  return speeds.cwiseMax(params_.vehicle.rotor_speed_min).cwiseMin(params_.vehicle.rotor_speed_max);
}

Vec4 Plant::rotor_accel(const PlantState& x, const Vec4& cmd) const {
  if (params_.actuator.model == ActuatorModel::Ideal) return Vec4::Zero();
  const double amax = params_.actuator.accel_max;
  const Vec4 target = clip_speeds(cmd);
  const Vec4 speed = x.segment<4>(ps::O1);
  return ((target - speed) * inv_tau_).cwiseMax(-amax).cwiseMin(amax);
}

EulerTrig EulerTrig::of(const PlantState& x) {
  EulerTrig t;
  for (int i = 0; i < 3; ++i) {
    t.s[i] = std::sin(x(ps::phi + i));
    t.c[i] = std::cos(x(ps::phi + i));
  }
  return t;
}

EulerTrig EulerTrig::shifted(const Vec3& delta) const {
  EulerTrig t;
  for (int i = 0; i < 3; ++i) {
    const double d = delta(i);
    double sd, cd;
    if (std::abs(d) <= 0.1) {
      // Taylor series to d^11 / d^10: truncation below 3e-19 for |d| <= 0.1.
      const double d2 = d * d;
      constexpr double s3 = -1.0 / 6, s5 = 1.0 / 120, s7 = -1.0 / 5040, s9 = 1.0 / 362880, s11 = -1.0 / 39916800;
      constexpr double c2 = -1.0 / 2, c4 = 1.0 / 24, c6 = -1.0 / 720, c8 = 1.0 / 40320, c10 = -1.0 / 3628800;
      sd = d * (1.0 + d2 * (s3 + d2 * (s5 + d2 * (s7 + d2 * (s9 + d2 * s11)))));
      cd = 1.0 + d2 * (c2 + d2 * (c4 + d2 * (c6 + d2 * (c8 + d2 * c10))));
    } else {
      sd = std::sin(d);
      cd = std::cos(d);
    }
    t.s[i] = s[i] * cd + c[i] * sd;
    t.c[i] = c[i] * cd - s[i] * sd;
  }
  return t;
}

PlantRate Plant::rate(const PlantState& x, const Vec4& alpha, const Vec3& force, const Vec3& torque) const {
  return rate(x, EulerTrig::of(x), alpha, force, torque);
}

PlantRate Plant::rate(const PlantState& x, const EulerTrig& trig, const Vec4& alpha, const Vec3& force,
                      const Vec3& torque) const {
  const VehicleParams& vp = params_.vehicle;
  const double g = vp.gravity;
  const double sphi = trig.s[0], cphi = trig.c[0], sth = trig.s[1], cth = trig.c[1], spsi = trig.s[2],
               cpsi = trig.c[2];
  const double u = x(ps::u), v = x(ps::v), w = x(ps::w);
  const double p = x(ps::p), q = x(ps::q), r = x(ps::r);
  const auto W = rotor_wrench(vp, x(ps::O1), x(ps::O2), x(ps::O3), x(ps::O4));
  const Eigen::Matrix3d R = rotation_matrix(sphi, cphi, sth, cth, spsi, cpsi);
  const Vec3 f_body = R.transpose() * (force * body_.inv_mass);

  PlantRate out;
  PlantState& d = out.dx;
  d.segment<3>(ps::x) = R * Vec3(u, v, w);
  d(ps::u) = (v * r - w * q) + g * sth + f_body(0);
  d(ps::v) = (w * p - u * r) - g * cth * sphi + f_body(1);
  d(ps::w) = (u * q - v * p) - g * cth * cphi + W.U1 * body_.inv_mass + f_body(2);
  d.segment<3>(ps::phi) = euler_rates(sphi, cphi, sth, cth, p, q, r);
  d.segment<3>(ps::p) =
      body_rate_derivative(body_, p, q, r, W.U2 + torque(0), W.U3 + torque(1), W.U4 + torque(2), W.Or);
  d.segment<4>(ps::O1) = alpha;
  out.power = 0.0;
  for (int i = 0; i < 4; ++i) out.power += motor_power(energy_, x(ps::O1 + i), alpha(i));
  return out;
}

double Plant::step(PlantState& x, const PlantInput& input, double dt) const {
  double energy = 0.0;
  // A non-finite rotor command is refused, as an ESC would: the rotors hold their speed.
  PlantInput held;
  const bool refused = !input.rotor_speed_cmd.allFinite();
  if (refused) held = {x.segment<4>(ps::O1), input.force, input.torque};
  const PlantInput& in = refused ? held : input;
  if (params_.actuator.model == ActuatorModel::Ideal) {
    const Vec4 target = clip_speeds(in.rotor_speed_cmd);
    const Vec4 jump = target - x.segment<4>(ps::O1);
    energy += energy_.c[5] * jump.squaredNorm() / command_period_;
    x.segment<4>(ps::O1) = target;
  }
  // Classic RK4. The stage attitudes differ from x's by a few milliradians, so their sines and cosines
  // come from x's by the addition formulas instead of three more libm calls per stage.
  const auto stage = [&](const PlantState& xs, const EulerTrig& trig) {
    return rate(xs, trig, rotor_accel(xs, in.rotor_speed_cmd), in.force, in.torque);
  };
  const EulerTrig t0 = EulerTrig::of(x);
  const PlantRate k1 = stage(x, t0);
  const Vec3 d1 = 0.5 * dt * k1.dx.segment<3>(ps::phi);
  const PlantRate k2 = stage(x + 0.5 * dt * k1.dx, t0.shifted(d1));
  const Vec3 d2 = 0.5 * dt * k2.dx.segment<3>(ps::phi);
  const PlantRate k3 = stage(x + 0.5 * dt * k2.dx, t0.shifted(d2));
  const Vec3 d3 = dt * k3.dx.segment<3>(ps::phi);
  const PlantRate k4 = stage(x + dt * k3.dx, t0.shifted(d3));
  x += dt / 6.0 * (k1.dx + 2.0 * k2.dx + 2.0 * k3.dx + k4.dx);
  energy += dt / 6.0 * (k1.power + 2.0 * k2.power + 2.0 * k3.power + k4.power);
  x.segment<4>(ps::O1) = clip_speeds(x.segment<4>(ps::O1));
  return energy;
}

PlantState Plant::hover_state(const Vec3& position, double yaw) const {
  PlantState x = PlantState::Zero();
  x.segment<3>(ps::x) = position;
  x(ps::psi) = yaw;
  x.segment<4>(ps::O1).setConstant(params_.hover_speed());
  return x;
}

Vec3 inertial_velocity(const PlantState& x) {
  const double sphi = std::sin(x(ps::phi)), cphi = std::cos(x(ps::phi));
  const double sth = std::sin(x(ps::theta)), cth = std::cos(x(ps::theta));
  const double spsi = std::sin(x(ps::psi)), cpsi = std::cos(x(ps::psi));
  return rotation_matrix(sphi, cphi, sth, cth, spsi, cpsi) * x.segment<3>(ps::u);
}

Vec4 plant_wrench(const VehicleParams& v, const PlantState& x) {
  return mix(v, x.segment<4>(ps::O1).cwiseAbs2());
}

}  // namespace quadjoule
