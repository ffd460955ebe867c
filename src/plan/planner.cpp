// hp-adaptive LGR planner: solve on a mesh, estimate the error in each interval, raise the degree where
// the solution is smooth or split the interval where it is not, warm-start the next solve from the last
// solution (Patterson, Hager & Rao's ph method as used by GPOPS-II). docs/planner.md has the details.
#include "quadjoule/plan/planner.hpp"

#include <IpIpoptApplication.hpp>
#include <IpSolveStatistics.hpp>
#if defined(__GLIBC__)
#include <malloc.h>
#endif
#include <Eigen/LU>
#include <fmt/format.h>

#include <chrono>
#include <cmath>
#include <functional>
#include <limits>
#include <mutex>
#include <numbers>
#include <optional>
#include <tuple>

#include "collocation_nlp.hpp"
#include "quadjoule/io/error.hpp"
#include "quadjoule/model/aero.hpp"
#include "quadjoule/model/dynamics.hpp"

namespace quadjoule {

const char* to_string(PlanStatus s) {
  switch (s) {
    case PlanStatus::Solved: return "solved";
    case PlanStatus::MeshToleranceNotMet: return "mesh_tolerance_not_met";
    case PlanStatus::Infeasible: return "infeasible";
    case PlanStatus::IterationLimit: return "iteration_limit";
    case PlanStatus::SolverFailed: return "solver_failed";
    case PlanStatus::Interrupted: return "interrupted";
  }
  return "unknown";
}

namespace {

using detail::CollocationNlp;
using detail::IntervalLayout;
using detail::Layout;
using detail::Mesh;
using detail::MeshInterval;
using detail::ProblemBounds;
using detail::RuleCache;

constexpr double kInf = 2e19;
using Guess = std::function<void(int phase, double t_in_phase, double* z20)>;

std::array<double, kOcpStates> hover_state(const Vec3& position, double yaw, double hover_speed) {
  std::array<double, kOcpStates> x{};
  for (int i = 0; i < 3; ++i) x[os::x + i] = position(i);
  x[os::psi] = yaw;
  for (int i = 0; i < 4; ++i) x[os::O1 + i] = hover_speed;
  return x;
}

// Checks the mission before any solve; a failure is Infeasible with a reason, or InputError for bounds
// that make no sense.
std::string precheck(const Params& params, const Mission& m) {
  const auto finite = [](const Vec3& v) { return v.allFinite(); };
  if (!finite(m.start) || !finite(m.goal)) throw InputError("mission: start and goal must be finite");
  if (!(m.tf_min > 0.0) || !(m.tf_max > m.tf_min))
    throw InputError(fmt::format("mission: need 0 < tf_min < tf_max (got {}, {})", m.tf_min, m.tf_max));
  if (m.final_time && !(*m.final_time > 0.0))
    throw InputError(fmt::format("mission: final_time {} must be > 0", *m.final_time));
  const PlanBounds& b = m.bounds;
  if (!(b.rotor_margin >= 0.0 && b.rotor_margin < 0.5)) throw InputError(fmt::format("mission: bounds.rotor_margin {} must be in [0, 0.5)", b.rotor_margin));
  if (!(b.accel_fraction > 0.0 && b.accel_fraction <= 1.0)) throw InputError(fmt::format("mission: bounds.accel_fraction {} must be in (0, 1]", b.accel_fraction));
  if (!(b.angle_max_deg > 0.0 && b.angle_max_deg < 89.0)) throw InputError(fmt::format("mission: bounds.angle_max_deg {} must be in (0, 89)", b.angle_max_deg));
  const double lo = (1.0 + b.rotor_margin) * params.vehicle.rotor_speed_min;
  const double hi = (1.0 - b.rotor_margin) * params.vehicle.rotor_speed_max;
  const double h = params.hover_speed();
  if (!(h > lo && h < hi)) return fmt::format("hover speed {:.1f} rad/s is outside the planner's rotor-speed range [{:.1f}, {:.1f}]", h, lo, hi);
  std::vector<std::pair<std::string, Vec3>> points = {{"start", m.start}, {"goal", m.goal}};
  for (std::size_t i = 0; i < m.waypoints.size(); ++i) points.emplace_back(fmt::format("waypoint {}", i + 1), m.waypoints[i]);
  for (const auto& [name, p] : points) {
    if (p.z() < m.z_min - 1e-12) return fmt::format("{} ({:g}, {:g}, {:g}) m is below the altitude floor z_min = {:g} m", name, p.x(), p.y(), p.z(), m.z_min);
    if (m.geofence && ((p.array() < m.geofence->min.array()).any() || (p.array() > m.geofence->max.array()).any()))
      return fmt::format("{} ({:g}, {:g}, {:g}) m is outside the geofence", name, p.x(), p.y(), p.z());
    for (std::size_t s = 0; s < m.spheres.size(); ++s)
      if ((p - m.spheres[s].center).norm() <= m.spheres[s].radius)
        return fmt::format("{} ({:g}, {:g}, {:g}) m is inside sphere obstacle {}", name, p.x(), p.y(), p.z(), s + 1);
    for (std::size_t c = 0; c < m.cylinders.size(); ++c)
      if (std::hypot(p.x() - m.cylinders[c].x, p.y() - m.cylinders[c].y) <= m.cylinders[c].radius)
        return fmt::format("{} ({:g}, {:g}, {:g}) m is inside cylinder obstacle {}", name, p.x(), p.y(), p.z(), c + 1);
  }
  if (m.final_time && (*m.final_time < m.tf_min || *m.final_time > m.tf_max))
    return fmt::format("final_time {:g} s is outside [tf_min, tf_max] = [{:g}, {:g}] s", *m.final_time, m.tf_min, m.tf_max);
  // A leg of (almost) no length makes a phase of zero duration, which the collocation cannot solve well
  // (measured: 112 s, then a failure); the same point twice in a row is a mistake in the mission. (Start
  // and goal alone may coincide: that is station keeping.)
  const std::vector<Vec3> route = m.route();
  for (std::size_t i = 0; route.size() > 2 && i + 1 < route.size(); ++i)
    if ((route[i + 1] - route[i]).norm() < 1e-2)
      return fmt::format("{} repeats the point before it ({:.3g} m apart): remove it",
                         i + 1 == route.size() - 1 ? std::string("the goal") : fmt::format("waypoint {}", i + 1),
                         (route[i + 1] - route[i]).norm());
  return {};
}

/// The speed bound in force: the smaller of the vehicle's and the mission's; infinity for none.
double effective_speed_max(const Params& params, const Mission& m) {
  double v = params.vehicle.speed_max > 0.0 ? params.vehicle.speed_max : std::numeric_limits<double>::infinity();
  if (m.bounds.speed_max) v = std::min(v, *m.bounds.speed_max);
  return v;
}

/// Total inertial force [N] the rotors must produce in level flight at velocity `v` in the mission's wind.
double level_thrust(const Params& params, const Vec3& v, const Vec3& wind) {
  const Vec3 drag = aero_force(params.aero, v, wind);
  return (Vec3(0.0, 0.0, params.vehicle.mass * params.vehicle.gravity) - drag).norm();
}

/// Least energy per metre of steady level flight (SPEC section 2b), searched over speed up to the bound:
/// the cruise speed the initial guess flies. Without drag it is the bound (or 15 m/s with none).
double cruise_speed(const Params& params, double speed_max) {
  const double vmax = std::isfinite(speed_max) ? speed_max : 40.0;
  if (params.aero.none()) return std::isfinite(speed_max) ? speed_max : 15.0;
  const EnergyCoefficients k = params.energy_coefficients();
  double best_v = vmax, best = std::numeric_limits<double>::infinity();
  for (double v = 0.5; v <= vmax + 1e-9; v += 0.25) {
    const double omega = params.rotor_speed_for(level_thrust(params, Vec3(v, 0.0, 0.0), Vec3::Zero()));
    const double per_metre = 4.0 * motor_power(k, omega, 0.0) / v;
    if (per_metre < best) {
      best = per_metre;
      best_v = v;
    }
  }
  return best_v;
}

ProblemBounds make_bounds(const Params& params, const Mission& m, double tf_guess, double speed_max) {
  ProblemBounds b;
  const PlanBounds& pb = m.bounds;
  const double angle = pb.angle_max_deg * std::numbers::pi / 180.0;
  for (int c = 0; c < kOcpVars; ++c) {
    b.lower[c] = -kInf;
    b.upper[c] = kInf;
  }
  b.lower[os::z] = m.z_min;
  if (m.geofence)
    for (int i = 0; i < 3; ++i) {
      b.lower[os::x + i] = std::max(b.lower[os::x + i], m.geofence->min(i));
      b.upper[os::x + i] = m.geofence->max(i);
    }
  if (std::isfinite(speed_max))
    for (int i = 0; i < 3; ++i) {  // implied by the speed bound; as simple bounds they help IPOPT
      b.lower[os::vx + i] = -speed_max;
      b.upper[os::vx + i] = speed_max;
    }
  b.lower[os::phi] = b.lower[os::theta] = -angle;
  b.upper[os::phi] = b.upper[os::theta] = angle;
  if (pb.yaw_deviation_deg) {
    const double dev = *pb.yaw_deviation_deg * std::numbers::pi / 180.0;
    b.lower[os::psi] = std::min(m.start_yaw, m.goal_yaw) - dev;
    b.upper[os::psi] = std::max(m.start_yaw, m.goal_yaw) + dev;
  }
  for (int i = 0; i < 4; ++i) {
    b.lower[os::O1 + i] = (1.0 + pb.rotor_margin) * params.vehicle.rotor_speed_min;
    b.upper[os::O1 + i] = (1.0 - pb.rotor_margin) * params.vehicle.rotor_speed_max;
    b.lower[kOcpStates + i] = -pb.accel_fraction * params.actuator.accel_max;
    b.upper[kOcpStates + i] = pb.accel_fraction * params.actuator.accel_max;
  }
  const double h = params.hover_speed();
  b.start = hover_state(m.start, m.start_yaw, h);
  b.goal = hover_state(m.goal, m.goal_yaw, h);
  if (!params.aero.none() && m.wind.norm() > 0.0) {
    // In a steady wind the goal's hover is not level: the thrust leans into the drag the wind puts on the
    // vehicle at rest, and the rotors carry the larger thrust (equal speeds, no moment). The start stays
    // the level hover the simulated flights begin from.
    const Vec3 thrust = params.vehicle.mass * Vec3(0.0, 0.0, params.vehicle.gravity) - aero_force(params.aero, Vec3::Zero(), m.wind);
    const Eigen::Vector2d tilt = tilt_along(thrust.normalized(), m.goal_yaw);
    b.goal[os::phi] = tilt(0);
    b.goal[os::theta] = tilt(1);
    const double omega = params.rotor_speed_for(thrust.norm());
    for (int i = 0; i < 4; ++i) b.goal[os::O1 + i] = omega;
  }
  b.waypoints = m.waypoints;
  // Scales: positions by the largest leg component (a 1 km route is not scaled like a 30 m hop), speeds
  // by the mean speed of the guess.
  const std::vector<Vec3> pts = m.route();
  double extent = 1.0, path = 0.0;
  for (std::size_t i = 0; i + 1 < pts.size(); ++i) {
    extent = std::max(extent, (pts[i + 1] - pts[i]).cwiseAbs().maxCoeff());
    path += (pts[i + 1] - pts[i]).norm();
  }
  const double speed = std::max(1.0, 2.0 * path / tf_guess);
  const double accel = pb.accel_fraction * params.actuator.accel_max;
  const double scales[kOcpVars] = {extent, extent, extent, speed, speed, speed, 1, 1, 1, 5, 5, 5,
                                   h, h, h, h, accel, accel, accel, accel};
  std::copy(std::begin(scales), std::end(scales), b.scale.begin());
  b.path = detail::path_constraints(m, speed_max, extent);
  const int phases = m.phases();
  if (m.final_time) {
    b.total_lower = b.total_upper = *m.final_time;
  } else {
    b.total_lower = m.tf_min;
    b.total_upper = m.tf_max;
  }
  b.duration_lower = phases > 1 ? 1e-2 : b.total_lower;
  b.duration_upper = b.total_upper;
  b.duration_scale = tf_guess / phases;
  b.objective_scale = 1.0 / (params.hover_power() * tf_guess);
  return b;
}

/// The route's initial guess: the polyline through start, waypoints and goal, flown along its arc length
/// with a speed profile that cruises at `cruise`, slows into turns (to cruise (1 + cos turn) / 2 at each
/// waypoint) and accelerates and brakes at `accel`; attitude and rotor speeds are those that produce the
/// profile's acceleration against gravity and drag (differential flatness of the point mass), so the guess
/// already flies the route. `arrival` receives the time each point is reached.
struct RouteGuess {
  std::vector<Vec3> points;
  std::vector<double> arrival;                 ///< s, per point
  std::vector<double> s_grid, t_grid, v_grid;  ///< arc length [m], time [s], speed [m/s] samples
  std::vector<double> leg_start;               ///< arc length at each point
  double duration = 0.0;
};

RouteGuess route_guess(const Mission& m, double cruise, double accel) {
  RouteGuess g;
  g.points = m.route();
  const std::size_t P = g.points.size();
  g.leg_start.assign(P, 0.0);
  for (std::size_t i = 1; i < P; ++i) g.leg_start[i] = g.leg_start[i - 1] + (g.points[i] - g.points[i - 1]).norm();
  const double L = g.leg_start.back();
  // Speed limit at each point: 0 at the ends, reduced by the turn angle at waypoints.
  std::vector<double> v_point(P, 0.0);
  for (std::size_t i = 1; i + 1 < P; ++i) {
    const Vec3 a = g.points[i] - g.points[i - 1], b = g.points[i + 1] - g.points[i];
    const double na = a.norm(), nb = b.norm();
    const double cos_turn = na > 1e-9 && nb > 1e-9 ? a.dot(b) / (na * nb) : -1.0;
    v_point[i] = cruise * 0.5 * (1.0 + cos_turn);
  }
  const int n = std::max(50, std::min(20000, static_cast<int>(L / 0.25)));
  g.s_grid.resize(n + 1);
  g.v_grid.assign(n + 1, cruise);
  for (int k = 0; k <= n; ++k) g.s_grid[k] = L * k / n;
  for (std::size_t i = 0; i < P; ++i) {
    const int k = static_cast<int>(std::lround(g.leg_start[i] / std::max(L, 1e-12) * n));
    g.v_grid[std::clamp(k, 0, n)] = std::min(g.v_grid[std::clamp(k, 0, n)], v_point[i]);
  }
  for (int k = 1; k <= n; ++k)  // forward: accelerate at most at `accel`
    g.v_grid[k] = std::min(g.v_grid[k], std::sqrt(g.v_grid[k - 1] * g.v_grid[k - 1] + 2.0 * accel * (g.s_grid[k] - g.s_grid[k - 1])));
  for (int k = n - 1; k >= 0; --k)  // backward: brake at most at `accel`
    g.v_grid[k] = std::min(g.v_grid[k], std::sqrt(g.v_grid[k + 1] * g.v_grid[k + 1] + 2.0 * accel * (g.s_grid[k + 1] - g.s_grid[k])));
  g.t_grid.assign(n + 1, 0.0);
  for (int k = 1; k <= n; ++k) {
    const double v_mean = 0.5 * (g.v_grid[k] + g.v_grid[k - 1]);
    g.t_grid[k] = g.t_grid[k - 1] + (g.s_grid[k] - g.s_grid[k - 1]) / std::max(v_mean, 1e-3);
  }
  g.duration = g.t_grid[n];
  g.arrival.resize(P);
  for (std::size_t i = 0; i < P; ++i) {
    const auto it = std::lower_bound(g.s_grid.begin(), g.s_grid.end(), g.leg_start[i] - 1e-9);
    g.arrival[i] = g.t_grid[std::min<std::size_t>(it - g.s_grid.begin(), n)];
  }
  return g;
}

Guess flat_route_guess(const Params& params, const Mission& m, RouteGuess route, const std::vector<double>& durations) {
  // Rescale the route's clock so each leg takes its phase duration.
  const double h = params.hover_speed();
  return [=](int phase, double t, double* z) {
    const double leg_t0 = route.arrival[phase], leg_t1 = route.arrival[phase + 1];
    const double stretch = std::max(leg_t1 - leg_t0, 1e-9) / std::max(durations[phase], 1e-9);
    const double tr = leg_t0 + std::clamp(t, 0.0, durations[phase]) * stretch;
    const auto it = std::upper_bound(route.t_grid.begin(), route.t_grid.end(), tr);
    const std::size_t k = std::clamp<std::size_t>(it - route.t_grid.begin(), 1, route.t_grid.size() - 1);
    const double dt = route.t_grid[k] - route.t_grid[k - 1];
    const double f = dt > 0.0 ? std::clamp((tr - route.t_grid[k - 1]) / dt, 0.0, 1.0) : 0.0;
    const double s = route.s_grid[k - 1] + f * (route.s_grid[k] - route.s_grid[k - 1]);
    const double speed = (route.v_grid[k - 1] + f * (route.v_grid[k] - route.v_grid[k - 1])) / stretch;
    const double along_accel = dt > 0.0 ? (route.v_grid[k] - route.v_grid[k - 1]) / dt / (stretch * stretch) : 0.0;
    const double s_leg = std::clamp(s, route.leg_start[phase], route.leg_start[phase + 1]);
    const Vec3 A = route.points[phase], B = route.points[phase + 1];
    const double len = route.leg_start[phase + 1] - route.leg_start[phase];
    const Vec3 dir = len > 1e-9 ? Vec3((B - A) / len) : Vec3::Zero();
    const Vec3 pos = len > 1e-9 ? Vec3(A + dir * (s_leg - route.leg_start[phase])) : A;
    const Vec3 vel = dir * speed, acc = dir * along_accel;
    std::fill(z, z + kOcpVars, 0.0);
    double t_before = 0.0, total = 0.0;
    for (std::size_t p = 0; p < durations.size(); ++p) {
      if (static_cast<int>(p) < phase) t_before += durations[p];
      total += durations[p];
    }
    const double yaw = m.start_yaw + (m.goal_yaw - m.start_yaw) * (t_before + t) / total;
    // Thrust vector that gives the acceleration against gravity and drag; attitude and rotor speeds from it.
    const Vec3 thrust = params.vehicle.mass * (acc + Vec3(0.0, 0.0, params.vehicle.gravity)) - aero_force(params.aero, vel, m.wind);
    const Eigen::Vector2d tilt = tilt_along(thrust.normalized(), yaw);
    const double angle = m.bounds.angle_max_deg * std::numbers::pi / 180.0;
    for (int i = 0; i < 3; ++i) {
      z[os::x + i] = pos(i);
      z[os::vx + i] = vel(i);
    }
    z[os::phi] = std::clamp(tilt(0), -angle, angle);
    z[os::theta] = std::clamp(tilt(1), -angle, angle);
    z[os::psi] = yaw;
    const double omega = params.rotor_speed_for(thrust.norm());
    for (int i = 0; i < 4; ++i) z[os::O1 + i] = std::isfinite(omega) ? omega : h;
  };
}

std::vector<double> sample_guess(const Layout& layout, const Guess& guess, const std::vector<double>& durations) {
  std::vector<double> z(layout.variables(), 0.0);
  double buf[kOcpVars];
  for (const IntervalLayout& iv : layout.intervals) {
    const double T = durations[iv.phase];
    for (int l = 0; l < iv.points; ++l) {
      const double t = T * (iv.s0 + 0.5 * (iv.rule->points(l) + 1.0) * iv.h);
      guess(iv.phase, t, buf);
      std::copy(buf, buf + kOcpVars, z.begin() + layout.state_col(iv.first + l));
    }
  }
  guess(layout.phases - 1, durations.back(), buf);
  std::copy(buf, buf + kOcpStates, z.begin() + layout.state_col(layout.final_point()));
  for (int p = 0; p < layout.phases; ++p) z[layout.duration_col(p)] = durations[p];
  return z;
}

Trajectory make_trajectory(const Params& params, const Layout& layout, const std::vector<double>& z, double control_limit,
                           const Vec3& wind) {
  std::vector<TrajectoryInterval> out;
  std::vector<double> phase_t0(layout.phases, 0.0);
  for (int p = 1; p < layout.phases; ++p) phase_t0[p] = phase_t0[p - 1] + z[layout.duration_col(p - 1)];
  for (const IntervalLayout& iv : layout.intervals) {
    const double T = z[layout.duration_col(iv.phase)];
    TrajectoryInterval ti;
    ti.t0 = phase_t0[iv.phase] + T * iv.s0;
    ti.t1 = phase_t0[iv.phase] + T * (iv.s0 + iv.h);
    ti.state_tau = iv.rule->support;
    ti.state_bary = iv.rule->bary;
    ti.control_tau = iv.rule->points;
    ti.control_bary = barycentric_weights(iv.rule->points);
    ti.states.resize(iv.points + 1, kOcpStates);
    ti.controls.resize(iv.points, kOcpControls);
    for (int j = 0; j <= iv.points; ++j)
      for (int c = 0; c < kOcpStates; ++c) ti.states(j, c) = z[layout.state_col(iv.first + j) + c];
    for (int j = 0; j < iv.points; ++j)
      for (int c = 0; c < kOcpControls; ++c) ti.controls(j, c) = z[layout.control_col(iv.first + j) + c];
    out.push_back(std::move(ti));
  }
  return Trajectory(params, std::move(out), control_limit, wind);
}

// Relative error of interval `iv` (GPOPS-II's estimate): the state polynomial against the integral of the
// dynamics at N+1 LGR points, divided by 1 + the largest magnitude of each state in the interval.
double interval_error(const OcpModel& model, const IntervalLayout& iv, const Layout& layout,
                      const std::vector<double>& z, RuleCache& rules) {
  const int n = iv.points;
  const LgrRule& fine = rules.get(n + 1);
  const double T = z[layout.duration_col(iv.phase)];
  Eigen::MatrixXd X(n + 1, kOcpStates), U(n, kOcpControls);
  for (int j = 0; j <= n; ++j)
    for (int c = 0; c < kOcpStates; ++c) X(j, c) = z[layout.state_col(iv.first + j) + c];
  for (int j = 0; j < n; ++j)
    for (int c = 0; c < kOcpControls; ++c) U(j, c) = z[layout.control_col(iv.first + j) + c];
  const Eigen::VectorXd control_bary = barycentric_weights(iv.rule->points);
  Eigen::MatrixXd Xbar(n + 2, kOcpStates), F(n + 1, kOcpStates);
  for (int l = 0; l <= n + 1; ++l) Xbar.row(l) = lagrange_row(iv.rule->support, iv.rule->bary, fine.support(l)) * X;
  for (int l = 0; l <= n; ++l) {
    const Eigen::Matrix<double, 1, kOcpControls> u = lagrange_row(iv.rule->points, control_bary, fine.points(l)) * U;
    const Eigen::Matrix<double, 1, kOcpStates> x = Xbar.row(l);
    Eigen::Matrix<double, 1, kOcpStates> f;
    model.dynamics(x.data(), u.data(), f.data());
    F.row(l) = f;
  }
  const Eigen::MatrixXd integral = fine.D.rightCols(n + 1).partialPivLu().solve(F) * (0.5 * iv.h * T);
  double err = 0.0;
  for (int c = 0; c < kOcpStates; ++c) {
    const double denom = 1.0 + Xbar.col(c).cwiseAbs().maxCoeff();
    for (int l = 1; l <= n + 1; ++l)
      err = std::max(err, std::abs(Xbar(0, c) + integral(l - 1, c) - Xbar(l, c)) / denom);
  }
  return err;
}

/// The solved NLP's multipliers as densities in time, to start the next mesh's NLP (warm start). A
/// collocation point's defect and bound multipliers scale with its quadrature weight, (T h / 2) w_l, so
/// divided by it they are samples of continuous functions (the costate, the bound and path multipliers'
/// densities); the next mesh multiplies the interpolated density by its own weights.
class MultiplierDensity {
 public:
  MultiplierDensity(const Layout& layout, const std::vector<double>& z, const detail::Multipliers& mult, int path_families)
      : families_(path_families) {
    const detail::RowMap rows(layout, static_cast<std::size_t>(path_families));
    std::vector<double> phase_t0(layout.phases, 0.0);
    for (int p = 1; p < layout.phases; ++p) phase_t0[p] = phase_t0[p - 1] + z[layout.duration_col(p - 1)];
    for (const IntervalLayout& iv : layout.intervals) {
      const double T = z[layout.duration_col(iv.phase)];
      for (int l = 0; l < iv.points; ++l) {
        const int i = iv.first + l;
        const double w = 0.5 * iv.h * T * iv.rule->weights(l);
        Sample smp;
        smp.t = phase_t0[iv.phase] + T * (iv.s0 + 0.5 * (iv.rule->points(l) + 1.0) * iv.h);
        smp.phase = iv.phase;
        for (int c = 0; c < kOcpVars; ++c) {
          smp.zl[c] = mult.z_lower[layout.state_col(i) + c] / w;
          smp.zu[c] = mult.z_upper[layout.state_col(i) + c] / w;
        }
        for (int r = 0; r < kOcpStates; ++r) smp.costate[r] = mult.lambda[rows.defect(i, r)] / (w / (0.5 * T * iv.h));
        smp.path.resize(families_);
        for (int k = 0; k < families_; ++k) smp.path[k] = i > 0 ? mult.lambda[rows.path(k, i)] / w : 0.0;
        samples_.push_back(std::move(smp));
      }
    }
    // The samples are in time order by construction: intervals in order, LGR points ascending in each.
    for (int p = 0; p < layout.phases; ++p) {
      durations_zl_.push_back(mult.z_lower[layout.duration_col(p)]);
      durations_zu_.push_back(mult.z_upper[layout.duration_col(p)]);
    }
    if (rows.total_time) total_time_lambda_ = mult.lambda[rows.total_time_row()];
  }

