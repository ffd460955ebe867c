#pragma once
// Figures and an HTML page from quadjoule's output files, drawn by gnuplot (Debian's gnuplot-nox).
//
// `write_report(dir, out)` looks in `dir` for a plan (plan.csv/plan.json, or plan/ below it), flights
// (track.csv/track.json, or track-*/ below it) and a sweep (sweep.csv, here or in plan/), and writes into
// `out` one PNG (1200 x 800) and one SVG per figure plus index.html with the summary tables.

#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

namespace quadjoule {

struct ReportResult {
  std::vector<std::string> figures;  ///< base names, each with .png and .svg in the output directory
  std::filesystem::path index;       ///< index.html
};

/// Throws InputError when `dir` holds nothing to report, IoError when gnuplot is missing or fails. The
/// report is made in a staging directory and published whole (OutputTree): a failure leaves `out` as it
/// was, and a second report on the same `out` is refused while one runs. `published_dir`: where `dir`
/// will be once its own staging is published (quadjoule run reports its outputs before they are in
/// place; `out` must then lie below `dir`); the page and figures.gp name that place.
ReportResult write_report(const std::filesystem::path& dir, const std::filesystem::path& out,
                          const std::filesystem::path& published_dir = {});

/// The page's summary and details of one output file, as write_report shows it: `file_name` is what the
/// file is called in an output directory (plan.json, track.json, mc.json, mc_sweep.json, tune.json,
/// compare.json), `text` its contents, `origin` its name in messages. Keys of another type than quadjoule
/// writes are shown as missing; text that is not a JSON object is an InputError "ORIGIN: ..." (the
/// fuzz target fuzz_report_json's entry).
std::string report_summary_html(const std::string& file_name, std::string_view text, const std::string& origin);

inline constexpr int kFigureWidth = 1200, kFigureHeight = 800;  ///< PNG size [px]

}  // namespace quadjoule
