#pragma once
// Plan output files (docs/formats.md): plan.json, the summary (status, tf_s, energy_J, phases,
// mesh_intervals, nodes, mesh_error, ...), written with the trajectory files of trajectory_io.hpp.

#include <filesystem>
#include <nlohmann/json.hpp>

#include <optional>
#include <string_view>

#include "quadjoule/io/output.hpp"
#include "quadjoule/plan/planner.hpp"
#include "quadjoule/plan/trajectory_io.hpp"

namespace quadjoule {

nlohmann::json plan_summary(const PlanInfo& info, const Mission& mission, const PlannerSettings& settings);

/// Stages plan.json (always) and, for a successful plan, plan.csv and plan_trajectory.json in `out`; after
/// a failed plan any stale plan.csv / plan_trajectory.json are removed on commit. plan.json carries
/// `trajectory_fnv1a64`, the checksum of the plan_trajectory.json beside it (check_plan_set).
void write_plan(OutputSet& out, const PlanResult& result, const Mission& mission, const PlannerSettings& settings,
                double csv_dt = 0.01);
/// The same into `dir`, committed at once.
void write_plan(const std::filesystem::path& dir, const PlanResult& result, const Mission& mission,
                const PlannerSettings& settings, double csv_dt = 0.01);
/// What a flight reads from the plan.json beside a plan: the plan's energy and its trajectory's checksum.
struct PlanSummary {
  double energy = 0.0;              ///< J, positive and finite
  std::string trajectory_fnv1a64;   ///< empty when the file has none (older files)
};
/// plan.json text; anything but an object with a positive finite `energy_J` (and, if present, a string
/// `trajectory_fnv1a64`) is an InputError naming `origin`.
PlanSummary parse_plan_summary(std::string_view text, const std::string& origin);
/// A plan output directory as a flight reads it: the trajectory, and the energy of the plan.json beside it
/// when there is one (checked against the trajectory with check_plan_set). Each file is read once.
struct PlanSet {
  Trajectory trajectory;
  std::optional<double> energy;  ///< J; none without a plan.json
};
PlanSet load_plan_set(const std::filesystem::path& dir, const Params& params);
/// Throws InputError naming `origin` (plan.json) when `summary` names a trajectory checksum that
/// `trajectory_text` (plan_trajectory.json) does not have: the two files come from different solves.
void check_plan_set(const PlanSummary& summary, std::string_view trajectory_text, const std::string& origin);

}  // namespace quadjoule
