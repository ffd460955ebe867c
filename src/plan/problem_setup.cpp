// What the planner derives from a mission before any solve (problem_setup.hpp).
#include "problem_setup.hpp"

#include <fmt/format.h>

#include <cmath>
#include <limits>
#include <numbers>

#include "quadjoule/io/error.hpp"
#include "quadjoule/model/aero.hpp"
#include "quadjoule/model/dynamics.hpp"

namespace quadjoule {

double effective_speed_max(const Params& params, const Mission& m) {
  double v = params.vehicle.speed_max > 0.0 ? params.vehicle.speed_max : std::numeric_limits<double>::infinity();
  if (m.bounds.speed_max) v = std::min(v, *m.bounds.speed_max);
  return v;
}

}  // namespace quadjoule

namespace quadjoule::detail {

namespace {

constexpr double kInf = 2e19;

std::array<double, kOcpStates> hover_state(const Vec3& position, double yaw, double hover_speed) {
  std::array<double, kOcpStates> x{};
  for (int i = 0; i < 3; ++i) x[os::x + i] = position(i);
  x[os::psi] = yaw;
  for (int i = 0; i < 4; ++i) x[os::O1 + i] = hover_speed;
  return x;
}

/// Total inertial force [N] the rotors must produce in level flight at velocity `v` in the mission's wind.
double level_thrust(const Params& params, const Vec3& v, const Vec3& wind) {
  const Vec3 drag = aero_force(params.aero, v, wind);
  return (Vec3(0.0, 0.0, params.vehicle.mass * params.vehicle.gravity) - drag).norm();
}

}  // namespace

/// The points the vehicle must be able to stand at: start, goal and the waypoints, each with its name.
std::vector<std::pair<std::string, Vec3>> named_points(const Mission& m) {
  std::vector<std::pair<std::string, Vec3>> points = {{"start", m.start}, {"goal", m.goal}};
  for (std::size_t i = 0; i < m.waypoints.size(); ++i) points.emplace_back(fmt::format("waypoint {}", i + 1), m.waypoints[i]);
  return points;
}

Mission with_clearance(const Mission& m, double clearance) {
  Mission out = m;
  for (auto& s : out.spheres) s.radius += clearance;
  for (auto& c : out.cylinders) c.radius += clearance;
  if (out.geofence) {
    out.geofence->min += Vec3::Constant(clearance);
    out.geofence->max -= Vec3::Constant(clearance);
  }
  return out;
}

std::string margin_refusal(const Params& params, const Mission& m) {
  const WindMargin w = wind_margin(m, params);
  if (!w.active()) return {};
  const double deg = 180.0 / std::numbers::pi;
  if (m.bounds.angle_max_deg - w.tilt * deg < 5.0)
    return fmt::format("the margin for {:g} m/s of unknown wind takes {:.1f} deg of the {:g} deg tilt bound (bounds.angle_max_deg): less than 5 deg is left",
                       w.wind, w.tilt * deg, m.bounds.angle_max_deg);
  // The thrust row at a hover in the mission's wind (its airspeed term 0): the weight must fit under it.
  const double weight = params.vehicle.mass * params.vehicle.gravity;
  if (const std::optional<PathConstraint> row = thrust_reserve_row(m, params, w, cruise_speed(params, effective_speed_max(params, m)));
      row && weight > row->upper)
    return fmt::format("the margin for {:g} m/s of unknown wind leaves no thrust to hover on: {:.2f} N of reserve and a {:.2f} N weight, {:.2f} N at the rotor bound",
                       w.wind, row->scale - row->upper, weight, row->scale);
  if (w.clearance > 0.0) {
    const Mission inflated = with_clearance(m, w.clearance);
    if (inflated.geofence && !(inflated.geofence->max.array() > inflated.geofence->min.array()).all())
      return fmt::format("the geofence is narrower than twice the clearance of {:g} m (uncertainty.clearance)", w.clearance);
    for (const auto& [name, p] : named_points(m))
      if (std::string why = point_refusal(inflated, name, p); !why.empty())
        return fmt::format("with the clearance of {:g} m for an unknown wind (uncertainty.clearance): {}", w.clearance, why);
  }
  return {};
}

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
  const double lo = std::max((1.0 + b.rotor_margin) * params.vehicle.rotor_speed_min, b.rotor_speed_min.value_or(0.0));
  const double hi = (1.0 - b.rotor_margin) * params.vehicle.rotor_speed_max;
  const double h = params.hover_speed();
  if (!(h > lo && h < hi)) return fmt::format("hover speed {:.1f} rad/s is outside the planner's rotor-speed range [{:.1f}, {:.1f}]", h, lo, hi);
  for (const auto& [name, p] : named_points(m))
    if (std::string why = point_refusal(m, name, p); !why.empty()) return why;
  if (std::string why = margin_refusal(params, m); !why.empty()) return why;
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

std::string route_time_check(const Mission& mission, double route_length, double speed_max) {
  if (!std::isfinite(speed_max)) return {};
  // The route's length at the speed bound is a lower bound on the time it takes.
  const double shortest = route_length / speed_max;
  const double allowed = mission.final_time.value_or(mission.tf_max);
  if (!(shortest > allowed)) return {};
  return fmt::format("the route is {:.1f} m long: at the speed bound of {:g} m/s it takes at least {:.2f} s, more than the {} of {:g} s",
                     route_length, speed_max, shortest, mission.final_time ? "final_time" : "tf_max", allowed);
}

void check_plan_start(const Mission& mission, const PlanStart& start) {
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
}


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

OcpModel objective_model(const OcpModel& energy_model, const Params& params, const Mission& mission,
                         const PlannerSettings& settings) {
  OcpModel nlp_model = energy_model;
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
  return nlp_model;
}

double margin_the_start_fits(const Params& params, const Mission& m, const OcpState& start) {
  const double W = m.uncertainty.wind;
  if (!(W > 0.0)) return W;
  const double cruise = cruise_speed(params, effective_speed_max(params, m));
  const double tilt = std::max(std::abs(start[os::phi]), std::abs(start[os::theta]));
  const auto fits = [&](double w) {
    Mission t = m;
    t.uncertainty.wind = w;
    const WindMargin margin = wind_margin(t, params);
    if (tilt > 0.98 * (m.bounds.angle_max_deg * std::numbers::pi / 180.0 - margin.tilt)) return false;
    const std::optional<PathConstraint> row = thrust_reserve_row(t, params, margin, cruise);
    return !row || row->value(start.data()) <= row->upper - 0.02 * row->scale;
  };
  if (fits(W)) return W;
  double lo = 0.0, hi = W;  // fits(lo) or lo = 0
  for (int i = 0; i < 20; ++i) {
    const double mid = 0.5 * (lo + hi);
    (fits(mid) ? lo : hi) = mid;
  }
  return lo;
}

ProblemBounds make_bounds(const Params& params, const Mission& m, double tf_guess, double speed_max) {
  ProblemBounds b;
  const PlanBounds& pb = m.bounds;
  // The margin for an unknown wind (docs/ocp.md): roll and pitch keep the tilt its drag takes at hover in
  // reserve, and the geofence shrinks by its clearance.
  const WindMargin margin = wind_margin(m, params);
  const double angle = pb.angle_max_deg * std::numbers::pi / 180.0 - margin.tilt;
  for (int c = 0; c < kOcpVars; ++c) {
    b.lower[c] = -kInf;
    b.upper[c] = kInf;
  }
  b.lower[os::z] = m.z_min;
  if (m.geofence)
    for (int i = 0; i < 3; ++i) {
      b.lower[os::x + i] = std::max(b.lower[os::x + i], m.geofence->min(i) + margin.clearance);
      b.upper[os::x + i] = m.geofence->max(i) - margin.clearance;
    }
  if (std::isfinite(speed_max))
    for (int i = 0; i < 3; ++i) {  // implied by the speed bound; as simple bounds they help IPOPT
      b.lower[os::vx + i] = -speed_max;
      b.upper[os::vx + i] = speed_max;
    }
  b.lower[os::phi] = b.lower[os::theta] = -angle;
  b.upper[os::phi] = b.upper[os::theta] = angle;
  if (pb.rate_max) {
    b.lower[os::p] = b.lower[os::q] = b.lower[os::r] = -*pb.rate_max;
    b.upper[os::p] = b.upper[os::q] = b.upper[os::r] = *pb.rate_max;
  }
  if (pb.yaw_deviation_deg) {
    const double dev = *pb.yaw_deviation_deg * std::numbers::pi / 180.0;
    b.lower[os::psi] = std::min(m.start_yaw, m.goal_yaw) - dev;
    b.upper[os::psi] = std::max(m.start_yaw, m.goal_yaw) + dev;
  }
  for (int i = 0; i < 4; ++i) {
    b.lower[os::O1 + i] = std::max((1.0 + pb.rotor_margin) * params.vehicle.rotor_speed_min, pb.rotor_speed_min.value_or(0.0));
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
  b.path = detail::path_constraints(m, params, speed_max, extent, cruise_speed(params, speed_max));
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

}  // namespace quadjoule::detail

namespace quadjoule {

std::string event_refusal(const Params& params, const Mission& m) {
  if (std::string why = event_refusal(m); !why.empty()) return why;
  const detail::WindMargin w = detail::wind_margin(m, params);
  if (!w.active() || !(w.clearance > 0.0)) return {};
  if (std::string why = event_refusal(detail::with_clearance(m, w.clearance)); !why.empty())
    return fmt::format("with the clearance of {:g} m for an unknown wind (uncertainty.clearance): {}", w.clearance, why);
  return {};
}

}  // namespace quadjoule
