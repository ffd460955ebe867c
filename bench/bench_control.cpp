// Controller step (LPV update + condensing + QP) at N = 4, 10, 20 (targets <= 5, 15, 50 us median), and a
// whole closed-loop default mission (target <= 50 ms wall).
#include <benchmark/benchmark.h>

#include <chrono>

#include "quadjoule/estimate/ekf.hpp"
#include "quadjoule/plan/planner.hpp"
#include "quadjoule/sim/closed_loop.hpp"
#include "quadjoule/sim/monte_carlo.hpp"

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
// range(0): the horizon N; range(1) = 0: the default preset (the tuner's outcome, N = 17, Ts 15 ms) with N
// overridden; range(1) = 1: the tuner's early nominal-only outcome (docs/tuner.md), whose aggressive
// weights keep rotor bounds active at N >= 10.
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
    for (long j = 0; j < std::lround(s.Ts / 1e-3); ++j) plant.step(x, in, 1e-3);
    if (controller.steps() >= steps_per_flight) {
      controller.reset();
      x = plant.hover_state();
    }
  }
}
BENCHMARK(BM_ControllerStep)->ArgsProduct({{4, 10, 17, 20}, {0, 1}})->UseManualTime()->Unit(benchmark::kMicrosecond)->Repetitions(5)->ReportAggregatesOnly(true);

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

static void BM_ClosedLoopDefaultMissionWithSensors(benchmark::State& state) {
  // Sensors and the Kalman filter in the loop, 5 s of pad alignment included.
  const PlanResult& p = plan();
  SensorSettings ss;
  TrackOptions opt;
  opt.record = false;
  opt.sensors = ss;
  for (auto _ : state) {
    const TrackResult r = track_plan(Params{}, Params{}, default_preset(), p.trajectory, p.info.energy, opt);
    benchmark::DoNotOptimize(r.metrics.rms_pos_err);
  }
}
BENCHMARK(BM_ClosedLoopDefaultMissionWithSensors)->Unit(benchmark::kMillisecond)->Repetitions(5)->ReportAggregatesOnly(true);

// Monte Carlo throughput: 40 flights of the robustness case (3 m/s wind, moderate turbulence,
// mass +10 %, sensors and the Kalman filter) on range(0) threads; the counter is flights per second.
// Across machines: `mpirun -n K quadjoule mc` (docs/robustness.md, measured there).
static void BM_MonteCarloRobustnessCase(benchmark::State& state) {
  McSettings s = robustness_case();
  s.runs = 40;
  s.threads = static_cast<int>(state.range(0));
  const std::atomic<bool> never{false};
  long flights = 0;
  for (auto _ : state) {
    const McResult r = monte_carlo(Params{}, default_preset(), plan().trajectory, plan().info.energy, s, {}, never);
    benchmark::DoNotOptimize(r.divergences);
    flights += static_cast<long>(r.runs.size());
  }
  state.counters["flights_per_s"] = benchmark::Counter(static_cast<double>(flights), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_MonteCarloRobustnessCase)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime()->Repetitions(3)->ReportAggregatesOnly(true);

static void BM_EkfPredict(benchmark::State& state) {
  Ekf f(EkfSettings{}, NavState{}, 9.81);
  const Vec3 gyro(0.1, -0.2, 0.3), accel(0.2, 0.1, 9.9);
  for (auto _ : state) {
    f.predict(gyro, accel, 0.01);
    benchmark::DoNotOptimize(f.state().position);
  }
}
BENCHMARK(BM_EkfPredict)->Unit(benchmark::kMicrosecond)->Repetitions(5)->ReportAggregatesOnly(true);

static void BM_EkfFuseFixTwoStepsLate(benchmark::State& state) {
  // One fix 20 ms old at Ts 10 ms: fused on the state of its time, two steps propagated again.
  Ekf f(EkfSettings{}, NavState{}, 9.81);
  const Vec3 gyro(0.0, 0.0, 0.0), accel(0.0, 0.0, 9.81);
  for (int i = 0; i < 4; ++i) f.predict(gyro, accel, 0.01);
  for (auto _ : state) {
    f.predict(gyro, accel, 0.01);
    benchmark::DoNotOptimize(f.fuse_fix(Vec3(0.001, 0.0, 0.0), 0.0, 2).nis);
  }
}
BENCHMARK(BM_EkfFuseFixTwoStepsLate)->Unit(benchmark::kMicrosecond)->Repetitions(5)->ReportAggregatesOnly(true);
