// hp-adaptive LGR planner: solve on a mesh, estimate the error in each interval, raise the degree where
// the solution is smooth or split the interval where it is not, warm-start the next solve from the last
// solution (Patterson, Hager & Rao's ph method as used by GPOPS-II). docs/planner.md has the details.
// This file is the driver; the steps live beside it: problem_setup (checks, bounds, the NLP's cost),
// initial_guess (route guess, first mesh), ipopt_mesh_solver (one mesh's NLP), mesh_solution (what is
// read off a solved mesh), transcription (the mesh, its layout and the refinement rule), sweep.
#include "quadjoule/plan/planner.hpp"

#if defined(__GLIBC__)
#include <malloc.h>
#endif
#include <fmt/format.h>

#include <chrono>
#include <cmath>
#include <limits>
#include <memory>
#include <mutex>
#include <optional>
#include <thread>

#include "initial_guess.hpp"
#include "interior_point.hpp"
#include "ipopt_mesh_solver.hpp"
#include "mesh_solution.hpp"
#include "problem_setup.hpp"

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

using namespace detail;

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

/// Debian's sequential MUMPS behind IPOPT keeps global state (its stub MPI): two solves on two threads at
/// once abort the process ("PB allocation in DMUMPS_LOAD_INIT", seen with mc --replan on 2 threads). One
/// solve at a time per process; the others wait.
std::mutex& solver_mutex() {
  static std::mutex m;
  return m;
}

class Stopwatch {
 public:
  [[nodiscard]] double elapsed() const { return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0_).count(); }

 private:
  std::chrono::steady_clock::time_point t0_ = std::chrono::steady_clock::now();
};

/// The mission as planned (a re-plan's start; tf_max from the route where the mission leaves it 0), its
/// speed bound in force and its route guess.
struct PlanProblem {
  Mission mission;
  double speed_max = 0.0;
  RouteGuess route;
};

PlanProblem prepare(const Params& params, const Mission& mission_in, const PlannerSettings& settings, const PlanStart* from) {
  PlanProblem pb{mission_in, 0.0, {}};
  Mission& mission = pb.mission;
  if (from) {
    mission.start = from->state.segment<3>(os::x);
    mission.start_yaw = from->state(os::psi);
  }
  pb.speed_max = effective_speed_max(params, mission);
  const double accel_guess = 4.0;  // m/s^2 along the route: about 25 deg of tilt
  const double cruise = cruise_speed(params, pb.speed_max);
  pb.route = route_guess(mission, std::min(cruise, 0.95 * pb.speed_max), accel_guess);
  if (mission.tf_max == 0.0)
    mission.tf_max = std::min(3600.0, std::max({60.0, pb.route.length() / settings.tf_max_speed, mission.final_time.value_or(0.0)}));
  return pb;
}

/// The hp loop's state from one mesh to the next.
struct Refinement {
  Trajectory last;                      ///< the last solved mesh's trajectory
  std::unique_ptr<Layout> last_layout;  ///< null until a mesh is solved
  std::vector<double> last_z;
  std::optional<MultiplierDensity> density;
  std::string stop_reason;              ///< why refinement ended above the tolerance
  bool time_ran_out = false;            ///< ... because PlannerSettings::time_limit ran out
  bool polish = false;                  ///< solving the last mesh again, from its own solution, to nlp_tolerance
  bool retried_first = false;           ///< the first mesh failed once and is being solved again on halved intervals
  double last_error = 1.0;
};

/// The NLP tolerance of the next solve: about a thousandth of the mesh error reached (1e-6 on the first
/// mesh), since tighter is wasted on a mesh that is refined next; nlp_tolerance for a polish, and within
/// a factor 10 of the mesh tolerance, where the mesh is likely the last (a polish after a loose solve
/// cost about as many iterations as the solve).
double mesh_nlp_tolerance(const PlannerSettings& settings, const Refinement& r) {
  const bool near_final = r.last_error <= 10.0 * settings.mesh_tolerance;
  return r.polish || near_final ? settings.nlp_tolerance : std::clamp(1e-3 * std::min(r.last_error, 1e-3), settings.nlp_tolerance, 1e-6);
}

