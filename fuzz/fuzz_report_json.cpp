// libFuzzer target: the summary files `report` reads (plan.json, track.json, mc.json, mc_sweep.json,
// tune.json, compare.json), through report_summary_html. The first byte picks the file's kind; an
// accepted file gives a page section whose text is HTML-escaped (no raw '<' from the input).
#include <array>

#include "fuzz_util.hpp"
#include "quadjoule/report/report.hpp"

using namespace quadjoule;

extern "C" int LLVMFuzzerTestOneInput(const unsigned char* data, std::size_t size) {
  static const std::array<const char*, 6> kinds = {"plan.json", "track.json", "mc.json", "mc_sweep.json", "tune.json", "compare.json"};
  if (size == 0) return 0;
  const char* kind = kinds[data[0] % kinds.size()];
  const std::string text = qjfuzz::text_of(data + 1, size - 1);
  qjfuzz::reader_contract(kind, [&] {
    const std::string html = report_summary_html(kind, text, kind);
    qjfuzz::require(html.find("<script") == std::string::npos, "no markup from the input reaches the page");
  });
  return 0;
}
