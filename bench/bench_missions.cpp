// The mission benchmark set (bench/missions/*.yaml): plans every mission to the mesh tolerance on
// presets/drag_model.yaml and prints, per mission, the status, tf, energy, mesh size, mesh and IPOPT
// iterations, wall time and peak memory. Each mission is planned in a child process of its own so that its
// peak resident set size is its own. Usage: bench_missions [--dir DIR] [--tolerance TOL] [--nlp-tolerance
// TOL] [--initial-end-width S] [--initial-waypoint-width S] [--initial-growth G] [--initial-points N]
// [--yaw-rate-weight W] [--rotor-accel-weight W] [--refinement-target F] [--params FILE] [--solver
// ipopt|riccati|both] [--threads N] [--json FILE]. With --solver both each mission is planned by both backends in the
// same run and printed side by side with the ratio of their wall times (docs/solver.md). Targets
// (docs/planner.md): median <= 1 s, each <= 5 s, default <= 0.5 s, <= 200 MB. bench/missions_more holds
// missions outside the set.
#include <fmt/format.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "quadjoule/io/error.hpp"
#include "quadjoule/io/params_yaml.hpp"
#include "quadjoule/plan/planner.hpp"

using namespace quadjoule;

namespace {

nlohmann::json plan_one(const std::filesystem::path& file, const Params& params, const PlannerSettings& settings) {
  const Mission m = load_mission(file.string());
  const PlanResult r = plan_mission(params, m, settings);
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  int riccati_meshes = 0;
  for (const auto& h : r.info.history) riccati_meshes += h.solver.rfind("riccati", 0) == 0 ? 1 : 0;  // "riccati" or "riccati (retry)"
  return {{"riccati_meshes", riccati_meshes},
          {"mission", file.stem().string()},        {"status", to_string(r.info.status)},
          {"tf_s", r.info.tf},                       {"energy_J", r.info.energy},
          {"intervals", r.info.mesh_intervals},      {"nodes", r.info.nodes},
          {"mesh_iterations", r.info.history.size()}, {"nlp_iterations", r.info.nlp_iterations},
          {"mesh_error", r.info.mesh_error},          {"wall_s", r.info.solve_time},
          {"peak_rss_MB", static_cast<double>(u.ru_maxrss) / 1024.0}, {"message", r.info.message}};
}

// Runs plan_one in a child and reads its JSON line back through a pipe.
nlohmann::json plan_in_child(const std::filesystem::path& file, const Params& params, const PlannerSettings& settings) {
  std::cout.flush();  // the child must not inherit buffered output
  int fd[2];
  if (pipe(fd) != 0) throw std::runtime_error("pipe failed");
  const pid_t pid = fork();
  if (pid == 0) {
    close(fd[0]);
    std::string line;
    try {
      line = plan_one(file, params, settings).dump() + "\n";
    } catch (const std::exception& e) {
      line = nlohmann::json({{"mission", file.stem().string()}, {"status", "error"}, {"message", e.what()}}).dump() + "\n";
    }
    const char* p = line.data();
    std::size_t left = line.size();
    while (left > 0) {
      const ssize_t n = write(fd[1], p, left);
      if (n <= 0) break;
      p += n;
      left -= static_cast<std::size_t>(n);
    }
    close(fd[1]);
    _exit(0);
  }
  close(fd[1]);
  std::string text;
  char buf[4096];
  ssize_t n;
  while ((n = read(fd[0], buf, sizeof buf)) > 0) text.append(buf, static_cast<std::size_t>(n));
  close(fd[0]);
  int status = 0;
  waitpid(pid, &status, 0);
  if (text.empty()) return {{"mission", file.stem().string()}, {"status", "crashed"}, {"message", "child exited without a result"}};
  return nlohmann::json::parse(text);
}

double median_of(std::vector<double> w) {
  std::sort(w.begin(), w.end());
  return w.size() % 2 ? w[w.size() / 2] : 0.5 * (w[w.size() / 2 - 1] + w[w.size() / 2]);
}

/// --solver both: each mission by IPOPT and by the Riccati interior point, side by side.
void compare_backends(const std::vector<std::filesystem::path>& files, const Params& params, PlannerSettings settings, nlohmann::json& all) {
  std::cout << fmt::format("{:<20} | {:<11} {:>10} {:>8} {:>4} {:>5} {:>6} {:>7} {:>6} | {:<11} {:>10} {:>8} {:>7} {:>5} {:>6} {:>7} {:>6} | {:>8} {:>8} {:>6}\n",
                           "mission", "ipopt", "E [J]", "tf [s]", "mesh", "its", "ms/it", "wall s", "RSS MB", "riccati", "E [J]", "tf [s]",
                           "mesh", "its", "ms/it", "wall s", "RSS MB", "dE rel", "dtf [s]", "ratio");
  std::vector<double> wi, wr, ratios;
  for (const auto& f : files) {
    settings.solver = PlanSolver::Ipopt;
    const nlohmann::json a = plan_in_child(f, params, settings);
    settings.solver = PlanSolver::Riccati;
    const nlohmann::json b = plan_in_child(f, params, settings);
    all.push_back({{"mission", f.stem().string()}, {"ipopt", a}, {"riccati", b}});
    if (!a.contains("tf_s") || !b.contains("tf_s")) {
      std::cout << fmt::format("{:<20} | {} {} | {} {}\n", f.stem().string(), a["status"].get<std::string>(), a["message"].get<std::string>(),
                               b["status"].get<std::string>(), b["message"].get<std::string>());
      continue;
    }
    const auto cols = [](const nlohmann::json& r, bool meshes_by_riccati) {
      const int its = r["nlp_iterations"].get<int>();
      const std::string mesh = meshes_by_riccati ? fmt::format("{}/{}", r["riccati_meshes"].get<int>(), r["mesh_iterations"].get<int>())
                                                 : fmt::format("{}", r["mesh_iterations"].get<int>());
      return fmt::format("{:<11} {:>10.3f} {:>8.4f} {:>4} {:>5} {:>6.1f} {:>7.3f} {:>6.1f}", r["status"].get<std::string>().substr(0, 11),
                         r["energy_J"].get<double>(), r["tf_s"].get<double>(), mesh, its,
                         1e3 * r["wall_s"].get<double>() / std::max(1, its), r["wall_s"].get<double>(), r["peak_rss_MB"].get<double>());
    };
    const double ea = a["energy_J"].get<double>(), eb = b["energy_J"].get<double>();
    const double ratio = a["wall_s"].get<double>() / std::max(1e-9, b["wall_s"].get<double>());
    wi.push_back(a["wall_s"].get<double>());
    wr.push_back(b["wall_s"].get<double>());
    ratios.push_back(ratio);
    std::cout << fmt::format("{:<20} | {} | {} | {:>8.1e} {:>8.1e} {:>6.2f}\n", f.stem().string(), cols(a, false), cols(b, true),
                             (eb - ea) / std::abs(ea), b["tf_s"].get<double>() - a["tf_s"].get<double>(), ratio);
    std::cout.flush();
  }
  if (wi.empty()) return;
  std::cout << fmt::format("median wall: ipopt {:.3f} s, riccati {:.3f} s; max: ipopt {:.3f} s, riccati {:.3f} s; ratio (ipopt / riccati) median {:.2f}, min {:.2f}\n",
                           median_of(wi), median_of(wr), *std::max_element(wi.begin(), wi.end()), *std::max_element(wr.begin(), wr.end()),
                           median_of(ratios), *std::min_element(ratios.begin(), ratios.end()));
}

}  // namespace

