// `quadjoule tune`'s flags, in both programs: `quadjoule` checks them and hands the command to
// quadjoule-tune (tune_command.hpp), which parses them again and runs the tuner.
#include <fmt/format.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <iostream>
#include <stdexcept>
#include <vector>

#include "tune_command.hpp"

namespace quadjoule::cli {

void add_tune_command(CLI::App& app, Common& common, Runner& run, TuneRunner how) {
  static TuneCliOptions o;
  TuneSettings& ts = o.settings;
  CLI::App* cmd = app.add_subcommand("tune", "tune the controller automatically (CMA-ES over weights, horizon, Ts, poles, switches)");
  cmd->add_option("--params", common.params_file, "YAML file overriding vehicle/motor/actuator parameters")->check(CLI::ExistingFile);
  std::string& out = out_option(cmd, "quadjoule-out/tune");
  cmd->add_flag("--json", common.json, "print the summary JSON on stdout");
  cmd->add_option("--from", ts.from, "start point: preset seed or default")->capture_default_str()->check(CLI::IsMember({"seed", "default"}));
  cmd->add_option("--time-limit", ts.time_limit, "wall-time budget for the whole run [s], 0 = none")->capture_default_str()->check(CLI::Range(0.0, 86400.0));
  cmd->add_option("--evaluations", ts.evaluations, "objective evaluations at most, 0 = none (bounded runs are reproducible)")->capture_default_str()->check(CLI::Range(0L, 100000000L));
  cmd->add_option("--seed", ts.seed, "random seed (CMA-ES and the random missions)")->capture_default_str();
  cmd->add_option("--threads", ts.threads, "threads for scenario evaluations, 0 = all hardware threads")->capture_default_str()->check(CLI::Range(0, 256));
  cmd->add_option("--population", ts.population, "CMA-ES population per generation")->capture_default_str()->check(CLI::Range(5, 1000));
  cmd->add_option("--disturbed", ts.disturbed, "seeded flights of the robustness case (wind, turbulence, mass +10 %, sensors)")->capture_default_str()->check(CLI::Range(0, 100));
  cmd->add_option("--random-missions", ts.random_missions, "seeded random missions besides the default one")->capture_default_str()->check(CLI::Range(0, 100));
  cmd->add_option("--space", o.space_file, "YAML file with search-space bounds (docs/tuner.md)")->check(CLI::ExistingFile);
  cmd->add_flag("--resume", ts.resume, "continue from OUT/checkpoint.json");
  cmd->callback([&common, &run, &out, how] {
    common.out_dir = out;
    o.out = out;
    run = [&common, how] { return how(common, o); };
  });
}

int exec_tune_program(const Common& common, TuneCliOptions& /*options: quadjoule-tune reads them again*/) {
  std::error_code ec;
  const std::filesystem::path self = std::filesystem::read_symlink("/proc/self/exe", ec);
  const std::filesystem::path program = (ec ? std::filesystem::path(common.args.at(0)).parent_path() : self.parent_path()) / "quadjoule-tune";
  std::vector<char*> argv;
  std::string name = program.string();
  argv.push_back(name.data());
  std::vector<std::string> args(common.args.begin() + 1, common.args.end());
  for (std::string& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  std::cout.flush();
  std::fflush(stdout);
  ::execv(name.c_str(), argv.data());
  throw std::runtime_error(fmt::format("tune: cannot run {} ({}); it is built and installed beside quadjoule", name, std::strerror(errno)));
}

}  // namespace quadjoule::cli
