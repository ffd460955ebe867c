#pragma once
// A mission: where to go, through which waypoints, in what time, avoiding what (docs/ocp.md).

#include <optional>
#include <string>
#include <vector>

#include "quadjoule/io/geodetic.hpp"
#include "quadjoule/model/plant.hpp"

namespace quadjoule {

struct SphereObstacle {
  Vec3 center = Vec3::Zero();  ///< m
  double radius = 1.0;         ///< m
};

/// Vertical cylinder of infinite height.
struct CylinderObstacle {
  double x = 0.0, y = 0.0;  ///< axis position [m]
  double radius = 1.0;      ///< m
};

/// Axis-aligned box the vehicle must stay inside.
struct Geofence {
  Vec3 min = Vec3::Constant(-1e3), max = Vec3::Constant(1e3);  ///< m
};

/// The planner's bounds beside the physical ones (docs/ocp.md, tracking margins).
struct PlanBounds {
  double rotor_margin = 0.1;     ///< plan rotor speeds in [(1 + margin) O_min, (1 - margin) O_max]; 0 plans on the limits
  double accel_fraction = 0.8;   ///< |alpha| <= accel_fraction * alpha_max
  double angle_max_deg = 60.0;   ///< |phi|, |theta| <= angle_max
  /// |p|, |q|, |r| <= rate_max [rad/s] on the planned body rates (unset: free).
  std::optional<double> rate_max;
  /// Planned rotor speeds at or above this [rad/s], where it is above (1 + rotor_margin) O_min (unset:
  /// that). A floor keeps collective thrust, and with it the rotors' room for moments, in a descent.
  std::optional<double> rotor_speed_min;
  /// |v| <= speed_max [m/s] on the inertial speed; it can only tighten the vehicle's `speed_max`
  /// (the smaller of the two holds). Unset: the vehicle's.
  std::optional<double> speed_max;
  /// Yaw held within this many degrees of [min, max] of the start and goal yaw (unset: yaw free, as the
  /// problem of docs/ocp.md states it; the least-energy yaw then swings widely on long legs, docs/mission.md).
  std::optional<double> yaw_deviation_deg;
  /// A plan that leaves less than this share of the battery (Params::battery, docs/battery.md) is refused as
  /// infeasible [%]. Unset: the battery is reported, never a reason to refuse.
  std::optional<double> battery_reserve;
};

/// Margins for what the plan does not know (docs/ocp.md, "Margins for an unknown wind"): the plan keeps
/// the tilt and thrust that `wind` m/s of drag from any direction asks for inside its bounds, and keeps
/// `clearance` farther from the obstacles and the geofence. wind 0: no margin (the plan of the exact problem).
struct Uncertainty {
  double wind = 0.0;                 ///< W [m/s], horizontal, from any direction, beyond the mission's `wind`
  std::optional<double> clearance;   ///< m; unset: kClearancePerWind W
};
/// The default clearance per m/s of unknown wind [s]: 0.5 m at 5 m/s, the deviation that the flights in
/// that wind are to stay within (docs/robustness.md).
inline constexpr double kClearancePerWind = 0.1;

/// Something that changes in flight (docs/replan.md): at flight time t the operator moves the goal, gives
/// new waypoints for the rest of the route, or both. `plan` ignores events; `track --replan` re-plans on them.
struct MissionEvent {
  double t = 0.0;                              ///< s after take-off
  std::optional<Vec3> goal;                    ///< the new goal [m]
  std::optional<std::vector<Vec3>> waypoints;  ///< the waypoints still to pass, in order [m] (may be empty)
  int line = 0;                                ///< the mission file's line of the event (0: not from a file), for messages
};

/// A mission file may list at most this many waypoints (each is a phase of the NLP: 1000 took 3 GB and
/// minutes before the first mesh; 20 take a minute to 1e-6) and this many obstacles of each kind.
inline constexpr std::size_t kMaxWaypoints = 100;
inline constexpr std::size_t kMaxObstacles = 200;
inline constexpr std::size_t kMaxEvents = 100;

struct Mission {
  Vec3 start = Vec3::Zero();             ///< m
  Vec3 goal = Vec3(10.0, 25.0, 15.0);    ///< m
  double start_yaw = 0.0;                ///< rad
  double goal_yaw = 0.0;                 ///< rad
  std::vector<Vec3> waypoints;           ///< passed through in order, each ends a phase [m]
  std::optional<double> final_time;      ///< fixed tf [s]; unset: tf is free in [tf_min, tf_max]
  double tf_min = 0.5;                   ///< s
  double tf_max = 0.0;                   ///< s; 0: from the route, max(60 s, length / 1 m/s), at most 3600 s
  double z_min = 0.0;                    ///< altitude floor [m]
  std::optional<Geofence> geofence;
  std::vector<SphereObstacle> spheres;
  std::vector<CylinderObstacle> cylinders;
  PlanBounds bounds;
  Vec3 wind = Vec3::Zero();              ///< steady wind the plan knows [m/s], inertial (docs/model.md, aerodynamics and wind)
  Uncertainty uncertainty;               ///< the margin for the wind it does not know
  std::vector<MissionEvent> events;      ///< in flight, by increasing t (docs/replan.md)
  /// WGS84 position of the local frame's origin (x east, y north, z up; io/geodetic.hpp): a QGC plan's home,
  /// or a mission file's `origin`. Unset: the mission has no place on the Earth.
  std::optional<GeoPoint> origin;
  /// Per leg (phases() entries), the speed bound a QGC plan's DO_CHANGE_SPEED items asked for [m/s]; NaN
  /// where none. The planner has one speed bound for the whole mission, so the smallest of them is also
  /// bounds.speed_max (docs/qgc.md). Empty for a mission file.
  std::vector<double> leg_speeds;
  /// What the loader skipped or approximated, one line each, for the command to print (docs/qgc.md).
  std::vector<std::string> notes;

