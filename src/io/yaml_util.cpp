#include "yaml_util.hpp"

#include <map>

#include <fmt/format.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <utility>

#include "quadjoule/io/output.hpp"

namespace quadjoule::yamlio {

namespace {
std::string line_of(const std::string& file, const YAML::Mark& m) {
  if (m.is_null()) return file;
  return fmt::format("{}:{}", file, m.line + 1);
}

thread_local KeyRecorder* t_recorder = nullptr;
}  // namespace

KeyRecorder::KeyRecorder() : outer_(t_recorder) { t_recorder = this; }
KeyRecorder::~KeyRecorder() { t_recorder = outer_; }

void MapReader::record(const std::string& key) const {
  if (t_recorder == nullptr) [[likely]] return;
  // events[3].goal -> events[].goal: one row per key of a list's items.
  std::string path = path_of(key), generic;
  for (std::size_t i = 0; i < path.size(); ++i) {
    generic += path[i];
    if (path[i] != '[') continue;
    while (i + 1 < path.size() && path[i + 1] != ']') ++i;
  }
  t_recorder->keys_.insert(generic);
}

YAML::Node load_string(const std::string& text, const std::string& origin) {
  try {
    // Every document is read, so that a second one (after `---`) is refused rather than silently dropped.
    const std::vector<YAML::Node> docs = YAML::LoadAll(text);
    if (docs.size() > 1)
      throw InputError(fmt::format("{}: a second YAML document (after `---`): one document per file", line_of(origin, docs[1].Mark())));
    YAML::Node n = docs.empty() ? YAML::Node() : docs.front();
    if (!n.IsDefined() || n.IsNull()) return YAML::Node(YAML::NodeType::Map);
    if (!n.IsMap()) throw InputError(fmt::format("{}:1: expected a YAML map at the top level", origin));
    return n;
  } catch (const YAML::ParserException& e) {
    throw InputError(fmt::format("{}: YAML syntax error: {}", line_of(origin, e.mark), e.msg));
  }
}

YAML::Node load_file(const std::string& path) { return load_string(read_text_file(path, kMaxYamlBytes), path); }

MapReader::MapReader(const YAML::Node& node, std::string key_path, std::string file)
    : node_(node), path_(std::move(key_path)), file_(std::move(file)) {
  if (!node_.IsMap()) fail("", "expected a map");
  // A key given twice: YAML leaves it undefined which one holds (yaml-cpp reads the first), so refuse it.
  std::map<std::string, int> first_line;
  for (const auto& kv : node_) {
    if (!kv.first.IsScalar()) continue;  // reported by finish()
    const auto [it, fresh] = first_line.emplace(kv.first.Scalar(), kv.first.Mark().line + 1);
    if (!fresh)
      throw InputError(fmt::format("{}: {}: given twice (first on line {})", where(kv.first), path_of(input_excerpt(kv.first.Scalar())), it->second));
  }
}

std::string MapReader::where(const YAML::Node& n) const { return line_of(file_, n.Mark()); }

std::string MapReader::path_of(const std::string& key) const {
  if (path_.empty()) return key;
  if (key.empty()) return path_;
  return path_ + "." + key;
}

void MapReader::fail(const std::string& key, const std::string& what) const {
  YAML::Node n = key.empty() ? node_ : std::as_const(node_)[key];
  const std::string loc = (n.IsDefined() ? where(n) : where(node_));
  throw InputError(fmt::format("{}: {}: {}", loc, path_of(key).empty() ? "(top level)" : path_of(key), what));
}

bool MapReader::has(const std::string& key) const {
  record(key);
  return std::as_const(node_)[key].IsDefined();
}

bool MapReader::number(const std::string& key, double& out, const std::function<std::string(double)>& check) {
  record(key);
  const YAML::Node n = std::as_const(node_)[key];
  if (!n.IsDefined()) return false;
  used_.insert(key);
  if (!n.IsScalar()) fail(key, "expected a number");
  double value = 0.0;
  try {
    value = n.as<double>();
  } catch (const YAML::Exception&) {
    fail(key, fmt::format("expected a number, got '{}'", input_excerpt(n.Scalar())));
  }
  if (!std::isfinite(value)) fail(key, fmt::format("value {} is not finite", input_excerpt(n.Scalar())));
  if (check) {
    const std::string err = check(value);
    if (!err.empty()) fail(key, fmt::format("value {} {}", input_excerpt(n.Scalar()), err));
  }
  out = value;
  return true;
}

bool MapReader::integer(const std::string& key, int& out, int min_value, int max_value) {
  record(key);
  const YAML::Node n = std::as_const(node_)[key];
  if (!n.IsDefined()) return false;
  used_.insert(key);
  long long value = 0;
  try {
    if (!n.IsScalar()) throw YAML::Exception(YAML::Mark(), "");
    value = n.as<long long>();
  } catch (const YAML::Exception&) {
    fail(key, fmt::format("expected an integer, got '{}'", n.IsScalar() ? input_excerpt(n.Scalar()) : "a non-scalar"));
  }
  if (value < min_value || value > max_value)
    fail(key, fmt::format("value {} must be in [{}, {}]", value, min_value, max_value));
  out = static_cast<int>(value);
  return true;
}

bool MapReader::boolean(const std::string& key, bool& out) {
  record(key);
  const YAML::Node n = std::as_const(node_)[key];
  if (!n.IsDefined()) return false;
  used_.insert(key);
  try {
    if (!n.IsScalar()) throw YAML::Exception(YAML::Mark(), "");
    out = n.as<bool>();
  } catch (const YAML::Exception&) {
    fail(key, fmt::format("expected true or false, got '{}'", n.IsScalar() ? input_excerpt(n.Scalar()) : "a non-scalar"));
  }
  return true;
}

bool MapReader::text(const std::string& key, std::string& out, std::initializer_list<const char*> allowed) {
  record(key);
  const YAML::Node n = std::as_const(node_)[key];
  if (!n.IsDefined()) return false;
  used_.insert(key);
  if (!n.IsScalar()) fail(key, "expected a string");
  const std::string s = n.Scalar();
  if (allowed.size() > 0) {
    bool ok = false;
    std::string list;
    for (const char* a : allowed) {
      ok = ok || s == a;
      list += (list.empty() ? "" : ", ") + std::string(a);
    }
    if (!ok) fail(key, fmt::format("value '{}' is not one of: {}", input_excerpt(s), list));
  }
  out = s;
  return true;
}

bool MapReader::numbers(const std::string& key, std::vector<double>& out, std::size_t expected_size) {
  record(key);
  const YAML::Node n = std::as_const(node_)[key];
  if (!n.IsDefined()) return false;
  used_.insert(key);
  if (!n.IsSequence() || n.size() != expected_size)
    fail(key, fmt::format("expected a list of {} numbers", expected_size));
  std::vector<double> values;
  for (const auto& e : n) {
    double v = 0.0;
    try {
      if (!e.IsScalar()) throw YAML::Exception(YAML::Mark(), "");
      v = e.as<double>();
    } catch (const YAML::Exception&) {
      throw InputError(fmt::format("{}: {}: expected a number, got '{}'", where(e), path_of(key),
                                   e.IsScalar() ? input_excerpt(e.Scalar()) : "a non-scalar"));
    }
    if (!std::isfinite(v))
      throw InputError(fmt::format("{}: {}: value {} is not finite", where(e), path_of(key), input_excerpt(e.Scalar())));
    values.push_back(v);
  }
  out = std::move(values);
  return true;
}

std::optional<MapReader> MapReader::map(const std::string& key) {
  record(key);
  const YAML::Node n = std::as_const(node_)[key];
  if (!n.IsDefined()) return std::nullopt;
  used_.insert(key);
  if (!n.IsMap()) fail(key, "expected a map");
  return MapReader(n, path_of(key), file_);
}

std::optional<YAML::Node> MapReader::sequence(const std::string& key) {
  record(key);
  const YAML::Node n = std::as_const(node_)[key];
  if (!n.IsDefined()) return std::nullopt;
  used_.insert(key);
  if (!n.IsSequence()) fail(key, "expected a list");
  return n;
}

void MapReader::finish() const {
  for (const auto& kv : node_) {
    // `? [a, b]: 1`, `? {a: 1}` and `~: 1` are valid YAML whose keys are no names.
    if (!kv.first.IsScalar())
      throw InputError(fmt::format("{}: {}: a key must be a plain name, not a list, map or null", where(kv.first),
                                   path_.empty() ? "(top level)" : path_));
    const std::string key = kv.first.Scalar();
    if (!used_.count(key))
      throw InputError(fmt::format("{}: {}: unknown key", where(kv.first), path_of(input_excerpt(key))));
  }
}

std::function<std::string(double)> positive() {
  return [](double v) { return v > 0.0 ? std::string() : std::string("must be > 0"); };
}
std::function<std::string(double)> non_negative() {
  return [](double v) { return v >= 0.0 ? std::string() : std::string("must be >= 0"); };
}
std::function<std::string(double)> in_range(double lo, double hi, const char* unit) {
  const std::string after = unit ? std::string(" ") + unit : std::string();
  return [lo, hi, after](double v) {
    return (v >= lo && v <= hi) ? std::string() : fmt::format("must be in [{}, {}]{}", lo, hi, after);
  };
}

}  // namespace quadjoule::yamlio
