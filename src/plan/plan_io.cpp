#include "quadjoule/plan/plan_io.hpp"

#include <fmt/format.h>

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

}  // namespace quadjoule
