#pragma once
// Private: the arithmetic of the cascade's stages (controller.cpp), as functions of their inputs so each
// can be tested alone. The position loop's virtual input v (an inertial acceleration demand, gravity
// excluded) is shaped by the square-root hover law, fitted into the thrust cap and a tilt bound, and
// turned into roll and pitch references by the feedback-linearization formulas (docs/controller.md);
// the attitude loop's wrench is mixed into rotor-speed commands, with the rotor lag inverted.

#include <Eigen/Core>

#include <algorithm>
#include <cmath>

#include "quadjoule/model/params.hpp"

namespace quadjoule::cascade {

using Vec3 = Eigen::Vector3d;
using Vec4 = Eigen::Vector4d;

/// Square-root hover law: the horizontal demand, linear up to jerk_max / kh [m/s^2], grows as
/// sqrt(2 J n / kh - J^2 / kh^2) beyond, so it falls as the error closes no faster than a rate-bounded
/// tilt can follow. `kh` is the horizontal velocity gain [1/s]; nothing changes for kh <= 0.
inline void square_root_hover_law(Vec3& demand, double jerk_max, double kh) {
  const double J = jerk_max, n = demand.head<2>().norm();
  if (kh > 0.0 && n > J / kh) demand.head<2>() *= std::sqrt(2.0 * J * n / kh - J * J / (kh * kh)) / n;
}

/// Fits the demand into a collective of at most a_max [m/s^2]: the vertical demand first, the horizontal
/// scaled down to what is left. True when the horizontal demand was cut.
inline bool fit_thrust_cap(Vec3& demand, double a_max, double g) {
  demand(2) = std::min(demand(2), a_max - g);
  const double vert = demand(2) + g, h = demand.head<2>().norm();
  const double h_max = std::sqrt(std::max(a_max * a_max - vert * vert, 0.0));
  if (!(h > h_max)) return false;
  demand.head<2>() *= h_max / h;
  return true;
}

/// Scales the horizontal demand down so that the thrust's tilt stays within tilt_limit [rad].
inline void limit_tilt(Vec3& demand, double tilt_limit, double g) {
  const double h = demand.head<2>().norm(), h_max = std::tan(tilt_limit) * (demand(2) + g);
  if (h > h_max) demand.head<2>() *= h_max / h;
}

/// Roll and pitch that point the thrust along the demand at heading `yaw` (feedback linearization):
/// a = v_x / (v_z + g), b = v_y / (v_z + g), theta = atan(a c + b d), phi = atan((a d - b c) / sqrt(1 +
/// (a c + b d)^2)), c = cos yaw, d = sin yaw. Returns (phi, theta, yaw).
inline Vec3 attitude_for_demand(const Vec3& demand, double yaw, double g) {
  const double a = demand(0) / (demand(2) + g), b = demand(1) / (demand(2) + g);
  const double c = std::cos(yaw), d = std::sin(yaw);
  const double ac_bd = a * c + b * d;
  return {std::atan((a * d - b * c) / std::sqrt(1.0 + ac_bd * ac_bd)), std::atan(ac_bd), yaw};
}

/// `from` moved toward `to` by at most `step` in each component.
inline Vec3 slew_toward(const Vec3& from, const Vec3& to, double step) {
  return from + (to - from).cwiseMax(Vec3::Constant(-step)).cwiseMin(Vec3::Constant(step));
}

struct RotorCommand {
  Vec4 speed;              ///< rad/s, within the rotor bounds
  bool saturated = false;  ///< the wrench asked for a squared speed outside the bounds
};

/// The mixer inverse of `wrench` (U1..U4), bounded to the rotor range. With the lag compensated, the
/// command held over one step of `Ts` lands the lagged rotor on target + lead at the step's end:
/// O(t + Ts) = cmd + (O - cmd) e^{-Ts/tau}  =>  cmd = (target - O e^{-Ts/tau}) / (1 - e^{-Ts/tau}),
/// `lag_decay` = e^{-Ts/tau}, `lead` the plan's rotor-speed change over the step (or zero).
RotorCommand rotor_commands(const VehicleParams& v, const Vec4& wrench, bool lag_compensation, double lag_decay,
                            const Vec4& lead, const Vec4& rotor_speed);

}  // namespace quadjoule::cascade
