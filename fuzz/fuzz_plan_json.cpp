// libFuzzer target: plan_trajectory.json (parse_plan, behind load_plan: track --plan, mc, the C API).
// An accepted trajectory must sample without faults anywhere in and around [0, duration], and must write
// back (trajectory_to_json) to a file that reads back.
#include "fuzz_util.hpp"
#include "quadjoule/plan/plan_io.hpp"

using namespace quadjoule;

extern "C" int LLVMFuzzerTestOneInput(const unsigned char* data, std::size_t size) {
  const std::string text = qjfuzz::text_of(data, size);
  qjfuzz::reader_contract("plan_trajectory.json", [&] {
    const Trajectory tr = parse_plan(text, Params{}, "plan_trajectory.json");
    qjfuzz::require(!tr.empty(), "at least one interval");
    const double T = tr.duration();
    for (const double t : {-1.0, 0.0, 0.5 * T, T, T + 1.0}) (void)tr.sample(t);
    for (const TrajectoryInterval& iv : tr.intervals()) {
      (void)tr.sample(iv.t0);
      (void)tr.sample(0.5 * (iv.t0 + iv.t1));
    }
    qjfuzz::reader_contract("printed", [&] { parse_plan(trajectory_to_json(tr).dump(), Params{}, "printed"); });
  });
  return 0;
}
