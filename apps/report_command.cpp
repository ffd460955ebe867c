// `quadjoule report DIR`: figures and index.html from the outputs in DIR.
#include <fmt/format.h>

#include <iostream>
#include <nlohmann/json.hpp>

#include "commands.hpp"
#include "quadjoule/report/report.hpp"

namespace quadjoule::cli {

void add_report_command(CLI::App& app, Common& common, Runner& run) {
  static std::string dir;
  CLI::App* cmd = app.add_subcommand("report", "turn plan, track and run outputs into figures (PNG, SVG) and an HTML page");
  cmd->add_option("dir", dir, "a plan, track or run output directory")->required()->check(CLI::ExistingDirectory);
  std::string& out_dir = out_option(cmd, "", "output directory (default: DIR/report)");
  cmd->add_flag("--json", common.json, "print the list of files as JSON on stdout");
  cmd->callback([&common, &run, &out_dir] {
    common.out_dir = out_dir;
    run = [&common] {
      const std::filesystem::path out = common.out_dir.empty() ? std::filesystem::path(dir) / "report" : std::filesystem::path(common.out_dir);
      const ReportResult r = write_report(dir, out);
      if (common.json) {
        nlohmann::json j;
        j["index"] = r.index.string();
        j["figures"] = r.figures;
        std::cout << j.dump(2) << "\n";
      } else {
        std::cout << fmt::format("report: {} figures, open {}\n", r.figures.size(), r.index.string());
      }
      return 0;
    };
  });
}

}  // namespace quadjoule::cli
