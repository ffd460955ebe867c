#pragma once
// Shared helpers for tests: running the quadjoule executable and scratch directories.
#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>
#include <string>
#include <sys/wait.h>
#include <unistd.h>

namespace qjtest {

struct CommandResult {
  int exit_code;
  std::string output;  ///< stdout and stderr together
};

inline CommandResult run_quadjoule(const std::string& args) {
  const std::string cmd = std::string(QUADJOULE_EXE) + " " + args + " 2>&1";
  FILE* pipe = ::popen(cmd.c_str(), "r");
  std::string out;
  std::array<char, 4096> buf{};
  while (pipe && std::fgets(buf.data(), static_cast<int>(buf.size()), pipe)) out += buf.data();
  const int status = pipe ? ::pclose(pipe) : -1;
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, out};
}

/// `mc` of the 5 m/s unknown-wind case (default mission, drag model, a 5 m/s wind from a random direction
/// unknown to the plan, moderate turbulence, sensors; 1000 runs, or the first `runs`) of `seed`, without
/// its output: the replays of its runs (replay_unknown_wind_run) start from it.
inline std::string unknown_wind_mc(int seed, int runs = 1000) {
  return "mc -n " + std::to_string(runs) + " --params " + std::string(QUADJOULE_SOURCE_DIR) +
         "/presets/drag_model.yaml --wind 5 --turbulence moderate --sensors --seed " + std::to_string(seed);
}

/// The JSON file at `path`; null when it cannot be read, so that every field check on it fails.
inline nlohmann::json read_json(const std::filesystem::path& path) {
  std::ifstream in(path);
  if (!in) return nullptr;
  return nlohmann::json::parse(in, nullptr, false);
}

/// One run of a Monte Carlo table flown alone (`mc ... --replay RUN --out DIR`). The checks read its
/// track.json; the printed text is only shown when one fails.
struct Replay {
  int exit_code;
  std::string output;  ///< stdout and stderr together
  nlohmann::json track;  ///< DIR/track.json (null when none was written)

  /// How the flight ended: "diverged", "completed" or "not completed" (track.json's `diverged` and
  /// `completed`; "no track.json" when it lacks them).
  [[nodiscard]] std::string outcome() const {
    if (!track.is_object() || !track.contains("diverged") || !track.contains("completed")) return "no track.json";
    if (track["diverged"].get<bool>()) return "diverged";
    return track["completed"].get<bool>() ? "completed" : "not completed";
  }
  /// track.json's `recovery.entries` (-1 when it is missing).
  [[nodiscard]] int recovery_entries() const { return field("recovery", "entries", -1); }
  /// track.json's `recovery.at_end`: still in the recovery mode when the flight ended.
  [[nodiscard]] bool recovering_at_end() const {
    return track.is_object() && track.contains("recovery") && track["recovery"].value("at_end", false);
  }
  /// track.json's `replan.NAME`: the re-plan counts (requested, switched, failed, late, dropped; -1 when missing).
  [[nodiscard]] int replans(const char* name) const { return field("replan", name, -1); }
  /// A completion time from track.json's `completion_time_s` or `replan.once.completion_time_s` (NaN
  /// when the flight never completed, so that every comparison with it fails).
  [[nodiscard]] double completion_time() const { return seconds(track.is_object() ? track.value("completion_time_s", nlohmann::json()) : nlohmann::json()); }
  [[nodiscard]] double completion_time_once() const {
    const nlohmann::json once = track.is_object() && track.contains("replan") ? track["replan"].value("once", nlohmann::json::object()) : nlohmann::json::object();
    return seconds(once.value("completion_time_s", nlohmann::json()));
  }

 private:
  [[nodiscard]] int field(const char* group, const char* name, int missing) const {
    if (!track.is_object() || !track.contains(group) || !track[group].contains(name)) return missing;
    return track[group][name].get<int>();
  }
  static double seconds(const nlohmann::json& v) { return v.is_number() ? v.get<double>() : std::numeric_limits<double>::quiet_NaN(); }
};

/// Run `run` of unknown_wind_mc(`seed`) replayed into `out`, with `flags` (a controller file, --replan...).
inline Replay replay_unknown_wind_run(int seed, int run, const std::filesystem::path& out, const std::string& flags = "") {
  CommandResult r = run_quadjoule(unknown_wind_mc(seed) + " --replay " + std::to_string(run) + " --out " + out.string() + flags);
  return {r.exit_code, std::move(r.output), read_json(out / "track.json")};
}

/// The first `runs` runs of unknown_wind_mc(`seed`) flown into `out` with `flags`: the exit code, the
/// printed text (shown when a check fails) and the mc.json it wrote (null when none was written).
struct McSummary {
  int exit_code;
  std::string output;
  nlohmann::json mc;
  /// mc.json's count `key` (failures, divergences, runs_with_recovery); throws when it is missing, which
  /// fails the test.
  [[nodiscard]] int count(const char* key) const { return mc.at(key).get<int>(); }
};
inline McSummary unknown_wind_summary(int seed, int runs, const std::filesystem::path& out, const std::string& flags = "") {
  CommandResult r = run_quadjoule(unknown_wind_mc(seed, runs) + " --out " + out.string() + flags);
  return {r.exit_code, std::move(r.output), read_json(out / "mc.json")};
}

/// Controller files (docs/tracker.md) that fly the default cascade with a mechanism switched off.
/// Without the slew bound on the position loop's attitude offset (offset_rate_max 0), and with the
/// recovery's tilt bound at 0.6 rad throughout instead of 0.6 while levelling and 0.9 once level.
inline const std::string kWithoutSlewBoundOrStagedRecoveryTilt = "offset_rate_max: 0\nrecovery: {tilt_limit: 0.6, hold_tilt_limit: 0.6}\n";
/// Without the limits on the hover loop past the plan's end: no slew bound of its own
/// (offset_rate_hover_max 0), no tilt bound (hover_tilt_limit 0), linear instead of square-root shaped
/// (hover_jerk_max 0).
inline const std::string kWithoutHoverLimits = "offset_rate_hover_max: 0\nhover_tilt_limit: 0\nhover_jerk_max: 0\n";
/// The position loop linear while the plan is flown (plan_jerk_max 0), as it was when the single runs the
/// regression tests replay were found: with the square-root law (the default) most of them no longer
/// meet what they pin (the gust's swing, the recovery, the lost flip), so each flies that cascade to pin
/// its own mechanism.
inline const std::string kLinearWhilePlanFlown = "plan_jerk_max: 0\n";

/// A fresh empty directory under the system temp dir, removed at scope exit.
struct ScratchDir {
  std::filesystem::path path;
  explicit ScratchDir(const std::string& name) {
    path = std::filesystem::temp_directory_path() / ("quadjoule-test-" + name + "-" + std::to_string(::getpid()));
    std::filesystem::remove_all(path);
    std::filesystem::create_directories(path);
  }
  ~ScratchDir() {
    std::error_code ec;
    std::filesystem::remove_all(path, ec);
  }
  [[nodiscard]] std::string file(const std::string& name, const std::string& contents) const {
    const auto p = path / name;
    std::ofstream(p) << contents;
    return p.string();
  }
};

}  // namespace qjtest
