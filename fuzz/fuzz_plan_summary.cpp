// libFuzzer target: plan.json beside a plan (parse_plan_summary and check_plan_set, behind track --plan and
// mc --plan). An accepted summary has a positive finite energy, and its checksum either is empty or is
// compared with a trajectory text without any other exception.
#include <cmath>

#include "fuzz_util.hpp"
#include "quadjoule/plan/plan_io.hpp"

using namespace quadjoule;

extern "C" int LLVMFuzzerTestOneInput(const unsigned char* data, std::size_t size) {
  const std::string text = qjfuzz::text_of(data, size);
  qjfuzz::reader_contract("plan.json", [&] {
    const PlanSummary s = parse_plan_summary(text, "plan.json");
    qjfuzz::require(std::isfinite(s.energy) && s.energy > 0.0, "a positive finite energy");
    qjfuzz::require(s.trajectory_fnv1a64.empty() || s.trajectory_fnv1a64.size() == 16, "a checksum of 16 digits");
    // The summary's own text as the trajectory: a mismatch (or nothing to compare) is the only outcome.
    qjfuzz::reader_contract("plan.json", [&] { check_plan_set(s, text, "plan.json"); });
  });
  return 0;
}
