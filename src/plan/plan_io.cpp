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
  j["tf_s"] = info.tf;
  j["energy_J"] = info.energy;
  j["phases"] = info.phases;
  j["mesh_intervals"] = info.mesh_intervals;
  j["nodes"] = info.nodes;
  j["mesh_error"] = info.mesh_error;
  j["mesh_tolerance"] = settings.mesh_tolerance;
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
                    {"tf_s", h.tf}, {"solve_time_s", h.solve_time}});
  j["mesh_history"] = hist;
  return j;
}

void write_plan(const std::filesystem::path& dir, const PlanResult& result, const Mission& mission,
                const PlannerSettings& settings, double csv_dt) {
  ensure_directory(dir);
  const bool ok = succeeded(result.info.status);
  if (ok) {
    write_file_atomic(dir / "plan.csv", plan_table(result.trajectory, csv_dt).to_csv());
    write_file_atomic(dir / "plan_trajectory.json", trajectory_to_json(result.trajectory).dump() + "\n");
  } else {
    std::error_code ec;
    std::filesystem::remove(dir / "plan.csv", ec);
    std::filesystem::remove(dir / "plan_trajectory.json", ec);
  }
  write_file_atomic(dir / "plan.json", plan_summary(result.info, mission, settings).dump(2) + "\n");
}

}  // namespace quadjoule
