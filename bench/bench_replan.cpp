// Re-plan latency from mid-flight (the target: p95 <= 200 ms on the 2-core machine): plans a
// mission once, then re-plans it from its own state at every 0.25 s of its first 90 % (the in-flight
// planner's request and settings, docs/replan.md), a moved goal too, and prints each solve and the p50 /
// p95 / max latency. Usage: bench_replan [--params FILE] [--mission FILE] [--tolerance TOL] [--shift M]
// [--wind VX] (the re-plan made in a wind the first plan did not know) [--near 0|1] (force the barrier
// choice) [--matching 0|1] (PlannerSettings::kkt_matching of the re-plans) [--mu MU] [--solver ipopt|riccati] (the re-plans' backend) [--verbose] (every mesh of every solve)
#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <cstring>
#include <iostream>
#include <string>
#include <vector>

#include "quadjoule/io/error.hpp"
#include "quadjoule/io/params_yaml.hpp"
#include "quadjoule/replan/replan.hpp"
#include "quadjoule/sim/monte_carlo.hpp"

using namespace quadjoule;

int main(int argc, char** argv) {
  std::string params_file, mission_file;
  PlannerSettings rs = ReplanSettings::default_planner();
  double shift = 0.0, mu = PlanStart{}.mu_init;
  bool verbose = false;
  double wind_x = 0.0;
  int near = -1;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    const auto value = [&] {
      if (i + 1 >= argc) throw InputError(fmt::format("bench_replan: {} needs a value", a));
      return std::string(argv[++i]);
    };
    if (a == "--params") params_file = value();
    else if (a == "--mission") mission_file = value();
    else if (a == "--tolerance") rs.mesh_tolerance = std::stod(value());
    else if (a == "--shift") shift = std::stod(value());
    else if (a == "--mu") mu = std::stod(value());
    else if (a == "--wind") wind_x = std::stod(value());
    else if (a == "--near") near = value() == "1";
    else if (a == "--matching") rs.kkt_matching = value() == "1";
    else if (a == "--verbose") verbose = true;
    else if (a == "--solver") rs.solver = value() == "riccati" ? PlanSolver::Riccati : PlanSolver::Ipopt;
    else if (a == "--help") {
      std::cout << "bench_replan [--params FILE] [--mission FILE] [--tolerance TOL] [--shift M] [--wind VX] [--near 0|1] [--matching 0|1] [--mu MU] [--verbose]: re-plan latency from mid-flight\n";
      return 0;
    } else {
      std::cerr << "bench_replan: unknown argument " << a << "\n";
      return 2;
    }
  }
  const Params p = params_file.empty() ? Params{} : load_params(params_file);
  Mission m = mission_file.empty() ? Mission{} : load_mission(mission_file);
  const PlanResult first = plan_mission(p, m, PlannerSettings{});
  if (!succeeded(first.info.status)) {
    std::cerr << "bench_replan: the first plan failed: " << first.info.message << "\n";
    return 3;
  }
  const auto plan = std::make_shared<const Trajectory>(first.trajectory);
  fmt::print("first plan: {:.3f} s, {:.1f} J, {} nodes, {:.2f} s to solve; re-plans at tolerance {:g}{}\n", first.info.tf,
             first.info.energy, first.info.nodes, first.info.solve_time, rs.mesh_tolerance,
             shift > 0.0 ? fmt::format(", goal moved {:g} m along x", shift) : std::string());
  fmt::print("{:>8} {:>10} {:>8} {:>7} {:>7} {:>7} {:>10} {:>10}\n", "t [s]", "status", "tf [s]", "meshes", "ipopt", "nodes",
             "E [J]", "wall [ms]");
  std::vector<double> wall;
  Mission target = m;
  target.goal.x() += shift;
  for (double t = 0.25; t < 0.9 * first.info.tf; t += 0.25) {
    ReplanRequest req = make_replan_request(target, plan, t, t, plan->state(t), m.wind + Vec3(wind_x, 0.0, 0.0));
    req.start.mu_init = mu;
    if (near >= 0) req.start.near = near == 1;
    const auto t0 = std::chrono::steady_clock::now();
    const PlanResult r = plan_mission(p, req.mission, rs, req.start);
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    wall.push_back(s);
    fmt::print("{:8.2f} {:>10} {:8.3f} {:7} {:7} {:7} {:10.1f} {:10.1f}\n", t, to_string(r.info.status), r.info.tf, r.info.history.size(),
               r.info.nlp_iterations, r.info.nodes, r.info.energy, 1e3 * s);
    if (verbose)
      for (const MeshIterationInfo& h : r.info.history)
        fmt::print("           mesh: {} intervals, {} points, {} its, error {:.2e}, {:.1f} J, {:.0f} ms, {}\n", h.intervals, h.points,
                   h.nlp_iterations, h.mesh_error, h.energy, 1e3 * h.solve_time, h.nlp_status);
  }
  std::sort(wall.begin(), wall.end());
  fmt::print("re-plan latency over {} solves: p50 {:.0f} ms, p95 {:.0f} ms, max {:.0f} ms (target p95 <= 200 ms)\n", wall.size(),
             1e3 * nearest_rank(wall, 0.5), 1e3 * nearest_rank(wall, 0.95), 1e3 * wall.back());
  return 0;
}
