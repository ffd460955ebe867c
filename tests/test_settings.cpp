// The settings reference (docs/settings.md, include/quadjoule/io/settings_reference.hpp): every key a YAML
// reader asks for and every flag of every command has a row, every row is a real key or flag, the rows'
// defaults and ranges are the readers', and the committed page is the generator's output.
#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include <cmath>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <regex>
#include <set>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "quadjoule/io/controller_yaml.hpp"
#include "quadjoule/io/error.hpp"
#include "quadjoule/io/params_yaml.hpp"
#include "quadjoule/io/settings_reference.hpp"
#include "quadjoule/plan/mission.hpp"
#include "quadjoule/tune/tuner.hpp"
#include "test_util.hpp"
#include "yaml_util.hpp"

using namespace quadjoule;

namespace {

const SettingSource kFiles[] = {SettingSource::Params, SettingSource::Mission, SettingSource::Controller, SettingSource::TuneSpace};

/// Reads `yaml` with the reader of `source`: the InputError's message, or empty when it is accepted.
std::string read_with(SettingSource source, const std::string& yaml) {
  try {
    switch (source) {
      case SettingSource::Params: parse_params(yaml, "s.yaml"); break;
      case SettingSource::Mission: parse_mission(yaml, "s.yaml"); break;
      case SettingSource::Controller: parse_controller(yaml, "s.yaml", default_preset()); break;
      case SettingSource::TuneSpace: parse_tune_space(yaml, "s.yaml"); break;
      case SettingSource::Command: return "not a file";
    }
  } catch (const InputError& e) {
    return e.what();
  }
  return {};
}

std::vector<SettingRow> rows_of(SettingSource source) {
  std::vector<SettingRow> rows;
  for (const SettingRow& r : yaml_settings())
    if (r.source == source) rows.push_back(r);
  return rows;
}

/// One document of every row's key at its default (or example, where there is no default value); a list's
/// item keys go into one item. `replaced` sets one key to another value instead.
std::string document_of(const std::vector<SettingRow>& rows, const std::pair<std::string, std::string>& replaced = {}) {
  YAML::Node doc(YAML::NodeType::Map);
  for (const SettingRow& r : rows) {
    std::vector<std::string> parts;
    std::istringstream in(r.key);
    for (std::string part; std::getline(in, part, '.');) parts.push_back(part);
    YAML::Node at = doc;
    for (std::size_t i = 0; i + 1 < parts.size(); ++i) {
      const bool list = parts[i].ends_with("[]");
      const std::string name = list ? parts[i].substr(0, parts[i].size() - 2) : parts[i];
      if (!at[name].IsDefined()) {
        if (list) at[name].push_back(YAML::Node(YAML::NodeType::Map));
        else at[name] = YAML::Node(YAML::NodeType::Map);
      }
      const YAML::Node next = list ? at[name][0] : at[name];
      at.reset(next);
    }
    const std::string value = r.key == replaced.first ? replaced.second : (r.example.empty() ? r.default_value : r.example);
    at[parts.back()] = YAML::Load(value);
  }
  YAML::Emitter out;
  out << doc;
  return out.c_str();
}

/// The keys a reader asks for while it reads `yaml` (which it must accept).
std::set<std::string> keys_read(SettingSource source, const std::string& yaml) {
  const yamlio::KeyRecorder recorder;
  EXPECT_EQ(read_with(source, yaml), "") << yaml;
  return recorder.keys();
}

std::string file_text(const std::string& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

std::string number_text(double v) {
  std::ostringstream s;
  s.precision(17);
  s << v;
  return s.str();
}

/// A range "[lo, hi]", or "[lo, hi] within [a, b]" (a pair inside [a, b]), read apart.
struct Interval {
  std::string lo, hi;
  bool pair = false;
};
std::optional<Interval> interval_of(const std::string& range) {
  static const std::regex single(R"(^\[(\S+), (\S+)\]$)"), pair(R"(^\[lo, hi\] within \[(\S+), (\S+)\]$)");
  std::smatch m;
  if (std::regex_match(range, m, pair)) return Interval{m[1].str(), m[2].str(), true};
  if (std::regex_match(range, m, single)) return Interval{m[1].str(), m[2].str(), false};
  return std::nullopt;
}

/// The ends of a row's interval range (none for other ranges).
std::vector<std::string> ends(const std::string& range) {
  const std::optional<Interval> i = interval_of(range);
  if (!i) return {};
  if (i->pair) return {"[" + i->lo + ", " + i->hi + "]"};
  return {i->lo, i->hi};
}

/// Values just outside a row's range, where the range is one the test can read: "> 0", ">= 0", "each > 0",
/// "each >= 0", "each < 0", an interval, "{a, b}", "true, false".
std::vector<std::string> outside(const std::string& range) {
  if (range == "> 0") return {"0"};
  if (range == ">= 0") return {"-1"};
  if (range == "each > 0") return {"[0, 0, 0]", "[-1, -1, -1]"};
  if (range == "each < 0") return {"[0, 0, 0]", "[1, 1, 1]"};
  if (range == "each >= 0") return {"[-1, -1, -1]"};
  if (range == "true, false") return {"maybe"};
  if (range.starts_with("{")) return {"not-a-choice"};
  const std::optional<Interval> i = interval_of(range);
  if (!i) return {};
  const double lo = std::stod(i->lo), hi = std::stod(i->hi);
  const std::string below = number_text(lo - 0.5 * (1.0 + std::abs(lo))), above = number_text(hi + 0.5 * (1.0 + std::abs(hi)));
  if (i->pair) return {"[" + below + ", " + i->hi + "]", "[" + i->lo + ", " + above + "]"};
  return {below, above};
}

}  // namespace

TEST(Settings, TheRecorderSeesEveryKeyAskedForAndChangesNoReading) {
  const std::string params = "vehicle:\n  mass: 0.8\n";
  const std::string without = params_to_yaml(parse_params(params, "s.yaml"));
  std::string with;
  std::set<std::string> keys, inner;
  {
    const yamlio::KeyRecorder recorder;
    {
      const yamlio::KeyRecorder hides_it;
      parse_tune_space("", "s.yaml");
      inner = hides_it.keys();
    }
    with = params_to_yaml(parse_params(params, "s.yaml"));
    keys = recorder.keys();
  }
  EXPECT_EQ(with, without);
  EXPECT_TRUE(inner.contains("pole_ratio"));
  EXPECT_FALSE(keys.contains("pole_ratio")) << "an inner recorder hides the outer one while it lives";
  EXPECT_TRUE(keys.contains("vehicle.mass"));
  EXPECT_TRUE(keys.contains("vehicle.Ix")) << "asked for although absent";
  EXPECT_TRUE(keys.contains("motor")) << "a section is asked for too";
  EXPECT_FALSE(keys.contains("motor.kv")) << "an absent section's reader does not run";
  const std::set<std::string> listed = keys_read(SettingSource::Mission, "spheres: [{center: [1, 2, 3], radius: 1}, {center: [4, 5, 6], radius: 2}]\n");
  EXPECT_TRUE(listed.contains("spheres[].radius"));
  for (const std::string& k : listed) EXPECT_EQ(k.find("[1]"), std::string::npos) << k;
}

TEST(Settings, EveryKeyAReaderAsksForHasARow) {
  // Every section and one item of every list, so that every nested reader runs.
  const std::map<SettingSource, std::string> every_section = {
      {SettingSource::Params, "vehicle: {}\nmotor: {}\nactuator: {}\naero: {}\n"},
      {SettingSource::Mission, "geofence: {}\nspheres: [{center: [0, 0, -50], radius: 1}]\ncylinders: [{center: [100, 100], radius: 1}]\n"
                               "events: [{t: 1, goal: [1, 2, 3], waypoints: []}]\nbounds: {}\n"},
      {SettingSource::Controller, "recovery: {}\n"},
      {SettingSource::TuneSpace, ""},
  };
  for (const SettingSource source : kFiles) {
    std::set<std::string> rows;
    for (const SettingRow& r : rows_of(source)) rows.insert(r.key);
    // The table's own document too: a section the hand-written one lacks is then read as well.
    std::set<std::string> keys = keys_read(source, every_section.at(source));
    keys.merge(keys_read(source, document_of(rows_of(source))));
    EXPECT_GT(keys.size(), 0u);
    for (const std::string& key : keys) {
      // A section (vehicle, spheres) is covered by the rows of its keys.
      const bool section = std::any_of(rows.begin(), rows.end(), [&](const std::string& r) {
        return r.starts_with(key + ".") || r.starts_with(key + "[].");
      });
      EXPECT_TRUE(rows.contains(key) || section) << to_string(source) << ": the reader asks for '" << key << "', which has no row";
    }
    for (const std::string& row : rows)
      EXPECT_TRUE(keys.contains(row)) << to_string(source) << ": row '" << row << "' is no key the reader asks for";
  }
}

TEST(Settings, EveryRowIsAKeyTheReaderAccepts) {
  for (const SettingSource source : kFiles) {
    std::vector<SettingRow> rows = rows_of(source);
    ASSERT_FALSE(rows.empty());
    EXPECT_EQ(read_with(source, document_of(rows)), "") << document_of(rows);
    // A stale row (a key the reader no longer knows) makes the document unreadable.
    SettingRow stale = rows.front();
    stale.key = stale.key.substr(0, stale.key.rfind('.') + 1) + "no_such_key";
    rows.push_back(stale);
    EXPECT_NE(read_with(source, document_of(rows)).find("unknown key"), std::string::npos);
  }
}

TEST(Settings, TheDefaultsAreTheDefaultObjects) {
  const auto values = [](const std::string& yaml) { return YAML::Dump(YAML::Load(yaml)); };  // comments dropped
  EXPECT_EQ(values(params_to_yaml(parse_params(document_of(rows_of(SettingSource::Params)), "s.yaml"))), values(params_to_yaml(Params{})));
  EXPECT_EQ(values(controller_to_yaml(parse_controller(document_of(rows_of(SettingSource::Controller)), "s.yaml", seed_preset()))),
            values(controller_to_yaml(default_preset())));
  const TuneSpace read = parse_tune_space(document_of(rows_of(SettingSource::TuneSpace)), "s.yaml"), built_in;
  EXPECT_EQ(std::tie(read.log_q_min, read.log_q_max, read.log_s_min, read.log_s_max, read.log_r_min, read.log_r_max, read.ts_min,
                     read.ts_max, read.pole_min, read.pole_max, read.ratio_min, read.ratio_max),
            std::tie(built_in.log_q_min, built_in.log_q_max, built_in.log_s_min, built_in.log_s_max, built_in.log_r_min,
                     built_in.log_r_max, built_in.ts_min, built_in.ts_max, built_in.pole_min, built_in.pole_max,
                     built_in.ratio_min, built_in.ratio_max));
  EXPECT_EQ(std::tie(read.horizon_min, read.horizon_max, read.outer_min, read.outer_max, read.search_switches),
            std::tie(built_in.horizon_min, built_in.horizon_max, built_in.outer_min, built_in.outer_max, built_in.search_switches));
  // The mission rows: every key without an example reads back as the built-in mission's.
  std::vector<SettingRow> defaults;
  for (const SettingRow& r : rows_of(SettingSource::Mission))
    if (r.example.empty()) defaults.push_back(r);
  const Mission m = parse_mission(document_of(defaults), "s.yaml"), built_mission;
  EXPECT_EQ(m.start, built_mission.start);
  EXPECT_EQ(m.goal, built_mission.goal);
  EXPECT_EQ(m.wind, built_mission.wind);
  EXPECT_EQ(std::tie(m.tf_min, m.z_min, m.bounds.rotor_margin, m.bounds.accel_fraction, m.bounds.angle_max_deg),
            std::tie(built_mission.tf_min, built_mission.z_min, built_mission.bounds.rotor_margin, built_mission.bounds.accel_fraction,
                     built_mission.bounds.angle_max_deg));
}

TEST(Settings, TheRangesAreTheReaders) {
  int probed = 0;
  for (const SettingSource source : kFiles) {
    const std::vector<SettingRow> rows = rows_of(source);
    for (const SettingRow& r : rows)
      for (const std::string& value : outside(r.range)) {
        ++probed;
        const std::string path = std::regex_replace(r.key, std::regex(R"(\[\])"), "[0]");
        const std::string message = read_with(source, document_of(rows, {r.key, value}));
        EXPECT_NE(message.find(path), std::string::npos)
            << to_string(source) << ": " << r.key << ": " << value << " is outside the row's range " << r.range << ", yet: '" << message << "'";
      }
  }
  EXPECT_GT(probed, 80);
  // The ends themselves pass the range check (another check, such as tf_min below tf_max, may still refuse them).
  for (const SettingSource source : kFiles) {
    const std::vector<SettingRow> rows = rows_of(source);
    for (const SettingRow& r : rows)
      for (const std::string& value : ends(r.range)) {
        const std::string message = read_with(source, document_of(rows, {r.key, value}));
        EXPECT_TRUE(message.find("must be in [") == std::string::npos && message.find("must be increasing and within") == std::string::npos)
            << to_string(source) << ": " << r.key << ": " << value << " is an end of the row's range " << r.range << ", yet: '" << message << "'";
      }
  }
}

TEST(Settings, EveryFlagOfEveryCommandHasARowAndEveryFlagRowIsAFlag) {
  const qjtest::CommandResult r = qjtest::run_quadjoule("settings --format flags");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  std::set<std::pair<std::string, std::string>> flags, rows;
  std::istringstream lines(r.output);
  for (std::string command, flag; lines >> command >> flag;) flags.emplace(command, flag);
  for (const SettingRow& row : command_settings()) EXPECT_TRUE(rows.emplace(row.command, row.key).second) << row.command << " " << row.key << " twice";
  for (const auto& [command, flag] : flags) EXPECT_TRUE(rows.contains({command, flag})) << "quadjoule " << command << " " << flag << " has no row";
  for (const auto& [command, flag] : rows) EXPECT_TRUE(flags.contains({command, flag})) << "row quadjoule " << command << " " << flag << " is no flag";
  for (const char* command : {"params", "sim", "plan", "track", "tune", "mc", "compare", "report", "run", "settings"})
    EXPECT_TRUE(flags.contains({command, command == std::string("report") ? "--out" : command == std::string("settings") ? "--format" : "--params"}))
        << command;
}

TEST(Settings, EveryRowHasAUnitDefaultRangeLevelAndDescription) {
  const qjtest::CommandResult r = qjtest::run_quadjoule("settings --format json");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const nlohmann::json rows = nlohmann::json::parse(r.output, nullptr, false);
  ASSERT_TRUE(rows.is_array()) << r.output;
  EXPECT_EQ(rows.size(), yaml_settings().size() + command_settings().size());
  std::set<std::string> seen;
  for (const nlohmann::json& row : rows) {
    const std::string name = row.value("source", "") + " " + row.value("command", "") + " " + row.value("key", "");
    EXPECT_TRUE(seen.insert(name).second) << name << " twice";
    for (const char* field : {"unit", "default", "range", "description"})
      EXPECT_FALSE(row.value(field, "").empty()) << name << ": no " << field;
    EXPECT_TRUE(row.value("level", "") == "basic" || row.value("level", "") == "advanced") << name;
    EXPECT_EQ(row.value("description", "").find('\n'), std::string::npos) << name << ": more than one line";
  }
}

TEST(Settings, DocsSettingsMdIsTheGeneratorsOutput) {
  const qjtest::CommandResult r = qjtest::run_quadjoule("settings");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const std::string doc = file_text(std::string(QUADJOULE_SOURCE_DIR) + "/docs/settings.md");
  EXPECT_TRUE(doc.starts_with("<!-- Generated by `quadjoule settings --format markdown > docs/settings.md`"));
  EXPECT_TRUE(doc == r.output) << "docs/settings.md is stale: run `quadjoule settings --format markdown > docs/settings.md`";
  for (const SettingRow& row : yaml_settings()) EXPECT_NE(doc.find("| `" + row.key + "` |"), std::string::npos) << row.key;
}
