#pragma once
// Trajectory files (docs/formats.md), without the planner: what a flight needs to read a plan.
//   plan.csv              the trajectory sampled every `dt` seconds plus the final time: t, 16 states,
//                         4 controls, U1..U4, power
//   plan_trajectory.json  the collocation polynomials themselves, from which `load_plan` rebuilds the
//                         exact trajectory (the tracker's reference)

#include <filesystem>
#include <nlohmann/json.hpp>
#include <string_view>

#include "quadjoule/io/output.hpp"
#include "quadjoule/plan/lgr.hpp"
#include "quadjoule/plan/trajectory.hpp"

namespace quadjoule {

/// Columns of plan.csv, in order.
std::vector<std::string> plan_columns();
Table plan_table(const Trajectory& trajectory, double dt);
nlohmann::json trajectory_to_json(const Trajectory& trajectory);
/// Throws InputError naming the file for a malformed trajectory.
Trajectory trajectory_from_json(const nlohmann::json& j, const Params& params, const std::string& origin);
/// Reads plan_trajectory.json from a plan output directory.
Trajectory load_plan(const std::filesystem::path& dir, const Params& params);
/// The text of DIR/plan_trajectory.json (read_text_file's cap), or an InputError saying DIR is no plan
/// output directory.
std::string read_plan_text(const std::filesystem::path& dir);
/// Same, from the text of a plan_trajectory.json; `origin` names it in messages.
Trajectory parse_plan(std::string_view json_text, const Params& params, const std::string& origin);

}  // namespace quadjoule
