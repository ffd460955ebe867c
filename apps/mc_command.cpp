// `quadjoule mc`: Monte Carlo of the default mission (or --plan) over wind, turbulence, gusts and mismatch.
#include <fmt/format.h>

#include <chrono>
#include <fstream>
#include <iostream>

#include "commands.hpp"
#include "progress.hpp"
#include "quadjoule/io/controller_yaml.hpp"
#include "quadjoule/io/error.hpp"
#include "quadjoule/io/params_yaml.hpp"
#include "quadjoule/plan/plan_io.hpp"
#include "quadjoule/sim/monte_carlo.hpp"
#ifdef QUADJOULE_WITH_MPI
#include "quadjoule/tune/mpi_evaluator.hpp"
#endif

namespace quadjoule::cli {

namespace {
/// What mpirun / mpiexec put into the environment (OpenMPI's, PMI's or PMIx's name for `what`, SIZE or
/// RANK); -1 when not started by one.
int launch_environment(const char* what) {
  for (const char* prefix : {"OMPI_COMM_WORLD_", "PMI_", "PMIX_"})
    if (const char* v = std::getenv(fmt::format("{}{}", prefix, what).c_str())) return std::atoi(v);
  return -1;
}
/// Started on more than one rank: MPI is only initialised then, so a plain `mc` never pays for it.
bool launched_on_ranks() { return launch_environment("SIZE") > 1; }


/// The mc command's options, as CLI11 fills them.
struct McCliOptions {
  McSettings ms;
  std::string turbulence = "none", plan_dir, preset_name = "default", controller_file;
  SensorOptions sensors;
  int replay = -1;
  std::string sweep, mission_file;
  ReplanOptions replan;
  double rotor_accel_weight = 0.0;  // W s^4/rad^4, of the plan made here and of the re-plans
};

void add_mc_options(CLI::App* cmd, McCliOptions& o) {
  McSettings& ms = o.ms;
  cmd->add_option("-n,--runs", ms.runs, "number of runs")->capture_default_str()->check(CLI::Range(1, 1000000));
  cmd->add_option("--wind", ms.wind_speed, "steady wind speed [m/s], random direction per run")->capture_default_str()->check(CLI::Range(0.0, 30.0));
  cmd->add_option("--turbulence", o.turbulence, "Dryden turbulence: none, light, moderate, severe")->capture_default_str()->check(CLI::IsMember({"none", "light", "moderate", "severe"}));
  cmd->add_option("--gust", ms.gust, "1-cosine gust amplitude [m/s], random direction and time per run")->capture_default_str()->check(CLI::Range(0.0, 30.0));
  cmd->add_option("--mass-scale", ms.mass_scale, "plant mass / the controller's")->capture_default_str()->check(CLI::Range(0.5, 2.0));
  cmd->add_option("--inertia-scale", ms.inertia_scale, "plant inertia / the controller's")->capture_default_str()->check(CLI::Range(0.5, 2.0));
  cmd->add_option("--cT-scale", ms.cT_scale, "plant thrust coefficient / the controller's")->capture_default_str()->check(CLI::Range(0.5, 2.0));
  cmd->add_option("--cQ-scale", ms.cQ_scale, "plant drag-torque coefficient / the controller's")->capture_default_str()->check(CLI::Range(0.5, 2.0));
  cmd->add_option("--unmodelled-drag", ms.unmodelled_drag(0), "linear drag the plant has beyond the model's aero.linear_drag [N s/m], every axis")->capture_default_str()->check(CLI::Range(0.0, 10.0));
  cmd->add_option("--motor-lag", ms.motor_lag, "plant rotor time constant [s] (default: the nominal)")->check(CLI::Range(1e-4, 0.2));
  cmd->add_option("--deviation-limit", ms.deviation_limit, "a run farther than this from its plan at any time counts as straying (mc.json max_deviation_over) [m]")->capture_default_str()->check(CLI::Range(0.001, 1000.0));
  cmd->add_option("--seed", ms.seed, "seed; run i uses seed and i")->capture_default_str();
  cmd->add_option("--threads", ms.threads, "threads, 0 = all hardware threads")->capture_default_str()->check(CLI::Range(0, 256));
  cmd->add_option("--plan", o.plan_dir, "a plan output directory (default: plan the default mission)")->check(CLI::ExistingDirectory);
  cmd->add_option("--preset", o.preset_name, "controller preset")->capture_default_str()->check(CLI::IsMember({"default", "seed"}));
  cmd->add_option("--controller", o.controller_file, "controller YAML overriding the preset")->check(CLI::ExistingFile);
  add_sensor_options(cmd, o.sensors, false);
  cmd->add_option("--sweep", o.sweep, "the robustness envelope: AXIS=LO:HI:N (wind, gust [m/s], position-noise [m], mass-scale), "
                  "-n runs at each of N values; writes mc_sweep.csv / mc_sweep.json");
  cmd->add_option("--mission", o.mission_file, "mission file (YAML or a QGroundControl plan, docs/qgc.md): planned first unless --plan is given (then the plan must be its); "
                  "its events happen in flight with --replan")->check(CLI::ExistingFile);
  add_replan_options(cmd, o.replan, "; each run also flies the plan made once on the same disturbances, for comparison");
  add_rotor_accel_weight_option(cmd, o.rotor_accel_weight);
  cmd->add_option("--replay", o.replay, "fly run I of the table alone and write its track.csv / track.json into --out")->check(CLI::Range(0, 999999));
}

/// What every mode of mc flies: the parameters, the controller, the plan and where the files go.
struct McJob {
  const Common& common;
  McCliOptions& o;
  Params params;
  ControllerSettings settings;
  Trajectory plan;
  double energy_plan = 0.0;  ///< J
  std::filesystem::path dir;
  double margin_wind = 0.0;  ///< the plan's margin for an unknown wind [m/s]
};

/// --replay I: run I flown alone, its track files written.
int replay_run(const McJob& job) {
  const McCliOptions& o = job.o;
  if (launched_on_ranks() && launch_environment("RANK") > 0) return 0;  // one flight: rank 0 flies it
  const Params plant = mismatched_plant(job.params, o.ms);
  const auto [mr, tr] = mc_run(plant, job.params, job.settings, job.plan, job.energy_plan, o.ms, o.replay, true);
  nlohmann::json extra = nlohmann::json::object();
  if (mr.replan)
    extra["replan"] = {{"requested", mr.replan->requested}, {"switched", mr.replan->switched}, {"failed", mr.replan->failed},
                       {"late", mr.replan->late}, {"dropped", mr.replan->dropped},
                       {"once", {{"completion_time_s", mr.replan->completion_once >= 0 ? nlohmann::json(mr.replan->completion_once) : nlohmann::json()},
                                 {"diverged", mr.replan->diverged_once}, {"energy_at_completion_J", mr.replan->energy_once}}}};
  nlohmann::json j = write_track_outputs(job.dir, tr, job.settings, plant, "mc --replay", extra);
  const TrackMetrics& m = mr.metrics;
  std::cout << fmt::format("mc run {} (seed {}, wind from {:.1f} deg): {}  completion {}  RMS {:.2f} cm  max {:.2f} cm\n", o.replay, mr.seed,
                           mr.wind_direction * 180.0 / 3.141592653589793,
                           m.diverged ? "DIVERGED" : (m.completion_time >= 0 ? "completed" : "not completed"),
                           m.completion_time >= 0 ? fmt::format("{:.3f} s", m.completion_time) : std::string("-"),
                           100 * m.rms_pos_err, 100 * m.max_pos_err);
  std::cout << deviation_line(m) << "\n";
  if (m.recovery_entries > 0)
    std::cout << fmt::format("recovery: {} entr{}, {:.2f} s in the recovery mode{}\n", m.recovery_entries, m.recovery_entries == 1 ? "y" : "ies",
                             m.recovery_time, m.recovering_at_end ? ", still recovering at the end" : "");
  if (const auto& rp = mr.replan)
    std::cout << fmt::format("re-plans: {} requested, {} switched, {} failed, {} late, {} dropped; the plan made once: {}\n", rp->requested,
                             rp->switched, rp->failed, rp->late, rp->dropped,
                             rp->diverged_once ? "DIVERGED" : rp->completion_once >= 0 ? fmt::format("completed {:.3f} s", rp->completion_once) : std::string("not completed"));
  std::cout << fmt::format("wrote {0}/track.json, {0}/track.csv\n", job.dir.string());
  return 0;
}

nlohmann::json sweep_summary(const McJob& job, const SweepSpec& spec, const Table& t) {
  nlohmann::json j;
  j["command"] = "mc --sweep";
  j["preset"] = job.settings.name;
  j["axis"] = to_string(spec.axis);
  j["unit"] = unit_of(spec.axis);
  j["runs_per_value"] = job.o.ms.runs;
  j["seed"] = job.o.ms.seed;
  j["interrupted"] = interrupted().load();
  j["tf_plan_s"] = job.plan.duration();
  j["energy_plan_J"] = job.energy_plan;
  j["points"] = nlohmann::json::array();
  for (std::size_t r = 0; r < t.rows(); ++r) {
    nlohmann::json row;
    for (std::size_t c = 0; c < t.columns().size(); ++c) row[t.columns()[c]] = t.at(r, c);
    j["points"].push_back(row);
  }
  return j;
}

/// --sweep AXIS=LO:HI:N: the robustness envelope, -n runs at each value.
int run_sweep(const McJob& job, const SweepSpec& spec, std::chrono::steady_clock::time_point t0) {
  const McCliOptions& o = job.o;
  const std::vector<EnvelopePoint> pts = mc_sweep(job.params, job.settings, job.plan, job.energy_plan, o.ms, spec, [&](int done, int total) {
    show_progress(double(done) / total, std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(),
                  fmt::format("mc --sweep: {}/{} runs", done, total));
  }, interrupted());
  release_sigint();
  end_progress();
  const Table t = sweep_table(pts, spec.axis);
  const nlohmann::json j = sweep_summary(job, spec, t);
  OutputSet files(job.dir);
  files.add("mc_sweep.csv", t.to_csv());
  files.add("mc_sweep.json", j.dump(2) + "\n");
  files.commit();
  if (job.common.json) {
    std::cout << j.dump(2) << "\n";
    return 0;
  }
  std::cout << fmt::format("mc --sweep {}: {} runs per value{}\n", o.sweep, o.ms.runs, interrupted().load() ? " (interrupted)" : "");
  std::cout << fmt::format("  {:>10}  {:>11}  {:>17}  {:>9}  {:>14}  {:>14}  {:>14}\n", fmt::format("{} [{}]", to_string(spec.axis), unit_of(spec.axis)),
                           "divergences", "rate (95 % CI)", "recovered", "RMS p50 [cm]", "RMS p95 [cm]", "compl. p95 [s]");
  for (std::size_t r = 0; r < t.rows(); ++r)
    std::cout << fmt::format("  {:>10.4g}  {:>11}  {:>5.2f} % ({:.2f}-{:.2f})  {:>9}  {:>14.2f}  {:>14.2f}  {:>14.3f}\n", t.at(r, 0), int(t.at(r, 2)),
                             100 * t.at(r, 3), 100 * t.at(r, 4), 100 * t.at(r, 5), int(t.at(r, 7)), 100 * t.at(r, 8), 100 * t.at(r, 9), t.at(r, 10));
  std::cout << fmt::format("wrote {0}/mc_sweep.json, {0}/mc_sweep.csv\n", job.dir.string());
  return 0;
}

/// mc.json's "settings": what the runs were flown with.
nlohmann::json mc_settings_json(const McJob& job, int mpi_ranks) {
  const McSettings& ms = job.o.ms;
  nlohmann::json s = {{"wind_mps", ms.wind_speed}, {"turbulence", to_string(ms.turbulence)}, {"gust_mps", ms.gust},
                      {"mass_scale", ms.mass_scale}, {"inertia_scale", ms.inertia_scale}, {"cT_scale", ms.cT_scale},
                      {"cQ_scale", ms.cQ_scale}, {"motor_lag_s", ms.motor_lag > 0 ? ms.motor_lag : job.params.actuator.time_constant},
                      {"seed", ms.seed}, {"deviation_limit_m", ms.deviation_limit}, {"interrupted", interrupted().load()},
                      {"rotor_accel_weight_W_s4_per_rad4", job.o.plan_dir.empty() ? nlohmann::json(job.o.rotor_accel_weight) : nlohmann::json()}};
  s["mpi_ranks"] = mpi_ranks;
  if (ms.sensors) {
    const SensorSettings& ss = *ms.sensors;
    s["sensors"] = {{"position_sigma_m", ss.position_sigma}, {"position_rate_hz", ss.position_rate},
                    {"position_delay_s", ss.position_delay}, {"yaw_sigma_rad", ss.yaw_sigma},
                    {"gyro_noise_density_radps_per_rthz", ss.imu.gyro_noise_density},
                    {"accel_noise_density_mps2_per_rthz", ss.imu.accel_noise_density},
                    {"gyro_bias_sigma_radps", ss.imu.gyro_bias_sigma}, {"accel_bias_sigma_mps2", ss.imu.accel_bias_sigma},
                    {"fault_probability", ss.fault_probability}};
  } else {
    s["sensors"] = nullptr;
  }
  return s;
}

void print_mc_summary(const McResult& r, const nlohmann::json& j, const std::filesystem::path& dir) {
  std::cout << fmt::format("mc: {} runs, {} failures, {} divergences, {} with a recovery ({:.1f} s)\n", r.run_count(), r.failures,
                           r.divergences, r.recovered, r.wall_time);
  for (const char* key : {"rms_pos_err_m", "max_pos_err_m", "max_deviation_m", "completion_time_s", "energy_J", "wind_peak_mps",
                          "estimation_rms_position_error_m", "estimation_nis_mean"})
    if (j.contains(key))
      std::cout << fmt::format("  {:<18} p50 {:10.4f}  p95 {:10.4f}  max {:10.4f}\n", key, j[key]["p50"].get<double>(),
                               j[key]["p95"].get<double>(), j[key]["max"].get<double>());
  if (const auto d = j.find("max_deviation_over"); d != j.end())
    std::cout << fmt::format("  max deviation from the plan: {} runs over 0.25 m, {} over 0.5 m, {} over 1 m; {} over the limit of {:g} m\n",
                             (*d)["0.25_m"].get<int>(), (*d)["0.5_m"].get<int>(), (*d)["1_m"].get<int>(), (*d)["over_limit"].get<int>(),
                             (*d)["limit_m"].get<double>());
  if (j.contains("replan")) {
    const nlohmann::json& rp = j["replan"];
    const auto ms_of = [&](const char* q) { return rp["latency_s"][q].is_null() ? 0.0 : 1e3 * rp["latency_s"][q].get<double>(); };
    std::cout << fmt::format("  re-plans: {} requested, {} switched, {} failed, {} late, {} dropped; latency p50 {:.0f} ms, p95 {:.0f} ms, max {:.0f} ms\n",
                             rp["requested"].get<int>(), rp["switched"].get<int>(), rp["failed"].get<int>(), rp["late"].get<int>(),
                             rp["dropped"].get<int>(), ms_of("p50"), ms_of("p95"), ms_of("max"));
    std::cout << fmt::format("  the plan made once on the same runs: {} failures, {} divergences; energy at completion {:+.2f}% with re-planning, at arrival {:+.2f}%, completion {:+.1f} s in all ({} runs where both completed)\n",
                             rp["once_failures"].get<int>(), rp["once_divergences"].get<int>(),
                             100 * rp["energy_change_vs_once"].get<double>(), 100 * rp["energy_at_arrival_change_vs_once"].get<double>(),
                             rp["completion_time_s"].get<double>() - rp["completion_time_once_s"].get<double>(),
                             rp["runs_compared"].get<std::size_t>());
  }
  if (j.contains("battery")) {
    const nlohmann::json& b = j["battery"]["soc_left_pct"];
    const auto pct = [](const nlohmann::json& v) { return v.is_null() ? std::string("empty") : fmt::format("{:.1f} %", v.get<double>()); };
    std::cout << fmt::format("  battery left       min {}  p5 {}  p50 {}; {} runs below the {:g} % reserve\n", pct(b["min"]), pct(b["p05"]),
                             pct(b["p50"]), j["battery"]["runs_below_reserve"].get<long>(), j["battery"]["reserve_pct"].get<double>());
  }
  std::cout << fmt::format("wrote {0}/mc.json, {0}/mc.csv\n", dir.string());
}

#ifdef QUADJOULE_WITH_MPI
using MaybeMpi = std::optional<MpiSession>;
#else
struct MaybeMpi {};
#endif

/// The Monte Carlo table: mc.csv is streamed row by row as the runs finish (in run order), and the runs
/// themselves are not kept: 100,000 runs hold their tally (about 50 bytes a run), not a table. Rank 0 writes.
int run_table(McJob& job, MaybeMpi& mpi, bool root, std::chrono::steady_clock::time_point t0) {
  McSettings& ms = job.o.ms;
  const auto progress = [&](int done, int total) {
    if (!root) return;
    show_progress(double(done) / total, std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(),
                  fmt::format("mc: {}/{} runs", done, total));
  };
  std::optional<OutputSet> files;
  std::size_t csv = 0;
  if (root) {
    files.emplace(job.dir);
    csv = files->open("mc.csv");
    files->append(csv, csv_header(mc_columns(job.o.replan.enabled)));
  }
  std::string row_text;
  std::vector<double> soc_left;  // % of the pack each run left (docs/battery.md)
  ms.keep_runs = false;
  ms.on_run = [&](const McRun& finished) {
    if (!files) return;
    soc_left.push_back(soc_left_at_mean_power(job.params.battery, finished.metrics.energy, job.plan.duration()));  // energy_J over [0, tf]
    const std::vector<double> row = mc_row(finished);
    row_text.clear();
    append_csv_row(row_text, row.data(), row.size());
    files->append(csv, row_text);
  };
#ifdef QUADJOULE_WITH_MPI
  const McResult r = mpi ? mpi->monte_carlo(job.params, job.settings, job.plan, job.energy_plan, ms, progress, interrupted())
                         : monte_carlo(job.params, job.settings, job.plan, job.energy_plan, ms, progress, interrupted());
  const int ranks = mpi ? mpi->size() : 1;
#else
  (void)mpi;
  const McResult r = monte_carlo(job.params, job.settings, job.plan, job.energy_plan, ms, progress, interrupted());
  const int ranks = 1;
#endif
  release_sigint();
  if (!root) return 0;  // rank 0 writes
  end_progress();
  nlohmann::json j = r.summary();
  j["command"] = "mc";
  j["preset"] = job.settings.name;
  j["tf_plan_s"] = job.plan.duration();
  j["energy_plan_J"] = job.energy_plan;
  j["margin_wind_mps"] = job.margin_wind;  // the plan's margin for an unknown wind (docs/ocp.md)
  j["settings"] = mc_settings_json(job, ranks);
  if (!soc_left.empty()) {
    std::sort(soc_left.begin(), soc_left.end());
    const double reserve = job.params.battery.reserve;
    const auto below = std::count_if(soc_left.begin(), soc_left.end(), [&](double v) { return v < reserve; });
    const auto finite = [](double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); };
    j["battery"] = {{"reserve_pct", reserve}, {"runs_below_reserve", below},
                    {"soc_left_pct", {{"min", finite(soc_left.front())}, {"p05", finite(nearest_rank(soc_left, 0.05))},
                                      {"p50", finite(nearest_rank(soc_left, 0.5))}, {"max", finite(soc_left.back())}}}};
  }
  files->add("mc.json", j.dump(2) + "\n");
  files->commit();
  if (job.common.json)
    std::cout << j.dump(2) << "\n";
  else
    print_mc_summary(r, j, job.dir);
  return 0;
}

int run_mc(const Common& common, McCliOptions& o) {
  McSettings& ms = o.ms;
  if (const SensorSettings* ss = o.sensors.get()) ms.sensors = *ss;
  ms.unmodelled_drag = Vec3::Constant(ms.unmodelled_drag(0));
  McJob job{common, o, flight_params(common.params_file, o.plan_dir), preset(o.preset_name), {}, 0.0, common.out_dir};
  if (!o.controller_file.empty()) job.settings = load_controller(o.controller_file, job.settings);
  check_sample_time(job.settings, TrackOptions{}.plant_dt, o.controller_file);
  ms.turbulence = parse_turbulence(o.turbulence);
  if (o.replay >= ms.runs)
    throw InputError(fmt::format("mc: --replay {}: the table has runs 0 to {} (-n {})", o.replay, ms.runs - 1, ms.runs));
  std::optional<SweepSpec> spec;
  if (!o.sweep.empty()) {
    if (o.replay >= 0) throw InputError("mc: --sweep and --replay do not go together (replay one run of one value instead)");
    spec = parse_sweep(o.sweep);
  }
  if ((ms.wind_speed > 0 || ms.gust > 0 || ms.turbulence != Turbulence::None) && ms.unmodelled_drag.isZero())
    warn_wind_without_drag(job.params, "mc", "--wind, --gust or --turbulence (with --unmodelled-drag 0)");
  const std::optional<Mission> given = load_flight_mission(o.mission_file, job.params, "mc");
  if (events_refused(given, job.params, o.mission_file, "mc")) return static_cast<int>(ExitCode::SolverFailed);
  FlightPlan fp = [&] {
    const StopOnSigint on_sigint;  // Ctrl-C while the plan is made: stopped at its next iteration, said below
    return plan_for_flight(job.params, o.plan_dir, "mc", given, o.mission_file, o.rotor_accel_weight);
  }();
  if (interrupted().load()) {
    std::cerr << "quadjoule mc: interrupted while planning; nothing written\n";
    return interrupted_exit_code();
  }
  if (!fp.ok) return static_cast<int>(ExitCode::SolverFailed);
  job.plan = std::move(fp.trajectory);
  job.energy_plan = fp.energy;
  job.margin_wind = fp.margin_wind;
  const Mission mission = flight_mission(given, o.mission_file, o.plan_dir, job.plan, o.replan.enabled);
  check_event_times(mission, o.mission_file, job.plan.duration(), TrackOptions{}.max_extra_time);
  if (o.replan.enabled) {
    if (launched_on_ranks()) throw InputError("mc --replan: not on MPI ranks yet (the re-plan figures are not gathered); run it in one process");
    ReplanSettings rs = o.replan.get();
    rs.planner.rotor_accel_weight = o.rotor_accel_weight;
    ms.flight = replanning_mc_flight(std::make_shared<const Trajectory>(job.plan), mission, job.energy_plan, rs);
  }
  if (o.replay >= 0) return replay_run(job);
  MaybeMpi mpi;
#ifdef QUADJOULE_WITH_MPI
  if (launched_on_ranks()) mpi.emplace();
  const bool root = !mpi || mpi->is_root();
  if (spec && !root) return 0;  // a sweep runs on rank 0 alone
#else
  if (launched_on_ranks())
    throw InputError("mc: started on several MPI ranks, but this build has no MPI (QUADJOULE_WITH_MPI off)");
  const bool root = true;
#endif
  if (root) ensure_directory(job.dir);
  catch_sigint();
  const auto t0 = std::chrono::steady_clock::now();
  if (spec) return run_sweep(job, *spec, t0);
  return run_table(job, mpi, root, t0);
}

}  // namespace

void add_mc_command(CLI::App& app, Common& common, Runner& run) {
  static McCliOptions o;
  CLI::App* cmd = app.add_subcommand("mc", "Monte Carlo over wind, turbulence, gusts and model mismatch");
  cmd->add_option("--params", common.params_file, "YAML file overriding vehicle/motor/actuator parameters")->check(CLI::ExistingFile);
  std::string& out = out_option(cmd, "quadjoule-out/mc");
  cmd->add_flag("--json", common.json, "print the summary JSON on stdout");
  add_mc_options(cmd, o);
  cmd->callback([&common, &run, &out] {
    common.out_dir = out;
    run = [&common] { return run_mc(common, o); };
  });
}

}  // namespace quadjoule::cli
