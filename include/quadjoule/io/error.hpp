#pragma once
// Errors that reach the user, each with the documented exit code the CLI returns for it (docs/cli.md).

#include <stdexcept>
#include <string>
#include <string_view>

namespace quadjoule {

enum class ExitCode : int {
  Ok = 0,
  Internal = 1,       ///< unexpected failure inside quadjoule
  BadInput = 2,       ///< a file, key, value or flag is wrong; nothing was written
  SolverFailed = 3,   ///< the planner found no acceptable solution (infeasible, IPOPT failure, limits)
  TrackFailed = 4,    ///< the closed loop diverged or never completed the mission
  Interrupted = 130,  ///< Ctrl-C (SIGINT) before there was anything to publish; nothing was written
  Terminated = 143,   ///< the same after SIGTERM
};

/// Bad input: the message is one line naming what is wrong and where (file:line: key: ...). Control
/// characters that a message echoes from the input (a newline, tab or NUL inside a key or value) are
/// shown escaped (\n, \t, \x00), so the message stays one printable line whatever the file holds.
class InputError : public std::runtime_error {
 public:
  explicit InputError(std::string_view message) : std::runtime_error(escape_control(message)) {}

  static std::string escape_control(std::string_view text) {
    std::string out;
    out.reserve(text.size());
    for (const char c : text) {
      const auto u = static_cast<unsigned char>(c);
      if (c == '\n') {
        out += "\\n";
      } else if (c == '\t') {
        out += "\\t";
      } else if (c == '\r') {
        out += "\\r";
      } else if (u < 0x20 || u == 0x7f) {
        constexpr char hex[] = "0123456789abcdef";
        out += "\\x";
        out += hex[u >> 4];
        out += hex[u & 0xf];
      } else {
        out += c;
      }
    }
    return out;
  }
};

/// A key or value from the input as a message shows it: at most `max_bytes` (cut at a UTF-8 character
/// boundary, then "..."), so that a runaway scalar or field does not become the whole message.
inline std::string input_excerpt(std::string_view text, std::size_t max_bytes = 60) {
  if (text.size() <= max_bytes) return std::string(text);
  std::size_t n = max_bytes;
  while (n > 0 && (static_cast<unsigned char>(text[n]) & 0xc0) == 0x80) --n;
  return std::string(text.substr(0, n)) + "...";
}

/// The planner returned no plan where a command needs one (infeasible, IPOPT failure, limits): exit 3.
class PlanningError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// A file could not be read or written.
class IoError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

}  // namespace quadjoule
