#include "quadjoule/plan/plan_io.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <sstream>

#include "quadjoule/io/error.hpp"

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
  return j;
}

void write_plan(OutputSet& out, const PlanResult& result, const Mission& mission, const PlannerSettings& settings,
                double csv_dt) {
  nlohmann::json summary = plan_summary(result.info, mission, settings);
  if (succeeded(result.info.status)) {
    const std::string trajectory = trajectory_to_json(result.trajectory).dump() + "\n";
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
                const PlannerSettings& settings, double csv_dt) {
  OutputSet out(dir);
  write_plan(out, result, mission, settings, csv_dt);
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

PlanSet load_plan_set(const std::filesystem::path& dir, const Params& params) {
  const std::string text = read_plan_text(dir);
  PlanSet set{parse_plan(text, params, (dir / "plan_trajectory.json").string()), std::nullopt};
  // plan.json gives E* for the comparisons; without one the flight is reported without it, but a file that
  // is there must be this trajectory's summary.
  const auto summary = dir / "plan.json";
  if (std::ifstream(summary)) {
    const PlanSummary s = parse_plan_summary(read_text_file(summary.string()), summary.string());
    check_plan_set(s, text, summary.string());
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
