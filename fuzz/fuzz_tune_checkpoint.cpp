// libFuzzer target: the tuner's checkpoint (parse_tune_checkpoint, behind tune --resume). An accepted
// checkpoint is inside the default tune space: every point finite, best_x within the box.
#include <cmath>

#include "fuzz_util.hpp"
#include "quadjoule/tune/tuner.hpp"

using namespace quadjoule;

extern "C" int LLVMFuzzerTestOneInput(const unsigned char* data, std::size_t size) {
  const std::string text = qjfuzz::text_of(data, size);
  const TuneSpace space;
  qjfuzz::reader_contract("checkpoint.json", [&] {
    const TuneCheckpoint c = parse_tune_checkpoint(text, "checkpoint.json", space);
    const auto [lb, ub] = tune_bounds(space);
    qjfuzz::require(c.best_x.size() == lb.size() && !c.population.empty(), "best_x and the population have the tune space's dimension");
    for (std::size_t d = 0; d < lb.size(); ++d) qjfuzz::require(lb[d] <= c.best_x[d] && c.best_x[d] <= ub[d], "best_x within the box");
    for (const auto& x : c.population) {
      qjfuzz::require(x.size() == lb.size(), "each member has the tune space's dimension");
      for (const double v : x) qjfuzz::require(std::isfinite(v), "each member finite");
    }
    qjfuzz::require(std::isfinite(c.best) && c.generations >= 0 && c.evaluations >= 0 && (c.phase == 1 || c.phase == 2), "counters in range");
  });
  return 0;
}
