#pragma once
// Errors that reach the user, each with the documented exit code the CLI returns for it (docs/cli.md).

#include <stdexcept>
#include <string>

namespace quadjoule {

enum class ExitCode : int {
  Ok = 0,
  Internal = 1,       ///< unexpected failure inside quadjoule
  BadInput = 2,       ///< a file, key, value or flag is wrong; nothing was written
  SolverFailed = 3,   ///< the planner found no acceptable solution (infeasible, IPOPT failure, limits)
  TrackFailed = 4,    ///< the closed loop diverged or never completed the mission
};

/// Bad input: the message is one line naming what is wrong and where (file:line: key: ...).
class InputError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// A file could not be read or written.
class IoError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

}  // namespace quadjoule
