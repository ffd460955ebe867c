#pragma once
// The simulated 6-DOF plant (docs/model.md, rigid-body plant): rigid body with body velocities (u, v, w), Euler angles ZYX,
// body rates and four rotor speeds, integrated by fixed-step RK4. Sizes are fixed; nothing is allocated
// on the heap after construction.

#include <Eigen/Core>

#include "quadjoule/model/dynamics.hpp"
#include "quadjoule/model/mixer.hpp"
#include "quadjoule/model/params.hpp"

namespace quadjoule {

/// Index of each component of the plant state.
namespace ps {
enum : int { x = 0, y, z, u, v, w, phi, theta, psi, p, q, r, O1, O2, O3, O4, size };
}

using PlantState = Eigen::Matrix<double, ps::size, 1>;
using Vec3 = Eigen::Matrix<double, 3, 1>;

/// What acts on the plant during one step.
struct PlantInput {
  Vec4 rotor_speed_cmd = Vec4::Zero();  ///< commanded rotor speeds [rad/s]
  Vec3 force = Vec3::Zero();            ///< external force in the inertial frame [N] (wind, drag)
  Vec3 torque = Vec3::Zero();           ///< external torque in the body frame [N m]
};

/// Time derivative of the plant state and the electrical power drawn at that instant.
struct PlantRate {
  PlantState dx;
  double power;  ///< W, all four motors
};

/// Sines and cosines of the three Euler angles (phi, theta, psi).
struct EulerTrig {
  double s[3], c[3];
  static EulerTrig of(const PlantState& x);
  /// Trig of the angles shifted by `delta` [rad], by the addition formulas (exact to rounding for the
  /// small shifts of an RK4 stage; falls back to libm for shifts above 0.1 rad).
  [[nodiscard]] EulerTrig shifted(const Vec3& delta) const;
};

class Plant {
 public:
  explicit Plant(const Params& params);

  /// Rotor accelerations the actuator model produces for a command (zero for ideal actuators).
  [[nodiscard]] Vec4 rotor_accel(const PlantState& x, const Vec4& cmd) const;
  /// Rigid-body derivative for given rotor accelerations (used directly to replay a plan).
  [[nodiscard]] PlantRate rate(const PlantState& x, const Vec4& rotor_accel, const Vec3& force,
                               const Vec3& torque) const;
  [[nodiscard]] PlantRate rate(const PlantState& x, const PlantInput& in) const {
    return rate(x, EulerTrig::of(x), rotor_accel(x, in.rotor_speed_cmd), in.force, in.torque);
  }
  /// Same, with the attitude's sines and cosines already known.
  [[nodiscard]] PlantRate rate(const PlantState& x, const EulerTrig& trig, const Vec4& rotor_accel,
                               const Vec3& force, const Vec3& torque) const;

  /// Advances `x` by one RK4 step of `dt` seconds with the input held; returns the energy drawn [J].
  /// With ideal actuators the rotor speeds first jump to the clipped command, and the jump is metered
  /// as an acceleration of (jump / command_period) over one command period. A non-finite rotor command
  /// is refused: the rotors hold their speed for the step.
  double step(PlantState& x, const PlantInput& in, double dt) const;

  /// Control period over which an ideal actuator's speed jump is metered [s] (default 1 ms).
  void set_command_period(double seconds) { command_period_ = seconds; }

  /// Level hover at `position` with yaw `yaw` [rad] and all rotors at hover speed.
  [[nodiscard]] PlantState hover_state(const Vec3& position = Vec3::Zero(), double yaw = 0.0) const;
  [[nodiscard]] Vec4 clip_speeds(const Vec4& speeds) const;

  [[nodiscard]] const Params& params() const { return params_; }
  [[nodiscard]] const EnergyCoefficients& energy_coefficients() const { return energy_; }

 private:
  Params params_;
  EnergyCoefficients energy_;
  RigidBodyConstants body_;
  double inv_tau_;
  double command_period_ = 1e-3;
};

/// Inertial velocity R [u v w] of a plant state [m/s].
Vec3 inertial_velocity(const PlantState& x);
/// Wrench (U1..U4) of a plant state's rotor speeds.
Vec4 plant_wrench(const VehicleParams& v, const PlantState& x);

}  // namespace quadjoule
