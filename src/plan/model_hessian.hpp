#pragma once
// Private: the Hessian of one collocation point's Lagrangian term, written out by hand.
//
//   psi(z) = w L(x, u) - sum_r mu_r f_r(x, u)        (z = [x u], 20 variables; OcpModel's f and L)
//
// Nested forward AD of psi over its 17 nonlinear variables was a quarter of the planner's time
// (docs/planner.md, "where the time goes"); the terms below are the same derivatives in closed form, and
// tests/test_plan.cpp checks them against nested AD to round-off at random points on both models.
//
// The terms of psi with a nonzero Hessian, with s = cT/m sum O_i^2 and g(phi, theta, psi) = R e_z:
//   cost        w sum_i (c2 O_i^2 + c3 O_i^3 + c4 O_i^4 + c5 alpha_i^2) + w k r^2   (k: yaw_rate_weight)
//   thrust      -s G,  G = mu_v . g                                    (angles, rotor speeds)
//   drag        (c/m) |a| (mu_v . a),  a = v - w_air                   (velocities; linear drag is linear)
//   kinematics  -[mu_phi (p + Y tan theta) + mu_theta Z + mu_psi Y sec theta],
//               Y = sin phi q + cos phi r,  Z = cos phi q - sin phi r
//   body rates  -[mu_p (kr q r - gr q Or + U2/Ix) + mu_q (kp p r + gp p Or + U3/Iy) + mu_r (ky p q + U4/Iz)]

#include <Eigen/Core>
#include <cmath>

#include "quadjoule/plan/ocp_model.hpp"

namespace quadjoule::detail {

using PointGradient = Eigen::Matrix<double, kOcpVars, 1>;
using PointHessian = Eigen::Matrix<double, kOcpVars, kOcpVars>;

/// The gradient and Hessian of psi by nested forward AD over all 20 variables (collocation_nlp.cpp): how
/// the model's sparsity pattern is found, and the reference the closed form below is tested against. Terms
/// with mu_r = 0 are left out.
void nested_ad_second_order(const OcpModel& model, const double* z, double w, const double* mu, PointGradient& grad,
                            PointHessian& hess);

/// Accumulates symmetric entries of one point's Hessian; the terms below add into it in a fixed order.
struct HessianSum {
  PointHessian& H;
  void add(int a, int b, double v) {
    H(a, b) += v;
    if (a != b) H(b, a) += v;
  }
};

/// Sines and cosines of the Euler angles at z, shared by the thrust and kinematics terms.
struct EulerTrig {
  double sf, cf, st, ct, sp, cp;
  explicit EulerTrig(const double* z)
      : sf(std::sin(z[os::phi])), cf(std::cos(z[os::phi])), st(std::sin(z[os::theta])), ct(std::cos(z[os::theta])),
        sp(std::sin(z[os::psi])), cp(std::cos(z[os::psi])) {}
};

/// The cost: w sum_i (c2 O_i^2 + ... + c5 alpha_i^2) + w k r^2.
inline void cost_hessian(const OcpModel& m, const double* z, double w, HessianSum& h) {
  const auto& c = m.energy.c;
  const double* O = z + os::O1;
  for (int i = 0; i < 4; ++i) {
    h.add(os::O1 + i, os::O1 + i, w * (2.0 * c[2] + O[i] * (6.0 * c[3] + 12.0 * c[4] * O[i])));
    h.add(kOcpStates + i, kOcpStates + i, w * 2.0 * c[5]);
  }
  if (m.yaw_rate_weight != 0.0) h.add(os::r, os::r, w * 2.0 * m.yaw_rate_weight);
}

/// Thrust: -s G(phi, theta, psi), s = cT/m sum O_i^2, G = mu_v . R e_z.
inline void thrust_hessian(const OcpModel& m, const double* z, const double* mu, const EulerTrig& t, HessianSum& h) {
  const double sf = t.sf, cf = t.cf, st = t.st, ct = t.ct, sp = t.sp, cp = t.cp;
  const VehicleParams& veh = m.vehicle;
  const RigidBodyConstants& k = m.body;
  const double* O = z + os::O1;
  const double ks = veh.cT * k.inv_mass;  // s = ks sum O_i^2
  const double s = ks * (O[0] * O[0] + O[1] * O[1] + O[2] * O[2] + O[3] * O[3]);
  const double m1 = mu[os::vx], m2 = mu[os::vy], m3 = mu[os::vz];
  const double g1 = cp * st * cf + sp * sf, g2 = sp * st * cf - cp * sf, g3 = ct * cf;
  const double G = m1 * g1 + m2 * g2 + m3 * g3;
  // First derivatives of g by (phi, theta, psi).
  const double g1f = -cp * st * sf + sp * cf, g1t = cp * ct * cf, g1p = -g2;
  const double g2f = -sp * st * sf - cp * cf, g2t = sp * ct * cf, g2p = g1;
  const double g3f = -ct * sf, g3t = -st * cf;
  const double Gf = m1 * g1f + m2 * g2f + m3 * g3f, Gt = m1 * g1t + m2 * g2t + m3 * g3t, Gp = m1 * g1p + m2 * g2p;
  // Second derivatives.
  const double Gff = -m1 * g1 - m2 * g2 - m3 * g3;
  const double Gtt = -m1 * cp * st * cf - m2 * sp * st * cf - m3 * ct * cf;
  const double Gpp = -m1 * g1 - m2 * g2;
  const double Gft = -m1 * cp * ct * sf - m2 * sp * ct * sf + m3 * st * sf;
  const double Gfp = -m1 * g2f + m2 * g1f;
  const double Gtp = -m1 * sp * ct * cf + m2 * cp * ct * cf;
  h.add(os::phi, os::phi, -s * Gff);
  h.add(os::theta, os::theta, -s * Gtt);
  h.add(os::psi, os::psi, -s * Gpp);
  h.add(os::theta, os::phi, -s * Gft);
  h.add(os::psi, os::phi, -s * Gfp);
  h.add(os::psi, os::theta, -s * Gtp);
  for (int i = 0; i < 4; ++i) {
    const double ds = 2.0 * ks * O[i];
    h.add(os::O1 + i, os::phi, -Gf * ds);
    h.add(os::O1 + i, os::theta, -Gt * ds);
    h.add(os::O1 + i, os::psi, -Gp * ds);
    h.add(os::O1 + i, os::O1 + i, -G * 2.0 * ks);
  }
}

/// Quadratic drag: (c/m) n (mu_v . a), n = sqrt(a . a + 1e-12) as in aero_force, a = v - w_air.
inline void drag_hessian(const OcpModel& m, const double* z, const double* mu, HessianSum& h) {
  if (!(m.has_aero && m.aero.quadratic_drag != 0.0)) return;
  const double a[3] = {z[os::vx] - m.wind(0), z[os::vy] - m.wind(1), z[os::vz] - m.wind(2)};
  const double mv[3] = {mu[os::vx], mu[os::vy], mu[os::vz]};
  const double n = std::sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2] + 1e-12);
  const double kd = m.aero.quadratic_drag * m.body.inv_mass;
  const double ma = mv[0] * a[0] + mv[1] * a[1] + mv[2] * a[2];
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j <= i; ++j) {
      const double v = (a[i] * mv[j] + mv[i] * a[j]) / n + ma * ((i == j ? 1.0 / n : 0.0) - a[i] * a[j] / (n * n * n));
      h.add(os::vx + i, os::vx + j, kd * v);
    }
}

