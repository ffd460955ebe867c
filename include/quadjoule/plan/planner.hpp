#pragma once
// The least-energy planner: Legendre-Gauss-Radau collocation on an hp-adaptive mesh, solved by IPOPT
// (docs/planner.md). One call, one result: a status, an info struct, the trajectory.

#include <string>
#include <vector>

#include <atomic>

#include "quadjoule/model/params.hpp"
#include "quadjoule/plan/mission.hpp"
#include "quadjoule/plan/trajectory.hpp"

namespace quadjoule {

enum class PlanStatus : int {
  Solved = 0,                ///< NLP solved and the mesh error is below the tolerance
  MeshToleranceNotMet = 1,   ///< the best solved mesh, above the tolerance: the mesh budget or the time limit
                             ///< ran out, or a later mesh's NLP failed (the message says which)
  Infeasible = -1,           ///< no trajectory satisfies the bounds (IPOPT or the mission's own check)
  IterationLimit = -2,       ///< IPOPT stopped at its iteration or time limit
  SolverFailed = -3,         ///< any other IPOPT failure; or the best solved mesh's error is above
                             ///< kMeshErrorUnflyable (not accurate enough to fly), unless the time limit
                             ///< or the stop flag ended the solve
  Interrupted = -4,          ///< PlannerSettings::stop was raised before any mesh was solved
};
/// The mesh error (relative) past which the best solved mesh is a failure, not mesh_tolerance_not_met.
inline constexpr double kMeshErrorUnflyable = 0.1;
const char* to_string(PlanStatus s);
inline bool succeeded(PlanStatus s) { return static_cast<int>(s) >= 0; }

enum class HessianMode { Exact, LimitedMemory };

/// Which NLP solver a mesh is solved with. Ipopt: IPOPT with MUMPS (the default and the reference).
/// Riccati: quadjoule's own interior point on the staged Riccati solve (docs/solver.md), for what it
/// covers so far (one phase); a mesh it does not cover or does not solve goes to IPOPT.
enum class PlanSolver { Ipopt, Riccati };

/// What the planner minimises. Time is the baseline of docs/compare.md: the same problem and bounds with
/// cost P_hover tf + time_energy_weight E (the small energy term makes the bang-bang rotor accelerations
/// of a pure minimum-time problem smooth enough for the mesh to converge).
enum class PlanObjective { Energy, Time };

struct PlannerSettings {
  double mesh_tolerance = 1e-6;   ///< target max relative state error per interval (GPOPS-II style estimate)
  int max_mesh_iterations = 12;   ///< NLP solves at most; raise for tighter tolerances
  /// The initial mesh per phase: intervals of initial_end_width s at a hover end (the first phase's
  /// start, the last one's end) and initial_waypoint_width s at a waypoint, each next one toward the
  /// phase's middle initial_growth times wider, at most initial_max_width s (durations of the route guess);
  /// the middle is split into equal intervals of at most initial_max_width s, but into no more than
  /// initial_middle_intervals (a long leg then starts from tens of intervals, not hundreds).
  /// With initial_end_width 0: initial_intervals Chebyshev-spaced intervals per phase (kept for
  /// bench_plan's scaling runs). Why these widths: docs/planner.md, "Why these defaults".
  double initial_end_width = 0.04;      ///< s
  double initial_waypoint_width = 0.3;  ///< s
  double initial_growth = 2.0;
  double initial_max_width = 4.0;       ///< s
  int initial_middle_intervals = 8;     ///< at most this many intervals in a phase's middle
  int initial_intervals = 16;     ///< with initial_end_width 0: per phase (shared by duration), Chebyshev-spaced
  int initial_points = 4;         ///< collocation points per interval of the initial mesh
  int min_points = 5;             ///< N_min: points per new subinterval when an interval is split
  int max_points = 7;             ///< N_max: above this an interval is split instead of raised in degree
                                  ///< (the factorization's work per node grows as N^2; docs/planner.md)
  /// An interval above the tolerance is raised in degree (or split) for refinement_target x
  /// mesh_tolerance, not for the tolerance itself: P = ceil(log(e / (target tol)) / log N). The error
  /// falls more slowly than N^-P. Smaller: fewer meshes near the tolerance, more nodes in each (docs/planner.md,
  /// "Why these defaults"). 1: the ph method as published.
  double refinement_target = 0.1;
  int max_total_points = 3000;    ///< refinement stops before the mesh exceeds this many collocation points
  double nlp_tolerance = 1e-9;    ///< IPOPT tol (scaled problem)
  int max_nlp_iterations = 1000;  ///< per NLP solve
  double max_cpu_seconds = 120.0; ///< per NLP solve
  double time_limit = 60.0;       ///< s of wall time for the whole solve; past it the best solved mesh is
                                  ///< returned (mesh_tolerance_not_met); 0: no limit
  /// MUMPS's weighted matching and scaling (mumps_permuting_scaling 7, IPOPT's default) in the analysis
  /// of each NLP's KKT matrix: fewer IPOPT iterations on a plan's own meshes, a one-off cost per mesh that
  /// a re-plan of a few iterations does not recover, so the re-planner turns it off (docs/planner.md and
  /// docs/replan.md, "Why these defaults").
  bool kkt_matching = true;
  bool warm_start = true;         ///< start each mesh's NLP from the last one's primal and dual solution
  /// With a margin for an unknown wind (Mission::uncertainty): also plan without it, so that PlanInfo::margin
  /// says what the margin cost (a second solve; plan_mission without a PlanStart only)
  bool margin_cost = true;
                                  ///< (interpolated) with a small barrier; a failed warm solve is retried cold
  double tf_max_speed = 1.0;      ///< m/s: without a mission tf_max, tf_max = max(60 s, route length / this)
  HessianMode hessian = HessianMode::Exact;
  PlanSolver solver = PlanSolver::Ipopt;  ///< the NLP solver of each mesh (PlanSolver)
  /// Threads of the riccati backend's Newton step (its intervals condensed in parallel; the iterates are
  /// the same on any count): 0, the hardware threads, at most four. IPOPT's MUMPS stays on one.
  int threads = 0;
  PlanObjective objective = PlanObjective::Energy;
  double time_energy_weight = 1e-2;  ///< with PlanObjective::Time, the weight of E beside P_hover tf
  /// W s^2/rad^2: the NLP's running cost gets yaw_rate_weight r^2 beside the motors' power (the reported
  /// energy is the motors' alone). The model has no yaw damping, so a constant yaw rate costs nothing and a
  /// long cruise's heading is a flat direction of the problem, on which IPOPT spends iterations and the
  /// mesh nodes. Larger: less heading change and fewer iterations, a plan further from the least-energy
  /// one (docs/planner.md, "Why these defaults"). 0: the problem of docs/ocp.md exactly.
  double yaw_rate_weight = 0.1;
  /// W s^4/rad^4: the NLP's running cost gets rotor_accel_weight sum_i alpha_i^2 beside the motors' own
  /// c6 alpha_i^2 (the reported energy is still the motors'). An opt-in speed setting, not the least-energy
  /// answer: the rotor accelerations are a nearly flat direction of the problem over a cruise (c6 = 2.9e-6
  /// for the Hummingbird's motors), and a heavier weight smooths them, so the mesh needs fewer nodes and
  /// the plan costs a little more (docs/planner.md, "Why these defaults"). 0: the exact problem.
  double rotor_accel_weight = 0.0;
  int print_level = 0;            ///< IPOPT output, 0 silent .. 12
  /// Raised (by a signal handler, another thread) to stop at the next IPOPT iteration: the best solved
  /// mesh is returned (mesh_tolerance_not_met, PlanInfo::interrupted), or Interrupted if there is none.
  const std::atomic<bool>* stop = nullptr;
};

struct MeshIterationInfo {
  int intervals = 0, points = 0, nlp_iterations = 0;
  bool warm = false;              ///< started from the last mesh's primal and dual solution
  double mesh_error = 0.0, energy = 0.0, tf = 0.0, solve_time = 0.0;
  std::string nlp_status;
  std::string solver = "ipopt";   ///< what solved the mesh: "ipopt", "riccati", "riccati (retry)" (docs/solver.md) or "ipopt (fallback)"
};

/// What the margin for an unknown wind (Mission::uncertainty, docs/ocp.md) took: its reserves and the
/// energy against the plan without it.
struct MarginInfo {
  double wind = 0.0;                ///< W [m/s]
  double clearance = 0.0;           ///< m
  double tilt_reserve = 0.0;        ///< rad, off the roll and pitch bound
  double drag_at_rest = 0.0;        ///< N, of W on the vehicle at rest
  bool compared = false;            ///< the plan without the margin was made (PlannerSettings::margin_cost)
  std::string unmargined_status;    ///< its status
  double unmargined_energy = 0.0;   ///< J
  double unmargined_tf = 0.0;       ///< s
};

struct PlanInfo {
  PlanStatus status = PlanStatus::SolverFailed;
  std::string message;            ///< one line, the reason on failure
  double tf = 0.0;                ///< s
  double energy = 0.0;            ///< J
  int phases = 1;
  int mesh_intervals = 0;
  int nodes = 0;                  ///< collocation points of the final mesh
  double mesh_error = 0.0;
  int nlp_iterations = 0;         ///< summed over mesh iterations
  double solve_time = 0.0;        ///< s, wall
  bool interrupted = false;       ///< PlannerSettings::stop ended the solve
  std::vector<MeshIterationInfo> history;
  std::optional<MarginInfo> margin;  ///< with a margin for an unknown wind
};

struct PlanResult {
  PlanInfo info;
  Trajectory trajectory;  ///< empty unless succeeded(info.status)
};

/// One point of an energy-against-final-time sweep.
struct SweepPoint {
  double tf = 0.0;      ///< s (fixed)
  PlanStatus status = PlanStatus::SolverFailed;
  double energy = 0.0;  ///< J (NaN when the solve failed)
  double mesh_error = 0.0;
  int nodes = 0;
  std::string message;  ///< the planner's reason when the point failed
};

/// Solves the fixed-final-time problem at `count` final times evenly spaced in [tf_from, tf_to]; the
/// minimum of the energy curve is the free-time optimum. Failed points carry their status.
std::vector<SweepPoint> sweep_final_time(const Params& params, const Mission& mission, const PlannerSettings& settings,
                                         double tf_from, double tf_to, int count);
/// The same at the given final times [s] (each > 0), in their order.
std::vector<SweepPoint> sweep_final_times(const Params& params, const Mission& mission, const PlannerSettings& settings,
                                          const std::vector<double>& final_times);

/// Solves the least-energy problem for `mission`. Never throws for solver trouble: it is in info.status.
/// Throws InputError for a malformed mission (bad bounds).
PlanResult plan_mission(const Params& params, const Mission& mission, const PlannerSettings& settings = {});

/// The speed bound a plan keeps [m/s]: the smaller of the vehicle's `speed_max` (0: none) and the
/// mission's `bounds.speed_max`; infinity for none.
double effective_speed_max(const Params& params, const Mission& mission);
/// Why the mission's events cannot be flown to (empty: they can): an event's goal or waypoint below
/// z_min, outside the geofence or inside an obstacle, each grown by the clearance of the mission's
/// margin for an unknown wind (uncertainty.clearance) as the planner grows them for the start and goal.
std::string event_refusal(const Params& params, const Mission& mission);

/// Where a re-plan starts (docs/replan.md): a state in flight instead of the hover at mission.start, and a
/// previous plan's remainder as the initial guess and mesh.
struct PlanStart {
  OcpState state = OcpState::Zero();  ///< the start state; the mission's start and start_yaw are taken from it
  /// The initial guess: `previous` sampled from `previous_t0` on, phase p lasting phase_durations[p] [s];
  /// its positions shifted smoothly (zero at the start, all of it at the end) by `goal_shift` [m], for a
  /// moved goal. Null: the route guess.
  const ReferenceTrajectory* previous = nullptr;
  double previous_t0 = 0.0;            ///< s
  std::vector<double> phase_durations; ///< one per phase of the mission; empty: from the route guess
  Vec3 goal_shift = Vec3::Zero();
  /// Initial mesh per phase: interval edges as fractions of the phase, 0 = e_0 < ... < e_K = 1 (empty: the
  /// default initial mesh), and each interval's collocation points (K per phase; empty: 5 each).
  std::vector<std::vector<double>> interval_edges;
  std::vector<std::vector<int>> interval_points;
  /// The guess is nearly the answer (the previous plan, same goal and wind): the first mesh is solved with
  /// IPOPT's monotone barrier from `mu_init`, which stays near it; false: the adaptive barrier.
  bool near = false;
  double mu_init = 1e-8;
};

/// The least-energy problem from `start` (a re-plan in flight) to the mission's waypoints and goal.
PlanResult plan_mission(const Params& params, const Mission& mission, const PlannerSettings& settings,
                        const PlanStart& start);

}  // namespace quadjoule
