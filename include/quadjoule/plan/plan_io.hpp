#pragma once
// Plan output files (docs/formats.md): plan.json, the summary (status, tf_s, energy_J, phases,
// mesh_intervals, nodes, mesh_error, ...), written with the trajectory files of trajectory_io.hpp; read
// back for a flight by plan_set.hpp.

#include <filesystem>
#include <nlohmann/json.hpp>

#include <optional>
#include <string_view>

#include "quadjoule/io/output.hpp"
#include "quadjoule/plan/planner.hpp"
#include "quadjoule/plan/plan_set.hpp"
#include "quadjoule/plan/trajectory_io.hpp"

namespace quadjoule {

nlohmann::json plan_summary(const PlanInfo& info, const Mission& mission, const PlannerSettings& settings);

/// Stages plan.json (always) and, for a successful plan, plan.csv and plan_trajectory.json in `out`; after
/// a failed plan any stale plan.csv / plan_trajectory.json are removed on commit. plan.json carries
/// `trajectory_fnv1a64`, the checksum of the plan_trajectory.json beside it (check_plan_set). Both files
/// record `params`, the parameters the plan was solved on (params_to_json), and their `params_fnv1a64`.
void write_plan(OutputSet& out, const PlanResult& result, const Mission& mission, const PlannerSettings& settings,
                const Params& params, double csv_dt = 0.01);
/// The same into `dir`, committed at once.
void write_plan(const std::filesystem::path& dir, const PlanResult& result, const Mission& mission,
                const PlannerSettings& settings, const Params& params, double csv_dt = 0.01);
}  // namespace quadjoule