Mesh halved(const Mesh& mesh) {
  Mesh out = mesh;
  for (auto& phase : out.phases) {
    std::vector<MeshInterval> ivs;
    for (const MeshInterval& iv : phase) {
      const double mid = 0.5 * (iv.s0 + iv.s1);
      ivs.push_back({iv.s0, mid, iv.points});
      ivs.push_back({mid, iv.s1, iv.points});
    }
    phase = std::move(ivs);
  }
  return out;
}

enum class AfterFailure { Retry, KeepBest, Fail };

/// A mesh whose NLP failed (mesh iteration `it`, from 0). The first mesh of a mission that passed the
/// checks is solved once more on halved intervals, from the same route guess (measured: forest at a
/// fixed 7.2553 s failed with IPOPT status -2 and solves this way). Past a solved mesh, the best solved
/// mesh stands, above the tolerance (never empty-handed). Otherwise the plan fails with a status.
AfterFailure after_failed_mesh(const PlannerSettings& settings, const MeshSolve& s, int it, const Stopwatch& clock,
                               Refinement& r, Mesh& mesh, PlanInfo& info) {
  const bool time_out = s.status == MeshSolveStatus::TimedOut;
  const bool stopped = settings.stop != nullptr && settings.stop->load();
  if (!r.last_layout && !r.retried_first && !time_out && !stopped && s.status != MeshSolveStatus::Infeasible) {
    r.retried_first = true;
    mesh = halved(mesh);
    return AfterFailure::Retry;
  }
  info.interrupted = stopped;
  if (r.last_layout) {
    r.time_ran_out = !stopped && time_out && settings.time_limit > 0.0 && clock.elapsed() >= settings.time_limit - 0.05;
    r.stop_reason = stopped         ? fmt::format("interrupted on mesh iteration {}", it + 1)
                    : r.time_ran_out ? fmt::format("the time limit of {:g} s ran out on mesh iteration {}", settings.time_limit, it + 1)
                                     : fmt::format("the NLP of mesh iteration {} failed ({})", it + 1, s.text());
    return AfterFailure::KeepBest;
  }
  if (stopped) {
    info.status = PlanStatus::Interrupted;
    info.message = fmt::format("interrupted on mesh iteration {}, before any mesh was solved", it + 1);
  } else if (s.status == MeshSolveStatus::Infeasible) {
    info.status = PlanStatus::Infeasible;
    info.message = fmt::format("IPOPT found the problem locally infeasible on mesh iteration {} (goal out of reach within the bounds and tf_max?)", it + 1);
  } else if (s.status == MeshSolveStatus::IterationLimit || time_out) {
    info.status = PlanStatus::IterationLimit;
    info.message = fmt::format("IPOPT stopped at its {} limit on mesh iteration {}", s.status == MeshSolveStatus::IterationLimit ? "iteration" : "time", it + 1);
  } else {
    info.status = PlanStatus::SolverFailed;
    info.message = fmt::format("IPOPT failed with status {} on mesh iteration {}", s.code, it + 1);
  }
  info.solve_time = clock.elapsed();
  return AfterFailure::Fail;
}

/// Reads a solved mesh off its solution: the trajectory, the interval errors (returned), the phase
/// durations, tf and energy into `mi`, and the multipliers for the next warm start.
std::vector<double> record_solved_mesh(const Params& params, const OcpModel& model, const ProblemBounds& bounds, const Mission& mission,
                                       std::unique_ptr<Layout> layout, MeshSolve& s, RuleCache& rules, Refinement& r,
                                       std::vector<double>& durations, MeshIterationInfo& mi) {
  r.last_z = std::move(s.solution);
  r.last = make_trajectory(params, *layout, r.last_z, bounds.upper[kOcpStates], mission.wind);
  std::vector<double> errors;
  for (const IntervalLayout& iv : layout->intervals) errors.push_back(interval_error(model, iv, *layout, r.last_z, rules));
  mi.mesh_error = *std::max_element(errors.begin(), errors.end());
  r.last_error = mi.mesh_error;
  mi.tf = 0.0;
  for (int p = 0; p < layout->phases; ++p) {
    durations[p] = r.last_z[layout->duration_col(p)];
    mi.tf += durations[p];
  }
  mi.energy = mesh_energy(model, *layout, r.last_z);
  r.density.emplace(*layout, r.last_z, s.multipliers, static_cast<int>(bounds.path.size()));
  r.last_layout = std::move(layout);
  return errors;
}

