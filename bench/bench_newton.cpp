// One Newton step of the collocation NLP through quadjoule's own structured solve (src/plan/staged_newton:
// condensing every interval, the Riccati recursion with one refinement step, the step expanded back),
// the linear algebra of one interior-point iteration (an IPOPT iteration at this size costs 26-46 ms). The
// mesh: K equal intervals of N points on the default mission (seed model, single phase, no path rows),
// the route guess as the point, random multipliers and barrier diagonal. Arguments: K, N, condensing only.
#include <benchmark/benchmark.h>

#include <random>

#include "initial_guess.hpp"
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
  StagedNewton step(model, bounds, layout);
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
BENCHMARK(StagedNewtonStep)->Args({85, 4, 0})->Args({68, 5, 0})->Args({49, 7, 0})->Args({85, 4, 1})->Args({68, 5, 1})->Args({49, 7, 1})->Unit(benchmark::kMillisecond)->Repetitions(5)
    ->ReportAggregatesOnly(true);
