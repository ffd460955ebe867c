#pragma once
// Private helpers for the YAML readers: every value is checked for type, finiteness and range, every
// map for unknown keys, and every message names file:line, the dotted key and the value.

#include <yaml-cpp/yaml.h>

#include <functional>
#include <initializer_list>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include "quadjoule/io/error.hpp"

namespace quadjoule::yamlio {

/// A YAML input (mission, parameters, controller, tuner space) or a mission file is at most this long: they
/// are a few kB, and yaml-cpp's document takes about 240 bytes of memory for each byte of input.
inline constexpr std::size_t kMaxYamlBytes = std::size_t{1} << 20;
/// Loads a YAML file (at most kMaxYamlBytes); a missing file, a larger one or a syntax error raises
/// InputError naming file:line.
YAML::Node load_file(const std::string& path);
/// Parses YAML text (`origin` names it in messages).
YAML::Node load_string(const std::string& text, const std::string& origin);

/// For tests (tests/test_settings.cpp): while one lives on this thread, every MapReader adds the dotted path
/// of each key it is asked for, present or not (list indices as `[]`: `spheres[].radius`), so that a test
/// can list every key the readers know. Readers behave the same with or without one; without one each key
/// costs them a test of a thread-local pointer.
class KeyRecorder {
 public:
  KeyRecorder();
  ~KeyRecorder();
  KeyRecorder(const KeyRecorder&) = delete;
  KeyRecorder& operator=(const KeyRecorder&) = delete;
  [[nodiscard]] const std::set<std::string>& keys() const { return keys_; }

 private:
  friend class MapReader;
  std::set<std::string> keys_;
  KeyRecorder* outer_;  ///< the recorder this one hides, restored when it ends
};

/// A map being read: remembers which keys were consumed so `finish` can reject the rest.
class MapReader {
 public:
  MapReader(const YAML::Node& node, std::string key_path, std::string file);

  [[nodiscard]] bool has(const std::string& key) const;
  /// Reads a finite number if the key is present; `check` returns an error text or empty.
  bool number(const std::string& key, double& out,
              const std::function<std::string(double)>& check = {});
  bool integer(const std::string& key, int& out, int min_value, int max_value);
  bool boolean(const std::string& key, bool& out);
  bool text(const std::string& key, std::string& out, std::initializer_list<const char*> allowed = {});
  /// A fixed-length list of finite numbers.
  bool numbers(const std::string& key, std::vector<double>& out, std::size_t expected_size);
  /// A sub-map (nullopt if absent).
  std::optional<MapReader> map(const std::string& key);
  /// A sequence node (for lists of maps); marks the key used.
  std::optional<YAML::Node> sequence(const std::string& key);

  /// Raises InputError for the first key that was never read.
  void finish() const;

  [[noreturn]] void fail(const std::string& key, const std::string& what) const;
  [[nodiscard]] std::string where(const YAML::Node& n) const;
  [[nodiscard]] std::string path_of(const std::string& key) const;
  [[nodiscard]] const std::string& file() const { return file_; }
  [[nodiscard]] const YAML::Node& node() const { return node_; }

 private:
  void record(const std::string& key) const;  ///< tells the KeyRecorder, if one lives

  YAML::Node node_;
  std::string path_;
  std::string file_;
  std::set<std::string> used_;
};

/// Range checks for MapReader::number.
std::function<std::string(double)> positive();
std::function<std::string(double)> non_negative();
/// [lo, hi], the unit (if any) after the range in the message: "must be in [10, 1000000] mAh".
std::function<std::string(double)> in_range(double lo, double hi, const char* unit = nullptr);

}  // namespace quadjoule::yamlio