enum class AfterSolve { Polish, Done, Refine };

/// What follows a solved mesh: a polish (the same mesh warm from its own solution, to nlp_tolerance),
/// the end (converged, or a budget ran out: `stop_reason` says which), or a refined mesh.
AfterSolve after_solved_mesh(const PlannerSettings& settings, const MeshIterationInfo& mi, double tol, int it,
                             const Stopwatch& clock, const std::vector<double>& errors, Refinement& r, Mesh& mesh) {
  if (mi.mesh_error <= settings.mesh_tolerance) {
    if (r.polish || tol <= settings.nlp_tolerance) return AfterSolve::Done;
    r.polish = true;
    return AfterSolve::Polish;
  }
  r.polish = false;  // a polished mesh whose error estimate rose above the tolerance is refined further
  if (it + 1 == std::max(1, settings.max_mesh_iterations)) {
    r.stop_reason = fmt::format("{} mesh iterations (max_mesh_iterations)", it + 1);
    return AfterSolve::Done;
  }
  if (settings.time_limit > 0.0 && clock.elapsed() >= settings.time_limit) {
    r.stop_reason = fmt::format("the time limit of {:g} s ran out after mesh iteration {}", settings.time_limit, it + 1);
    r.time_ran_out = true;
    return AfterSolve::Done;
  }
  Mesh next = refine(mesh, errors, settings.mesh_tolerance, settings.refinement_target, settings.min_points, settings.max_points);
  if (next.total_points() > settings.max_total_points) {
    r.stop_reason = fmt::format("the next mesh would exceed {} points (max_total_points)", settings.max_total_points);
    return AfterSolve::Done;
  }
  mesh = std::move(next);
  return AfterSolve::Refine;
}

/// quadjoule's interior point on one mesh: warm from the request's multipliers where it has them.
/// `retry`: a warm mesh's second try after the first failed, from IPOPT's warm barrier (adaptive from
/// 1e-6, at most 100 iterations) instead of the final one.
InteriorPointResult riccati_attempt(const PlannerSettings& settings, const OcpModel& model, const ProblemBounds& bounds, const Layout& layout,
                                    const std::vector<double>& z0, const MeshSolveRequest& request, bool retry = false) {
  const bool warm = request.warm != nullptr;
  InteriorPointSettings ips;
  ips.tolerance = std::max(request.tolerance, 1e-9);
  ips.max_iterations = std::min(settings.max_nlp_iterations, 300);
  ips.start = request.warm;
  // Warm: at the final barrier, tol / 1000 (docs/solver.md: at tol / 10 the barrier's pull off the
  // bounds held long_1km's warm meshes 0.5-1.5 J above the optimum, growing with the nodes, and the
  // refinement chased that error to 471 intervals against IPOPT's 100); a re-plan's first mesh from a
  // guess that is nearly its answer: from the re-plan's small barrier, as IPOPT is.
  ips.mu_min = warm ? ips.tolerance / 1000.0 : 0.0;
  ips.mu_init = warm ? ips.mu_min : request.near_replan ? std::max(request.near_mu_init, ips.tolerance / 10.0) : 0.1;
  // A re-plan's first mesh from a guess that is not nearly its answer (a new wind, a moved goal): the
  // adaptive barrier (docs/solver.md: bench_replan in a 5 m/s wind p50 70 -> 52 ms, p95 175 -> 154 ms).
  // The plan's own first mesh keeps the monotone one: adaptive there was faster on most missions but
  // sent survey_20 from 5 to 24 s and long_2km from 1 to 2.9 s (a later warm mesh failed and went to
  // IPOPT), and the random missions' median from 0.59 to 0.63 s.
  ips.adaptive_mu = !warm && request.replan && !request.near_replan;
  if (retry) {
    ips.mu_init = std::max(1e-6, ips.mu_min);
    ips.adaptive_mu = true;
    ips.max_iterations = std::min(ips.max_iterations, 100);
  }
  ips.stop = settings.stop;
  ips.time_limit = std::min(settings.max_cpu_seconds, request.budget());
  // 0: the hardware threads, at most four (the Riccati recursion between the condensings is sequential,
  // about half a step on two threads: more threads gain little and spin idle through it).
  ips.threads = settings.threads > 0 ? settings.threads : static_cast<int>(std::clamp(std::thread::hardware_concurrency(), 1u, 4u));
  return solve_interior_point(model, bounds, layout, z0, ips);
}

