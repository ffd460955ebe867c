#pragma once
// Figures and an HTML page from quadjoule's output files, drawn by gnuplot (Debian's gnuplot-nox).
//
// `write_report(dir, out)` looks in `dir` for a plan (plan.csv/plan.json, or plan/ below it), flights
// (track.csv/track.json, or track-*/ below it) and a sweep (sweep.csv, here or in plan/), and writes into
// `out` one PNG (1200 x 800) and one SVG per figure plus index.html with the summary tables.

#include <filesystem>
#include <string>
#include <vector>

namespace quadjoule {

struct ReportResult {
  std::vector<std::string> figures;  ///< base names, each with .png and .svg in the output directory
  std::filesystem::path index;       ///< index.html
};

/// Throws InputError when `dir` holds nothing to report, IoError when gnuplot is missing or fails.
ReportResult write_report(const std::filesystem::path& dir, const std::filesystem::path& out);

inline constexpr int kFigureWidth = 1200, kFigureHeight = 800;  ///< PNG size [px]

}  // namespace quadjoule
