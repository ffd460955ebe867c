#pragma once
// The rotor mixer (docs/model.md, rotor numbering and the mixer): U = M (O1^2, O2^2, O3^2, O4^2) and its exact inverse.

#include <Eigen/Core>

#include "quadjoule/model/params.hpp"

namespace quadjoule {

using Vec4 = Eigen::Matrix<double, 4, 1>;

/// Squared rotor speeds [rad^2/s^2] -> (U1 [N], U2, U3, U4 [N m]).
inline Vec4 mix(const VehicleParams& v, const Vec4& speed_sq) {
  const double tl = v.cT * v.arm_length;
  return {v.cT * speed_sq.sum(), tl * (speed_sq(3) - speed_sq(1)), tl * (speed_sq(2) - speed_sq(0)),
          v.cQ * (-speed_sq(0) + speed_sq(1) - speed_sq(2) + speed_sq(3))};
}

/// The mixer inverse as the MPC's rotor-speed constraints use it: O^2 = thrust_gain U1 + moments (U2, U3, U4).
/// The same map as unmix (tests/test_model.cpp checks that they agree).
struct MixerInverse {
  double thrust_gain;                    ///< 1 / (4 cT)
  Eigen::Matrix<double, 4, 3> moments;   ///< d O_i^2 / d (U2, U3, U4)
};
inline MixerInverse mixer_inverse(const VehicleParams& v) {
  const double a = 1.0 / (4.0 * v.cT), b = 1.0 / (2.0 * v.cT * v.arm_length), c = 1.0 / (4.0 * v.cQ);
  return {a, (Eigen::Matrix<double, 4, 3>() << 0, -b, -c, -b, 0, c, 0, b, -c, b, 0, c).finished()};
}

/// (U1, U2, U3, U4) -> squared rotor speeds. The result may be negative for a wrench no rotor can make.
inline Vec4 unmix(const VehicleParams& v, const Vec4& U) {
  const double a = U(0) / (4.0 * v.cT);
  const double b = 1.0 / (2.0 * v.cT * v.arm_length);
  const double c = U(3) / (4.0 * v.cQ);
  return {a - b * U(2) - c, a - b * U(1) + c, a + b * U(2) - c, a + b * U(1) + c};
}

}  // namespace quadjoule
