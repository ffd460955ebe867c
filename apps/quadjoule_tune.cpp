// quadjoule-tune: the `tune` command in a program of its own, the one that links pagmo2. `quadjoule tune`
// replaces itself with it (execv, same process, same arguments): loading libpagmo costs every process
// about 50 ms and 36 MB at start (its static initializers), which `plan`, `track` and the rest need not pay.
#include "cli_main.hpp"
#include "tune_command.hpp"

namespace quadjoule::cli {
namespace {
void add_tune_alone(CLI::App& app, Common& common, Runner& run) { add_tune_command(app, common, run, run_tune); }
}  // namespace
}  // namespace quadjoule::cli

int main(int argc, char** argv) { return quadjoule::cli::run_cli(argc, argv, quadjoule::cli::add_tune_alone); }
