// quadjoule: least-energy quadrotor missions. Thin command-line layer over the library; see docs/cli.md.
#include <fmt/format.h>

#include <CLI/CLI.hpp>
#include <iostream>

#include "commands.hpp"
#include "quadjoule/io/error.hpp"

int main(int argc, char** argv) {
  using namespace quadjoule;
  CLI::App app{"quadjoule " QUADJOULE_VERSION ": plan least-energy quadrotor missions, track them with an MPC cascade"};
  app.set_version_flag("--version", "quadjoule " QUADJOULE_VERSION);
  app.require_subcommand(1);
  app.footer(
      "Exit codes: 0 ok, 1 internal error, 2 bad input (nothing written), 3 planner failed,\n"
      "            4 tracking failed (diverged or never settled).");

  cli::Common common;
  cli::Runner run;
  cli::add_params_command(app, common, run);
  cli::add_sim_command(app, common, run);
  cli::add_plan_command(app, common, run);
  cli::add_track_command(app, common, run);
  cli::add_tune_command(app, common, run);
  cli::add_mc_command(app, common, run);
  cli::add_report_command(app, common, run);
  cli::add_run_command(app, common, run);

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int rc = app.exit(e);
    return rc == 0 ? 0 : static_cast<int>(ExitCode::BadInput);
  }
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
  } catch (const std::exception& e) {
    std::cerr << "quadjoule: internal error: " << e.what() << "\n";
    return static_cast<int>(ExitCode::Internal);
  }
}
