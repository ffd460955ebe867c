#pragma once
// Shared helpers for tests: running the quadjoule executable and scratch directories.
#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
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

/// `mc` of issue 16's Monte Carlo case (default mission, drag model, a 5 m/s wind from a random direction
/// unknown to the plan, moderate turbulence, sensors; 1000 runs) of `seed`, without its output: the
/// replays of its runs (`--replay I`) in test_robustness and test_replan start from it.
inline std::string drag_case_mc(int seed) {
  return "mc -n 1000 --params " + std::string(QUADJOULE_SOURCE_DIR) +
         "/presets/drag_model.yaml --wind 5 --turbulence moderate --sensors --seed " + std::to_string(seed);
}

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