  /// Starting multipliers for `layout` whose phase durations are `durations`.
  [[nodiscard]] detail::Multipliers on(const Layout& layout, const std::vector<double>& durations) const {
    const detail::RowMap rows(layout, static_cast<std::size_t>(families_));
    detail::Multipliers out;
    out.z_lower.assign(layout.variables(), 0.0);
    out.z_upper.assign(layout.variables(), 0.0);
    out.lambda.assign(rows.count(), 0.0);
    std::vector<double> phase_t0(layout.phases, 0.0);
    for (int p = 1; p < layout.phases; ++p) phase_t0[p] = phase_t0[p - 1] + durations[p - 1];
    for (const IntervalLayout& iv : layout.intervals) {
      const double T = durations[iv.phase];
      for (int l = 0; l < iv.points; ++l) {
        const int i = iv.first + l;
        const double w = 0.5 * iv.h * T * iv.rule->weights(l);
        const double t = phase_t0[iv.phase] + T * (iv.s0 + 0.5 * (iv.rule->points(l) + 1.0) * iv.h);
        const Sample smp = at(t, iv.phase);
        for (int c = 0; c < kOcpVars; ++c) {
          out.z_lower[layout.state_col(i) + c] = smp.zl[c] * w;
          out.z_upper[layout.state_col(i) + c] = smp.zu[c] * w;
        }
        for (int r = 0; r < kOcpStates; ++r) out.lambda[rows.defect(i, r)] = smp.costate[r] * (w / (0.5 * T * iv.h));
        for (int k = 0; k < families_ && i > 0; ++k) out.lambda[rows.path(k, i)] = smp.path[k] * w;
      }
    }
    for (int p = 0; p < layout.phases; ++p) {
      out.z_lower[layout.duration_col(p)] = durations_zl_[p];
      out.z_upper[layout.duration_col(p)] = durations_zu_[p];
    }
    if (rows.total_time) out.lambda[rows.total_time_row()] = total_time_lambda_;
    return out;
  }

