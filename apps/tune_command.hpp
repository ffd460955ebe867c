#pragma once
// `quadjoule tune`: its flags (tune_options.cpp, in both programs) and its run (tune_command.cpp, in
// quadjoule-tune only, the program that links pagmo2).

#include <functional>
#include <string>

#include "commands.hpp"
#include "quadjoule/tune/tuner.hpp"

namespace quadjoule::cli {

/// What `tune`'s flags set.
struct TuneCliOptions {
  TuneSettings settings;
  std::string space_file;  ///< --space
  std::string out;         ///< --out
};

/// What the parsed `tune` command does.
using TuneRunner = std::function<int(const Common& common, TuneCliOptions& options)>;

/// Adds `tune` and its flags to `app`; once parsed, `run` calls `how`.
void add_tune_command(CLI::App& app, Common& common, Runner& run, TuneRunner how);

/// Runs the tuner and writes its outputs (quadjoule-tune).
int run_tune(const Common& common, TuneCliOptions& options);

/// Replaces this process with quadjoule-tune, from the directory this program is in, with the same
/// arguments (`common.args`); returns only by throwing when that fails (naming the program and why:
/// an internal error, exit 1).
int exec_tune_program(const Common& common, TuneCliOptions& options);

}  // namespace quadjoule::cli
