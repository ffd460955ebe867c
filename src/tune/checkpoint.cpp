// The tuner's search box and its checkpoint file, apart from the tuner (no pagmo): the fuzz target
// fuzz_tune_checkpoint builds this file alone.
#include <fmt/format.h>

#include <cmath>

#include "quadjoule/io/error.hpp"
#include "quadjoule/io/output.hpp"
#include "quadjoule/tune/tuner.hpp"

namespace quadjoule {

std::pair<std::vector<double>, std::vector<double>> tune_bounds(const TuneSpace& s) {
  return {{s.log_q_min, s.log_q_min, s.log_s_min, s.log_s_min, s.log_r_min, static_cast<double>(s.horizon_min), s.ts_min,
           static_cast<double>(s.outer_min), s.pole_min, s.ratio_min, s.pole_min, s.ratio_min, 0.0, 0.0},
          {s.log_q_max, s.log_q_max, s.log_s_max, s.log_s_max, s.log_r_max, static_cast<double>(s.horizon_max), s.ts_max,
           static_cast<double>(s.outer_max), s.pole_max, s.ratio_max, s.pole_max, s.ratio_max, 1.0, 1.0}};
}

TuneCheckpoint parse_tune_checkpoint(const std::string& text, const std::string& origin, const TuneSpace& space) {
  const nlohmann::json j = parse_json(text, origin);
  TuneCheckpoint c;
  try {
    if (!j.is_object() || j.at("format") != "quadjoule-tune-checkpoint-1") throw std::runtime_error("unknown format");
    c.population = j.at("population_x").get<std::vector<std::vector<double>>>();
    c.generations = j.at("generations").get<int>();
    c.evaluations = j.at("evaluations").get<long>();
    c.best = j.at("best").get<double>();
    c.best_x = j.at("best_x").get<std::vector<double>>();
    for (const auto& row : j.at("convergence")) {
      // Each row is checked before it is read (a short row must not be read out of bounds).
      if (!row.is_array() || row.size() < 5 || row.size() > 6) throw std::runtime_error("convergence: each row needs 5 or 6 numbers");
      c.convergence.push_back({row.at(0).get<int>(), row.at(1).get<long>(), row.at(2).get<double>(), row.at(3).get<double>(),
                               row.at(4).get<double>(), row.size() > 5 ? row.at(5).get<int>() : 2});
    }
    c.phase = j.value("phase", 2);
  } catch (const std::exception& e) {
    throw InputError(fmt::format("{}: not a tune checkpoint: {}", origin, input_excerpt(e.what(), 200)));
  }
  const auto where = [&](const std::string& what) { return InputError(fmt::format("{}: {}", origin, what)); };
  const auto [lb, ub] = tune_bounds(space);
  const std::size_t dim = lb.size();
  if (c.best_x.size() != dim) throw where(fmt::format("best_x: has {} numbers, the tune space {}", c.best_x.size(), dim));
  if (c.population.empty()) throw where("population_x: empty");
  // Each member inside the box, as CMA-ES keeps them (its bounds are forced): a member of 1e308 made every
  // candidate score alike, and CMA-ES then ended each generation before evaluating anything.
  for (std::size_t i = 0; i < c.population.size(); ++i) {
    const std::vector<double>& x = c.population[i];
    if (x.size() != dim) throw where(fmt::format("population_x: a member has {} numbers, the tune space {}", x.size(), dim));
    for (std::size_t d = 0; d < dim; ++d)
      if (!std::isfinite(x[d]) || x[d] < lb[d] || x[d] > ub[d])
        throw where(fmt::format("population_x[{}][{}]: value {} is outside the tune space [{}, {}]", i, d, x[d], lb[d], ub[d]));
  }
  for (std::size_t d = 0; d < dim; ++d) {
    const double v = c.best_x[d];
    if (!std::isfinite(v) || v < lb[d] || v > ub[d])
      throw where(fmt::format("best_x[{}]: value {} is outside the tune space [{}, {}]", d, v, lb[d], ub[d]));
  }
  for (const ConvergenceRow& r : c.convergence)
    if (r.generation < 0 || r.evaluations < 0 || !std::isfinite(r.wall_time) || !std::isfinite(r.best) ||
        !std::isfinite(r.generation_best) || (r.phase != 1 && r.phase != 2))
      throw where("convergence: a row out of range (generation, evaluations, finite times and objectives, phase 1 or 2)");
  if (!std::isfinite(c.best) || c.generations < 0 || c.evaluations < 0 || (c.phase != 1 && c.phase != 2))
    throw where("best, generations, evaluations or phase out of range");
  return c;
}

}  // namespace quadjoule
