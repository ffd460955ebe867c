// Flies a plan read from its files, linking only quadjoule::sim: the flight side of the package needs no
// planner, so neither IPOPT nor pagmo nor MPI (run.cmake checks the executable's libraries).
#include <cstdio>

#include "quadjoule/plan/trajectory_io.hpp"
#include "quadjoule/sim/closed_loop.hpp"

int main(int argc, char** argv) {
  using namespace quadjoule;
  if (argc != 2) {
    std::fprintf(stderr, "usage: flight_only PLAN_DIR\n");
    return 1;
  }
  const Trajectory plan = load_plan(argv[1], Params{});
  const TrackResult r = track_plan(Params{}, Params{}, default_preset(), plan, 0.0);
  std::printf("flight_only: tf %.3f s, tracked RMS %.4f m\n", plan.duration(), r.metrics.rms_pos_err);
  return r.metrics.completion_time >= 0.0 ? 0 : 2;
}
