// MeshSolve*: one mesh's whole NLP from the route guess, quadjoule's interior point (src/plan/interior_point)
// against IPOPT (tolerance 1e-9) on the same mesh; counters: iterations, energy, tf.
// StagedNewtonStep: one Newton step of the collocation NLP through quadjoule's own structured solve (src/plan/staged_newton:
// condensing every interval, the Riccati recursion with one refinement step, the step expanded back),
// the linear algebra of one interior-point iteration (an IPOPT iteration at this size costs 26-46 ms). The
// mesh: K equal intervals of N points on the default mission (seed model, single phase, no path rows),
// the route guess as the point, random multipliers and barrier diagonal. Arguments: K, N, condensing only,
// threads (StagedNewton's; the Riccati recursion stays on one).
#include <benchmark/benchmark.h>

#include <random>

#include "initial_guess.hpp"
#include "interior_point.hpp"
#include "ipopt_mesh_solver.hpp"
#include "problem_setup.hpp"
#include "quadjoule/io/params_yaml.hpp"
#include "staged_newton.hpp"

using namespace quadjoule;
using namespace quadjoule::detail;

namespace {

void StagedNewtonStep(benchmark::State& state) {
  const int K = static_cast<int>(state.range(0)), N = static_cast<int>(state.range(1));
  const Params params = load_params(std::string(QUADJOULE_SOURCE_DIR) + "/presets/seed_model.yaml");
  const Mission mission;
  const OcpModel model(params, mission.wind);
  const double tf = 3.6;
  const ProblemBounds bounds = make_bounds(params, mission, tf, effective_speed_max(params, mission));
  Mesh mesh;
  std::vector<MeshInterval> ivs;
  for (int k = 0; k < K; ++k) ivs.push_back({double(k) / K, double(k + 1) / K, N});
  mesh.phases.push_back(ivs);
  RuleCache rules;
  const Layout layout(mesh, rules);
  NewtonPoint pt;
  pt.z = sample_guess(layout, flat_route_guess(params, mission, route_guess(mission, 10.0, 4.0), {tf}), {tf});
  const RowMap rows(layout, 0);
  std::mt19937 rng(1);
  std::normal_distribution<double> n01(0.0, 1.0);
  std::uniform_real_distribution<double> u(0.1, 2.0);
  for (int r = 0; r < rows.count(); ++r) pt.lambda.push_back(0.1 * n01(rng));
  for (int v = 0; v < layout.variables(); ++v) {
    pt.sigma.push_back(u(rng));
    pt.grad.push_back(n01(rng));
  }
  pt.c.assign(rows.count(), 0.01);
  StagedNewton step(model, bounds, layout, static_cast<int>(state.range(3)));
  std::vector<double> dz;
  const bool condense_only = state.range(2) == 1;
  for (auto _ : state) {
    step.condense(pt);
    if (condense_only) continue;
    const ocp::RiccatiInfo info = step.solve(dz);
    benchmark::DoNotOptimize(dz.data());
    if (info.status != ocp::RiccatiStatus::Ok) state.SkipWithError("not solved");
  }
  state.counters["points"] = K * N;
  state.counters["variables"] = layout.variables();
}

}  // namespace

// The default mission's final mesh holds about 340 points: 55-85 intervals of 4-7 points.
// Third argument 1: the condensing alone (the rest of a step is the Riccati solve and the expansion).
// Fourth: threads.
BENCHMARK(StagedNewtonStep)
    ->Args({85, 4, 0, 1})->Args({68, 5, 0, 1})->Args({49, 7, 0, 1})->Args({85, 4, 1, 1})->Args({68, 5, 1, 1})->Args({49, 7, 1, 1})
    ->Args({85, 4, 0, 2})->Args({68, 5, 0, 2})->Args({49, 7, 0, 2})->Args({85, 4, 1, 2})->Args({68, 5, 1, 2})->Args({49, 7, 1, 2})
    ->Unit(benchmark::kMillisecond)->Repetitions(5)->UseRealTime()
    ->ReportAggregatesOnly(true);

namespace {

/// The whole NLP of one mesh solved from the route guess: quadjoule's interior point against IPOPT.
struct MeshCase {
  Params params = load_params(std::string(QUADJOULE_SOURCE_DIR) + "/presets/seed_model.yaml");
  Mission mission;
  OcpModel model{params, mission.wind};
  ProblemBounds bounds;
  RuleCache rules;
  std::unique_ptr<Layout> layout;
  std::vector<double> z0;
  MeshCase(int K, int N) {
    mission.tf_max = 60.0;
    const double tf = 3.6;
    bounds = make_bounds(params, mission, tf, effective_speed_max(params, mission));
    Mesh mesh;
    std::vector<MeshInterval> ivs;
    for (int k = 0; k < K; ++k) ivs.push_back({double(k) / K, double(k + 1) / K, N});
    mesh.phases.push_back(ivs);
    layout = std::make_unique<Layout>(mesh, rules);
    z0 = sample_guess(*layout, flat_route_guess(params, mission, route_guess(mission, 10.0, 4.0), {tf}), {tf});
  }
};

void MeshSolveInteriorPoint(benchmark::State& state) {
  const MeshCase c(static_cast<int>(state.range(0)), static_cast<int>(state.range(1)));
  InteriorPointResult r;
  for (auto _ : state) r = solve_interior_point(c.model, c.bounds, *c.layout, c.z0);
  if (!r.converged) state.SkipWithError(r.message.c_str());
  state.counters["iterations"] = r.iterations;
  state.counters["energy_J"] = r.objective;
  state.counters["tf_s"] = r.z[c.layout->duration_col(0)];
}

void MeshSolveIpopt(benchmark::State& state) {
  const MeshCase c(static_cast<int>(state.range(0)), static_cast<int>(state.range(1)));
  PlannerSettings settings;
  IpoptMeshSolver ipopt(settings);
  MeshSolveRequest request;
  request.tolerance = 1e-9;
  MeshSolve r;
  for (auto _ : state) r = ipopt.solve(c.model, c.bounds, *c.layout, c.z0, request);
  if (!r.ok()) {
    state.SkipWithError(r.text().c_str());
    return;
  }
  CollocationNlp nlp(c.model, c.bounds, *c.layout, r.solution, true);
  double f = 0.0;
  nlp.eval_f(static_cast<int>(r.solution.size()), r.solution.data(), true, f);
  state.counters["iterations"] = r.iterations;
  state.counters["energy_J"] = f;
  state.counters["tf_s"] = r.solution[c.layout->duration_col(0)];
}

}  // namespace

BENCHMARK(MeshSolveInteriorPoint)->Args({68, 5})->Args({20, 5})->Unit(benchmark::kMillisecond)->Iterations(1)->Repetitions(3)->ReportAggregatesOnly(true);
BENCHMARK(MeshSolveIpopt)->Args({68, 5})->Args({20, 5})->Unit(benchmark::kMillisecond)->Iterations(1)->Repetitions(3)->ReportAggregatesOnly(true);
