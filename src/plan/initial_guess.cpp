// The planner's initial guesses and first mesh (initial_guess.hpp).
#include "initial_guess.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "quadjoule/model/aero.hpp"
#include "quadjoule/model/dynamics.hpp"

namespace quadjoule::detail {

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

Guess replan_guess(const PlanStart& from, const std::vector<double>& durations) {
  const ReferenceTrajectory* prev = from.previous;
  const auto* prev_lgr = dynamic_cast<const Trajectory*>(prev);
  std::vector<double> t0s(durations.size(), 0.0);
  for (std::size_t p = 1; p < durations.size(); ++p) t0s[p] = t0s[p - 1] + durations[p - 1];
  const double total = t0s.back() + durations.back(), t_prev = from.previous_t0;
  const Vec3 shift = from.goal_shift;
  return [prev, prev_lgr, t0s, total, t_prev, shift](int phase, double t, double* z) {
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

Guess trajectory_guess(const Trajectory* last, const std::vector<double>& durations) {
  std::vector<double> t0s(durations.size(), 0.0);
  for (std::size_t p = 1; p < durations.size(); ++p) t0s[p] = t0s[p - 1] + durations[p - 1];
  return [last, t0s](int phase, double t, double* z) {
    const double time = t0s[phase] + t;
    const OcpState x = last->state(time);
    const OcpControl u = last->control(std::min(time, last->duration() - 1e-12));
    std::copy(x.data(), x.data() + kOcpStates, z);
    std::copy(u.data(), u.data() + kOcpControls, z + kOcpStates);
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

std::vector<double> initial_durations(const Mission& mission, const RouteGuess& route, const PlanStart* from, double& tf_guess) {
  tf_guess = mission.final_time ? *mission.final_time : route.duration;
  tf_guess = std::clamp(tf_guess, mission.tf_min, mission.tf_max);
  std::vector<double> durations;
  for (int p = 0; p < mission.phases(); ++p)
    durations.push_back(std::max(1e-2, (route.arrival[p + 1] - route.arrival[p]) * tf_guess / std::max(route.duration, 1e-9)));
  if (from && !from->phase_durations.empty()) {
    durations = from->phase_durations;
    double total = 0.0;
    for (double d : durations) total += d;
    const double target = std::clamp(mission.final_time ? *mission.final_time : total, mission.tf_min, mission.tf_max);
    for (double& d : durations) d *= target / total;
    tf_guess = target;
  }
  return durations;
}

namespace {

std::vector<MeshInterval> replan_intervals(const PlanStart& from, int phase) {
  std::vector<MeshInterval> ivs;
  const std::vector<double>& e = from.interval_edges[phase];
  for (std::size_t k = 0; k + 1 < e.size(); ++k)
    ivs.push_back({e[k], e[k + 1], from.interval_points.empty() ? 5 : from.interval_points[phase][k]});
  return ivs;
}

// With initial_end_width 0: initial_intervals for the whole route, shared among the phases by their
// guessed duration, at least 4 per phase (a 20-leg survey starts from 80-odd intervals, not 20 x 16).
// Chebyshev spacing: intervals shorter near the phase ends, where a leg accelerates and brakes, and
// longer in its middle, where a long leg cruises.
std::vector<MeshInterval> chebyshev_intervals(const PlannerSettings& settings, int phases, double duration, double tf_guess, int pts) {
  const int K = phases == 1 ? std::max(1, settings.initial_intervals)
                            : std::max(std::min(4, std::max(1, settings.initial_intervals)),
                                       static_cast<int>(std::lround(settings.initial_intervals * duration / tf_guess)));
  const auto edge = [K](int k) { return k == 0 ? 0.0 : k == K ? 1.0 : 0.5 * (1.0 - std::cos(std::numbers::pi * k / K)); };
  std::vector<MeshInterval> ivs;
  for (int k = 0; k < K; ++k) ivs.push_back({edge(k), edge(k + 1), pts});
  return ivs;
}

}  // namespace

Mesh initial_mesh(const PlannerSettings& settings, const std::vector<double>& durations, double tf_guess, const PlanStart* from) {
  Mesh mesh;
  const int phases = static_cast<int>(durations.size());
  const int pts = std::max(2, settings.initial_points);
  for (int p = 0; p < phases; ++p) {
    if (from && !from->interval_edges.empty()) {
      mesh.phases.push_back(replan_intervals(*from, p));
    } else if (settings.initial_end_width > 0.0) {
      // Widths in seconds: a leg accelerates and brakes at a hover end over about the same time whatever
      // its length, so the first interval there has a fixed width; at a waypoint, which is flown through,
      // a wider one. They grow geometrically toward the phase's middle, where a long leg cruises.
      const double a = p == 0 ? settings.initial_end_width : settings.initial_waypoint_width;
      const double b = p + 1 == phases ? settings.initial_end_width : settings.initial_waypoint_width;
      mesh.phases.push_back(graded_intervals(durations[p], a, b, settings.initial_growth, settings.initial_max_width,
                                             settings.initial_middle_intervals, pts));
    } else {
      mesh.phases.push_back(chebyshev_intervals(settings, phases, durations[p], tf_guess, pts));
    }
  }
  return mesh;
}

}  // namespace quadjoule::detail
