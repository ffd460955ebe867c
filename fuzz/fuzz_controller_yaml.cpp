// libFuzzer target: controller settings files (parse_controller, behind load_controller and --controller).
// Accepted settings written back with controller_to_yaml (track's controller.yaml) must read back equal.
#include "fuzz_util.hpp"
#include "quadjoule/io/controller_yaml.hpp"

using namespace quadjoule;

namespace {
// yaml-cpp reads bytes that are not UTF-8 and writes them back as U+FFFD: only UTF-8 names must read back equal.
bool valid_utf8(const std::string& s) {
  for (std::size_t i = 0; i < s.size();) {
    const auto c = static_cast<unsigned char>(s[i]);
    const std::size_t n = c < 0x80 ? 1 : (c >> 5) == 0x6 ? 2 : (c >> 4) == 0xe ? 3 : (c >> 3) == 0x1e ? 4 : 0;
    if (n == 0 || i + n > s.size()) return false;
    for (std::size_t k = 1; k < n; ++k)
      if ((static_cast<unsigned char>(s[i + k]) & 0xc0) != 0x80) return false;
    i += n;
  }
  return true;
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const unsigned char* data, std::size_t size) {
  const std::string text = qjfuzz::text_of(data, size);
  qjfuzz::reader_contract("controller.yaml", [&] {
    const ControllerSettings s = parse_controller(text, "controller.yaml", default_preset());
    qjfuzz::require(s.Ts > 0 && s.horizon >= 1 && s.outer_every >= 1, "Ts > 0, horizon >= 1, outer_every >= 1");
    ControllerSettings back;
    try {
      back = parse_controller(controller_to_yaml(s), "printed", default_preset());
    } catch (const InputError& e) {
      qjfuzz::bug(std::string("controller_to_yaml output does not read back: ") + e.what());
    }
    qjfuzz::require(back.name == s.name || !valid_utf8(s.name), "the name reads back unchanged");
    qjfuzz::require(back.horizon == s.horizon && back.outer_every == s.outer_every, "integers read back unchanged");
  });
  return 0;
}
