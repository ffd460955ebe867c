// The command line's driver, shared by quadjoule and quadjoule-tune: parses, checks, runs the chosen
// command and maps its errors to the exit codes of docs/cli.md.
#include "cli_main.hpp"

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <CLI/CLI.hpp>
#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <csignal>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <string>
#include <vector>

#include "quadjoule/io/error.hpp"

namespace {
/// A numeric flag given as nan or inf: CLI11's range checks let NaN through (every comparison with it is
/// false), so every FLOAT option of the chosen subcommand is checked here, before anything runs.
std::string non_finite_flag(const CLI::App& app) {
  for (const CLI::App* sub : app.get_subcommands()) {
    for (const CLI::Option* opt : sub->get_options()) {
      if (opt->count() == 0 || opt->get_type_name().find("FLOAT") == std::string::npos) continue;
      for (const std::string& token : opt->results()) {
        char* end = nullptr;
        const double v = std::strtod(token.c_str(), &end);
        if (end != token.c_str() && !std::isfinite(v))
          return fmt::format("{}: {} is not a finite number", opt->get_name(), token);
      }
    }
    if (const std::string inner = non_finite_flag(*sub); !inner.empty()) return inner;
  }
  return {};
}

/// A CLI11 parse error as the one line every error is: CLI11's own text, its lines joined.
std::string one_line(std::string text) {
  while (!text.empty() && text.back() == '\n') text.pop_back();
  for (std::size_t at = text.find('\n'); at != std::string::npos; at = text.find('\n', at)) text.replace(at, 1, "; ");
  return text;
}

/// Runs the chosen command and maps its errors to the exit codes of docs/cli.md.
int run_command(const quadjoule::cli::Runner& run) {
  using namespace quadjoule;
  try {
    return run ? run() : static_cast<int>(ExitCode::Internal);
  } catch (const InputError& e) {
    std::cerr << "quadjoule: error: " << e.what() << "\n";
    return static_cast<int>(ExitCode::BadInput);
  } catch (const PlanningError& e) {
    std::cerr << "quadjoule: error: " << e.what() << "\n";
    return static_cast<int>(ExitCode::SolverFailed);
  } catch (const IoError& e) {
    std::cerr << "quadjoule: error: " << e.what() << "\n";
    return static_cast<int>(ExitCode::BadInput);
  } catch (const std::filesystem::filesystem_error& e) {
    // A path that cannot be read (a symbolic link loop in a report's directory, a permission): bad input.
    std::cerr << "quadjoule: error: " << (e.path1().empty() ? std::string() : e.path1().string() + ": ") << e.code().message() << "\n";
    return static_cast<int>(ExitCode::BadInput);
  } catch (const std::exception& e) {
    std::cerr << "quadjoule: internal error: " << e.what() << "\n";
    return static_cast<int>(ExitCode::Internal);
  }
}

/// What was printed must have reached stdout: a full disk (> /dev/full) or a failed pipe is exit 2 (the
/// command's files, if any, are published by then), not a silent 0.
int check_stdout(int rc) {
  errno = 0;
  std::cout.flush();
  const bool failed = std::cout.fail() || std::fflush(stdout) != 0 || std::ferror(stdout);
  if (!failed) return rc;
  std::cerr << "quadjoule: error: stdout: cannot write the output (" << (errno ? std::strerror(errno) : "write error") << ")\n";
  return rc == 0 ? static_cast<int>(quadjoule::ExitCode::BadInput) : rc;
}
}  // namespace

namespace quadjoule::cli {

int run_cli(int argc, char** argv, const CommandAdder& add_commands) {
  CLI::App app{"quadjoule " QUADJOULE_VERSION ": plan least-energy quadrotor missions, track them with an MPC cascade"};
  app.set_version_flag("--version", "quadjoule " QUADJOULE_VERSION);
  app.require_subcommand(1);
  app.footer(
      "Exit codes: 0 ok, 1 internal error, 2 bad input (nothing written), 3 planner failed,\n"
      "            4 tracking failed (diverged or never settled), 130 (SIGINT) or 143 (SIGTERM) interrupted\n"
      "            before anything was written; a second signal ends the process at once.");

  Common common;
  common.args.assign(argv, argv + argc);
  Runner run;
  add_commands(app, common, run);

  // A closed stdout: the first file a command opens would take its descriptor and receive the summary.
  if (::fcntl(STDOUT_FILENO, F_GETFD) == -1) {
    std::cerr << "quadjoule: error: stdout is closed; nothing was run\n";
    return static_cast<int>(ExitCode::BadInput);
  }
  // A reader that closes the pipe early (`quadjoule params | head -1`): the write fails with EPIPE and
  // check_stdout says so with exit 2, instead of the process dying of SIGPIPE (exit 141) in silence.
  std::signal(SIGPIPE, SIG_IGN);
  if (argc > 1 && argv[1][0] != '-') {  // a command that does not exist, named as such
    const std::string name = argv[1];
    std::vector<std::string> names;
    for (const CLI::App* sub : app.get_subcommands([](const CLI::App*) { return true; })) names.push_back(sub->get_name());
    if (std::find(names.begin(), names.end(), name) == names.end()) {
      std::cerr << fmt::format("quadjoule: error: unknown command '{}'; the commands are {} (see quadjoule --help)\n", one_line(name), fmt::join(names, ", "));
      return static_cast<int>(ExitCode::BadInput);
    }
  }
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    if (e.get_exit_code() == 0) return check_stdout(app.exit(e));  // --help, --version
    std::cerr << "quadjoule: error: " << one_line(e.what()) << " (see quadjoule --help)\n";
    return static_cast<int>(ExitCode::BadInput);
  }
  if (const std::string bad = non_finite_flag(app); !bad.empty()) {
    std::cerr << "quadjoule: error: " << bad << "\n";
    return static_cast<int>(ExitCode::BadInput);
  }
  return check_stdout(run_command(run));
}

}  // namespace quadjoule::cli
