#pragma once
// Private: one mesh's collocation NLP solved by IPOPT (the planner's NLP backend). The IPOPT application
// is set up once per plan and reused for every mesh; each solve sets its tolerance, time budget and start
// (cold, or warm from the last mesh's interpolated multipliers with a small barrier).

#include <IpIpoptApplication.hpp>

#include <atomic>
#include <functional>
#include <string>
#include <vector>

#include "collocation_nlp.hpp"
#include "quadjoule/plan/planner.hpp"

namespace quadjoule::detail {

/// How one mesh's NLP ended.
enum class MeshSolveStatus {
  Optimal,          ///< converged to the tolerance
  Acceptable,       ///< converged to the acceptable tolerance
  TimedOut,         ///< the CPU-time limit or the deadline (or the stop flag) ended it
  Infeasible,       ///< locally infeasible
  IterationLimit,   ///< max_nlp_iterations
  Failed,           ///< any other failure (`code` holds IPOPT's status)
};

struct MeshSolve {
  MeshSolveStatus status = MeshSolveStatus::Failed;
  int code = 0;                 ///< IPOPT's ApplicationReturnStatus
  int iterations = 0;           ///< NLP iterations, summed over a warm try and its cold retry
  bool warm = false;            ///< the solution came from the warm start
  std::vector<double> solution;
  Multipliers multipliers;
  [[nodiscard]] bool ok() const { return status == MeshSolveStatus::Optimal || status == MeshSolveStatus::Acceptable; }
  /// "optimal", "acceptable" or "ipopt status N" (plan.json's per-mesh status).
  [[nodiscard]] std::string text() const;
};

/// What a mesh solve is asked for.
struct MeshSolveRequest {
  double tolerance = 1e-9;        ///< IPOPT tol
  /// s of wall time left, asked at the start of each attempt (a cold retry gets what the warm try left)
  std::function<double()> budget = [] { return 1e20; };
  const Multipliers* warm = nullptr;  ///< start multipliers (warm start), or null for a cold start
  bool replan = false;            ///< a re-plan's first mesh (its guess the previous plan's remainder)
  bool near_replan = false;       ///< ... from a guess that is nearly the answer
  double near_mu_init = 1e-8;     ///< its monotone barrier's starting mu
};

class IpoptMeshSolver {
 public:
  explicit IpoptMeshSolver(const PlannerSettings& settings);
  /// False when IPOPT failed to initialise (no solve is possible).
  [[nodiscard]] bool ready() const { return ready_; }
  /// Solves the NLP of `layout` from `z0`; a warm solve that fails (other than by time) is retried cold.
  MeshSolve solve(const OcpModel& model, const ProblemBounds& bounds, const Layout& layout, const std::vector<double>& z0,
                  const MeshSolveRequest& request);

 private:
  struct Attempt {
    Ipopt::ApplicationReturnStatus status;
    Ipopt::SmartPtr<CollocationNlp> nlp;
    int iterations;
  };
  Attempt attempt(const OcpModel& model, const ProblemBounds& bounds, const Layout& layout, const std::vector<double>& z0,
                  const MeshSolveRequest& request, bool use_warm);

  const PlannerSettings& settings_;
  Ipopt::SmartPtr<Ipopt::IpoptApplication> app_;
  bool ready_ = false;
};

}  // namespace quadjoule::detail
