// `quadjoule plan`: the least-energy planner on the default mission, a mission file or flags.
#include <fmt/format.h>

#include <atomic>
#include <cmath>
#include <filesystem>
#include <iostream>
#include <optional>
#include <sstream>
#include <nlohmann/json.hpp>

#include "commands.hpp"
#include "quadjoule/io/error.hpp"
#include "quadjoule/io/output.hpp"
#include "quadjoule/io/params_yaml.hpp"
#include "quadjoule/io/qgc_plan.hpp"
#include "quadjoule/plan/plan_io.hpp"

namespace quadjoule::cli {

namespace {
struct PlanOptions {
  std::string mission_file;
  std::vector<double> start, goal;
  double tf = 0.0;
  std::string sweep;
  double csv_dt = 0.01;
  std::string hessian = "exact";
  std::string solver = "ipopt";
  std::string objective = "energy";
  std::string export_qgc;
  PlannerSettings settings;
};

/// plan --export-qgc: the mission as a QGroundControl plan, each leg at the plan's mean speed on it.
std::string export_qgc_text(const Mission& m, const PlanResult& r, const BatteryResult& battery, const BatteryParams& pack) {
  std::vector<std::pair<double, Vec3>> knots;
  for (const TrajectoryInterval& iv : r.trajectory.intervals()) knots.emplace_back(iv.t0, r.trajectory.state(iv.t0).segment<3>(os::x));
  knots.emplace_back(r.info.tf, r.trajectory.state(r.info.tf).segment<3>(os::x));
  const std::vector<double> times = leg_times(m, knots, r.info.tf);
  const std::vector<Vec3> route = m.route();
  std::vector<double> speeds;
  for (std::size_t k = 0; k < times.size(); ++k) speeds.push_back((route[k + 1] - route[k]).norm() / std::max(times[k], 1e-9));
  const nlohmann::json metadata = {{"generator", "quadjoule plan"}, {"tf_s", r.info.tf}, {"energy_J", r.info.energy},
                                   {"leg_times_s", times}, {"battery", battery_json(battery, pack)}};
  return qgc_plan_text(m, speeds, metadata);
}

/// True where the export goes into --out (a file of the set) rather than beside it.
bool export_in_set(const std::string& path, const std::string& out_dir) {
  const std::filesystem::path p(path);
  std::error_code ec;
  const auto dir = std::filesystem::weakly_canonical(p.has_parent_path() ? p.parent_path() : std::filesystem::path("."), ec);
  return !ec && dir == std::filesystem::weakly_canonical(out_dir, ec);
}

/// --export-qgc's path, checked before the solve: replaceable (check_replaceable), and not one of the
/// plan set's own files in --out (plan.json replaced by the export made the set unreadable). An export
/// into --out itself becomes a file of the set (listed in its manifest, published with it).
void check_export_path(const std::string& path, const std::string& out_dir) {
  if (!export_in_set(path, out_dir)) {
    check_replaceable(path, "--export-qgc");
    return;
  }
  const std::string name = std::filesystem::path(path).filename().string();
  for (const char* own : {"plan.json", "plan.csv", "plan_trajectory.json", "battery.csv", "manifest.json"})
    if (name == own) throw InputError(fmt::format("--export-qgc {}: is the plan set's own {} in --out {}; name another file", path, own, out_dir));
  check_regular_or_absent(path, "--export-qgc");  // its directory is --out, made with the set
}

Vec3 as_vec3(const std::vector<double>& v) { return Vec3(v[0], v[1], v[2]); }

int interrupted_exit(const std::string& what) {
  std::cerr << fmt::format("quadjoule plan: interrupted {}; nothing written\n", what);
  return interrupted_exit_code();
}

int run_sweep(const Common& common, const PlanOptions& o, const Params& p, const Mission& m) {
  double a = 0, b = 0;
  int n = 0;
  char c1 = 0, c2 = 0;
  std::istringstream ss(o.sweep);
  const bool read = static_cast<bool>(ss >> a >> c1 >> b >> c2 >> n) && (ss >> std::ws).eof();  // nothing after N (3:4:2:99)
  if (!read || c1 != ':' || c2 != ':' || !(a > 0) || !(b >= a) || !(b <= 3600.0) || n < 1 || n > 1000)  // 3600 s: --tf's bound
    throw InputError(fmt::format("--sweep-tf: '{}' is not A:B:N with 0 < A <= B <= 3600 [s] and 1 <= N <= 1000", o.sweep));
  OutputSet files(common.out_dir);
  const StopOnSigint on_sigint;
  const auto points = sweep_final_time(p, m, o.settings, a, b, n);
  if (interrupted().load()) return interrupted_exit("during the sweep");
  // Route length, for the energy per metre and the mean speed of each point.
  const double length = m.route_length();
  Table t({"tf_s", "energy_J", "status", "mesh_error", "nodes", "mean_speed_mps", "energy_per_m_Jpm"});
  nlohmann::json j;
  j["command"] = "plan --sweep-tf";
  j["points"] = nlohmann::json::array();
  int best = -1;
  for (std::size_t i = 0; i < points.size(); ++i) {
    const auto& s = points[i];
    // sweep.csv keeps the solved points only (readers refuse NaN); sweep.json has every point and status.
    if (succeeded(s.status))
      t.add_row({s.tf, s.energy, static_cast<double>(static_cast<int>(s.status)), s.mesh_error, static_cast<double>(s.nodes),
                 length > 0.0 ? length / s.tf : 0.0, length > 0.0 ? s.energy / length : 0.0});
    j["points"].push_back({{"tf_s", s.tf}, {"status", to_string(s.status)},
                           {"energy_J", std::isfinite(s.energy) ? nlohmann::json(s.energy) : nlohmann::json(nullptr)},
                           {"mesh_error", s.mesh_error},
                           {"mean_speed_mps", length > 0.0 ? nlohmann::json(length / s.tf) : nlohmann::json(nullptr)},
                           {"energy_per_m_Jpm", length > 0.0 && std::isfinite(s.energy) ? nlohmann::json(s.energy / length) : nlohmann::json(nullptr)}});
    if (succeeded(s.status) && (best < 0 || s.energy < points[best].energy)) best = static_cast<int>(i);
  }
  if (best >= 0) j["best"] = {{"tf_s", points[best].tf}, {"energy_J", points[best].energy}};
  files.add("sweep.csv", t.to_csv());
  files.add("sweep.json", j.dump(2) + "\n");
  files.commit();
  if (common.json) {
    std::cout << j.dump(2) << "\n";
  } else {
    std::cout << fmt::format("{:>9}  {:>12}  {}\n", "tf [s]", "energy [J]", "status");
    for (const auto& s : points) std::cout << fmt::format("{:9.3f}  {:12.2f}  {}\n", s.tf, s.energy, to_string(s.status));
    std::cout << fmt::format("wrote {}/sweep.csv, {}/sweep.json\n", common.out_dir, common.out_dir);
  }
  if (best < 0) {
    std::cerr << fmt::format("quadjoule plan --sweep-tf: no final time in {}:{} gave a plan; at {:g} s: {}: {}\n", a, b, points.front().tf,
                             to_string(points.front().status), points.front().message);
    return static_cast<int>(ExitCode::SolverFailed);
  }
  return 0;
}
/// "margin for 5 m/s of unknown wind: ...; without it 4180.68 J, tf 3.9198 s: the margin costs +13.95 J (+0.33 %)".
std::string margin_line(const MarginInfo& mg, double energy) {
  std::string s = fmt::format("margin for {:g} m/s of unknown wind: {:.1f} deg of tilt and the thrust its drag asks for kept in reserve, obstacles {:g} m farther",
                              mg.wind, mg.tilt_reserve * 180.0 / 3.141592653589793, mg.clearance);
  if (!mg.compared) return s;
  return s + (mg.unmargined_energy > 0.0 ? fmt::format("; without it {:.2f} J, tf {:.4f} s: the margin costs {:+.2f} J ({:+.2f} %)", mg.unmargined_energy,
                                                       mg.unmargined_tf, energy - mg.unmargined_energy, 100.0 * (energy / mg.unmargined_energy - 1.0))
                                         : fmt::format("; without it: {}", mg.unmargined_status));
}
}  // namespace

namespace {

/// The plan solved and its set published (plan.json, plan.csv, plan_trajectory.json, battery.csv, the
/// export where it goes into --out), the summary printed; the exit code.
int plan_and_publish(const Common& common, const PlanOptions& o, const Params& p, const Mission& m) {
  const auto csv_rows = [&](double duration) { check_csv_rows(std::floor(duration / o.csv_dt) + 2, "plan.csv", fmt::format("--csv-dt {:g} (tf {:g} s)", o.csv_dt, duration)); };
  OutputSet files(common.out_dir);  // locked from here: a second plan on this --out is refused at once
  const PlanResult r = [&] {
    const StopOnSigint on_sigint;
    return plan_mission(p, m, o.settings);
  }();
  if (r.info.status == PlanStatus::Interrupted) return interrupted_exit("before the first mesh was solved");
  if (succeeded(r.info.status)) csv_rows(r.info.tf);
  write_plan(files, r, m, o.settings, p, o.csv_dt);
  std::optional<BatteryResult> battery;
  std::string refused;
  if (succeeded(r.info.status)) {
    const Table rows = plan_table(r.trajectory, o.csv_dt);
    battery = plan_battery(p, m, rows);
    add_plan_extras(files, m, rows, *battery, p.battery);
    refused = battery_refusal(m, *battery);
    if (!refused.empty()) {  // a plan that cuts into the mission's reserve is no plan to fly
      nlohmann::json j = nlohmann::json::parse(files.staged("plan.json"));
      j["status"] = "infeasible";
      j["message"] = refused;
      files.add("plan.json", j.dump(2) + "\n");
      files.remove("plan_trajectory.json");
    }
  }
  // The export is written with the set: into it where it lies in --out, else staged beside it and
  // renamed after the set is published (a failed write then leaves neither).
  std::optional<StagedFile> exported;
  if (!o.export_qgc.empty() && refused.empty() && succeeded(r.info.status)) {
    const std::string text = export_qgc_text(m, r, *battery, p.battery);
    if (export_in_set(o.export_qgc, common.out_dir)) {
      files.add(std::filesystem::path(o.export_qgc).filename().string(), text);
    } else {
      exported.emplace(o.export_qgc);
      exported->stage(text);
    }
  }
  const std::string refused_summary = refused.empty() ? std::string() : files.staged("plan.json");
  files.commit();
  if (exported) exported->publish();
  if (!refused.empty()) {
    if (common.json) std::cout << refused_summary;
    std::cerr << "quadjoule plan: " << refused << "\n";
    return static_cast<int>(ExitCode::SolverFailed);
  }
  const nlohmann::json j = plan_summary(r.info, m, o.settings);
  if (common.json) std::cout << j.dump(2) << "\n";
  // A plan returned short of the tolerance (or with another note) says so in one line on stderr, with --json too.
  if (succeeded(r.info.status) && !r.info.message.empty()) std::cerr << fmt::format("quadjoule plan: note: {}\n", r.info.message);
  if (!succeeded(r.info.status)) {
    std::cerr << fmt::format("quadjoule plan: {}: {}\n", to_string(r.info.status), r.info.message);
    return static_cast<int>(ExitCode::SolverFailed);
  }
  if (!common.json) {
    std::cout << fmt::format("plan: {}  tf* = {:.4f} s  E* = {:.2f} J  ({} phase{}, {} intervals, {} nodes, mesh error {:.1e}, {} NLP iterations, {:.2f} s)\n",
                             to_string(r.info.status), r.info.tf, r.info.energy, r.info.phases, r.info.phases > 1 ? "s" : "",
                             r.info.mesh_intervals, r.info.nodes, r.info.mesh_error, r.info.nlp_iterations, r.info.solve_time);
    if (r.info.margin) std::cout << margin_line(*r.info.margin, r.info.energy) << "\n";
    std::cout << battery_line(*battery) << "\n";
    std::cout << fmt::format("wrote {0}/plan.json, {0}/plan.csv, {0}/plan_trajectory.json, {0}/battery.csv\n", common.out_dir);
  }
  if (!o.export_qgc.empty() && !common.json) std::cout << fmt::format("wrote {}\n", o.export_qgc);
  return 0;
}

}  // namespace

void add_plan_command(CLI::App& app, Common& common, Runner& run) {
  static PlanOptions o;
  CLI::App* cmd = app.add_subcommand("plan", "solve the least-energy optimal-control problem (LGR collocation, hp mesh, IPOPT)");
  cmd->add_option("--params", common.params_file, "YAML file overriding vehicle/motor/actuator parameters")->check(CLI::ExistingFile);
  std::string& out = out_option(cmd, "quadjoule-out/plan");
  cmd->add_flag("--json", common.json, "print the summary JSON on stdout");
  cmd->add_option("--mission", o.mission_file, "mission file: YAML (docs/mission.md) or a QGroundControl plan, .plan JSON or QGC WPL 110 (docs/qgc.md) (default: the built-in mission (0,0,0) -> (10,25,15) m)")->check(CLI::ExistingFile);
  cmd->add_option("--export-qgc", o.export_qgc, "also write the mission as a QGroundControl plan with a DO_CHANGE_SPEED per leg at the plan's speeds (needs a mission with an origin; docs/qgc.md)");
  cmd->add_option("--start", o.start, "start position X,Y,Z [m]")->expected(3)->delimiter(',');
  cmd->add_option("--goal", o.goal, "goal position X,Y,Z [m]")->expected(3)->delimiter(',');
  CLI::Option* tf = cmd->add_option("--tf", o.tf, "fixed final time [s] (default: free final time)")->check(CLI::Range(1e-3, 3600.0));
  cmd->add_option("--sweep-tf", o.sweep, "A:B:N solve the fixed-tf problem at N times in [A, B] s; writes sweep.csv/json")->excludes(tf);
  cmd->add_option("--tolerance", o.settings.mesh_tolerance, "mesh error tolerance (relative)")->capture_default_str()->check(CLI::Range(1e-12, 1.0));
  cmd->add_option("--max-mesh-iterations", o.settings.max_mesh_iterations, "NLP solves at most")->capture_default_str()->check(CLI::Range(1, 100));
  cmd->add_option("--max-iterations", o.settings.max_nlp_iterations, "IPOPT iterations per solve")->capture_default_str()->check(CLI::Range(1, 100000));
  cmd->add_option("--hessian", o.hessian, "exact (closed-form Hessian) or lbfgs (limited memory)")->capture_default_str()->check(CLI::IsMember({"exact", "lbfgs"}));
  cmd->add_option("--solver", o.solver, "NLP solver of each mesh: ipopt, or riccati (quadjoule's own interior point, in progress; IPOPT where it does not converge; docs/solver.md)")->capture_default_str()->check(CLI::IsMember({"ipopt", "riccati"}));
  cmd->add_option("--threads", o.settings.threads, "threads of the riccati backend's Newton step (its intervals condensed in parallel; the same plan on any count), 0 = the hardware threads, at most 4")->capture_default_str()->check(CLI::Range(0, 256));
  cmd->add_option("--objective", o.objective, "energy (least energy) or time (minimum time, the baseline of docs/compare.md: P_hover tf + 0.01 E)")->capture_default_str()->check(CLI::IsMember({"energy", "time"}))->excludes(tf);
  cmd->add_option("--time-limit", o.settings.time_limit, "wall-time limit of the whole solve [s]; past it the best solved mesh is returned (0: none)")->capture_default_str()->check(CLI::Range(0.0, 86400.0));
  cmd->add_option("--yaw-rate-weight", o.settings.yaw_rate_weight, "W s^2/rad^2: k r^2 added to the NLP's running cost, against the free heading's flat direction (the reported energy is the motors'); 0: the problem of docs/ocp.md exactly")->capture_default_str()->check(CLI::Range(0.0, 1e6));
  cmd->add_option("--rotor-accel-weight", o.settings.rotor_accel_weight, "W s^4/rad^4: w sum alpha_i^2 added to the NLP's running cost (the reported energy is the motors'); an opt-in speed setting: smoother rotor accelerations, fewer mesh nodes, a slightly dearer plan (docs/planner.md); 0: the exact problem")->capture_default_str()->check(CLI::Range(0.0, 1.0));
  cmd->add_flag("!--no-warm-start", o.settings.warm_start, "start every mesh's NLP cold (primal guess only) instead of from the last mesh's primal and dual solution");
  cmd->add_option("--csv-dt", o.csv_dt, "time between plan.csv rows [s]")->capture_default_str()->check(CLI::Range(1e-4, 1.0));
  cmd->add_option("--print-level", o.settings.print_level, "IPOPT output level 0..12")->capture_default_str()->check(CLI::Range(0, 12));
  cmd->callback([&common, &run, &out] {
    common.out_dir = out;
    run = [&common] {
      const Params p = common.params_file.empty() ? Params{} : load_params(common.params_file);
      Mission m = o.mission_file.empty() ? Mission{} : load_mission_noted(o.mission_file, p, "plan");
      if (!o.export_qgc.empty() && !m.origin)
        throw InputError("--export-qgc: the mission has no geodetic origin (a QGroundControl plan's home, or a mission file's `origin`)");
      if (!o.export_qgc.empty()) check_export_path(o.export_qgc, common.out_dir);
      if (!o.start.empty()) m.start = as_vec3(o.start);
      if (!o.goal.empty()) m.goal = as_vec3(o.goal);
      if (o.tf > 0.0) m.final_time = o.tf;
      const auto csv_rows = [&](double duration) { check_csv_rows(std::floor(duration / o.csv_dt) + 2, "plan.csv", fmt::format("--csv-dt {:g} (tf {:g} s)", o.csv_dt, duration)); };
      if (m.final_time) csv_rows(*m.final_time);  // before the solve; a free final time is checked on the plan
      o.settings.hessian = o.hessian == "exact" ? HessianMode::Exact : HessianMode::LimitedMemory;
      o.settings.solver = o.solver == "riccati" ? PlanSolver::Riccati : PlanSolver::Ipopt;
      o.settings.objective = o.objective == "time" ? PlanObjective::Time : PlanObjective::Energy;
      o.settings.stop = &interrupted();  // Ctrl-C stops the planner at its next IPOPT iteration
      if (!o.sweep.empty()) return run_sweep(common, o, p, m);
      return plan_and_publish(common, o, p, m);
    };
  });
}

}  // namespace quadjoule::cli
