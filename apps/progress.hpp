#pragma once
// Progress display shared by long commands: a bar with ETA on a terminal; otherwise (a pipe, a log file) a
// plain line at each tenth of the work, not one per step (10,000 Monte Carlo runs wrote 10,000 lines).
#include <fmt/format.h>
#include <unistd.h>

#include <iostream>
#include <string>

namespace quadjoule::cli {

/// `fraction` in [0, 1] of the work done after `elapsed` seconds; `what` describes the state.
inline void show_progress(double fraction, double elapsed, const std::string& what) {
  if (fraction < 0.0) {  // no budget: no bar and no ETA (it used to show "0 %, ETA 0 s" for ever)
    std::cerr << fmt::format("{}{}  ({:.1f} s, no limit: Ctrl-C stops and writes the best so far){}", ::isatty(STDERR_FILENO) ? "\r" : "", what,
                             elapsed, ::isatty(STDERR_FILENO) ? " " : "\n")
              << std::flush;
    return;
  }
  fraction = std::min(1.0, std::max(0.0, fraction));
  const double eta = fraction > 0 ? elapsed * (1.0 - fraction) / fraction : 0.0;
  if (::isatty(STDERR_FILENO)) {
    const int width = 30, filled = static_cast<int>(fraction * width);
    std::cerr << fmt::format("\r[{}{}] {:3.0f}%  {}  ETA {:4.0f} s ", std::string(filled, '#'), std::string(width - filled, ' '),
                             100 * fraction, what, eta)
              << std::flush;
  } else {
    static int last_tenth = -1;
    static double last_fraction = 2.0;
    if (fraction < last_fraction) last_tenth = -1;  // a new run of the display (the next point of a sweep)
    last_fraction = fraction;
    const int tenth = static_cast<int>(fraction * 10.0);
    if (tenth <= last_tenth) return;
    last_tenth = tenth;
    std::cerr << fmt::format("{}  ({:.0f}%, {:.1f} s, ETA {:.0f} s)\n", what, 100 * fraction, elapsed, eta);
  }
}

/// Ends the bar's line on a terminal.
inline void end_progress() {
  if (::isatty(STDERR_FILENO)) std::cerr << "\n";
}

}  // namespace quadjoule::cli
