// quadjoule: least-energy quadrotor missions. Thin command-line layer over the library; see docs/cli.md.
#include "cli_main.hpp"
#include "tune_command.hpp"

namespace quadjoule::cli {
void add_commands(CLI::App& app, Common& common, Runner& run) {
  add_params_command(app, common, run);
  add_sim_command(app, common, run);
  add_plan_command(app, common, run);
  add_track_command(app, common, run);
  add_tune_command(app, common, run, exec_tune_program);
  add_mc_command(app, common, run);
  add_compare_command(app, common, run);
  add_report_command(app, common, run);
  add_run_command(app, common, run);
  add_settings_command(app, common, run);
}
}  // namespace quadjoule::cli

int main(int argc, char** argv) { return quadjoule::cli::run_cli(argc, argv, quadjoule::cli::add_commands); }