int main(int argc, char** argv) {
  std::filesystem::path dir = QUADJOULE_MISSIONS_DIR;
  std::string params_file, json_file, solver = "ipopt";
  PlannerSettings settings;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    const auto next = [&]() -> std::string {
      if (i + 1 >= argc) throw InputError(fmt::format("bench_missions: {} needs a value", a));
      return argv[++i];
    };
    if (a == "--help" || a == "-h") {
      std::cout << "bench_missions [--dir DIR] [--tolerance TOL] [--nlp-tolerance TOL] [--initial-end-width S]\n"
                   "               [--initial-waypoint-width S] [--initial-growth G] [--initial-points N]\n"
                   "               [--yaw-rate-weight W] [--rotor-accel-weight W] [--refinement-target F] [--params FILE]\n"
                   "               [--solver ipopt|riccati|both] [--threads N] [--json FILE]\n"
                   "Plans every DIR/*.yaml (default: the repository's bench/missions) on --params (default:\n"
                   "presets/drag_model.yaml) and prints a table. The --initial-* flags set the first mesh\n"
                   "(PlannerSettings, docs/planner.md): its interval at a hover end [s] (default 0.04; 0: the\n"
                   "Chebyshev mesh of 16 intervals, the earlier first mesh), at a waypoint [s] (0.3), the growth\n"
                   "toward a phase's middle (2) and the points per interval (4). --yaw-rate-weight sets\n"
                   "PlannerSettings::yaw_rate_weight [W s^2/rad^2] (default 0.1; 0: the problem of docs/ocp.md),\n"
                   "--rotor-accel-weight PlannerSettings::rotor_accel_weight [W s^4/rad^4] (default 0),\n"
                   "--refinement-target PlannerSettings::refinement_target (default 0.1; 1: the published ph rule).\n"
                   "--solver picks the NLP backend (PlannerSettings::solver, default ipopt); both plans each mission\n"
                   "with each backend in the same run and prints them side by side with the wall-time ratio.\n"
                   "--threads sets PlannerSettings::threads, the riccati backend's condensing threads (default 0:\n"
                   "the hardware threads, at most 4; the plans are the same on any count).\n";
      return 0;
    } else if (a == "--dir") {
      dir = next();
    } else if (a == "--tolerance") {
      settings.mesh_tolerance = std::stod(next());
    } else if (a == "--nlp-tolerance") {
      settings.nlp_tolerance = std::stod(next());
    } else if (a == "--initial-end-width") {
      settings.initial_end_width = std::stod(next());
    } else if (a == "--initial-waypoint-width") {
      settings.initial_waypoint_width = std::stod(next());
    } else if (a == "--initial-growth") {
      settings.initial_growth = std::stod(next());
    } else if (a == "--initial-points") {
      settings.initial_points = std::stoi(next());
    } else if (a == "--refinement-target") {
      settings.refinement_target = std::stod(next());
    } else if (a == "--yaw-rate-weight") {
      settings.yaw_rate_weight = std::stod(next());
    } else if (a == "--rotor-accel-weight") {
      settings.rotor_accel_weight = std::stod(next());
    } else if (a == "--params") {
      params_file = next();
    } else if (a == "--solver") {
      solver = next();
      if (solver != "ipopt" && solver != "riccati" && solver != "both") throw InputError("bench_missions: --solver must be ipopt, riccati or both");
      settings.solver = solver == "riccati" ? PlanSolver::Riccati : PlanSolver::Ipopt;
    } else if (a == "--threads") {
      settings.threads = std::stoi(next());
    } else if (a == "--json") {
      json_file = next();
    } else {
      std::cerr << "bench_missions: unknown argument '" << a << "' (see --help)\n";
      return 2;
    }
  }
  // The mission set is planned on the model with drag and the speed bound unless told otherwise.
  const Params params = load_params(params_file.empty() ? std::string(QUADJOULE_SOURCE_DIR) + "/presets/drag_model.yaml" : params_file);
  std::vector<std::filesystem::path> files;
  for (const auto& e : std::filesystem::directory_iterator(dir))
    if (e.path().extension() == ".yaml") files.push_back(e.path());
  std::sort(files.begin(), files.end());
  nlohmann::json all = nlohmann::json::array();
  if (solver == "both") {
    compare_backends(files, params, settings, all);
    if (!json_file.empty()) std::ofstream(json_file) << all.dump(2) << "\n";
    return 0;
  }
  std::cout << fmt::format("{:<20} {:<22} {:>9} {:>10} {:>5} {:>6} {:>4} {:>5} {:>9} {:>8} {:>7}\n", "mission", "status", "tf [s]",
                           "E [J]", "ivals", "nodes", "mesh", "its", "err", "wall [s]", "RSS MB");
  std::vector<double> walls;
  for (const auto& f : files) {
    const nlohmann::json r = plan_in_child(f, params, settings);
    all.push_back(r);
    if (!r.contains("tf_s")) {
      std::cout << fmt::format("{:<20} {:<22} {}\n", r["mission"].get<std::string>(), r["status"].get<std::string>(),
                               r["message"].get<std::string>());
      continue;
    }
    walls.push_back(r["wall_s"].get<double>());
    std::cout << fmt::format("{:<20} {:<22} {:>9.3f} {:>10.2f} {:>5} {:>6} {:>4} {:>5} {:>9.1e} {:>8.2f} {:>7.1f}\n",
                             r["mission"].get<std::string>(), r["status"].get<std::string>(), r["tf_s"].get<double>(),
                             r["energy_J"].get<double>(), r["intervals"].get<int>(), r["nodes"].get<int>(),
                             r["mesh_iterations"].get<int>(), r["nlp_iterations"].get<int>(), r["mesh_error"].get<double>(),
                             r["wall_s"].get<double>(), r["peak_rss_MB"].get<double>());
    std::cout.flush();
  }
  if (!walls.empty()) {
    std::cout << fmt::format("median wall {:.2f} s, max {:.2f} s over {} missions\n", median_of(walls),
                             *std::max_element(walls.begin(), walls.end()), walls.size());
  }
  if (!json_file.empty()) std::ofstream(json_file) << all.dump(2) << "\n";
  return 0;
}
