#pragma once
// One reference of every setting a user can give (docs/settings.md, printed by `quadjoule settings`): each
// key of the parameter, mission, controller and tuner search-space YAML files, and each flag of each
// `quadjoule` command, with its unit, default, range, level and what it does.
//
// The YAML rows take their defaults from the code: the default Params and the default preset written by
// params_to_yaml and controller_to_yaml, the default Mission and TuneSpace written the same way here. The
// flag rows name the command, the flag, its unit and level; the command's own CLI11 option supplies the
// description, default and range (apps/settings_command.cpp). tests/test_settings.cpp checks that every
// key a reader asks for and every flag of every command has a row, and that every row is a real key or flag.

#include <nlohmann/json.hpp>

#include <string>
#include <vector>

namespace quadjoule {

/// Basic: what a typical mission or flight sets; advanced: the rest.
enum class SettingLevel { Basic, Advanced };
/// Where a setting is given: one of the YAML files, or a flag of a `quadjoule` command.
enum class SettingSource { Params, Mission, Controller, TuneSpace, Command };

struct SettingRow {
  SettingSource source = SettingSource::Params;
  std::string command;        ///< Command rows: the subcommand (`plan`, `track`, ...); empty for YAML rows
  std::string key;            ///< dotted YAML key (list items as `spheres[].radius`), or the flag (`--tolerance`)
  std::string unit;           ///< "-" where dimensionless
  /// YAML rows: the default objects' value, or what holds when the key is absent. Command rows from
  /// command_settings(): what holds when the flag is not given, for a flag whose command captures no
  /// default (the command's captured default replaces it).
  std::string default_value;
  std::string range;          ///< accepted values as the reader checks them (Command rows: from the flag's checks)
  SettingLevel level = SettingLevel::Advanced;
  std::string description;    ///< one line (Command rows: the flag's own help text)
  std::string example;        ///< YAML rows without a default value (required, unset): a value the reader accepts
};

/// Every key of the four YAML readers, defaults filled in.
std::vector<SettingRow> yaml_settings();
/// Every flag of every command: command, key, unit, level and the default text for flags with no captured
/// default; description and range are the command's to fill in.
std::vector<SettingRow> command_settings();

std::string to_string(SettingSource source);
std::string to_string(SettingLevel level);

/// docs/settings.md: a header naming `generated_by`, then one table per YAML file and per command (the
/// commands in the order of their first row).
std::string settings_markdown(const std::vector<SettingRow>& rows, const std::string& generated_by);
/// The same rows as a JSON array of objects (source, command, key, unit, default, range, level, description).
nlohmann::json settings_json(const std::vector<SettingRow>& rows);

}  // namespace quadjoule
