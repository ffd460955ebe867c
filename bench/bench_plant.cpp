// Plant RK4 step: target <= 0.2 us per step on the 2-core CI machine.
#include <benchmark/benchmark.h>

#include "quadjoule/model/plant.hpp"

using namespace quadjoule;

static void BM_PlantRk4Step(benchmark::State& state) {
  Params p;
  p.actuator.model = state.range(0) ? ActuatorModel::Lag : ActuatorModel::Ideal;
  Plant plant(p);
  PlantState x = plant.hover_state();
  PlantInput in;
  const double h = p.hover_speed();
  in.rotor_speed_cmd = Vec4(h + 3.0, h - 1.0, h + 1.0, h - 2.0);  // a slow roll, pitch and yaw
  double energy = 0.0;
  int k = 0;
  for (auto _ : state) {
    // Restart from hover every simulated second so the attitude stays in a realistic range.
    if (++k == 1000) {
      k = 0;
      x = plant.hover_state();
    }
    energy += plant.step(x, in, 1e-3);
    benchmark::DoNotOptimize(x);
  }
  benchmark::DoNotOptimize(energy);
  state.SetLabel(state.range(0) ? "lag actuators" : "ideal actuators");
}
BENCHMARK(BM_PlantRk4Step)->Arg(1)->Arg(0)->Repetitions(5)->ReportAggregatesOnly(true);
