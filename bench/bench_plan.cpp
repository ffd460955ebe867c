// Planner: the default mission to mesh tolerance 1e-6 (target <= 1 s wall on one core), one NLP solve
// against the number of collocation points (should grow close to linearly), and peak memory
// (target <= 200 MB, reported as the process's maximum resident set size).
#include <benchmark/benchmark.h>
#include <sys/resource.h>

#include "quadjoule/plan/planner.hpp"

using namespace quadjoule;

static double peak_rss_mb() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return static_cast<double>(u.ru_maxrss) / 1024.0;
}

static void BM_PlanDefaultMission(benchmark::State& state) {
  PlannerSettings s;
  s.mesh_tolerance = 1e-6;
  PlanResult r;
  for (auto _ : state) {
    r = plan_mission(Params{}, Mission{}, s);
    benchmark::DoNotOptimize(r.info.energy);
  }
  state.counters["nodes"] = r.info.nodes;
  state.counters["nlp_iterations"] = r.info.nlp_iterations;
  state.counters["mesh_iterations"] = static_cast<double>(r.info.history.size());
  state.counters["mesh_error"] = r.info.mesh_error;
  state.counters["peak_rss_MB"] = peak_rss_mb();
}
BENCHMARK(BM_PlanDefaultMission)->Unit(benchmark::kMillisecond)->Iterations(3)->Repetitions(1);

// A single NLP solve (one mesh iteration) on K intervals of 4 points (Chebyshev-spaced): time against 4K points.
static void BM_SingleSolveByNodes(benchmark::State& state) {
  PlannerSettings s;
  s.initial_end_width = 0.0;  // the Chebyshev mesh of K intervals
  s.initial_intervals = static_cast<int>(state.range(0));
  s.initial_points = 4;
  s.max_mesh_iterations = 1;
  PlanResult r;
  for (auto _ : state) {
    r = plan_mission(Params{}, Mission{}, s);
    benchmark::DoNotOptimize(r.info.energy);
  }
  state.counters["nodes"] = r.info.nodes;
  state.counters["nlp_iterations"] = r.info.nlp_iterations;
  state.counters["ms_per_iteration"] = 1e3 * r.info.solve_time / std::max(1, r.info.nlp_iterations);
}
BENCHMARK(BM_SingleSolveByNodes)->Arg(10)->Arg(20)->Arg(40)->Arg(80)->Arg(160)->Unit(benchmark::kMillisecond)->Iterations(1);