  [[nodiscard]] int phases() const { return static_cast<int>(waypoints.size()) + 1; }
  /// start, the waypoints in order, goal.
  [[nodiscard]] std::vector<Vec3> route() const {
    std::vector<Vec3> points = {start};
    points.insert(points.end(), waypoints.begin(), waypoints.end());
    points.push_back(goal);
    return points;
  }
  /// Length of the polyline through route() [m].
  [[nodiscard]] double route_length() const {
    const std::vector<Vec3> points = route();
    double length = 0.0;
    for (std::size_t i = 0; i + 1 < points.size(); ++i) length += (points[i + 1] - points[i]).norm();
    return length;
  }
};

/// Reads a mission file: a QGroundControl plan (JSON, or the plain-text `QGC WPL 110`; io/qgc_plan.hpp,
/// docs/qgc.md) by its content or its .plan / .waypoints name, a mission YAML file (docs/mission.md)
/// otherwise. Unknown keys, wrong types, NaN/inf and non-physical values raise InputError naming
/// file:line, key and value.
Mission load_mission(const std::string& path);
/// A mission YAML text (`origin` names it in messages).
Mission parse_mission(const std::string& yaml_text, const std::string& origin);
/// Why the mission's events cannot be flown, or empty: an event goal or waypoint below z_min, outside the
/// geofence or inside an obstacle ("events[1].goal (3, 4, -1) m is below the altitude floor z_min = 0 m"),
/// the checks the planner makes of the start, goal and waypoints before any solve.
std::string event_refusal(const Mission& mission);
/// Why the point `p`, named `name`, is not a place the vehicle may be in `m` (below z_min, outside the
/// geofence, inside an obstacle), or empty. The planner checks the start, goal and waypoints with it.
std::string point_refusal(const Mission& m, const std::string& name, const Vec3& p);

}  // namespace quadjoule
