// Controller step (LPV update + condensing + QP) at N = 4, 10, 20 (targets <= 5, 15, 50 us median), and a
// whole closed-loop default mission (target <= 50 ms wall).
#include <benchmark/benchmark.h>

#include <chrono>

#include "quadjoule/plan/planner.hpp"
#include "quadjoule/sim/closed_loop.hpp"

using namespace quadjoule;

namespace {
const PlanResult& plan() {
  static const PlanResult r = [] {
    PlannerSettings s;
    s.mesh_tolerance = 1e-6;
    return plan_mission(Params{}, Mission{}, s);
  }();
  return r;
}
}  // namespace

// Steps the controller along a closed-loop flight of the plan; the plant steps are excluded from timing.
// range(1) = 0: the default preset (hand-tuned; its QPs rarely have an active bound);
// range(1) = 1: the tuner's nominal outcome (docs/tuner.md), whose aggressive weights keep rotor bounds
// active at N >= 10.
static void BM_ControllerStep(benchmark::State& state) {
  ControllerSettings s = default_preset();
  s.horizon = static_cast<int>(state.range(0));
  if (state.range(1) == 1) {
    s.Ts = 0.005;
    s.Q = Vec3(0.1016, 0.1016, 2.324);
    s.S = Vec3(7231.0, 7231.0, 9685.0);
    s.R = Vec3::Constant(0.01896);
    s.pole1 = s.pole2 = Vec3::Constant(-12.0);
  }
  state.SetLabel(state.range(1) ? "tuner outcome" : "default preset");
  const Params params;
  Controller controller(params, s, make_reference(plan().trajectory, s.Ts, s.horizon + 2));
  Plant plant(params);
  PlantState x = plant.hover_state();
  const long steps_per_flight = static_cast<long>(plan().info.tf / s.Ts);
  for (auto _ : state) {
    const Measurement m = measure(x);
    const auto t0 = std::chrono::steady_clock::now();
    const ControlOutput out = controller.step(m);
    const auto t1 = std::chrono::steady_clock::now();
    benchmark::DoNotOptimize(out);
    state.SetIterationTime(std::chrono::duration<double>(t1 - t0).count());
    PlantInput in;
    in.rotor_speed_cmd = out.rotor_speed_cmd;
    for (int j = 0; j < 10; ++j) plant.step(x, in, 1e-3);
    if (controller.steps() >= steps_per_flight) {
      controller.reset();
      x = plant.hover_state();
    }
  }
}
BENCHMARK(BM_ControllerStep)->ArgsProduct({{4, 10, 20}, {0, 1}})->UseManualTime()->Unit(benchmark::kMicrosecond)->Repetitions(5)->ReportAggregatesOnly(true);

static void BM_ClosedLoopDefaultMission(benchmark::State& state) {
  const PlanResult& p = plan();
  TrackOptions opt;
  opt.record = false;
  for (auto _ : state) {
    const TrackResult r = track_plan(Params{}, Params{}, default_preset(), p.trajectory, p.info.energy, opt);
    benchmark::DoNotOptimize(r.metrics.rms_pos_err);
  }
}
BENCHMARK(BM_ClosedLoopDefaultMission)->Unit(benchmark::kMillisecond)->Repetitions(5)->ReportAggregatesOnly(true);
