// Example 1: plan the default mission (0,0,0) -> (10,25,15) m with free final time and print the result.
#include <cstdio>

#include "quadjoule/plan/planner.hpp"

int main(int argc, char** argv) {
  using namespace quadjoule;
  PlannerSettings settings;
  if (argc > 1) settings.print_level = std::atoi(argv[1]);
  if (argc > 2) settings.mesh_tolerance = std::atof(argv[2]);
  if (argc > 3) settings.max_points = std::atoi(argv[3]);
  if (argc > 4) settings.min_points = std::atoi(argv[4]);
  const PlanResult r = plan_mission(Params{}, Mission{}, settings);
  std::printf("status %s: %s\n", to_string(r.info.status), r.info.message.c_str());
  for (const auto& h : r.info.history)
    std::printf("  mesh: %3d intervals %4d points  nlp %3d it %-10s  %.3f s  tf %.6f s  E %.4f J  err %.2e\n", h.intervals,
                h.points, h.nlp_iterations, h.nlp_status.c_str(), h.solve_time, h.tf, h.energy, h.mesh_error);
  std::printf("tf* = %.6f s, E* = %.4f J, nodes %d, mesh error %.2e, %d NLP iterations, %.3f s\n", r.info.tf,
              r.info.energy, r.info.nodes, r.info.mesh_error, r.info.nlp_iterations, r.info.solve_time);
  return succeeded(r.info.status) ? 0 : 3;
}
