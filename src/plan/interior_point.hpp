#pragma once
// Private: a primal-dual interior-point method for one mesh's collocation NLP whose Newton steps come
// from the staged Riccati solve (staged_newton.hpp; docs/solver.md). The barrier problem
//   min s_f f(z) - mu sum log(z - lo) - mu sum log(hi - z)   s.t.  c(z) = 0
// is solved for a falling mu (monotone: mu <- max(mu_min, min(0.2 mu, mu^1.5)) once its own error is
// below 10 mu; mu_min is tol / 10 unless set; or adaptive, settings.adaptive_mu: Mehrotra's probing
// while the KKT error falls, the monotone rule otherwise), each step [W + Sigma + delta I, J'; J, 0] (dz, lambda+) =
// -(grad, c) with Sigma the bound multipliers over the slacks and delta > 0 only while the reduced
// Hessian is not positive definite (inertia correction; delta I in IPOPT's scaled variables, so
// delta / scale^2 on each); the step is cut to the fraction-to-boundary rule and then by backtracking on
// IPOPT's filter (with one second-order correction of a rejected first trial, taken only where it passes
// the filter). After 5 cut steps in a row the full step is tried without the line search (IPOPT's
// watchdog), kept where the barrier problem's KKT error falls; three failed tries end the solve (it
// crawls). Steps after a cut one (on a cold mesh, after three) are damped (delta from 1e-4, growing
// while the steps stay cut). An acceptable point whose step must be cut below 1 % ends the solve,
// acceptable. Any number of phases (waypoints); the total-time row of more than one phase through a
// slack, or held for a fixed final time; no feasibility restoration. The bounds are relaxed by 1e-8 of their size, and a slack that
// falls below eps^0.75 of its bound's size has the bound moved out to that distance (IPOPT's
// bound_relax_factor and slack move: at a small barrier, tau = 1 - mu otherwise rounds slacks to zero).
// With the environment variable QUADJOULE_IPM_TRACE set, each iteration prints one line.

#include <atomic>
#include <string>
#include <vector>

#include "collocation_nlp.hpp"

namespace quadjoule::detail {

struct InteriorPointSettings {
  double tolerance = 1e-8;     ///< on the scaled KKT error (dual infeasibility, defects, complementarity)
  int max_iterations = 200;
  double mu_init = 0.1;
  double mu_min = 0.0;         ///< the final barrier (0: tolerance / 10)
  /// The adaptive barrier: mu chosen each iteration by Mehrotra's probing while the KKT error falls,
  /// the monotone barrier otherwise (IPOPT's mu_strategy adaptive with mu_oracle probing).
  bool adaptive_mu = false;
  /// A warm start: the unscaled NLP's multipliers (IPOPT's layout), null for none; with it the start
  /// point is pushed into its bounds by `warm_push` relative instead of 1e-2.
  const Multipliers* start = nullptr;
  double warm_push = 1e-6;
  const std::atomic<bool>* stop = nullptr;  ///< raised: the solve ends at the next iteration, timed out
  double time_limit = 1e20;                 ///< s of wall time; past it the solve ends, timed out
  int threads = 1;  ///< threads of the Newton step's condensing (StagedNewton; the same iterates on any count)
};

struct InteriorPointResult {
  bool converged = false;
  bool timed_out = false;      ///< the stop flag or the time limit ended it
  bool acceptable = false;     ///< converged to IPOPT's acceptable level (10 iterations within max(1e-6, 100 tol))
  int iterations = 0;
  double objective = 0.0;      ///< f (unscaled)
  double kkt_error = 0.0;
  std::string message;
  std::vector<double> z, lambda;
  Multipliers multipliers;     ///< of the unscaled NLP, in IPOPT's layout (lambda, z_lower, z_upper)
};

InteriorPointResult solve_interior_point(const OcpModel& model, const ProblemBounds& bounds, const Layout& layout,
                                         std::vector<double> z0, const InteriorPointSettings& settings = {});

}  // namespace quadjoule::detail
