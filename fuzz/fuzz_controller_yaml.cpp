// libFuzzer target: controller settings files (parse_controller, behind load_controller and --controller).
// Accepted settings written back with controller_to_yaml (track's controller.yaml) must read back equal.
#include "fuzz_util.hpp"
#include "quadjoule/io/controller_yaml.hpp"

using namespace quadjoule;

namespace {
// yaml-cpp reads bytes that are not UTF-8 and writes them back as U+FFFD: only UTF-8 names must read back
// equal. Strict UTF-8 (RFC 3629): no overlong forms, no surrogates, nothing above U+10FFFF.
bool valid_utf8(const std::string& s) {
  const auto byte = [&](std::size_t i) { return static_cast<unsigned char>(s[i]); };
  for (std::size_t i = 0; i < s.size();) {
    const unsigned char c = byte(i);
    std::size_t n = 0;
    unsigned char lo = 0x80, hi = 0xbf;  // range of the second byte
    if (c < 0x80) {
      n = 1;
    } else if (c >= 0xc2 && c <= 0xdf) {
      n = 2;
    } else if (c >= 0xe0 && c <= 0xef) {
      n = 3;
      if (c == 0xe0) lo = 0xa0;
      if (c == 0xed) hi = 0x9f;
    } else if (c >= 0xf0 && c <= 0xf4) {
      n = 4;
      if (c == 0xf0) lo = 0x90;
      if (c == 0xf4) hi = 0x8f;
    } else {
      return false;
    }
    if (i + n > s.size()) return false;
    if (n > 1 && (byte(i + 1) < lo || byte(i + 1) > hi)) return false;
    for (std::size_t k = 2; k < n; ++k)
      if ((byte(i + k) & 0xc0) != 0x80) return false;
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
