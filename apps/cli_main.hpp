#pragma once
// The command line's driver, shared by the two programs: `quadjoule` (every command) and
// `quadjoule-tune` (the tuner alone, the one command that needs pagmo; `quadjoule tune` runs it).

#include <functional>

#include "commands.hpp"

namespace quadjoule::cli {

/// Adds the program's subcommands to `app`.
using CommandAdder = std::function<void(CLI::App& app, Common& common, Runner& run)>;

/// Parses `argv` against the commands `add_commands` adds, runs the chosen one and returns the process's
/// exit code (docs/cli.md): a bad flag or an unknown command is exit 2 with one line on stderr.
int run_cli(int argc, char** argv, const CommandAdder& add_commands);

}  // namespace quadjoule::cli
