// Plans a short hop and flies it: proves the installed headers, libraries and CMake package work.
#include <cstdio>

#include "quadjoule/plan/planner.hpp"
#include "quadjoule/sim/closed_loop.hpp"

int main() {
  using namespace quadjoule;
  Mission m;
  m.goal = Vec3(1.0, 0.0, 1.0);
  PlannerSettings s;
  s.mesh_tolerance = 1e-4;
  const PlanResult plan = plan_mission(Params{}, m, s);
  if (!succeeded(plan.info.status)) return 1;
  const TrackResult r = track_plan(Params{}, Params{}, default_preset(), plan.trajectory, plan.info.energy);
  std::printf("consumer: tf %.3f s, E %.1f J, tracked RMS %.4f m\n", plan.info.tf, plan.info.energy, r.metrics.rms_pos_err);
  return r.metrics.completion_time >= 0.0 ? 0 : 2;
}
