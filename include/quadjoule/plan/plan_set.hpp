#pragma once
// A plan output directory as a flight reads it (docs/formats.md, docs/cli.md#outputs): the trajectory,
// the parameters it was solved on, and the energy of the plan.json beside it, each file checked against
// the others and the set's manifest. In the trajectory library (no planner, no IPOPT): the C API's
// controller reads plans with it.

#include <filesystem>
#include <nlohmann/json.hpp>

#include <optional>
#include <string>
#include <string_view>

#include "quadjoule/model/params.hpp"
#include "quadjoule/plan/trajectory.hpp"

namespace quadjoule {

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
  Params params;                 ///< what the trajectory is flown on (plan_params)
};
/// `given`: the parameters of --params (none: not given), named `given_origin` in messages. The trajectory
/// is built on plan_params(recorded, given).
PlanSet load_plan_set(const std::filesystem::path& dir, const std::optional<Params>& given, const std::string& given_origin = "--params");
/// The parameters a plan_trajectory.json records (`params`, written by write_plan), or none for a file
/// without them (older files). A `params` that does not read back, or whose `params_fnv1a64` does not match
/// it, is an InputError naming `origin`.
std::optional<Params> recorded_params(const nlohmann::json& trajectory, const std::string& origin);
/// The parameters to fly a plan on: the recorded ones when none are given; the given ones when the plan
/// records none; otherwise the given ones must equal the recorded ones, or an InputError names every key
/// that differs ("--params FILE: ... aero.quadratic_drag: 0.0 vs 0.03 ...").
Params plan_params(const std::optional<Params>& recorded, const std::optional<Params>& given, const std::string& plan_origin,
                   const std::string& given_origin);
/// plan_params for a plan output directory (its plan_trajectory.json read for the recorded parameters).
Params plan_params(const std::filesystem::path& dir, const std::optional<Params>& given, const std::string& given_origin = "--params");
/// Throws InputError naming `origin` (plan.json) when `summary` names a trajectory checksum that
/// `trajectory_text` (plan_trajectory.json) does not have: the two files come from different solves.
void check_plan_set(const PlanSummary& summary, std::string_view trajectory_text, const std::string& origin);

}  // namespace quadjoule
