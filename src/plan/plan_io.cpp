#include "quadjoule/plan/plan_io.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <sstream>

#include "quadjoule/io/error.hpp"
#include "quadjoule/io/output.hpp"
#include "quadjoule/io/params_yaml.hpp"

namespace quadjoule {

nlohmann::json plan_summary(const PlanInfo& info, const Mission& mission, const PlannerSettings& settings) {
  nlohmann::json j;
  j["status"] = to_string(info.status);
  j["message"] = info.message;
  j["interrupted"] = info.interrupted;
  j["tf_s"] = info.tf;
  j["energy_J"] = info.energy;
  j["phases"] = info.phases;
  j["mesh_intervals"] = info.mesh_intervals;
  j["nodes"] = info.nodes;
  j["mesh_error"] = info.mesh_error;
  j["mesh_tolerance"] = settings.mesh_tolerance;
  j["yaw_rate_weight_W_s2_per_rad2"] = settings.yaw_rate_weight;
  j["rotor_accel_weight_W_s4_per_rad4"] = settings.rotor_accel_weight;
  j["nlp_iterations"] = info.nlp_iterations;
  j["solve_time_s"] = info.solve_time;
  j["free_final_time"] = !mission.final_time.has_value();
  j["mission"] = {{"start_m", {mission.start.x(), mission.start.y(), mission.start.z()}},
                  {"goal_m", {mission.goal.x(), mission.goal.y(), mission.goal.z()}},
                  {"waypoints", mission.waypoints.size()},
                  {"wind_mps", {mission.wind.x(), mission.wind.y(), mission.wind.z()}}};
  nlohmann::json hist = nlohmann::json::array();
  for (const auto& h : info.history)
    hist.push_back({{"intervals", h.intervals}, {"nodes", h.points}, {"nlp_iterations", h.nlp_iterations},
                    {"nlp_status", h.nlp_status}, {"mesh_error", h.mesh_error}, {"energy_J", h.energy},
                    {"tf_s", h.tf}, {"solve_time_s", h.solve_time}, {"solver", h.solver}});
  j["mesh_history"] = hist;
  if (const auto& m = info.margin) {
    // The margin for an unknown wind (docs/ocp.md) and what it cost against the plan without it.
    nlohmann::json mj = {{"wind_mps", m->wind}, {"clearance_m", m->clearance}, {"tilt_reserve_deg", m->tilt_reserve * 180.0 / 3.141592653589793},
                         {"drag_at_rest_N", m->drag_at_rest}, {"compared", m->compared}};
    if (m->compared) {
      mj["unmargined_status"] = m->unmargined_status;
      mj["unmargined_energy_J"] = m->unmargined_energy;
      mj["unmargined_tf_s"] = m->unmargined_tf;
      const bool ok = m->unmargined_energy > 0.0;
      mj["energy_cost_J"] = ok ? nlohmann::json(info.energy - m->unmargined_energy) : nlohmann::json(nullptr);
      mj["energy_cost_pct"] = ok ? nlohmann::json(100.0 * (info.energy / m->unmargined_energy - 1.0)) : nlohmann::json(nullptr);
    }
    j["margin"] = mj;
  }
  return j;
}

void write_plan(OutputSet& out, const PlanResult& result, const Mission& mission, const PlannerSettings& settings,
                const Params& params, double csv_dt) {
  nlohmann::json summary = plan_summary(result.info, mission, settings);
  summary["params"] = params_to_json(params);
  summary["params_fnv1a64"] = params_fnv1a64(params);
  if (succeeded(result.info.status)) {
    nlohmann::json tj = trajectory_to_json(result.trajectory);
    tj["params"] = summary["params"];
    tj["params_fnv1a64"] = summary["params_fnv1a64"];
    const std::string trajectory = tj.dump() + "\n";
    summary["trajectory_fnv1a64"] = fnv1a64_hex(trajectory);
    out.add("plan.csv", plan_table(result.trajectory, csv_dt).to_csv());
    out.add("plan_trajectory.json", trajectory);
  } else {
    out.remove("plan.csv");
    out.remove("plan_trajectory.json");
  }
  out.add("plan.json", summary.dump(2) + "\n");
}

void write_plan(const std::filesystem::path& dir, const PlanResult& result, const Mission& mission,
                const PlannerSettings& settings, const Params& params, double csv_dt) {
  OutputSet out(dir);
  write_plan(out, result, mission, settings, params, csv_dt);
  out.commit();
}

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
                               "(leave out --params to fly on the plan's, or plan again with these)",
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
