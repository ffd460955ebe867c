#pragma once
// The planner's model: 16 states, 4 controls (docs/ocp.md), as scalar templates so that the NLP can
// take exact derivatives by automatic differentiation.
//
//   state   X = [x y z, xdot ydot zdot, phi theta psi, p q r, O1 O2 O3 O4]   (inertial velocity, body rates)
//   control U = [alpha1 .. alpha4] = rotor accelerations [rad/s^2]
//   X' = f(X, U):  p' = v,  v' = R(phi, theta, psi) [0 0 U1/m] - g e_z + F_aero(v - w)/m,
//                  [phi' theta' psi'] = T [p q r],
//                  body-rate equations of docs/model.md, O_i' = alpha_i
//   L(X, U) = sum_i c1 + c2 O_i + c3 O_i^2 + c4 O_i^3 + c5 O_i^4 + c6 alpha_i^2     [W]
//             (+ yaw_rate_weight r^2 in the planner's NLP copy only; the metered model keeps it 0)
// The translational equations in inertial velocity are the plant's body-velocity equations rotated into the
// inertial frame, so a plan is flyable by the simulated plant exactly (no T = I simplification). F_aero is
// the drag of model/aero.hpp in the steady wind w the mission states (docs/model.md, aerodynamics and wind).

#include <cmath>

#include "quadjoule/model/aero.hpp"
#include "quadjoule/model/dynamics.hpp"
#include "quadjoule/model/params.hpp"

namespace quadjoule {

namespace os {
enum : int { x = 0, y, z, vx, vy, vz, phi, theta, psi, p, q, r, O1, O2, O3, O4, size };
}
inline constexpr int kOcpStates = os::size;
inline constexpr int kOcpControls = 4;
inline constexpr int kOcpVars = kOcpStates + kOcpControls;

/// Constants the model needs, computed once from the parameters.
struct OcpModel {
  VehicleParams vehicle;
  RigidBodyConstants body;
  EnergyCoefficients energy;
  AeroParams aero;
  Eigen::Vector3d wind = Eigen::Vector3d::Zero();  ///< steady air velocity [m/s], inertial
  bool has_aero = false;
  double yaw_rate_weight = 0.0;  ///< NLP only: k r^2 [W] added to the running cost (0: the motors' power alone)
  explicit OcpModel(const Params& p, const Eigen::Vector3d& steady_wind = Eigen::Vector3d::Zero())
      : vehicle(p.vehicle), body(p.vehicle), energy(p.energy_coefficients()), aero(p.aero), wind(steady_wind),
        has_aero(!p.aero.none()) {}

  /// dx[0..15] = f(x[0..15], u[0..3]).
  template <typename S>
  void dynamics(const S* x, const S* u, S* dx) const {
    using std::cos;
    using std::sin;
    const S sphi = sin(x[os::phi]), cphi = cos(x[os::phi]);
    const S sth = sin(x[os::theta]), cth = cos(x[os::theta]);
    const S spsi = sin(x[os::psi]), cpsi = cos(x[os::psi]);
    const auto W = rotor_wrench(vehicle, x[os::O1], x[os::O2], x[os::O3], x[os::O4]);
    const S thrust_acc = W.U1 * body.inv_mass;
    for (int i = 0; i < 3; ++i) dx[os::x + i] = x[os::vx + i];
    // R e_z = third column of R = Rz Ry Rx.
    dx[os::vx] = (cpsi * sth * cphi + spsi * sphi) * thrust_acc;
    dx[os::vy] = (spsi * sth * cphi - cpsi * sphi) * thrust_acc;
    dx[os::vz] = (cth * cphi) * thrust_acc - vehicle.gravity;
    if (has_aero) {
      S F[3];
      aero_force(aero, S(x[os::vx] - wind(0)), S(x[os::vy] - wind(1)), S(x[os::vz] - wind(2)), F);
      for (int i = 0; i < 3; ++i) dx[os::vx + i] = dx[os::vx + i] + F[i] * body.inv_mass;
    }
    const auto er = euler_rates(sphi, cphi, sth, cth, x[os::p], x[os::q], x[os::r]);
    const auto br = body_rate_derivative(body, x[os::p], x[os::q], x[os::r], W.U2, W.U3, W.U4, W.Or);
    for (int i = 0; i < 3; ++i) {
      dx[os::phi + i] = er(i);
      dx[os::p + i] = br(i);
    }
    for (int i = 0; i < 4; ++i) dx[os::O1 + i] = u[i];
  }

  /// Electrical power of the four motors [W].
  template <typename S>
  S running_cost(const S* x, const S* u) const {
    S sum = motor_power(energy, x[os::O1], u[0]);
    for (int i = 1; i < 4; ++i) sum = sum + motor_power(energy, x[os::O1 + i], u[i]);
    if (yaw_rate_weight != 0.0) sum = sum + yaw_rate_weight * x[os::r] * x[os::r];
    return sum;
  }
};

}  // namespace quadjoule
