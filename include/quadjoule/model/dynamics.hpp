#pragma once
// The physics of docs/model.md (frames, rigid-body plant) as scalar templates, so the simulator (double) and the planner
// (automatic-differentiation scalars) share one implementation.
//
//   U1 = cT sum O_i^2,  U2 = cT l (O4^2 - O2^2),  U3 = cT l (O3^2 - O1^2),  U4 = cQ (-O1^2 + O2^2 - O3^2 + O4^2)
//   Or = O1 - O2 + O3 - O4
//   p' = q r (Iy - Iz)/Ix - Jtp/Ix q Or + U2/Ix,  q' = p r (Iz - Ix)/Iy + Jtp/Iy p Or + U3/Iy,
//   r' = p q (Ix - Iy)/Iz + U4/Iz
//   [phi' theta' psi'] = T(phi, theta) [p q r],  R = Rz(psi) Ry(theta) Rx(phi) (body -> inertial)

#include <Eigen/Core>
#include <algorithm>
#include <cmath>

#include "quadjoule/model/params.hpp"

namespace quadjoule {

/// Total thrust and body moments [N, N m, N m, N m] plus the net rotor speed Or [rad/s].
template <typename S>
struct Wrench {
  S U1, U2, U3, U4, Or;
};

template <typename S>
Wrench<S> rotor_wrench(const VehicleParams& v, const S& O1, const S& O2, const S& O3, const S& O4) {
  const S s1 = O1 * O1, s2 = O2 * O2, s3 = O3 * O3, s4 = O4 * O4;
  return {v.cT * (s1 + s2 + s3 + s4), v.cT * v.arm_length * (s4 - s2), v.cT * v.arm_length * (s3 - s1),
          v.cQ * (-s1 + s2 - s3 + s4), O1 - O2 + O3 - O4};
}

/// Inertia ratios of the body-rate equations, computed once (the plant's hot loop has no divisions).
struct RigidBodyConstants {
  double inv_mass, inv_Ix, inv_Iy, inv_Iz;
  double roll_coupling, pitch_coupling, yaw_coupling;  ///< (Iy-Iz)/Ix, (Iz-Ix)/Iy, (Ix-Iy)/Iz
  double roll_gyro, pitch_gyro;                        ///< Jtp/Ix, Jtp/Iy
  explicit RigidBodyConstants(const VehicleParams& v)
      : inv_mass(1.0 / v.mass), inv_Ix(1.0 / v.Ix), inv_Iy(1.0 / v.Iy), inv_Iz(1.0 / v.Iz),
        roll_coupling((v.Iy - v.Iz) / v.Ix), pitch_coupling((v.Iz - v.Ix) / v.Iy),
        yaw_coupling((v.Ix - v.Iy) / v.Iz), roll_gyro(v.Jtp / v.Ix), pitch_gyro(v.Jtp / v.Iy) {}
};

/// Body angular accelerations [p' q' r'] from body rates, moments and the net rotor speed.
template <typename S>
Eigen::Matrix<S, 3, 1> body_rate_derivative(const RigidBodyConstants& k, const S& p, const S& q, const S& r,
                                            const S& U2, const S& U3, const S& U4, const S& Or) {
  Eigen::Matrix<S, 3, 1> d;
  d(0) = q * r * k.roll_coupling - k.roll_gyro * q * Or + U2 * k.inv_Ix;
  d(1) = p * r * k.pitch_coupling + k.pitch_gyro * p * Or + U3 * k.inv_Iy;
  d(2) = p * q * k.yaw_coupling + U4 * k.inv_Iz;
  return d;
}

/// Euler-angle rates from body rates: [phi' theta' psi'] = T(phi, theta) [p q r].
template <typename S>
Eigen::Matrix<S, 3, 1> euler_rates(const S& sphi, const S& cphi, const S& stheta, const S& ctheta, const S& p,
                                   const S& q, const S& r) {
  const S inv_ctheta = 1.0 / ctheta;
  const S yaw_part = (sphi * q + cphi * r) * inv_ctheta;
  Eigen::Matrix<S, 3, 1> d;
  d(0) = p + yaw_part * stheta;
  d(1) = cphi * q - sphi * r;
  d(2) = yaw_part;
  return d;
}

/// The matrix T(phi, theta) of [phi' theta' psi'] = T [p q r] (euler_rates applies it without forming it);
/// the LPV attitude model's input matrix is T diag(1/Ix, 1/Iy, 1/Iz).
inline Eigen::Matrix3d euler_rate_matrix(double phi, double theta) {
  const double sp = std::sin(phi), cp = std::cos(phi), ct = std::cos(theta), tt = std::tan(theta);
  Eigen::Matrix3d T;
  T << 1.0, sp * tt, cp * tt, 0.0, cp, -sp, 0.0, sp / ct, cp / ct;
  return T;
}

/// Body -> inertial rotation R = Rz(psi) Ry(theta) Rx(phi) from the sines and cosines of the angles.
template <typename S>
Eigen::Matrix<S, 3, 3> rotation_matrix(const S& sphi, const S& cphi, const S& sth, const S& cth, const S& spsi,
                                       const S& cpsi) {
  Eigen::Matrix<S, 3, 3> R;
  R << cpsi * cth, cpsi * sth * sphi - spsi * cphi, cpsi * sth * cphi + spsi * sphi,  //
      spsi * cth, spsi * sth * sphi + cpsi * cphi, spsi * sth * cphi - cpsi * sphi,   //
      -sth, cth * sphi, cth * cphi;
  return R;
}

/// Roll and pitch [rad] that turn the body z axis of rotation_matrix onto the unit vector n at heading yaw:
/// the attitude that points a thrust along n (the planner's route guess and wind hover, the re-planner).
inline Eigen::Vector2d tilt_along(const Eigen::Vector3d& n, double yaw) {
  const double c = std::cos(yaw), s = std::sin(yaw);
  const double bx = c * n.x() + s * n.y(), by = -s * n.x() + c * n.y();
  return {std::asin(std::clamp(-by, -1.0, 1.0)), std::atan2(bx, n.z())};
}

}  // namespace quadjoule