/// IPOPT's mesh solver, made when a mesh first needs it: the own solver's plans and re-plans mostly
/// never do, and making it (IPOPT's application and options) cost about 1.6 ms a plan.
class IpoptOnDemand {
 public:
  explicit IpoptOnDemand(const PlannerSettings& settings) : settings_(settings) {}
  /// The solver, or null where IPOPT failed to initialise.
  IpoptMeshSolver* get() {
    if (!solver_) solver_ = std::make_unique<IpoptMeshSolver>(settings_);
    return solver_->ready() ? solver_.get() : nullptr;
  }
  /// Drops the solver and what its last solve kept (MUMPS's factors and workspace: 14 MB of survey_20's
  /// heap through the own solver's later meshes); the next get() makes a new one.
  void release() { solver_.reset(); }

 private:
  const PlannerSettings& settings_;
  std::unique_ptr<IpoptMeshSolver> solver_;
};

/// One mesh's NLP: quadjoule's interior point where asked for, IPOPT otherwise or when it does not
/// converge. A warm mesh that the interior point does not solve from the final barrier is tried once
/// more from IPOPT's warm barrier before IPOPT gets it (docs/solver.md: the steps there stay short when
/// the interpolated point is far from the new mesh's answer; IPOPT cost 1.9-6.8 s on those meshes).
/// `used` receives "riccati", "riccati (retry)", "ipopt" or "ipopt (fallback)". The interior point stops
/// at the stop flag and the mesh's time budget as IPOPT does, with no fallback.
MeshSolve solve_mesh(const PlannerSettings& settings, IpoptOnDemand& ipopt, const OcpModel& model, const ProblemBounds& bounds,
                     const Layout& layout, const std::vector<double>& z0, const MeshSolveRequest& request, std::string& used) {
  used = "ipopt";
  if (settings.solver == PlanSolver::Riccati) {
    InteriorPointResult r = riccati_attempt(settings, model, bounds, layout, z0, request);
    const bool retried = !r.converged && !r.timed_out && request.warm != nullptr;
    if (retried) {
      const int first_try = r.iterations;  // counted with the retry's
      r = riccati_attempt(settings, model, bounds, layout, z0, request, true);
      r.iterations += first_try;
    }
    if (r.timed_out) {  // as IPOPT's time limit: no fallback, the planner keeps its best mesh
      MeshSolve s;
      s.status = MeshSolveStatus::TimedOut;
      s.iterations = r.iterations;
      used = "riccati";
      return s;
    }
    if (r.converged) {
      MeshSolve s;
      s.status = r.acceptable ? MeshSolveStatus::Acceptable : MeshSolveStatus::Optimal;
      s.iterations = r.iterations;
      s.warm = request.warm != nullptr;
      s.solution = std::move(r.z);
      s.multipliers = std::move(r.multipliers);
      used = retried ? "riccati (retry)" : "riccati";
      return s;
    }
    used = "ipopt (fallback)";
  }
  IpoptMeshSolver* solver = ipopt.get();
  if (!solver) {  // IPOPT failed to initialise: a failed mesh (ready() is checked first where IPOPT plans)
    MeshSolve s;
    s.status = MeshSolveStatus::Failed;
    return s;
  }
  MeshSolve s = solver->solve(model, bounds, layout, z0, request);
  if (settings.solver == PlanSolver::Riccati) ipopt.release();  // a fallback: the own solver takes the next mesh
  return s;
}

