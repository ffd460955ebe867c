#pragma once
// QGroundControl missions in and out (docs/qgc.md): the JSON plan format (fileType "Plan", version 1,
// mission version 2, geoFence version 2) and the plain-text `QGC WPL 110` format, read into a Mission in
// the east-north-up frame at the plan's home (io/geodetic.hpp); and a plan written back as a JSON plan
// file that a stock autopilot flies, one DO_CHANGE_SPEED item per leg at the least-energy plan's speed.
//
// What a plan file's items mean here:
//   NAV_TAKEOFF (22)           a vertical climb above home to the item's altitude (the start is home, on the ground)
//   NAV_WAYPOINT (16)          a waypoint (the last position item, when the file ends without a landing, is the goal)
//   NAV_LAND (21)              to above the item's position at the current altitude, then down to its altitude: the goal
//   NAV_RETURN_TO_LAUNCH (20)  to above home at the current altitude, then down to home: the goal
//   DO_CHANGE_SPEED (178)      a speed bound on the legs that follow (the planner applies the smallest to all)
//   survey, CorridorScan       the simple items they carry (TransectStyleComplexItem.Items), in order
//   camera, gimbal, trigger, ROI, servo, relay and CONDITION_YAW items: skipped, with a note
// and everything else is refused with the item's index and command.

#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "quadjoule/model/params.hpp"
#include "quadjoule/plan/mission.hpp"

namespace quadjoule {

/// Whether `path` names a QGroundControl plan: a .plan or .waypoints file, or one whose text starts with
/// `QGC WPL` or is a JSON object (after white space) with a "fileType" key.
bool is_qgc_plan_file(const std::string& path);
/// The same test on a file's text (its start is enough): a file read once is told apart by its contents.
bool is_qgc_plan_text(std::string_view text);
/// Reads a QGroundControl plan file (JSON or WPL); InputError naming the file, the item and its command.
Mission load_qgc_mission(const std::string& path);
/// The same from text (`origin` names it in messages).
Mission parse_qgc_mission(const std::string& text, const std::string& origin);

/// The notes a command prints when it loads `mission` for the vehicle `params`: the loader's, and one for
/// each DO_CHANGE_SPEED above the vehicle's speed bound (which holds).
std::vector<std::string> mission_notes(const Mission& mission, const Params& params);

/// The time a plan takes on each leg of `mission`'s route [s] (phases() entries): the waypoints are passed
/// at mesh-interval boundaries, found in order among `knots` (the time [s] and position [m] of each boundary,
/// and of the end at `duration`).
std::vector<double> leg_times(const Mission& mission, const std::vector<std::pair<double, Vec3>>& knots, double duration);

/// `mission` (which must have an origin) as a QGroundControl JSON plan: home at the origin, the route's
/// points as NAV_TAKEOFF / NAV_WAYPOINT / NAV_LAND / NAV_RETURN_TO_LAUNCH items in the relative-altitude
/// frame, each preceded by a DO_CHANGE_SPEED (ground speed) of `leg_speeds` (one per leg [m/s]); the
/// geofence box as an inclusion polygon and the cylinders as exclusion circles; `metadata` under the
/// top-level key "quadjoule".
std::string qgc_plan_text(const Mission& mission, const std::vector<double>& leg_speeds, const nlohmann::json& metadata);

}  // namespace quadjoule
