#include "quadjoule/plan/baselines.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <fmt/format.h>

#include "quadjoule/io/error.hpp"
#include "quadjoule/model/aero.hpp"
#include "quadjoule/model/dynamics.hpp"
#include "quadjoule/model/mixer.hpp"

namespace quadjoule {
namespace {

/// d^order/ds^order of s^i, as the factor i! / (i - order)! (0 when order > i).
double falling(int i, int order) {
  double f = 1.0;
  for (int k = 0; k < order; ++k) f *= (i - k);
  return f;
}

/// 5-point central difference of f at t with step h: the first derivative.
template <typename F>
auto central_derivative(const F& f, double t, double h) -> decltype(f(t)) {
  return decltype(f(t))((f(t - 2.0 * h) - 8.0 * f(t - h) + 8.0 * f(t + h) - f(t + 2.0 * h)) / (12.0 * h));
}

constexpr int kSnapDegree = 7;
constexpr int kSnapCoeffs = kSnapDegree + 1;
constexpr int kContinuousOrder = 4;  // position and derivatives 1..4 continuous at the waypoints
constexpr int kRestOrder = 3;        // velocity, acceleration and jerk zero at both ends

}  // namespace

int PolynomialPath::leg_of(double t) const {
  const auto it = std::upper_bound(knots.begin() + 1, knots.end(), t);
  const long leg = static_cast<long>(it - knots.begin()) - 1;
  return static_cast<int>(std::clamp<long>(leg, 0, legs() - 1));
}

Vec3 PolynomialPath::derivative(int leg, double t, int order) const {
  const double T = knots[leg + 1] - knots[leg];
  const double s = (t - knots[leg]) / T;
  const auto& c = coefficients[leg];
  Vec3 d = Vec3::Zero();
  double sp = 1.0;  // s^(i - order)
  for (int i = order; i < c.rows(); ++i) {
    d += falling(i, order) * sp * c.row(i).transpose();
    sp *= s;
  }
  return d / std::pow(T, order);
}

PolynomialPath PolynomialPath::rescaled(double new_duration) const {
  PolynomialPath out = *this;
  const double k = new_duration / duration();
  for (double& t : out.knots) t *= k;
  return out;
}

std::vector<double> allocate_leg_times(const std::vector<Vec3>& route, double mean_speed, double min_leg_time) {
  if (!(mean_speed > 0.0) || !std::isfinite(mean_speed))
    throw InputError(fmt::format("mean speed: {} m/s is not a positive number", mean_speed));
  std::vector<double> times;
  for (std::size_t k = 0; k + 1 < route.size(); ++k)
    times.push_back(std::max(min_leg_time, (route[k + 1] - route[k]).norm() / mean_speed));
  return times;
}

PolynomialPath minimum_snap(const std::vector<Vec3>& route, const std::vector<double>& leg_times, double yaw) {
  const int M = static_cast<int>(route.size()) - 1;
  if (M < 1) throw InputError("minimum snap: a route needs at least 2 points");
  if (static_cast<int>(leg_times.size()) != M)
    throw InputError(fmt::format("minimum snap: {} leg times for {} legs", leg_times.size(), M));
  for (double T : leg_times)
    if (!(T > 0.0) || !std::isfinite(T)) throw InputError(fmt::format("minimum snap: leg time {} s is not positive", T));
  // Rows are scaled by Tref^order so that derivative constraints of all orders have the size of a position.
  double Tref = 0.0;
  for (double T : leg_times) Tref += T / M;
  const int n = kSnapCoeffs * M;
  const int m = 2 * M + 2 * kRestOrder + kContinuousOrder * (M - 1);
  Eigen::MatrixXd Q = Eigen::MatrixXd::Zero(n, n), A = Eigen::MatrixXd::Zero(m, n);
  Eigen::MatrixXd b = Eigen::MatrixXd::Zero(m, 3);
  for (int k = 0; k < M; ++k) {
    // int_0^T (d^4p/dt^4)^2 dt = T^-7 int_0^1 (d^4p/ds^4)^2 ds
    const double w = std::pow(Tref / leg_times[k], 7);
    for (int i = 4; i < kSnapCoeffs; ++i)
      for (int j = 4; j < kSnapCoeffs; ++j)
        Q(kSnapCoeffs * k + i, kSnapCoeffs * k + j) = w * falling(i, 4) * falling(j, 4) / (i + j - 7);
  }
  // Row of d^order p/dt^order of leg k at s (0 or 1), scaled by Tref^order.
  auto put = [&](int row, int k, double s, int order, double sign) {
    const double scale = std::pow(Tref / leg_times[k], order);
    for (int i = order; i < kSnapCoeffs; ++i) A(row, kSnapCoeffs * k + i) += sign * scale * falling(i, order) * std::pow(s, i - order);
  };
  int row = 0;
  for (int k = 0; k < M; ++k) {
    put(row, k, 0.0, 0, 1.0);
    b.row(row++) = route[k].transpose();
    put(row, k, 1.0, 0, 1.0);
    b.row(row++) = route[k + 1].transpose();
  }
  for (int order = 1; order <= kRestOrder; ++order) {
    put(row++, 0, 0.0, order, 1.0);
    put(row++, M - 1, 1.0, order, 1.0);
  }
  for (int k = 0; k + 1 < M; ++k)
    for (int order = 1; order <= kContinuousOrder; ++order) {
      put(row, k, 1.0, order, 1.0);
      put(row, k + 1, 0.0, order, -1.0);
      ++row;
    }
  // KKT system of min c'Qc s.t. Ac = b (one solve for the three axes).
  Eigen::MatrixXd K = Eigen::MatrixXd::Zero(n + m, n + m);
  K.topLeftCorner(n, n) = 2.0 * Q;
  K.topRightCorner(n, m) = A.transpose();
  K.bottomLeftCorner(m, n) = A;
  Eigen::MatrixXd rhs = Eigen::MatrixXd::Zero(n + m, 3);
  rhs.bottomRows(m) = b;
  const Eigen::MatrixXd sol = K.fullPivLu().solve(rhs);
  PolynomialPath path;
  path.yaw = yaw;
  path.knots = {0.0};
  for (int k = 0; k < M; ++k) {
    path.knots.push_back(path.knots.back() + leg_times[k]);
    path.coefficients.emplace_back(sol.middleRows(kSnapCoeffs * k, kSnapCoeffs));
  }
  return path;
}

PolynomialPath trapezoid_path(const std::vector<Vec3>& route, double cruise_speed, double acceleration, double yaw) {
  if (route.size() < 2) throw InputError("trapezoid: a route needs at least 2 points");
  if (!(cruise_speed > 0.0) || !std::isfinite(cruise_speed))
    throw InputError(fmt::format("trapezoid: cruise speed {} m/s is not positive", cruise_speed));
  if (!(acceleration > 0.0) || !std::isfinite(acceleration))
    throw InputError(fmt::format("trapezoid: acceleration {} m/s^2 is not positive", acceleration));
  PolynomialPath path;
  path.yaw = yaw;
  path.knots = {0.0};
  // One straight segment p0 + u (d0 + v0 T s + a T^2 s^2 / 2) over s in [0, 1].
  auto segment = [&](const Vec3& p0, const Vec3& u, double d0, double v0, double a, double T) {
    Eigen::Matrix<double, Eigen::Dynamic, 3> c(3, 3);
    c.row(0) = (p0 + d0 * u).transpose();
    c.row(1) = (v0 * T * u).transpose();
    c.row(2) = (0.5 * a * T * T * u).transpose();
    path.coefficients.push_back(c);
    path.knots.push_back(path.knots.back() + T);
  };
  for (std::size_t k = 0; k + 1 < route.size(); ++k) {
    const Vec3 delta = route[k + 1] - route[k];
    const double d = delta.norm();
    if (d < 1e-9) continue;
    const Vec3 u = delta / d;
    const double v = std::min(cruise_speed, std::sqrt(acceleration * d));  // a triangle when the leg is short
    const double ta = v / acceleration, da = 0.5 * v * ta, tc = (d - 2.0 * da) / v;
    segment(route[k], u, 0.0, 0.0, acceleration, ta);
    if (tc > 1e-9) segment(route[k], u, da, v, 0.0, tc);
    segment(route[k], u, d - da, v, -acceleration, ta);
  }
  if (path.coefficients.empty()) throw InputError("trapezoid: the route has no length");
  return path;
}

FlatTrajectory::FlatTrajectory(const Params& params, PolynomialPath path, const Vec3& wind)
    : params_(params), body_(params.vehicle), energy_(params.energy_coefficients()), path_(std::move(path)), wind_(wind),
      step_(1e-3) {
  if (path_.legs() == 0 || !(path_.duration() > 0.0)) throw InputError("flat trajectory: an empty path");
  // A step well inside the shortest leg keeps the stencil on one polynomial's smooth continuation.
  for (int k = 0; k < path_.legs(); ++k) step_ = std::min(step_, 0.05 * (path_.knots[k + 1] - path_.knots[k]));
}

FlatTrajectory::Attitude FlatTrajectory::attitude(int leg, double t) const {
  return thrust_attitude(path_.derivative(leg, t, 1), path_.derivative(leg, t, 2));
}

FlatTrajectory::Attitude FlatTrajectory::thrust_attitude(const Vec3& v, const Vec3& a) const {
  const VehicleParams& veh = params_.vehicle;
  Vec3 thrust = veh.mass * (a + Vec3(0.0, 0.0, veh.gravity));
  if (!params_.aero.none()) thrust -= aero_force(params_.aero, v, wind_);
  const double U1 = thrust.norm();
  const Vec3 zb = thrust / U1;
  // z_b = Rz(psi) Ry(theta) Rx(phi) e_z; rotated back by the yaw it is (s_theta c_phi, -s_phi, c_theta c_phi).
  const double cy = std::cos(path_.yaw), sy = std::sin(path_.yaw);
  const double zx = cy * zb(0) + sy * zb(1), zy = -sy * zb(0) + cy * zb(1);
  return {Vec3(std::asin(std::clamp(-zy, -1.0, 1.0)), std::atan2(zx, zb(2)), path_.yaw), U1};
}

Vec3 FlatTrajectory::body_rates(int leg, double t) const {
  const Vec3 eta = attitude(leg, t).euler;
  const Vec3 deta = central_derivative([&](double s) { return Vec3(attitude(leg, s).euler); }, t, step_);
  // [p q r] = T(phi, theta)^-1 [phi' theta' psi'] (ZYX Euler angles).
  const double sp = std::sin(eta(0)), cp = std::cos(eta(0)), st = std::sin(eta(1)), ct = std::cos(eta(1));
  return {deta(0) - st * deta(2), cp * deta(1) + sp * ct * deta(2), -sp * deta(1) + cp * ct * deta(2)};
}

OcpState FlatTrajectory::flat_state(int leg, double t, Vec4* wrench) const {
  const VehicleParams& veh = params_.vehicle;
  const RigidBodyConstants& k = body_;
  const Attitude att = attitude(leg, t);
  const Vec3 w = body_rates(leg, t);
  const Vec3 dw = central_derivative([&](double s) { return Vec3(body_rates(leg, s)); }, t, step_);
  // The body-rate equations solved for the moments; the gyroscopic term needs the rotor speeds, which need
  // the moments: a fixed point, converged in a few passes (Jtp Or is a 1e-3 correction).
  Vec4 U(att.thrust, 0.0, 0.0, 0.0), O = Vec4::Zero();
  double Or = 0.0;
  for (int pass = 0; pass < 4; ++pass) {
    U(1) = veh.Ix * (dw(0) - w(1) * w(2) * k.roll_coupling + k.roll_gyro * w(1) * Or);
    U(2) = veh.Iy * (dw(1) - w(0) * w(2) * k.pitch_coupling - k.pitch_gyro * w(0) * Or);
    U(3) = veh.Iz * (dw(2) - w(0) * w(1) * k.yaw_coupling);
    O = unmix(veh, U).cwiseMax(0.0).cwiseSqrt();  // a wrench no rotor can make shows as a rotor at 0
    Or = O(0) - O(1) + O(2) - O(3);
  }
  if (wrench) *wrench = U;
  OcpState x;
  x.segment<3>(os::x) = path_.derivative(leg, t, 0);
  x.segment<3>(os::vx) = path_.derivative(leg, t, 1);
  x.segment<3>(os::phi) = att.euler;
  x.segment<3>(os::p) = w;
  x.segment<4>(os::O1) = O;
  return x;
}

TrajectorySample FlatTrajectory::sample(double t) const {
  TrajectorySample s;
  s.t = t;
  if (t >= duration()) {
    // The final hover: at rest at the end point, level (or leaning into the steady wind).
    const Attitude hover = thrust_attitude(Vec3::Zero(), Vec3::Zero());
    s.state.setZero();
    s.state.segment<3>(os::x) = path_.derivative(path_.legs() - 1, duration(), 0);
    s.state.segment<3>(os::phi) = hover.euler;
    s.wrench = Vec4(hover.thrust, 0.0, 0.0, 0.0);
    s.state.segment<4>(os::O1) = unmix(params_.vehicle, s.wrench).cwiseMax(0.0).cwiseSqrt();
    s.control.setZero();
    s.acceleration.setZero();
    s.jerk.setZero();
  } else {
    const double tc = std::max(t, 0.0);
    const int leg = path_.leg_of(tc);
    Vec4 W;
    s.state = flat_state(leg, tc, &W);
    s.wrench = W;
    s.control = central_derivative([&](double u) { return Vec4(flat_state(leg, u, nullptr).segment<4>(os::O1)); }, tc, step_);
    s.acceleration = path_.derivative(leg, tc, 2);
    s.jerk = path_.derivative(leg, tc, 3);
  }
  s.power = 0.0;
  for (int i = 0; i < 4; ++i) s.power += motor_power(energy_, s.state(os::O1 + i), s.control(i));
  return s;
}

double tilt_deg(const OcpState& x) {
  return std::acos(std::clamp(std::cos(x(os::phi)) * std::cos(x(os::theta)), -1.0, 1.0)) * 180.0 / M_PI;
}

ReferenceStats reference_stats(const ReferenceTrajectory& reference, const Params& params, const Mission& mission,
                               double dt, double path_tolerance) {
  ReferenceStats st;
  st.duration = reference.duration();
  st.min_rotor_speed = 1e300;
  const VehicleParams& veh = params.vehicle;
  const int n = std::max(2, static_cast<int>(std::ceil(st.duration / dt)));
  const double h = st.duration / n;
  double worst = 0.0;  // deepest intrusion into a mission constraint [m]
  auto intrude = [&](double depth, double t, const std::string& what) {
    if (depth > std::max(worst, path_tolerance)) {
      worst = depth;
      st.path_violation = fmt::format("{} by {:.2f} m at t = {:.2f} s", what, depth, t);
    }
  };
  double last_power = 0.0;
  Vec4 last_speed = Vec4::Zero();
  for (int i = 0; i <= n; ++i) {
    const double t = std::min(i * h, st.duration - 1e-12);
    const TrajectorySample s = reference.sample(t);
    const OcpState& x = s.state;
    st.energy += (i == 0 ? 0.0 : 0.5 * h * (s.power + last_power));
    last_power = s.power;
    st.peak_tilt_deg = std::max(st.peak_tilt_deg, tilt_deg(x));
    st.peak_speed = std::max(st.peak_speed, x.segment<3>(os::vx).norm());
    bool broken = false;
    for (int r = 0; r < 4; ++r) {
      // A step in the rotor speeds between samples (the trapezoid's attitude steps at its switch points)
      // counts as the acceleration it asks for over the sample interval.
      const double O = x(os::O1 + r), jump = i > 0 ? std::abs(O - last_speed(r)) / h : 0.0;
      const double alpha = std::max(std::abs(s.control(r)), jump > 2.0 * params.actuator.accel_max ? jump : 0.0);
      st.peak_rotor_speed = std::max(st.peak_rotor_speed, O);
      st.min_rotor_speed = std::min(st.min_rotor_speed, O);
      st.peak_rotor_accel = std::max(st.peak_rotor_accel, alpha);
      broken = broken || O < veh.rotor_speed_min - 1e-6 || O > veh.rotor_speed_max + 1e-6 || alpha > params.actuator.accel_max + 1e-6;
    }
    if (broken && i > 0) st.rotor_violation_time += h;
    last_speed = x.segment<4>(os::O1);
    const Vec3 p = x.segment<3>(os::x);
    intrude(mission.z_min - p(2), t, fmt::format("goes below the floor z = {:g} m", mission.z_min));
    if (mission.geofence) {
      const Vec3 below = mission.geofence->min - p, above = p - mission.geofence->max;
      intrude(std::max(below.maxCoeff(), above.maxCoeff()), t, "leaves the geofence");
    }
    for (std::size_t k = 0; k < mission.spheres.size(); ++k)
      intrude(mission.spheres[k].radius - (p - mission.spheres[k].center).norm(), t, fmt::format("enters sphere {}", k + 1));
    for (std::size_t k = 0; k < mission.cylinders.size(); ++k) {
      const auto& c = mission.cylinders[k];
      intrude(c.radius - std::hypot(p(0) - c.x, p(1) - c.y), t, fmt::format("enters cylinder {}", k + 1));
    }
  }
  return st;
}

}  // namespace quadjoule
