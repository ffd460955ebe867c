#pragma once
// Plan output files (docs/formats.md): plan.json, the summary (status, tf_s, energy_J, phases,
// mesh_intervals, nodes, mesh_error, ...), written with the trajectory files of trajectory_io.hpp.

#include <filesystem>
#include <nlohmann/json.hpp>

#include "quadjoule/plan/planner.hpp"
#include "quadjoule/plan/trajectory_io.hpp"

namespace quadjoule {

nlohmann::json plan_summary(const PlanInfo& info, const Mission& mission, const PlannerSettings& settings);

/// Writes plan.json (always) and, for a successful plan, plan.csv and plan_trajectory.json; after a
/// failed plan any stale plan.csv / plan_trajectory.json in `dir` are removed.
void write_plan(const std::filesystem::path& dir, const PlanResult& result, const Mission& mission,
                const PlannerSettings& settings, double csv_dt = 0.01);

}  // namespace quadjoule
