// Example 2: plan the default mission, then fly it with the seed and the default controller presets.
#include <cstdio>
#include <cstring>

#include "quadjoule/plan/planner.hpp"
#include "quadjoule/sim/closed_loop.hpp"

int main(int argc, char** argv) {
  using namespace quadjoule;
  const Params params;
  PlannerSettings ps;
  ps.mesh_tolerance = 1e-6;
  const PlanResult plan = plan_mission(params, Mission{}, ps);
  if (!succeeded(plan.info.status)) return 3;
  std::printf("plan: tf* = %.4f s, E* = %.2f J\n", plan.info.tf, plan.info.energy);
  for (const char* name : {"seed", "default"}) {
    if (argc > 1 && std::strcmp(argv[1], name) != 0) continue;
    const ControllerSettings s = preset(name);
    Params plant = params;
    if (std::strcmp(name, "seed") == 0) plant.actuator.model = ActuatorModel::Ideal;
    const TrackResult r = track_plan(plant, params, s, plan.trajectory, plan.info.energy);
    std::printf("%s: %s\n", name, r.metrics.to_json().dump().c_str());
    if (argc > 2) write_file_atomic(std::string(argv[2]) + "/track_" + name + ".csv", r.series.to_csv());
  }
  return 0;
}
