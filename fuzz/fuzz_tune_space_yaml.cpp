// libFuzzer target: tuner search-space files (parse_tune_space, behind load_tune_space and tune --space).
#include "fuzz_util.hpp"
#include "quadjoule/tune/tuner.hpp"

using namespace quadjoule;

extern "C" int LLVMFuzzerTestOneInput(const unsigned char* data, std::size_t size) {
  const std::string text = qjfuzz::text_of(data, size);
  qjfuzz::reader_contract("space.yaml", [&] {
    const TuneSpace s = parse_tune_space(text, "space.yaml");
    qjfuzz::require(s.log_q_min < s.log_q_max && s.log_s_min < s.log_s_max && s.log_r_min < s.log_r_max &&
                        s.ts_min < s.ts_max && s.pole_min < s.pole_max && s.ratio_min < s.ratio_max,
                    "every continuous range is increasing");
    qjfuzz::require(1 <= s.horizon_min && s.horizon_min <= s.horizon_max && s.horizon_max <= 60 &&
                        1 <= s.outer_min && s.outer_min <= s.outer_max && s.outer_max <= 20,
                    "integer ranges ordered and within their limits");
  });
  return 0;
}
