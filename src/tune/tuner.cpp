// The tuner: CMA-ES from pagmo2 over the 14-dimensional encoding of the controller settings (scenarios.cpp). The objective
// is deterministic (no wall-clock terms), so a run bounded by --evaluations gives the same result for the
// same seed whatever the number of threads or MPI ranks.
#include "quadjoule/tune/tuner.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <future>
#include <nlohmann/json.hpp>
#include <pagmo/algorithms/cmaes.hpp>
#include <pagmo/population.hpp>
#include <pagmo/problem.hpp>
#include <random>
#include <thread>

#include "quadjoule/io/error.hpp"
#include "quadjoule/io/output.hpp"
#include "quadjoule/plan/planner.hpp"
#include "quadjoule/sim/closed_loop.hpp"

namespace quadjoule {

namespace {
struct Context {
  TuneSpace space;
  const ScenarioEvaluator* evaluate = nullptr;
  std::size_t count = static_cast<std::size_t>(-1);  ///< scenarios scored (the warm-up's few, or all)
  long evaluations = 0;
  double best = 1e300;
  std::vector<double> best_x;
  std::vector<ScenarioScore> best_breakdown;
};

// pagmo user-defined problem; it holds a pointer because pagmo copies problems.
struct TuneProblem {
  Context* ctx = nullptr;
  [[nodiscard]] pagmo::vector_double fitness(const pagmo::vector_double& x) const {
    const auto scores = (*ctx->evaluate)(decode(x, ctx->space), ctx->count);
    double J = 0.0;
    for (const auto& s : scores) J += s.score;
    J /= static_cast<double>(std::max<std::size_t>(1, scores.size()));
    ++ctx->evaluations;
    if (J < ctx->best) {
      ctx->best = J;
      ctx->best_x = x;
      ctx->best_breakdown = scores;
    }
    return {J};
  }
  [[nodiscard]] std::pair<pagmo::vector_double, pagmo::vector_double> get_bounds() const { return tune_bounds(ctx->space); }
};

void write_checkpoint(const std::string& path, const pagmo::population& pop, const Context& ctx, const TuneResult& r) {
  nlohmann::json j;
  j["format"] = "quadjoule-tune-checkpoint-1";
  j["evaluations"] = ctx.evaluations;
  j["generations"] = r.generations;
  j["best"] = ctx.best;
  j["best_x"] = ctx.best_x;
  j["population_x"] = pop.get_x();
  nlohmann::json conv = nlohmann::json::array();
  for (const auto& c : r.convergence) conv.push_back({c.generation, c.evaluations, c.wall_time, c.best, c.generation_best, c.phase});
  j["convergence"] = conv;
  j["phase"] = r.convergence.empty() ? 2 : r.convergence.back().phase;
  write_file_atomic(path, j.dump() + "\n");
}

/// The first population: a resumed run's (with its counters, best and history restored into `ctx` and
/// `r`), or the start preset and the rest spread uniformly over the box: the seed preset sits where
/// everything diverges, so a population huddled around it learns nothing.
std::vector<std::vector<double>> starting_population(const TuneSpace& space, const TuneSettings& settings, const pagmo::vector_double& lb,
                                                     const pagmo::vector_double& ub, Context& ctx, TuneResult& r, int& generation0,
                                                     int& phase) {
  std::vector<std::vector<double>> start;
  if (settings.resume) {
    const TuneCheckpoint c = parse_tune_checkpoint(read_text_file(settings.checkpoint), settings.checkpoint, space);
    start = c.population;
    generation0 = c.generations;
    ctx.evaluations = c.evaluations;
    ctx.best = c.best;
    ctx.best_x = c.best_x;
    r.convergence = c.convergence;
    phase = c.phase;
    return start;
  }
  const std::vector<double> x0 = encode(preset(settings.from), space);
  std::mt19937 rng(settings.seed);
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  start.push_back(x0);
  for (int i = 1; i < settings.population; ++i) {
    std::vector<double> x(static_cast<std::size_t>(tune_dimension(space)));
    for (std::size_t d = 0; d < x.size(); ++d) x[d] = lb[d] + (ub[d] - lb[d]) * u01(rng);
    start.push_back(x);
  }
  return start;
}

/// Why the search stops before generation `g` (null: it goes on).
const char* stop_reason(const TuneSettings& settings, const Context& ctx, unsigned pop_size, double elapsed,
                        double last_generation_time, const std::atomic<bool>& stop) {
  if (stop.load()) return "interrupted";
  if (settings.evaluations > 0 && ctx.evaluations + pop_size > settings.evaluations) return "evaluations";
  if (settings.time_limit > 0.0 && elapsed + last_generation_time > settings.time_limit) return "time limit";
  if (pop_size < 5) return "evaluations";
  return nullptr;
}

}  // namespace

TuneResult tune(const TuneSpace& space, const TuneSettings& settings, const ScenarioEvaluator& evaluate,
                const std::function<void(const ConvergenceRow&, const TuneSettings&)>& progress, const std::atomic<bool>& stop) {
  const auto t0 = std::chrono::steady_clock::now();
  const auto elapsed = [&] { return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(); };
  Context ctx;
  ctx.space = space;
  ctx.space.recovery = preset(settings.from).recovery;
  ctx.space.disturbance_observer_time = preset(settings.from).disturbance_observer_time;
  ctx.evaluate = &evaluate;
  pagmo::problem prob{TuneProblem{&ctx}};
  const auto [lb, ub] = prob.get_bounds();
  TuneResult r;
  int generation0 = 0;
  int phase = settings.warmup_scenarios > 0 ? 1 : 2;
  const std::vector<std::vector<double>> start = starting_population(space, settings, lb, ub, ctx, r, generation0, phase);
  const auto set_phase = [&](int p) {
    phase = p;
    ctx.count = p == 1 ? static_cast<std::size_t>(settings.warmup_scenarios) : static_cast<std::size_t>(-1);
  };
  set_phase(phase);
  pagmo::population pop(prob, 0u, settings.seed);
  for (const auto& x : start) {
    if (settings.evaluations > 0 && ctx.evaluations >= settings.evaluations) break;
    pop.push_back(x);
  }
  const unsigned pop_size = static_cast<unsigned>(pop.size());
  const double sigma = phase == 2 && settings.warmup_scenarios > 0 ? 0.5 * settings.sigma0 : settings.sigma0;
  pagmo::cmaes algo(1, -1, -1, -1, -1, sigma, 1e-12, 1e-12, true, true, settings.seed + static_cast<unsigned>(generation0));
  const auto record = [&](int g, double generation_best) {
    const ConvergenceRow row{g, ctx.evaluations, elapsed(), ctx.best, generation_best, phase};
    r.convergence.push_back(row);
    r.generations = g;
    if (!settings.checkpoint.empty()) write_checkpoint(settings.checkpoint, pop, ctx, r);
    if (progress) progress(row, settings);
  };
  const auto best_of = [](const pagmo::population& population) {
    double best = 1e300;
    for (const auto& f : population.get_f()) best = std::min(best, f[0]);
    return best;
  };
  r.stop_reason = "converged";
  double last_generation_time = 0.0;
  for (int g = generation0 + 1;; ++g) {
    if (const char* why = stop_reason(settings, ctx, pop_size, elapsed(), last_generation_time, stop)) {
      r.stop_reason = why;
      break;
    }
    const bool warmup_over = settings.evaluations > 0 ? ctx.evaluations >= settings.warmup_share * settings.evaluations
                                                      : settings.time_limit > 0.0 ? elapsed() >= settings.warmup_share * settings.time_limit
                                                                                  : g > 50;
    if (phase == 1 && warmup_over) {
      // Every scenario counts from here: the best so far is void, the population is scored again, and a
      // fresh CMA-ES starts from it with half the step.
      set_phase(2);
      ctx.best = 1e300;
      ctx.best_x.clear();
      const auto xs = pop.get_x();
      pop = pagmo::population(prob, 0u, settings.seed + static_cast<unsigned>(g));
      for (const auto& x : xs) pop.push_back(x);
      algo = pagmo::cmaes(1, -1, -1, -1, -1, 0.5 * settings.sigma0, 1e-12, 1e-12, true, true, settings.seed + static_cast<unsigned>(g));
      record(g, best_of(pop));
      continue;
    }
    const double g0 = elapsed();
    const long evaluated = ctx.evaluations;
    pop = algo.evolve(pop);
    last_generation_time = elapsed() - g0;
    if (ctx.evaluations == evaluated) {
      // CMA-ES ends a generation before it evaluates when its population's objectives lie within 1e-12
      // of each other (ftol) or its step is below 1e-12 (xtol), and ends every later one alike: without
      // this stop the loop spun, never reaching the evaluation budget.
      r.stop_reason = "stalled: a CMA-ES generation evaluated nothing, its objectives all within 1e-12 or its step below 1e-12";
      break;
    }
    record(g, best_of(pop));
  }
  if (ctx.best_x.empty()) throw std::runtime_error("tune: no evaluation was made (raise --evaluations)");
  r.best = decode(ctx.best_x, ctx.space);
  r.best_objective = ctx.best;
  // Resumed, or stopped in the warm-up: score the best on every scenario.
  r.breakdown = ctx.best_breakdown.empty() || phase == 1 ? evaluate(r.best, static_cast<std::size_t>(-1)) : ctx.best_breakdown;
  r.evaluations = ctx.evaluations;
  r.wall_time = elapsed();
  return r;
}

}  // namespace quadjoule
