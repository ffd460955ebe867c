// `quadjoule settings`: the settings reference, docs/settings.md (include/quadjoule/io/settings_reference.hpp).
// The YAML rows come from the library; the flag rows are completed here from the commands themselves: a
// fresh app is built through add_commands, as main builds it, and each flag's help text, captured default
// and checks fill in its row.
#include <fmt/format.h>

#include <algorithm>
#include <iostream>
#include <map>
#include <memory>
#include <regex>
#include <sstream>

#include "commands.hpp"
#include "quadjoule/io/error.hpp"
#include "quadjoule/io/settings_reference.hpp"

namespace quadjoule::cli {

namespace {

/// An option that takes no value (`--json`, `--no-warm-start`).
bool takes_no_value(const CLI::Option& opt) { return opt.get_expected_max() == 0; }

/// The values a flag accepts, in words, from its type and checks ("FLOAT:FLOAT in [0 - 30]" -> "[0, 30]").
std::string range_of(const CLI::Option& opt) {
  if (takes_no_value(opt)) return "flag";
  std::vector<std::string> parts;
  std::istringstream in(opt.get_type_name());
  for (std::string part; std::getline(in, part, ':');) parts.push_back(part);
  static const std::map<std::string, std::string> bare = {{"FLOAT", "any number"}, {"INT", "any integer"},
                                                          {"UINT", "any unsigned integer"}, {"TEXT", "text"}};
  std::string checks;
  for (std::size_t i = 1; i < parts.size(); ++i) {
    static const std::regex interval(R"(^\w+ in \[(.*) - (.*)\]$)");
    std::smatch m;
    std::string words = parts[i];
    if (std::regex_match(parts[i], m, interval)) words = fmt::format("[{}, {}]", m[1].str(), m[2].str());
    else if (parts[i] == "FILE") words = "an existing file";
    else if (parts[i] == "DIR") words = "an existing directory";
    else if (parts[i].starts_with("{")) words = std::regex_replace(parts[i], std::regex(","), ", ");
    checks += (checks.empty() ? "" : "; ") + words;
  }
  if (checks.empty()) checks = bare.contains(parts.empty() ? "" : parts[0]) ? bare.at(parts[0]) : parts.empty() ? "text" : parts[0];
  const int n = opt.get_items_expected_min();
  return n > 1 ? fmt::format("{} values, each {}", n, checks) : checks;
}

/// Every subcommand's flags, help excluded, in the order the app registers them.
std::vector<std::pair<const CLI::App*, const CLI::Option*>> flags_of(const CLI::App& app) {
  std::vector<std::pair<const CLI::App*, const CLI::Option*>> flags;
  for (const CLI::App* sub : app.get_subcommands([](const CLI::App*) { return true; }))
    for (const CLI::Option* opt : sub->get_options())
      if (opt != sub->get_help_ptr() && opt != sub->get_help_all_ptr()) flags.emplace_back(sub, opt);
  return flags;
}

/// The flag rows completed from the commands; a flag without a row, or a row without a flag, goes to `problems`.
std::vector<SettingRow> flag_rows(const CLI::App& app, std::vector<std::string>& problems) {
  std::vector<SettingRow> specs = command_settings(), rows;
  std::vector<bool> used(specs.size(), false);
  for (const auto& [sub, opt] : flags_of(app)) {
    const auto it = std::find_if(specs.begin(), specs.end(), [&, sub = sub, opt = opt](const SettingRow& r) {
      return r.command == sub->get_name() && r.key == opt->get_name();
    });
    if (it == specs.end()) {
      problems.push_back(fmt::format("quadjoule {} {} has no row in src/io/settings_reference.cpp", sub->get_name(), opt->get_name()));
      continue;
    }
    used[static_cast<std::size_t>(it - specs.begin())] = true;
    SettingRow row = *it;
    if (takes_no_value(*opt)) row.default_value = "off";
    else if (!opt->get_default_str().empty()) row.default_value = opt->get_default_str();
    row.range = range_of(*opt);
    row.description = opt->get_description();
    rows.push_back(std::move(row));
  }
  for (std::size_t i = 0; i < specs.size(); ++i)
    if (!used[i]) problems.push_back(fmt::format("row quadjoule {} {} names no flag", specs[i].command, specs[i].key));
  return rows;
}

}  // namespace

void add_settings_command(CLI::App& app, Common&, Runner& run) {
  // Not static: the reference builds a second app, whose --format must start from its own default.
  const auto format = std::make_shared<std::string>("markdown");
  CLI::App* cmd = app.add_subcommand("settings", "print the settings reference: every YAML key and flag with unit, default, range and level");
  cmd->add_option("--format", *format, "markdown (docs/settings.md), json (the same rows) or flags (each command's flags, one a line)")
      ->capture_default_str()
      ->check(CLI::IsMember({"markdown", "json", "flags"}));
  cmd->callback([format, &run] {
    run = [format] {
      CLI::App fresh;  // every flag at its default, whatever this command line set
      Common common;
      Runner unused;
      add_commands(fresh, common, unused);
      if (*format == "flags") {
        for (const auto& [sub, opt] : flags_of(fresh)) std::cout << sub->get_name() << " " << opt->get_name() << "\n";
        return 0;
      }
      std::vector<std::string> problems;
      std::vector<SettingRow> rows = yaml_settings();
      for (SettingRow& r : flag_rows(fresh, problems)) rows.push_back(std::move(r));
      if (*format == "json") std::cout << settings_json(rows).dump(2) << "\n";
      else std::cout << settings_markdown(rows, "quadjoule settings --format markdown > docs/settings.md");
      for (const std::string& p : problems) std::cerr << "quadjoule settings: " << p << "\n";
      return problems.empty() ? 0 : static_cast<int>(ExitCode::Internal);
    };
  });
}

}  // namespace quadjoule::cli