/// The plan's summary from the last solved mesh (the history's last entry with a mesh error).
void summarise(const PlannerSettings& settings, const Refinement& r, PlanInfo& info) {
  const MeshIterationInfo* final_it = nullptr;
  for (const auto& h : info.history)
    if (h.nlp_status == "optimal" || h.nlp_status == "acceptable") final_it = &h;
  info.tf = final_it->tf;
  info.energy = final_it->energy;
  info.mesh_error = final_it->mesh_error;
  info.mesh_intervals = final_it->intervals;
  info.nodes = final_it->points;
  info.status = final_it->mesh_error <= settings.mesh_tolerance ? PlanStatus::Solved : PlanStatus::MeshToleranceNotMet;
  if (info.status != PlanStatus::MeshToleranceNotMet) return;
  const std::string why = r.stop_reason.empty() ? "refinement stopped" : r.stop_reason;
  // Past a relative error of 10 % the best mesh is no trajectory to fly, whatever the tolerance asked
  // (a vehicle of 1e6 kg ended at 8.3 with exit 0): a failure, unless the user stopped the solve or its
  // time limit ran out (then the best mesh is what was asked for, and the note says what it is).
  const bool unflyable = info.mesh_error > kMeshErrorUnflyable;
  if (unflyable && !info.interrupted && !r.time_ran_out) {
    info.status = PlanStatus::SolverFailed;
    info.message = fmt::format("mesh error {:.2e} above {:g}, far above the tolerance {:.1e}: {}; the best solved mesh is not accurate enough "
                               "to fly",
                               info.mesh_error, kMeshErrorUnflyable, settings.mesh_tolerance, why);
    return;
  }
  info.message = fmt::format("mesh error {:.2e} above the tolerance {:.1e}: {}; the best solved mesh is returned{}", info.mesh_error,
                             settings.mesh_tolerance, why, unflyable ? ", not accurate enough to fly" : "");
}

std::optional<MarginInfo> margin_info(const Params& params, const Mission& mission) {
  const WindMargin w = wind_margin(mission, params);
  if (!w.active()) return std::nullopt;
  MarginInfo m;
  m.wind = w.wind;
  m.clearance = w.clearance;
  m.tilt_reserve = w.tilt;
  m.drag_at_rest = w.drag_at_rest;
  return m;
}