/// Euler kinematics: -[mu_phi (p + Y tan theta) + mu_theta Z + mu_psi Y sec theta].
inline void kinematics_hessian(const double* z, const double* mu, const EulerTrig& t, HessianSum& h) {
  const double sf = t.sf, cf = t.cf, st = t.st, ct = t.ct;
  const double p6 = mu[os::phi], p7 = mu[os::theta], p8 = mu[os::psi];
  const double q = z[os::q], r = z[os::r];
  const double Y = sf * q + cf * r, Z = cf * q - sf * r;
  const double sec = 1.0 / ct, tn = st * sec;
  const double dtan = sec * sec, d2tan = 2.0 * sec * sec * tn;
  const double dsec = sec * tn, d2sec = sec * tn * tn + sec * sec * sec;
  h.add(os::phi, os::phi, -(-p6 * Y * tn - p7 * Z - p8 * Y * sec));
  h.add(os::theta, os::phi, -(p6 * Z * dtan + p8 * Z * dsec));
  h.add(os::theta, os::theta, -(p6 * Y * d2tan + p8 * Y * d2sec));
  h.add(os::q, os::phi, -(p6 * cf * tn - p7 * sf + p8 * cf * sec));
  h.add(os::r, os::phi, -(-p6 * sf * tn - p7 * cf - p8 * sf * sec));
  h.add(os::q, os::theta, -(p6 * sf * dtan + p8 * sf * dsec));
  h.add(os::r, os::theta, -(p6 * cf * dtan + p8 * cf * dsec));
}

/// Body rates: -[mu_p (kr q r - gr q Or + U2/Ix) + mu_q (kp p r + gp p Or + U3/Iy) + mu_r (ky p q + U4/Iz)].
inline void body_rate_hessian(const OcpModel& m, const double* mu, HessianSum& h) {
  const VehicleParams& veh = m.vehicle;
  const RigidBodyConstants& k = m.body;
  const double p9 = mu[os::p], p10 = mu[os::q], p11 = mu[os::r];
  h.add(os::r, os::q, -p9 * k.roll_coupling);
  h.add(os::r, os::p, -p10 * k.pitch_coupling);
  h.add(os::q, os::p, -p11 * k.yaw_coupling);
  const double sigma[4] = {1.0, -1.0, 1.0, -1.0};  // dOr/dO_i
  const double roll[4] = {0.0, -1.0, 0.0, 1.0};    // U2 / (cT l) = O4^2 - O2^2
  const double pitch[4] = {-1.0, 0.0, 1.0, 0.0};   // U3 / (cT l) = O3^2 - O1^2
  const double yaw[4] = {-1.0, 1.0, -1.0, 1.0};    // U4 / cQ
  const double kl = veh.cT * veh.arm_length;
  for (int i = 0; i < 4; ++i) {
    h.add(os::O1 + i, os::q, p9 * k.roll_gyro * sigma[i]);
    h.add(os::O1 + i, os::p, -p10 * k.pitch_gyro * sigma[i]);
    h.add(os::O1 + i, os::O1 + i,
          -2.0 * (p9 * k.inv_Ix * kl * roll[i] + p10 * k.inv_Iy * kl * pitch[i] + p11 * k.inv_Iz * veh.cQ * yaw[i]));
  }
}

/// H = d^2 psi / dz^2 at z (full symmetric matrix; entries outside the model's pattern are zero).
inline void lagrangian_hessian(const OcpModel& m, const double* z, double w, const double* mu, PointHessian& H) {
  H.setZero();
  HessianSum h{H};
  const EulerTrig trig(z);
  cost_hessian(m, z, w, h);
  thrust_hessian(m, z, mu, trig, h);
  drag_hessian(m, z, mu, h);
  kinematics_hessian(z, mu, trig, h);
  body_rate_hessian(m, mu, h);
}

}  // namespace quadjoule::detail
