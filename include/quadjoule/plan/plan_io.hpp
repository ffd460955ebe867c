#pragma once
// Plan output files (docs/formats.md):
//   plan.json             summary: status, tf_s, energy_J, phases, mesh_intervals, nodes, mesh_error, ...
//   plan.csv              the trajectory sampled every `dt` seconds plus the final time: t, 16 states,
//                         4 controls, U1..U4, power
//   plan_trajectory.json  the collocation polynomials themselves, from which `load_plan` rebuilds the
//                         exact trajectory (the tracker's reference)

#include <filesystem>
#include <nlohmann/json.hpp>
#include <string_view>

#include "quadjoule/io/output.hpp"
#include "quadjoule/plan/lgr.hpp"
#include "quadjoule/plan/planner.hpp"

namespace quadjoule {

nlohmann::json plan_summary(const PlanInfo& info, const Mission& mission, const PlannerSettings& settings);
/// Columns of plan.csv, in order.
std::vector<std::string> plan_columns();
Table plan_table(const Trajectory& trajectory, double dt);
nlohmann::json trajectory_to_json(const Trajectory& trajectory);
/// Throws InputError naming the file for a malformed trajectory.
Trajectory trajectory_from_json(const nlohmann::json& j, const Params& params, const std::string& origin);

/// Writes plan.json (always) and, for a successful plan, plan.csv and plan_trajectory.json; after a
/// failed plan any stale plan.csv / plan_trajectory.json in `dir` are removed.
void write_plan(const std::filesystem::path& dir, const PlanResult& result, const Mission& mission,
                const PlannerSettings& settings, double csv_dt = 0.01);
/// Reads plan_trajectory.json from a plan output directory.
Trajectory load_plan(const std::filesystem::path& dir, const Params& params);
/// Same, from the text of a plan_trajectory.json; `origin` names it in messages.
Trajectory parse_plan(std::string_view json_text, const Params& params, const std::string& origin);

}  // namespace quadjoule