PlanResult plan_mission_from(const Params& params, const Mission& mission_in, const PlannerSettings& settings,
                             const PlanStart* from) {
  keep_workspaces_in_heap();
  const std::lock_guard<std::mutex> one_solve_at_a_time(solver_mutex());
  const Stopwatch clock;
  PlanResult result;
  PlanInfo& info = result.info;
  info.phases = mission_in.phases();
  // A re-plan keeps the margin for an unknown wind that its start (as flown) fits, and the mission's
  // clearance from obstacles and the geofence whatever the wind it keeps.
  Mission fitted = mission_in;
  if (from && mission_in.uncertainty.wind > 0.0) {
    fitted.uncertainty.wind = margin_the_start_fits(params, mission_in, from->state);
    fitted.uncertainty.clearance = wind_margin(mission_in, params).clearance;
  }
  info.margin = margin_info(params, fitted);

  // The problem: checks, the NLP's cost, the first guess and mesh.
  const PlanProblem pb = prepare(params, fitted, settings, from);
  std::string why = precheck(params, pb.mission);
  if (why.empty()) why = route_time_check(pb.mission, pb.route.length(), pb.speed_max);
  if (!why.empty()) {
    info.status = PlanStatus::Infeasible;
    info.message = why;
    return result;
  }
  const OcpModel model(params, pb.mission.wind);  // meters the energy
  const OcpModel nlp_model = objective_model(model, params, pb.mission, settings);
  double tf_guess = 0.0;
  std::vector<double> durations = initial_durations(pb.mission, pb.route, from, tf_guess);
  ProblemBounds bounds = make_bounds(params, pb.mission, tf_guess, pb.speed_max);
  if (from) std::copy(from->state.data(), from->state.data() + kOcpStates, bounds.start.begin());
  Mesh mesh = initial_mesh(settings, durations, tf_guess, from);
  IpoptOnDemand solver(settings);
  if (settings.solver == PlanSolver::Ipopt && !solver.get()) {
    info.status = PlanStatus::SolverFailed;
    info.message = "IPOPT failed to initialise";
    return result;
  }
  RuleCache rules;
  Guess guess = from && from->previous ? replan_guess(*from, durations) : flat_route_guess(params, pb.mission, pb.route, durations);

  // hp refinement: solve a mesh, estimate its error, polish, refine or stop.
  Refinement r;
  for (int it = 0; it < std::max(1, settings.max_mesh_iterations); ++it) {
    auto layout = std::make_unique<Layout>(mesh, rules);
    const std::vector<double> z0 = r.polish ? r.last_z : sample_guess(*layout, guess, durations);
    const double tol = mesh_nlp_tolerance(settings, r);
    Multipliers warm_start;
    if (settings.warm_start && r.density) warm_start = r.density->on(*layout, durations);
    MeshSolveRequest request;
    request.tolerance = tol;
    request.budget = [&] { return settings.time_limit > 0.0 ? std::max(1e-3, settings.time_limit - clock.elapsed()) : 1e20; };
    request.warm = settings.warm_start && r.density ? &warm_start : nullptr;
    request.replan = from && from->previous && !r.last_layout;
    request.near_replan = request.replan && from->near;
    request.near_mu_init = from ? from->mu_init : 0.0;
    const Stopwatch mesh_clock;
    MeshIterationInfo mi;
    MeshSolve s = solve_mesh(settings, solver, nlp_model, bounds, *layout, z0, request, mi.solver);
    mi.warm = s.warm;
    mi.nlp_iterations = s.iterations;
    mi.intervals = mesh.total_intervals();
    mi.points = mesh.total_points();
    mi.solve_time = mesh_clock.elapsed();
    mi.nlp_status = s.text();
    info.nlp_iterations += mi.nlp_iterations;
    if (!s.ok()) {
      info.history.push_back(mi);
      const AfterFailure next = after_failed_mesh(settings, s, it, clock, r, mesh, info);
      if (next == AfterFailure::Retry) {
        --it;
        continue;
      }
      if (next == AfterFailure::KeepBest) break;
      return result;
    }
    const std::vector<double> errors = record_solved_mesh(params, model, bounds, pb.mission, std::move(layout), s, rules, r, durations, mi);
    info.history.push_back(mi);
    const AfterSolve next = after_solved_mesh(settings, mi, tol, it, clock, errors, r, mesh);
    if (next == AfterSolve::Done) break;
    if (next == AfterSolve::Refine) guess = trajectory_guess(&r.last, durations);
  }
  summarise(settings, r, info);
  result.trajectory = std::move(r.last);
  info.solve_time = clock.elapsed();
  return result;
}

}  // namespace

PlanResult plan_mission(const Params& params, const Mission& mission, const PlannerSettings& settings) {
  PlanResult r = plan_mission_from(params, mission, settings, nullptr);
  if (!r.info.margin || !settings.margin_cost || !succeeded(r.info.status)) return r;
  // What the margin cost: the same mission without it.
  Mission exact = mission;
  exact.uncertainty = Uncertainty{};
  const PlanResult u = plan_mission_from(params, exact, settings, nullptr);
  MarginInfo& m = *r.info.margin;
  m.compared = true;
  m.unmargined_status = to_string(u.info.status);
  m.unmargined_energy = u.info.energy;
  m.unmargined_tf = u.info.tf;
  return r;
}

PlanResult plan_mission(const Params& params, const Mission& mission, const PlannerSettings& settings,
                        const PlanStart& start) {
  check_plan_start(mission, start);
  return plan_mission_from(params, mission, settings, &start);
}

}  // namespace quadjoule
