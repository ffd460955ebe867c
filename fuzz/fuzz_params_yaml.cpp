// libFuzzer target: parameter files (parse_params, the text behind load_params and --params).
// Accepted parameters must give finite derived values, and what `quadjoule params` prints must read back.
#include <cmath>

#include "fuzz_util.hpp"
#include "quadjoule/io/params_yaml.hpp"

using namespace quadjoule;

extern "C" int LLVMFuzzerTestOneInput(const unsigned char* data, std::size_t size) {
  const std::string text = qjfuzz::text_of(data, size);
  qjfuzz::reader_contract("params.yaml", [&] {
    const Params p = parse_params(text, "params.yaml");
    qjfuzz::require(std::isfinite(p.hover_speed()) && std::isfinite(p.hover_power()), "finite hover speed and power");
    for (const double c : p.energy_coefficients().c) qjfuzz::require(std::isfinite(c), "finite energy coefficients c1..c6");
    qjfuzz::reader_contract("printed", [&] { parse_params(params_to_yaml(p), "printed"); });
  });
  return 0;
}
