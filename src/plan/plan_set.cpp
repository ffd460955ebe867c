#include "quadjoule/plan/plan_set.hpp"

#include <fmt/format.h>

#include <cmath>
#include <fstream>

#include "quadjoule/io/error.hpp"
#include "quadjoule/io/output.hpp"
#include "quadjoule/io/params_yaml.hpp"
#include "quadjoule/plan/trajectory_io.hpp"

namespace quadjoule {

PlanSummary parse_plan_summary(std::string_view text, const std::string& origin) {
  const nlohmann::json j = parse_json(text, origin);
  if (!j.is_object()) throw InputError(fmt::format("{}: expected a plan summary (a JSON object)", origin));
  PlanSummary s;
  const auto e = j.find("energy_J");
  if (e == j.end() || !e->is_number() || !std::isfinite(e->get<double>()) || e->get<double>() <= 0.0)
    throw InputError(fmt::format("{}: energy_J: expected the plan's energy, a positive number", origin));
  s.energy = e->get<double>();
  if (const auto h = j.find("trajectory_fnv1a64"); h != j.end()) {
    if (!h->is_string() || h->get<std::string>().size() != 16)
      throw InputError(fmt::format("{}: trajectory_fnv1a64: expected 16 hex digits", origin));
    s.trajectory_fnv1a64 = h->get<std::string>();
  }
  return s;
}

std::optional<Params> recorded_params(const nlohmann::json& trajectory, const std::string& origin) {
  if (!trajectory.is_object() || !trajectory.contains("params")) return std::nullopt;
  const Params p = params_from_json(trajectory["params"], origin);
  if (const auto h = trajectory.find("params_fnv1a64"); h != trajectory.end()) {
    if (!h->is_string() || *h != params_fnv1a64(p))
      throw InputError(fmt::format("{}: params_fnv1a64: {} does not match the params beside it ({}): the file was edited or damaged; plan again",
                                   origin, input_excerpt(h->dump()), params_fnv1a64(p)));
  }
  return p;
}

Params plan_params(const std::optional<Params>& recorded, const std::optional<Params>& given, const std::string& plan_origin,
                   const std::string& given_origin) {
  if (!recorded) return given.value_or(Params{});
  if (!given) return *recorded;
  const std::vector<std::string> differ = params_differences(params_to_json(*given), params_to_json(*recorded));
  if (differ.empty()) return *given;
  std::string keys;
  for (const std::string& d : differ) keys += (keys.empty() ? "" : "; ") + d;
  throw InputError(fmt::format("{}: differs from the parameters {} was solved on ({} key{}, given vs the plan's): {} "
                               "(leave them out to fly on the plan's, or plan again with these)",
                               given_origin, plan_origin, differ.size(), differ.size() == 1 ? "" : "s", keys));
}

Params plan_params(const std::filesystem::path& dir, const std::optional<Params>& given, const std::string& given_origin) {
  const std::string origin = (dir / "plan_trajectory.json").string();
  return plan_params(recorded_params(parse_json(read_plan_text(dir), origin), origin), given, origin, given_origin);
}

PlanSet load_plan_set(const std::filesystem::path& dir, const std::optional<Params>& given, const std::string& given_origin) {
  const std::string text = read_plan_text(dir);
  const std::string origin = (dir / "plan_trajectory.json").string();
  check_in_set(dir / "plan_trajectory.json", text);
  const nlohmann::json j = parse_json(text, origin);
  const Params params = plan_params(recorded_params(j, origin), given, origin, given_origin);
  PlanSet set{trajectory_from_json(j, params, origin), std::nullopt, params};
  // plan.json gives E* for the comparisons; without one the flight is reported without it, but a file that
  // is there must be this trajectory's summary.
  const auto summary = dir / "plan.json";
  if (std::ifstream(summary)) {
    const std::string summary_text = read_text_file(summary.string());
    const PlanSummary s = parse_plan_summary(summary_text, summary.string());
    check_plan_set(s, text, summary.string());  // the pair's own checksum first: its message names the pair
    check_in_set(summary, summary_text);
    set.energy = s.energy;
  }
  return set;
}

void check_plan_set(const PlanSummary& summary, std::string_view trajectory_text, const std::string& origin) {
  if (summary.trajectory_fnv1a64.empty()) return;  // a file without a checksum (older files): nothing to compare
  const std::string actual = fnv1a64_hex(trajectory_text);
  if (summary.trajectory_fnv1a64 != actual)
    throw InputError(fmt::format("{}: trajectory_fnv1a64: \"{}\" does not match the plan_trajectory.json beside it ({}): the two files come from different solves; plan again",
                                 origin, input_excerpt(summary.trajectory_fnv1a64), actual));
}

}  // namespace quadjoule
