// One mesh's collocation NLP solved by IPOPT (ipopt_mesh_solver.hpp).
#include "ipopt_mesh_solver.hpp"

#include <IpSolveStatistics.hpp>
#include <fmt/format.h>

#include <algorithm>
#include <chrono>

namespace quadjoule::detail {

namespace {

MeshSolveStatus classify(Ipopt::ApplicationReturnStatus st) {
  switch (st) {
    case Ipopt::Solve_Succeeded: return MeshSolveStatus::Optimal;
    case Ipopt::Solved_To_Acceptable_Level: return MeshSolveStatus::Acceptable;
    case Ipopt::Maximum_CpuTime_Exceeded:
    case Ipopt::User_Requested_Stop: return MeshSolveStatus::TimedOut;
    case Ipopt::Infeasible_Problem_Detected: return MeshSolveStatus::Infeasible;
    case Ipopt::Maximum_Iterations_Exceeded: return MeshSolveStatus::IterationLimit;
    default: return MeshSolveStatus::Failed;
  }
}

}  // namespace

std::string MeshSolve::text() const {
  if (status == MeshSolveStatus::Optimal) return "optimal";
  if (status == MeshSolveStatus::Acceptable) return "acceptable";
  return fmt::format("ipopt status {}", code);
}

IpoptMeshSolver::IpoptMeshSolver(const PlannerSettings& settings) : settings_(settings), app_(IpoptApplicationFactory()) {
  app_->RethrowNonIpoptException(false);
  app_->Options()->SetIntegerValue("print_level", settings.print_level);
  app_->Options()->SetStringValue("sb", "yes");
  app_->Options()->SetIntegerValue("max_iter", settings.max_nlp_iterations);
  app_->Options()->SetStringValue("nlp_scaling_method", "user-scaling");
  // MUMPS: a tight workspace (IPOPT grows it on demand) and AMD ordering; both measured several times
  // faster than the defaults on this problem's KKT systems (docs/planner.md).
  app_->Options()->SetIntegerValue("mumps_mem_percent", 100);
  app_->Options()->SetIntegerValue("mumps_pivot_order", 0);
  if (!settings.kkt_matching) app_->Options()->SetIntegerValue("mumps_permuting_scaling", 0);
  // The watchdog after 3 shortened steps instead of 10: the line search's long runs of cut steps (the
  // second mesh of a long leg) end sooner. Measured over the 11 missions: 1556 -> 1502 IPOPT iterations.
  app_->Options()->SetIntegerValue("watchdog_shortened_iter_trigger", 3);
  app_->Options()->SetStringValue("hessian_approximation", settings.hessian == HessianMode::Exact ? "exact" : "limited-memory");
  ready_ = app_->Initialize() == Ipopt::Solve_Succeeded;
}

IpoptMeshSolver::Attempt IpoptMeshSolver::attempt(const OcpModel& model, const ProblemBounds& bounds, const Layout& layout,
                                                  const std::vector<double>& z0, const MeshSolveRequest& request,
                                                  bool use_warm) {
  Ipopt::SmartPtr<CollocationNlp> nlp = new CollocationNlp(model, bounds, layout, z0, settings_.hessian == HessianMode::Exact);
  if (use_warm) nlp->set_start_multipliers(*request.warm);
  const double budget = request.budget();
  auto* o = app_->Options().operator->();
  o->SetNumericValue("tol", request.tolerance);
  o->SetNumericValue("acceptable_tol", std::max(1e-6, 100 * request.tolerance));
  o->SetNumericValue("max_cpu_time", std::min(settings_.max_cpu_seconds, budget));
  nlp->set_stop(settings_.stop);
  nlp->set_deadline(std::chrono::steady_clock::now() + std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                                                           std::chrono::duration<double>(std::min(budget, 1e9))));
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
    o->SetStringValue("mu_strategy", request.near_replan ? "monotone" : "adaptive");
    o->SetNumericValue("mu_init", request.near_replan ? request.near_mu_init : 0.1);
  }
  const Ipopt::ApplicationReturnStatus st = app_->OptimizeTNLP(Ipopt::GetRawPtr(nlp));
  const Ipopt::SmartPtr<Ipopt::SolveStatistics> stats = app_->Statistics();
  return {st, nlp, Ipopt::IsValid(stats) ? stats->IterationCount() : 0};
}

MeshSolve IpoptMeshSolver::solve(const OcpModel& model, const ProblemBounds& bounds, const Layout& layout,
                                 const std::vector<double>& z0, const MeshSolveRequest& request) {
  MeshSolve out;
  out.warm = request.warm != nullptr;
  Attempt a = attempt(model, bounds, layout, z0, request, out.warm);
  out.iterations = a.iterations;
  MeshSolveStatus status = classify(a.status);
  const bool ok = status == MeshSolveStatus::Optimal || status == MeshSolveStatus::Acceptable;
  if (!ok && out.warm && status != MeshSolveStatus::TimedOut) {
    // A warm start that failed is retried from the primal guess alone.
    a = attempt(model, bounds, layout, z0, request, false);
    out.warm = false;
    out.iterations += a.iterations;
    status = classify(a.status);
  }
  out.status = status;
  out.code = static_cast<int>(a.status);
  if (out.ok()) {
    out.solution = a.nlp->solution();
    out.multipliers = a.nlp->multipliers();
  }
  return out;
}

}  // namespace quadjoule::detail
