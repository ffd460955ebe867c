#pragma once
// Private: what the planner derives from a mission before any solve: the checks that make it infeasible
// or a bad input, the speed bound in force, the cruise speed of the initial guess, the NLP's running cost
// and the bounds, boundary conditions and scales of the collocation problem (docs/planner.md).

#include <string>

#include "collocation_nlp.hpp"
#include "quadjoule/model/params.hpp"
#include "quadjoule/plan/mission.hpp"
#include "quadjoule/plan/planner.hpp"

namespace quadjoule::detail {

/// The mission's reason to be infeasible (empty: none), checked before any solve; bounds that make no
/// sense raise InputError.
std::string precheck(const Params& params, const Mission& mission);
/// `m` with its obstacles grown and its geofence shrunk by `clearance` [m].
Mission with_clearance(const Mission& m, double clearance);
/// Why the margin for an unknown wind (mission.uncertainty, docs/ocp.md) cannot be kept (empty: it can):
/// it takes the whole tilt bound or the thrust to hover, or the clearance puts the start, goal or a
/// waypoint inside an obstacle or outside the geofence.
std::string margin_refusal(const Params& params, const Mission& m);

/// The reason a route of `route_length` m cannot be flown within the mission's time at the speed bound
/// (empty: it can, or there is no bound).
std::string route_time_check(const Mission& mission, double route_length, double speed_max);

/// Checks a re-plan's start (finite state, phase durations, interval edges and points); InputError if not.
void check_plan_start(const Mission& mission, const PlanStart& start);

using quadjoule::effective_speed_max;  // planner.hpp: the speed bound in force

/// Least energy per metre of steady level flight (docs/model.md, aerodynamics and wind), searched over
/// speed up to the bound: the cruise speed the initial guess flies. Without drag it is the bound (or
/// 15 m/s with none).
double cruise_speed(const Params& params, double speed_max);

/// The NLP's running cost: the motors' power (plus the planner's yaw-rate and rotor-acceleration
/// weights), or for minimum time P_hover + w x power (the same polynomial with scaled coefficients, so the
/// closed-form Hessian holds). InputError for settings out of range.
OcpModel objective_model(const OcpModel& energy_model, const Params& params, const Mission& mission,
                         const PlannerSettings& settings);

/// The margin for an unknown wind (Mission::uncertainty.wind, m/s) that a start state fits: the mission's,
/// or where the start (a re-plan's, as flown in a wind) lies beyond its tightened tilt bound or its thrust
/// reserve, the largest smaller one it meets with 2 % of room (0 when none does). A re-plan's first nodes
/// cannot leave a start that breaks the margin at once: its steps were cut to 1e-3 and its solves failed.
double margin_the_start_fits(const Params& params, const Mission& mission, const OcpState& start);

/// Bounds on states and controls, the boundary conditions (hover at both ends, the goal's hover leaning
/// into a steady wind), path constraints and scales for a guess of duration `tf_guess` [s].
ProblemBounds make_bounds(const Params& params, const Mission& mission, double tf_guess, double speed_max);

}  // namespace quadjoule::detail