 private:
  struct Sample {
    double t = 0.0;
    int phase = 0;
    std::array<double, kOcpVars> zl{}, zu{};
    std::array<double, kOcpStates> costate{};
    std::vector<double> path;
  };
  /// Linear interpolation in time between the samples of the same phase around t.
  [[nodiscard]] Sample at(double t, int phase) const {
    const auto it = std::lower_bound(samples_.begin(), samples_.end(), t, [](const Sample& x, double v) { return x.t < v; });
    const Sample* hi = it == samples_.end() ? &samples_.back() : &*it;
    const Sample* lo = it == samples_.begin() ? &samples_.front() : &*(it - 1);
    if (lo->phase != phase) lo = hi;
    if (hi->phase != phase) hi = lo;
    const double f = hi->t > lo->t ? std::clamp((t - lo->t) / (hi->t - lo->t), 0.0, 1.0) : 0.0;
    Sample out = *lo;
    for (int c = 0; c < kOcpVars; ++c) {
      out.zl[c] += f * (hi->zl[c] - lo->zl[c]);
      out.zu[c] += f * (hi->zu[c] - lo->zu[c]);
    }
    for (int r = 0; r < kOcpStates; ++r) out.costate[r] += f * (hi->costate[r] - lo->costate[r]);
    for (int k = 0; k < families_; ++k) out.path[k] += f * (hi->path[k] - lo->path[k]);
    return out;
  }
  int families_ = 0;
  std::vector<Sample> samples_;
  std::vector<double> durations_zl_, durations_zu_;
  double total_time_lambda_ = 0.0;
};

/// The KKT factorizations allocate and free workspaces of several MB on every IPOPT iteration. glibc serves
/// such blocks by mmap and unmaps them on free once they pass its (adaptive) threshold, and trims the heap
/// top, so each factorization page-faults its workspace into existence again: 25 % of the wall time on
/// zigzag_4's 600-node meshes (perf: memset in MUMPS's front assembly under page faults). A fixed 32 MB
/// threshold (glibc's largest) and no trimming let the next iteration reuse the blocks. Process-wide, set
/// once; peak memory is unchanged (measured).
void keep_workspaces_in_heap() {
#if defined(__GLIBC__)
  static std::once_flag once;
  std::call_once(once, [] {
    mallopt(M_MMAP_THRESHOLD, 32 * 1024 * 1024);
    mallopt(M_TRIM_THRESHOLD, std::numeric_limits<int>::max());
  });
#endif
}

PlanResult plan_mission_from(const Params& params, const Mission& mission_in, const PlannerSettings& settings,
                             const PlanStart* from);

}  // namespace


PlanResult plan_mission(const Params& params, const Mission& mission, const PlannerSettings& settings) {
  return plan_mission_from(params, mission, settings, nullptr);
}

PlanResult plan_mission(const Params& params, const Mission& mission, const PlannerSettings& settings,
                        const PlanStart& start) {
  if (!start.state.allFinite()) throw InputError("plan: the start state is not finite");
  if (!start.phase_durations.empty() && static_cast<int>(start.phase_durations.size()) != mission.phases())
    throw InputError(fmt::format("plan: {} phase durations for a mission of {} phases", start.phase_durations.size(), mission.phases()));
  for (double d : start.phase_durations)
    if (!(d > 0.0 && std::isfinite(d))) throw InputError(fmt::format("plan: phase duration {} s is not positive", d));
  if (!start.interval_edges.empty() && static_cast<int>(start.interval_edges.size()) != mission.phases())
    throw InputError(fmt::format("plan: interval edges for {} phases, the mission has {}", start.interval_edges.size(), mission.phases()));
  for (const auto& e : start.interval_edges) {
    if (e.size() < 2 || e.front() != 0.0 || e.back() != 1.0)
      throw InputError("plan: each phase's interval edges must run from 0 to 1");
    for (std::size_t i = 1; i < e.size(); ++i)
      if (!(e[i] > e[i - 1])) throw InputError("plan: interval edges must increase");
  }
  if (!start.interval_points.empty()) {
    if (start.interval_points.size() != start.interval_edges.size())
      throw InputError("plan: interval points for another number of phases than the interval edges");
    for (std::size_t p = 0; p < start.interval_points.size(); ++p) {
      if (start.interval_points[p].size() + 1 != start.interval_edges[p].size())
        throw InputError(fmt::format("plan: phase {}: {} interval point counts for {} intervals", p, start.interval_points[p].size(), start.interval_edges[p].size() - 1));
      for (int n : start.interval_points[p])
        if (n < 2 || n > 20) throw InputError(fmt::format("plan: {} points in an interval (2 to 20)", n));
    }
  }
  return plan_mission_from(params, mission, settings, &start);
}

namespace {

/// Debian's sequential MUMPS behind IPOPT keeps global state (its stub MPI): two solves on two threads at
/// once abort the process ("PB allocation in DMUMPS_LOAD_INIT", seen with mc --replan on 2 threads). One
/// solve at a time per process; the others wait.
std::mutex& solver_mutex() {
  static std::mutex m;
  return m;
}

PlanResult plan_mission_from(const Params& params, const Mission& mission_in, const PlannerSettings& settings,
                             const PlanStart* from) {
  keep_workspaces_in_heap();
  const std::lock_guard<std::mutex> one_solve_at_a_time(solver_mutex());
  const auto t_start = std::chrono::steady_clock::now();
  const auto elapsed = [&] { return std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count(); };
  PlanResult result;
  PlanInfo& info = result.info;
  info.phases = mission_in.phases();
  Mission mission = mission_in;
  if (from) {
    mission.start = from->state.segment<3>(os::x);
    mission.start_yaw = from->state(os::psi);
  }
  const double speed_max = effective_speed_max(params, mission);
  const double accel_guess = 4.0;  // m/s^2 along the route: about 25 deg of tilt
  const double cruise = cruise_speed(params, speed_max);
  RouteGuess route = route_guess(mission, std::min(cruise, 0.95 * speed_max), accel_guess);
  if (mission.tf_max == 0.0) {
    const double route_length = route.leg_start.back();
    mission.tf_max = std::min(3600.0, std::max({60.0, route_length / settings.tf_max_speed, mission.final_time.value_or(0.0)}));
  }
  std::string why = precheck(params, mission);
  if (why.empty() && std::isfinite(speed_max)) {
    // The route's length at the speed bound is a lower bound on the time it takes.
    const double shortest = route.leg_start.back() / speed_max;
    const double allowed = mission.final_time.value_or(mission.tf_max);
    if (shortest > allowed)
      why = fmt::format("the route is {:.1f} m long: at the speed bound of {:g} m/s it takes at least {:.2f} s, more than the {} of {:g} s",
                        route.leg_start.back(), speed_max, shortest, mission.final_time ? "final_time" : "tf_max", allowed);
  }
  if (!why.empty()) {
    info.status = PlanStatus::Infeasible;
    info.message = why;
    return result;
  }
  const OcpModel model(params, mission.wind);
  // The NLP's running cost: the motors' power, or for minimum time P_hover + w x power (the same
  // polynomial with scaled coefficients, so the closed-form Hessian holds). `model` meters the energy.
  OcpModel nlp_model = model;
  if (!(settings.refinement_target > 0.0 && settings.refinement_target <= 1.0))
    throw InputError(fmt::format("plan: refinement_target {} must be in (0, 1]", settings.refinement_target));
  if (!(settings.yaw_rate_weight >= 0.0 && std::isfinite(settings.yaw_rate_weight)))
    throw InputError(fmt::format("plan: yaw_rate_weight {} must be finite and >= 0 [W s^2/rad^2]", settings.yaw_rate_weight));
  nlp_model.yaw_rate_weight = settings.yaw_rate_weight;
  if (!(settings.rotor_accel_weight >= 0.0 && std::isfinite(settings.rotor_accel_weight)))
    throw InputError(fmt::format("plan: rotor_accel_weight {} must be finite and >= 0 [W s^4/rad^4]", settings.rotor_accel_weight));
  if (settings.objective == PlanObjective::Time) {
    if (mission.final_time) throw InputError("objective time: the mission fixes final_time; minimum time needs it free");
    for (double& c : nlp_model.energy.c) c *= settings.time_energy_weight;
    nlp_model.energy.c[0] += 0.25 * params.hover_power();
  }
  nlp_model.energy.c[5] += settings.rotor_accel_weight;  // on c6 alpha^2: the closed-form Hessian holds as it is

  // Phase durations from the route guess (or scaled to a fixed final time), inside [tf_min, tf_max].
  double tf_guess = mission.final_time ? *mission.final_time : route.duration;
  tf_guess = std::clamp(tf_guess, mission.tf_min, mission.tf_max);
  std::vector<double> durations;
  for (int p = 0; p < info.phases; ++p)
    durations.push_back(std::max(1e-2, (route.arrival[p + 1] - route.arrival[p]) * tf_guess / std::max(route.duration, 1e-9)));
  if (from && !from->phase_durations.empty()) {
    durations = from->phase_durations;
    double total = 0.0;
    for (double d : durations) total += d;
    const double target = std::clamp(mission.final_time ? *mission.final_time : total, mission.tf_min, mission.tf_max);
    for (double& d : durations) d *= target / total;
    tf_guess = target;
  }

  ProblemBounds bounds = make_bounds(params, mission, tf_guess, speed_max);
  if (from) std::copy(from->state.data(), from->state.data() + kOcpStates, bounds.start.begin());
  Mesh mesh;
  for (int p = 0; p < info.phases; ++p) {
    if (from && !from->interval_edges.empty()) {
      std::vector<MeshInterval> ivs;
      const std::vector<double>& e = from->interval_edges[p];
      for (std::size_t k = 0; k + 1 < e.size(); ++k)
        ivs.push_back({e[k], e[k + 1], from->interval_points.empty() ? 5 : from->interval_points[p][k]});
      mesh.phases.push_back(std::move(ivs));
      continue;
    }
    const int pts = std::max(2, settings.initial_points);
    if (settings.initial_end_width > 0.0) {
      // Widths in seconds: a leg accelerates and brakes at a hover end over about the same time whatever
      // its length, so the first interval there has a fixed width; at a waypoint, which is flown through,
      // a wider one. They grow geometrically toward the phase's middle, where a long leg cruises.
      const double a = p == 0 ? settings.initial_end_width : settings.initial_waypoint_width;
      const double b = p + 1 == info.phases ? settings.initial_end_width : settings.initial_waypoint_width;
      mesh.phases.push_back(detail::graded_intervals(durations[p], a, b, settings.initial_growth, settings.initial_max_width,
                                                     settings.initial_middle_intervals, pts));
      continue;
    }
    std::vector<MeshInterval> ivs;
    // With initial_end_width 0: initial_intervals for the whole route, shared among the phases by their
    // guessed duration, at least 4 per phase (a 20-leg survey starts from 80-odd intervals, not 20 x 16).
    const int K = info.phases == 1 ? std::max(1, settings.initial_intervals)
                                   : std::max(std::min(4, std::max(1, settings.initial_intervals)),
                                              static_cast<int>(std::lround(settings.initial_intervals * durations[p] / tf_guess)));
    // Chebyshev spacing: intervals shorter near the phase ends, where a leg accelerates and brakes, and
    // longer in its middle, where a long leg cruises.
    const auto edge = [K](int k) { return k == 0 ? 0.0 : k == K ? 1.0 : 0.5 * (1.0 - std::cos(std::numbers::pi * k / K)); };
    for (int k = 0; k < K; ++k) ivs.push_back({edge(k), edge(k + 1), pts});
    mesh.phases.push_back(std::move(ivs));
  }

  Ipopt::SmartPtr<Ipopt::IpoptApplication> app = IpoptApplicationFactory();
  app->RethrowNonIpoptException(false);
  app->Options()->SetIntegerValue("print_level", settings.print_level);
  app->Options()->SetStringValue("sb", "yes");
  app->Options()->SetIntegerValue("max_iter", settings.max_nlp_iterations);
  app->Options()->SetStringValue("nlp_scaling_method", "user-scaling");
  // MUMPS: a tight workspace (IPOPT grows it on demand) and AMD ordering; both measured several times
  // faster than the defaults on this problem's KKT systems (docs/planner.md).
  app->Options()->SetIntegerValue("mumps_mem_percent", 100);
  app->Options()->SetIntegerValue("mumps_pivot_order", 0);
  if (!settings.kkt_matching) app->Options()->SetIntegerValue("mumps_permuting_scaling", 0);
  // The watchdog after 3 shortened steps instead of 10: the line search's long runs of cut steps (the
  // second mesh of a long leg) end sooner. Measured over the 11 missions: 1556 -> 1502 IPOPT iterations.
  app->Options()->SetIntegerValue("watchdog_shortened_iter_trigger", 3);
  app->Options()->SetStringValue("hessian_approximation", settings.hessian == HessianMode::Exact ? "exact" : "limited-memory");
  if (app->Initialize() != Ipopt::Solve_Succeeded) {
    info.status = PlanStatus::SolverFailed;
    info.message = "IPOPT failed to initialise";
    return result;
  }

  RuleCache rules;
  Guess guess = flat_route_guess(params, mission, route, durations);
  if (from && from->previous) {
    // A re-plan: the previous plan's remainder, its positions shifted smoothly toward a moved goal.
    const ReferenceTrajectory* prev = from->previous;
    const auto* prev_lgr = dynamic_cast<const Trajectory*>(prev);
    std::vector<double> t0s(durations.size(), 0.0);
    for (std::size_t p = 1; p < durations.size(); ++p) t0s[p] = t0s[p - 1] + durations[p - 1];
    const double total = t0s.back() + durations.back(), t_prev = from->previous_t0;
    const Vec3 shift = from->goal_shift;
    guess = [prev, prev_lgr, t0s, total, t_prev, shift](int phase, double t, double* z) {
      const double since = t0s[phase] + t, time = t_prev + since;
      const OcpState x = prev->state(time);
      const OcpControl u = prev_lgr ? prev_lgr->control(std::min(time, prev->duration() - 1e-12))
                                    : OcpControl(prev->sample(time).control);
      std::copy(x.data(), x.data() + kOcpStates, z);
      std::copy(u.data(), u.data() + kOcpControls, z + kOcpStates);
      const double s = std::clamp(since / total, 0.0, 1.0);
      const double w = s * s * (3.0 - 2.0 * s), dw = 6.0 * s * (1.0 - s) / total;
      for (int i = 0; i < 3; ++i) {
        z[os::x + i] += w * shift(i);
        z[os::vx + i] += dw * shift(i);
      }
    };
  }
  Trajectory last;
  std::unique_ptr<Layout> last_layout;
  std::vector<double> last_z;
  std::optional<MultiplierDensity> density;
  std::string stop_reason;  // why refinement ended above the tolerance
  bool polish = false;      // solving the last mesh again, from its own solution, to nlp_tolerance
  bool retried_first = false;  // the first mesh failed once and is being solved again on halved intervals
  double last_error = 1.0;
  for (int it = 0; it < std::max(1, settings.max_mesh_iterations); ++it) {
    auto layout = std::make_unique<Layout>(mesh, rules);
    std::vector<double> z0 = polish ? last_z : sample_guess(*layout, guess, durations);
    // A solve to about a thousandth of the mesh error reached (1e-6 on the first mesh): tighter is wasted
    // on a mesh that is refined next. A mesh that meets the tolerance after such a loose solve is solved
    // again to nlp_tolerance from its own solution (see the polish below).
    // Within a factor 10 of the tolerance the mesh is likely the last, so it is solved to nlp_tolerance
    // straight away (a polish after a loose solve cost about as many iterations as the solve).
    const bool near_final = last_error <= 10.0 * settings.mesh_tolerance;
    const double tol = polish || near_final ? settings.nlp_tolerance
                                            : std::clamp(1e-3 * std::min(last_error, 1e-3), settings.nlp_tolerance, 1e-6);
    const bool warm = settings.warm_start && density.has_value();
    const auto solve = [&](bool use_warm) {
      Ipopt::SmartPtr<CollocationNlp> nlp = new CollocationNlp(nlp_model, bounds, *layout, z0, settings.hessian == HessianMode::Exact);
      if (use_warm) nlp->set_start_multipliers(density->on(*layout, durations));
      auto* o = app->Options().operator->();
      o->SetNumericValue("tol", tol);
      o->SetNumericValue("acceptable_tol", std::max(1e-6, 100 * tol));
      double budget = 1e20;
      if (settings.time_limit > 0.0) budget = std::max(1e-3, settings.time_limit - elapsed());
      o->SetNumericValue("max_cpu_time", std::min(settings.max_cpu_seconds, budget));
      nlp->set_stop(settings.stop);
      nlp->set_deadline(std::chrono::steady_clock::now() + std::chrono::duration_cast<std::chrono::steady_clock::duration>(std::chrono::duration<double>(std::min(budget, 1e9))));
      o->SetStringValue("warm_start_init_point", use_warm ? "yes" : "no");
      if (use_warm) {
        // A small barrier and bound pushes keep IPOPT near the interpolated solution instead of moving it
        // to the centre of the feasible region first. Measured on the default mission (docs/planner.md):
        // the monotone barrier from mu 1e-4 took more iterations than a cold start; adaptive from 1e-6 fewer.
        o->SetStringValue("mu_strategy", "adaptive");
        o->SetNumericValue("mu_init", 1e-6);
        o->SetNumericValue("warm_start_bound_push", 1e-6);
        o->SetNumericValue("warm_start_bound_frac", 1e-6);
        o->SetNumericValue("warm_start_slack_bound_push", 1e-6);
        o->SetNumericValue("warm_start_slack_bound_frac", 1e-6);
        o->SetNumericValue("warm_start_mult_bound_push", 1e-6);
      } else {
        // A re-plan whose guess is nearly its answer (the same goal and wind, the previous plan's
        // remainder): the monotone barrier from a tiny mu keeps IPOPT there (docs/replan.md: 8-12
        // iterations against 8-84 adaptive on the default mission). Otherwise the adaptive barrier.
        const bool near = from && from->previous && from->near && !last_layout;
        o->SetStringValue("mu_strategy", near ? "monotone" : "adaptive");
        o->SetNumericValue("mu_init", near ? from->mu_init : 0.1);
      }
      const Ipopt::ApplicationReturnStatus st = app->OptimizeTNLP(Ipopt::GetRawPtr(nlp));
      const Ipopt::SmartPtr<Ipopt::SolveStatistics> stats = app->Statistics();
      return std::tuple{st, nlp, Ipopt::IsValid(stats) ? stats->IterationCount() : 0};
    };
    const auto t0 = std::chrono::steady_clock::now();
    auto [st, nlp, iterations] = solve(warm);
    MeshIterationInfo mi;
    mi.warm = warm;
    mi.nlp_iterations = iterations;
    bool ok = st == Ipopt::Solve_Succeeded || st == Ipopt::Solved_To_Acceptable_Level;
    if (!ok && warm && st != Ipopt::Maximum_CpuTime_Exceeded && st != Ipopt::User_Requested_Stop) {
      // A warm start that failed is retried from the primal guess alone.
      auto [st2, nlp2, it2] = solve(false);
      st = st2;
      nlp = nlp2;
      mi.warm = false;
      mi.nlp_iterations += it2;
      ok = st == Ipopt::Solve_Succeeded || st == Ipopt::Solved_To_Acceptable_Level;
    }
    mi.intervals = mesh.total_intervals();
    mi.points = mesh.total_points();
    mi.solve_time = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    info.nlp_iterations += mi.nlp_iterations;
    mi.nlp_status = ok ? (st == Ipopt::Solve_Succeeded ? "optimal" : "acceptable") : fmt::format("ipopt status {}", static_cast<int>(st));
    if (!ok) {
      info.history.push_back(mi);
      const bool time_out = st == Ipopt::Maximum_CpuTime_Exceeded || st == Ipopt::User_Requested_Stop;
      const bool stopped = settings.stop != nullptr && settings.stop->load();
      if (!last_layout && !retried_first && !time_out && !stopped && st != Ipopt::Infeasible_Problem_Detected) {
        // The first mesh's NLP failed (a restoration failure, say) on a mission that passed the checks:
        // once more on a mesh of halved intervals, from the same route guess. Measured: forest at a fixed
        // 7.2553 s failed with status -2 and solves this way (7.255 s solved on the first mesh).
        retried_first = true;
        for (auto& phase : mesh.phases) {
          std::vector<MeshInterval> halved;
          for (const MeshInterval& iv : phase) {
            const double mid = 0.5 * (iv.s0 + iv.s1);
            halved.push_back({iv.s0, mid, iv.points});
            halved.push_back({mid, iv.s1, iv.points});
          }
          phase = std::move(halved);
        }
        --it;
        continue;
      }
      info.interrupted = stopped;
      if (last_layout) {
        // Never empty-handed: the best solved mesh stands, above the tolerance.
        stop_reason = stopped ? fmt::format("interrupted on mesh iteration {}", it + 1)
                      : time_out && settings.time_limit > 0.0 && elapsed() >= settings.time_limit - 0.05
                          ? fmt::format("the time limit of {:g} s ran out on mesh iteration {}", settings.time_limit, it + 1)
                          : fmt::format("the NLP of mesh iteration {} failed ({})", it + 1, mi.nlp_status);
        break;
      }
      if (stopped) {
        info.status = PlanStatus::Interrupted;
        info.message = fmt::format("interrupted on mesh iteration {}, before any mesh was solved", it + 1);
        info.solve_time = elapsed();
        return result;
      }
      if (st == Ipopt::Infeasible_Problem_Detected) {
        info.status = PlanStatus::Infeasible;
        info.message = fmt::format("IPOPT found the problem locally infeasible on mesh iteration {} (goal out of reach within the bounds and tf_max?)", it + 1);
      } else if (st == Ipopt::Maximum_Iterations_Exceeded || time_out) {
        info.status = PlanStatus::IterationLimit;
        info.message = fmt::format("IPOPT stopped at its {} limit on mesh iteration {}", st == Ipopt::Maximum_Iterations_Exceeded ? "iteration" : "time", it + 1);
      } else {
        info.status = PlanStatus::SolverFailed;
        info.message = fmt::format("IPOPT failed with status {} on mesh iteration {}", static_cast<int>(st), it + 1);
      }
      info.solve_time = elapsed();
      return result;
    }
    last_z = nlp->solution();
    last = make_trajectory(params, *layout, last_z, bounds.upper[kOcpStates], mission.wind);
    std::vector<double> errors;
    for (const IntervalLayout& iv : layout->intervals) errors.push_back(interval_error(model, iv, *layout, last_z, rules));
    mi.mesh_error = *std::max_element(errors.begin(), errors.end());
    last_error = mi.mesh_error;
    mi.tf = 0.0;
    for (int p = 0; p < layout->phases; ++p) {
      durations[p] = last_z[layout->duration_col(p)];
      mi.tf += durations[p];
    }
    {
      double J = 0.0;
      for (const IntervalLayout& iv : layout->intervals)
        for (int l = 0; l < iv.points; ++l) {
          const double* zi = last_z.data() + layout->state_col(iv.first + l);
          J += durations[iv.phase] * 0.5 * iv.h * iv.rule->weights(l) * model.running_cost(zi, zi + kOcpStates);
        }
      mi.energy = J;
    }
    info.history.push_back(mi);
    density.emplace(*layout, last_z, nlp->multipliers(), static_cast<int>(bounds.path.size()));
    last_layout = std::move(layout);
    if (mi.mesh_error <= settings.mesh_tolerance) {
      if (polish || tol <= settings.nlp_tolerance) break;
      polish = true;  // the same mesh once more, warm from its own solution, to nlp_tolerance
      continue;
    }
    polish = false;  // a polished mesh whose error estimate rose above the tolerance is refined further
    if (it + 1 == std::max(1, settings.max_mesh_iterations)) {
      stop_reason = fmt::format("{} mesh iterations (max_mesh_iterations)", it + 1);
      break;
    }
    if (settings.time_limit > 0.0 && elapsed() >= settings.time_limit) {
      stop_reason = fmt::format("the time limit of {:g} s ran out after mesh iteration {}", settings.time_limit, it + 1);
      break;
    }
    Mesh next = detail::refine(mesh, errors, settings.mesh_tolerance, settings.refinement_target, settings.min_points,
                               settings.max_points);
    if (next.total_points() > settings.max_total_points) {
      stop_reason = fmt::format("the next mesh would exceed {} points (max_total_points)", settings.max_total_points);
      break;
    }
    mesh = std::move(next);
    const Trajectory* prev = &last;
    std::vector<double> t0s(durations.size(), 0.0);
    for (std::size_t p = 1; p < durations.size(); ++p) t0s[p] = t0s[p - 1] + durations[p - 1];
    guess = [prev, t0s](int phase, double t, double* z) {
      const double time = t0s[phase] + t;
      const OcpState x = prev->state(time);
      const OcpControl u = prev->control(std::min(time, prev->duration() - 1e-12));
      std::copy(x.data(), x.data() + kOcpStates, z);
      std::copy(u.data(), u.data() + kOcpControls, z + kOcpStates);
    };
  }
  // The last solved mesh (the history's last entry with a mesh error).
  const MeshIterationInfo* final_it = nullptr;
  for (const auto& h : info.history)
    if (h.nlp_status == "optimal" || h.nlp_status == "acceptable") final_it = &h;
  info.tf = final_it->tf;
  info.energy = final_it->energy;
  info.mesh_error = final_it->mesh_error;
  info.mesh_intervals = final_it->intervals;
  info.nodes = final_it->points;
  info.status = final_it->mesh_error <= settings.mesh_tolerance ? PlanStatus::Solved : PlanStatus::MeshToleranceNotMet;
  if (info.status == PlanStatus::MeshToleranceNotMet)
    info.message = fmt::format("mesh error {:.2e} above the tolerance {:.1e}: {}; the best solved mesh is returned",
                               info.mesh_error, settings.mesh_tolerance, stop_reason.empty() ? "refinement stopped" : stop_reason);
  result.trajectory = std::move(last);
  info.solve_time = elapsed();
  return result;
}

}  // namespace

std::vector<SweepPoint> sweep_final_time(const Params& params, const Mission& mission, const PlannerSettings& settings,
                                         double tf_from, double tf_to, int count) {
  if (count < 1 || !(tf_from > 0.0) || !(tf_to >= tf_from))
    throw InputError(fmt::format("sweep: need 0 < A <= B and N >= 1 (got {}:{}:{})", tf_from, tf_to, count));
  std::vector<SweepPoint> out;
  for (int i = 0; i < count; ++i) {
    Mission m = mission;
    const double tf = count == 1 ? tf_from : tf_from + (tf_to - tf_from) * i / (count - 1);
    m.final_time = tf;
    // The bounds on the final time widened to hold tf, so that a very short or long tf is a planner
    // status, not a bad mission (a tf_max of 0, "from the route", already makes room for final_time).
    m.tf_min = std::min(m.tf_min, 0.5 * tf);
    if (m.tf_max > 0.0) m.tf_max = std::max(m.tf_max, tf);
    const PlanResult r = plan_mission(params, m, settings);
    out.push_back({tf, r.info.status, succeeded(r.info.status) ? r.info.energy : std::nan(""), r.info.mesh_error, r.info.nodes,
                   r.info.message});
  }
  return out;
}

}  // namespace quadjoule
