// `quadjoule tune` run: CMA-ES over the controller settings (docs/tuner.md), in the quadjoule-tune program
// (tune_options.cpp has the flags). Progress bar on a terminal, plain lines otherwise; Ctrl-C stops after
// the current generation and writes the best so far.
#include <fmt/format.h>
#include <unistd.h>

#include <chrono>
#include <iostream>
#include <nlohmann/json.hpp>

#include "tune_command.hpp"
#include "progress.hpp"
#include "quadjoule/io/controller_yaml.hpp"
#include "quadjoule/io/error.hpp"
#include "quadjoule/io/output.hpp"
#include "quadjoule/io/params_yaml.hpp"
#include "quadjoule/tune/tuner.hpp"
#ifdef QUADJOULE_WITH_MPI
#include "quadjoule/tune/mpi_evaluator.hpp"
#endif

namespace quadjoule::cli {

namespace {

void print_progress(const ConvergenceRow& row, const TuneSettings& s) {
  double frac = 0.0;
  if (s.evaluations > 0) frac = static_cast<double>(row.evaluations) / s.evaluations;
  if (s.time_limit > 0) frac = std::max(frac, row.wall_time / s.time_limit);
  if (s.evaluations <= 0 && s.time_limit <= 0) frac = -1.0;  // unbounded (warm-up ends after 50 generations)
  show_progress(frac, row.wall_time,
                fmt::format("tune: generation {} evaluations {} best {:.6g} generation best {:.6g}", row.generation,
                            row.evaluations, row.best, row.generation_best));
}
}  // namespace

int run_tune(const Common& common, TuneCliOptions& o) {
  const Params p = common.params_file.empty() ? Params{} : load_params(common.params_file);
  const TuneSpace space = o.space_file.empty() ? TuneSpace{} : load_tune_space(o.space_file);
  const std::filesystem::path dir = o.out;
  o.settings.checkpoint = (dir / "checkpoint.json").string();
  if (o.settings.resume && !std::filesystem::exists(o.settings.checkpoint))
    throw InputError(fmt::format("--resume: {} does not exist", o.settings.checkpoint));
#ifdef QUADJOULE_WITH_MPI
  MpiSession mpi;
  if (!mpi.is_root()) {  // workers evaluate scenarios until the root says stop
    const auto scenarios = make_scenarios(p, o.settings.random_missions, o.settings.seed, o.settings.disturbed);
    mpi.serve(p, scenarios, o.settings.threads);
    return 0;
  }
#endif
  ensure_directory(dir);
  catch_sigint();  // from here on Ctrl-C stops cleanly (after the first population at the earliest)
  const auto setup_start = std::chrono::steady_clock::now();
  const auto scenarios = make_scenarios(p, o.settings.random_missions, o.settings.seed, o.settings.disturbed);
  o.settings.warmup_scenarios = o.settings.disturbed > 0 ? 4 + o.settings.random_missions : 0;  // the undisturbed ones lead
  const double setup_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - setup_start).count();
  if (o.settings.time_limit > 0.0) o.settings.time_limit = std::max(1.0, o.settings.time_limit - setup_s);  // the limit covers the whole run
#ifdef QUADJOULE_WITH_MPI
  const ScenarioEvaluator evaluate = mpi.size() > 1 ? mpi.evaluator(p, scenarios, o.settings.threads) : thread_evaluator(p, scenarios, o.settings.threads);
#else
  const ScenarioEvaluator evaluate = thread_evaluator(p, scenarios, o.settings.threads);
#endif
  const TuneResult r = tune(space, o.settings, evaluate, print_progress, interrupted());
  release_sigint();
#ifdef QUADJOULE_WITH_MPI
  mpi.stop_workers();
#endif
  end_progress();
  Table conv({"generation", "evaluations", "wall_time_s", "best_objective", "generation_best_objective", "phase"});
  for (const auto& c : r.convergence)
    conv.add_row({double(c.generation), double(c.evaluations), c.wall_time, c.best, c.generation_best, double(c.phase)});
  nlohmann::json j;
  j["command"] = "tune";
  j["from"] = o.settings.from;
  j["seed"] = o.settings.seed;
  j["best_objective"] = r.best_objective;
  j["evaluations"] = r.evaluations;
  j["generations"] = r.generations;
  j["wall_time_s"] = r.wall_time;
  j["setup_time_s"] = setup_s;
  j["evaluations_per_s"] = r.wall_time > 0 ? r.evaluations / r.wall_time : 0.0;
  j["stop_reason"] = r.stop_reason;
  j["scenarios"] = nlohmann::json::array();
  for (const auto& s : r.breakdown)
    j["scenarios"].push_back({{"name", s.name}, {"score", s.score}, {"rms_pos_err_m", s.rms}, {"max_pos_err_m", s.max},
                              {"completion_excess_s", s.completion_excess}, {"energy_ratio", s.energy_ratio},
                              {"saturation_fraction", s.saturation}, {"failed", s.failed}});
  OutputSet files(dir);
  files.add("best.yaml", "# quadjoule tune: best settings (use with track --controller)\npreset: default\n" + controller_to_yaml(r.best));
  files.add("convergence.csv", conv.to_csv());
  files.add("tune.json", j.dump(2) + "\n");
  files.commit();
  if (common.json) {
    std::cout << j.dump(2) << "\n";
  } else {
    std::cout << fmt::format("tune: {} ({} evaluations, {} generations, {:.1f} s, {:.1f} evaluations/s), best objective {:.4f}\n",
                             r.stop_reason, r.evaluations, r.generations, r.wall_time, j["evaluations_per_s"].get<double>(), r.best_objective);
    for (const auto& s : r.breakdown)
      std::cout << fmt::format("  {:<9} score {:8.4f}  RMS {:6.2f} cm  max {:6.2f} cm  completion {:+.3f} s  energy {:+.2f}%{}\n", s.name,
                               s.score, 100 * s.rms, 100 * s.max, s.completion_excess, 100 * (s.energy_ratio - 1), s.failed ? "  FAILED" : "");
    std::cout << fmt::format("wrote {0}/best.yaml, {0}/tune.json, {0}/convergence.csv, {0}/checkpoint.json\n", dir.string());
  }
  return 0;
}

}  // namespace quadjoule::cli
