#pragma once
// The aerodynamic force (docs/model.md, aerodynamics and wind), as a scalar template so that the planner (AD scalars) and the
// simulator (double) share one definition:
//   F_aero = -D (v - w) - c |v - w| (v - w)   [N, inertial frame],  D = diag(Dx, Dy, Dz)
// with v the inertial velocity and w the air's velocity (wind).

#include <Eigen/Core>
#include <cmath>

#include "quadjoule/model/params.hpp"

namespace quadjoule {

/// F_aero for relative air velocity components (ax, ay, az) = v - w; writes F[0..2].
template <typename S>
void aero_force(const AeroParams& a, const S& ax, const S& ay, const S& az, S* F) {
  using std::sqrt;
  if (a.quadratic_drag != 0.0) {
    // |v - w| with a floor inside the root: the force stays twice differentiable at rest (the floor's
    // effect, c 1e-6 |v - w|, is below 1e-7 N at any speed).
    const S speed = sqrt(ax * ax + ay * ay + az * az + 1e-12);
    const S k = a.quadratic_drag * speed;
    F[0] = -(a.linear_drag[0] + k) * ax;
    F[1] = -(a.linear_drag[1] + k) * ay;
    F[2] = -(a.linear_drag[2] + k) * az;
  } else {
    F[0] = -a.linear_drag[0] * ax;
    F[1] = -a.linear_drag[1] * ay;
    F[2] = -a.linear_drag[2] * az;
  }
}

inline Eigen::Vector3d aero_force(const AeroParams& a, const Eigen::Vector3d& velocity, const Eigen::Vector3d& wind) {
  const Eigen::Vector3d rel = velocity - wind;
  Eigen::Vector3d F;
  aero_force(a, rel(0), rel(1), rel(2), F.data());
  return F;
}

}  // namespace quadjoule
