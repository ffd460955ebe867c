// libFuzzer target: CSV files (parse_csv, behind read_csv: `sim --profile`, and the report's plan.csv and
// mc.csv), then the rotor-speed profile built from an accepted table.
#include <cmath>

#include "fuzz_util.hpp"
#include "quadjoule/io/output.hpp"
#include "quadjoule/sim/open_loop.hpp"

using namespace quadjoule;

extern "C" int LLVMFuzzerTestOneInput(const unsigned char* data, std::size_t size) {
  const std::string text = qjfuzz::text_of(data, size);
  qjfuzz::reader_contract("data.csv", [&] {
    const Table t = parse_csv(text, "data.csv");
    qjfuzz::require(!t.columns().empty(), "a header");
    for (std::size_t r = 0; r < t.rows(); ++r)
      for (std::size_t c = 0; c < t.columns().size(); ++c) qjfuzz::require(std::isfinite(t.at(r, c)), "finite cells");
    const RotorProfile profile = RotorProfile::from_table(t, "data.csv");
    qjfuzz::require(profile.t.size() == profile.speed.size() && !profile.t.empty(), "one speed per time");
  });
  return 0;
}
