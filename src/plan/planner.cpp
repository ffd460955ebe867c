// hp-adaptive LGR planner: solve on a mesh, estimate the error in each interval, raise the degree where
// the solution is smooth or split the interval where it is not, warm-start the next solve from the last
// solution (Patterson, Hager & Rao's ph method as used by GPOPS-II). docs/planner.md has the details.
#include "quadjoule/plan/planner.hpp"

#include <IpIpoptApplication.hpp>
#include <IpSolveStatistics.hpp>
#include <Eigen/LU>
#include <fmt/format.h>

#include <chrono>
#include <cmath>
#include <functional>
#include <numbers>

#include "collocation_nlp.hpp"
#include "quadjoule/io/error.hpp"

namespace quadjoule {

const char* to_string(PlanStatus s) {
  switch (s) {
    case PlanStatus::Solved: return "solved";
    case PlanStatus::MeshToleranceNotMet: return "mesh_tolerance_not_met";
    case PlanStatus::Infeasible: return "infeasible";
    case PlanStatus::IterationLimit: return "iteration_limit";
    case PlanStatus::SolverFailed: return "solver_failed";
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
  return {};
}

ProblemBounds make_bounds(const Params& params, const Mission& m, double tf_guess) {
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
  b.lower[os::phi] = b.lower[os::theta] = -angle;
  b.upper[os::phi] = b.upper[os::theta] = angle;
  for (int i = 0; i < 4; ++i) {
    b.lower[os::O1 + i] = (1.0 + pb.rotor_margin) * params.vehicle.rotor_speed_min;
    b.upper[os::O1 + i] = (1.0 - pb.rotor_margin) * params.vehicle.rotor_speed_max;
    b.lower[kOcpStates + i] = -pb.accel_fraction * params.actuator.accel_max;
    b.upper[kOcpStates + i] = pb.accel_fraction * params.actuator.accel_max;
  }
  const double h = params.hover_speed();
  b.start = hover_state(m.start, m.start_yaw, h);
  b.goal = hover_state(m.goal, m.goal_yaw, h);
  b.waypoints = m.waypoints;
  const double extent = std::max(1.0, (m.goal - m.start).cwiseAbs().maxCoeff());
  const double speed = std::max(1.0, 2.0 * (m.goal - m.start).norm() / tf_guess);
  const double scales[kOcpVars] = {extent, extent, extent, speed, speed, speed, 1, 1, 1, 5, 5, 5,
                                   h, h, h, h, pb.accel_fraction * params.actuator.accel_max,
                                   pb.accel_fraction * params.actuator.accel_max,
                                   pb.accel_fraction * params.actuator.accel_max,
                                   pb.accel_fraction * params.actuator.accel_max};
  std::copy(std::begin(scales), std::end(scales), b.scale.begin());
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

// Straight legs between the points with a minimum-jerk profile each, level attitude, hover rotors.
Guess straight_line_guess(const Params& params, const Mission& m, const std::vector<double>& durations) {
  std::vector<Vec3> points = {m.start};
  for (const auto& w : m.waypoints) points.push_back(w);
  points.push_back(m.goal);
  double total = 0.0;
  for (double d : durations) total += d;
  const double h = params.hover_speed();
  return [=](int phase, double t, double* z) {
    const double T = durations[phase];
    const double s = std::clamp(t / T, 0.0, 1.0);
    const Vec3 A = points[phase], B = points[phase + 1];
    const double pos = s * s * s * (10.0 - 15.0 * s + 6.0 * s * s);
    const double vel = 30.0 * s * s * (1.0 - s) * (1.0 - s) / T;
    std::fill(z, z + kOcpVars, 0.0);
    for (int i = 0; i < 3; ++i) {
      z[os::x + i] = A(i) + (B(i) - A(i)) * pos;
      z[os::vx + i] = (B(i) - A(i)) * vel;
    }
    double t_before = 0.0;
    for (int p = 0; p < phase; ++p) t_before += durations[p];
    z[os::psi] = m.start_yaw + (m.goal_yaw - m.start_yaw) * (t_before + t) / total;
    for (int i = 0; i < 4; ++i) z[os::O1 + i] = h;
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

Trajectory make_trajectory(const Params& params, const Layout& layout, const std::vector<double>& z, double control_limit) {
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
  return Trajectory(params, std::move(out), control_limit);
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

Mesh refine(const Mesh& mesh, const std::vector<double>& errors, const PlannerSettings& s) {
  Mesh out;
  std::size_t k = 0;
  for (const auto& phase : mesh.phases) {
    std::vector<MeshInterval> next;
    for (const MeshInterval& iv : phase) {
      const double e = errors[k++];
      if (e <= s.mesh_tolerance) {
        next.push_back(iv);
        continue;
      }
      const int P = std::max(1, static_cast<int>(std::ceil(std::log(e / s.mesh_tolerance) / std::log(static_cast<double>(iv.points)))));
      if (iv.points + P <= s.max_points) {
        next.push_back({iv.s0, iv.s1, iv.points + P});
      } else {
        const int B = std::max(2, static_cast<int>(std::ceil(static_cast<double>(iv.points + P) / s.min_points)));
        for (int b = 0; b < B; ++b)
          next.push_back({iv.s0 + (iv.s1 - iv.s0) * b / B, b + 1 == B ? iv.s1 : iv.s0 + (iv.s1 - iv.s0) * (b + 1) / B, s.min_points});
      }
    }
    out.phases.push_back(std::move(next));
  }
  return out;
}

}  // namespace

PlanResult plan_mission(const Params& params, const Mission& mission, const PlannerSettings& settings) {
  const auto t_start = std::chrono::steady_clock::now();
  PlanResult result;
  PlanInfo& info = result.info;
  info.phases = mission.phases();
  if (const std::string why = precheck(params, mission); !why.empty()) {
    info.status = PlanStatus::Infeasible;
    info.message = why;
    return result;
  }
  const OcpModel model(params);

  // Initial durations: total from a bang-bang estimate at ~5 m/s^2 over the path, split by leg length.
  std::vector<Vec3> points = {mission.start};
  for (const auto& w : mission.waypoints) points.push_back(w);
  points.push_back(mission.goal);
  std::vector<double> legs;
  double path = 0.0;
  for (std::size_t i = 0; i + 1 < points.size(); ++i) {
    legs.push_back(std::max(1e-3, (points[i + 1] - points[i]).norm()));
    path += legs.back();
  }
  double tf_guess = mission.final_time ? *mission.final_time : 2.0 * std::sqrt(path / 5.0) * std::sqrt(static_cast<double>(legs.size()));
  tf_guess = std::clamp(tf_guess, mission.tf_min, mission.tf_max);
  std::vector<double> durations;
  for (double l : legs) durations.push_back(tf_guess * l / path);

  const ProblemBounds bounds = make_bounds(params, mission, tf_guess);
  Mesh mesh;
  for (int p = 0; p < info.phases; ++p) {
    std::vector<MeshInterval> ivs;
    const int K = std::max(1, settings.initial_intervals);
    const int pts = std::max(2, settings.initial_points);
    for (int k = 0; k < K; ++k) ivs.push_back({static_cast<double>(k) / K, k + 1 == K ? 1.0 : static_cast<double>(k + 1) / K, pts});
    mesh.phases.push_back(std::move(ivs));
  }

  Ipopt::SmartPtr<Ipopt::IpoptApplication> app = IpoptApplicationFactory();
  app->RethrowNonIpoptException(false);
  app->Options()->SetIntegerValue("print_level", settings.print_level);
  app->Options()->SetStringValue("sb", "yes");
  app->Options()->SetNumericValue("tol", settings.nlp_tolerance);
  app->Options()->SetNumericValue("acceptable_tol", std::max(1e-6, 100 * settings.nlp_tolerance));
  app->Options()->SetIntegerValue("max_iter", settings.max_nlp_iterations);
  app->Options()->SetNumericValue("max_cpu_time", settings.max_cpu_seconds);
  app->Options()->SetStringValue("nlp_scaling_method", "user-scaling");
  app->Options()->SetStringValue("mu_strategy", "adaptive");
  // MUMPS: a tight workspace (IPOPT grows it on demand) and AMD ordering; both measured several times
  // faster than the defaults on this problem's KKT systems (docs/planner.md).
  app->Options()->SetIntegerValue("mumps_mem_percent", 100);
  app->Options()->SetIntegerValue("mumps_pivot_order", 0);
  app->Options()->SetStringValue("hessian_approximation", settings.hessian == HessianMode::Exact ? "exact" : "limited-memory");
  if (app->Initialize() != Ipopt::Solve_Succeeded) {
    info.status = PlanStatus::SolverFailed;
    info.message = "IPOPT failed to initialise";
    return result;
  }

  RuleCache rules;
  Guess guess = straight_line_guess(params, mission, durations);
  Trajectory last;
  std::unique_ptr<Layout> last_layout;
  std::vector<double> last_z;
  for (int it = 0; it < std::max(1, settings.max_mesh_iterations); ++it) {
    auto layout = std::make_unique<Layout>(mesh, rules);
    std::vector<double> z0 = sample_guess(*layout, guess, durations);
    Ipopt::SmartPtr<CollocationNlp> nlp = new CollocationNlp(model, mission, bounds, *layout, z0, settings.hessian == HessianMode::Exact);
    const auto t0 = std::chrono::steady_clock::now();
    const Ipopt::ApplicationReturnStatus st = app->OptimizeTNLP(Ipopt::GetRawPtr(nlp));
    MeshIterationInfo mi;
    mi.intervals = mesh.total_intervals();
    mi.points = mesh.total_points();
    mi.solve_time = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    const Ipopt::SmartPtr<Ipopt::SolveStatistics> stats = app->Statistics();
    mi.nlp_iterations = Ipopt::IsValid(stats) ? stats->IterationCount() : 0;
    info.nlp_iterations += mi.nlp_iterations;
    const bool ok = st == Ipopt::Solve_Succeeded || st == Ipopt::Solved_To_Acceptable_Level;
    mi.nlp_status = ok ? (st == Ipopt::Solve_Succeeded ? "optimal" : "acceptable") : fmt::format("ipopt status {}", static_cast<int>(st));
    if (!ok) {
      info.history.push_back(mi);
      if (st == Ipopt::Infeasible_Problem_Detected) {
        info.status = PlanStatus::Infeasible;
        info.message = fmt::format("IPOPT found the problem locally infeasible on mesh iteration {} (goal out of reach within the bounds and tf_max?)", it + 1);
      } else if (st == Ipopt::Maximum_Iterations_Exceeded || st == Ipopt::Maximum_CpuTime_Exceeded) {
        info.status = PlanStatus::IterationLimit;
        info.message = fmt::format("IPOPT stopped at its {} limit on mesh iteration {}", st == Ipopt::Maximum_Iterations_Exceeded ? "iteration" : "time", it + 1);
      } else {
        info.status = PlanStatus::SolverFailed;
        info.message = fmt::format("IPOPT failed with status {} on mesh iteration {}", static_cast<int>(st), it + 1);
      }
      info.solve_time = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
      return result;
    }
    last_z = nlp->solution();
    last = make_trajectory(params, *layout, last_z, bounds.upper[kOcpStates]);
    std::vector<double> errors;
    for (const IntervalLayout& iv : layout->intervals) errors.push_back(interval_error(model, iv, *layout, last_z, rules));
    mi.mesh_error = *std::max_element(errors.begin(), errors.end());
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
    last_layout = std::move(layout);
    if (mi.mesh_error <= settings.mesh_tolerance) break;
    Mesh next = refine(mesh, errors, settings);
    if (next.total_points() > settings.max_total_points) break;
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
  const MeshIterationInfo& final_it = info.history.back();
  info.tf = final_it.tf;
  info.energy = final_it.energy;
  info.mesh_error = final_it.mesh_error;
  info.mesh_intervals = final_it.intervals;
  info.nodes = final_it.points;
  info.status = final_it.mesh_error <= settings.mesh_tolerance ? PlanStatus::Solved : PlanStatus::MeshToleranceNotMet;
  if (info.status == PlanStatus::MeshToleranceNotMet)
    info.message = fmt::format("mesh error {:.2e} above the tolerance {:.1e} after {} mesh iterations", info.mesh_error, settings.mesh_tolerance, info.history.size());
  result.trajectory = std::move(last);
  info.solve_time = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
  return result;
}

std::vector<SweepPoint> sweep_final_time(const Params& params, const Mission& mission, const PlannerSettings& settings,
                                         double tf_from, double tf_to, int count) {
  if (count < 1 || !(tf_from > 0.0) || !(tf_to >= tf_from))
    throw InputError(fmt::format("sweep: need 0 < A <= B and N >= 1 (got {}:{}:{})", tf_from, tf_to, count));
  std::vector<SweepPoint> out;
  for (int i = 0; i < count; ++i) {
    Mission m = mission;
    const double tf = count == 1 ? tf_from : tf_from + (tf_to - tf_from) * i / (count - 1);
    m.final_time = tf;
    m.tf_min = std::min(m.tf_min, tf);
    m.tf_max = std::max(m.tf_max, tf);
    const PlanResult r = plan_mission(params, m, settings);
    out.push_back({tf, r.info.status, succeeded(r.info.status) ? r.info.energy : std::nan(""), r.info.mesh_error, r.info.nodes});
  }
  return out;
}

}  // namespace quadjoule
