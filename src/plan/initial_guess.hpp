#pragma once
// Private: the planner's initial guesses and first mesh (docs/planner.md). A guess is a function of
// (phase, time in the phase) that writes the 20 state and control values there; the collocation points
// of a layout sample it.

#include <functional>
#include <vector>

#include "quadjoule/model/params.hpp"
#include "quadjoule/plan/mission.hpp"
#include "quadjoule/plan/planner.hpp"
#include "quadjoule/plan/trajectory.hpp"
#include "transcription.hpp"

namespace quadjoule::detail {

using Guess = std::function<void(int phase, double t_in_phase, double* z20)>;

/// The route's initial guess: the polyline through start, waypoints and goal, flown along its arc length
/// with a speed profile that cruises at `cruise`, slows into turns (to cruise (1 + cos turn) / 2 at each
/// waypoint) and accelerates and brakes at `accel`; attitude and rotor speeds are those that produce the
/// profile's acceleration against gravity and drag (differential flatness of the point mass), so the guess
/// already flies the route. `arrival` receives the time each point is reached.
struct RouteGuess {
  std::vector<Vec3> points;
  std::vector<double> arrival;                 ///< s, per point
  std::vector<double> s_grid, t_grid, v_grid;  ///< arc length [m], time [s], speed [m/s] samples
  std::vector<double> leg_start;               ///< arc length at each point
  double duration = 0.0;
  [[nodiscard]] double length() const { return leg_start.back(); }  ///< m
};

RouteGuess route_guess(const Mission& mission, double cruise, double accel);

/// The route guess with its clock rescaled so that phase p lasts durations[p].
Guess flat_route_guess(const Params& params, const Mission& mission, RouteGuess route, const std::vector<double>& durations);

/// A re-plan's guess: the previous plan's remainder from `from.previous_t0`, its positions shifted smoothly
/// toward a moved goal (`from.goal_shift`: none at the start, all of it at the end).
Guess replan_guess(const PlanStart& from, const std::vector<double>& durations);

/// The next mesh's guess: the last solved trajectory (phases of `durations`), sampled.
Guess trajectory_guess(const Trajectory* last, const std::vector<double>& durations);

/// The guess at every state and control point of `layout`, and the phase durations.
std::vector<double> sample_guess(const Layout& layout, const Guess& guess, const std::vector<double>& durations);

/// Phase durations [s] from the route guess (scaled to a fixed final time), inside [tf_min, tf_max], or
/// from a re-plan's start; `tf_guess` receives their sum.
std::vector<double> initial_durations(const Mission& mission, const RouteGuess& route, const PlanStart* from, double& tf_guess);

/// The first mesh: a re-plan's own edges, graded intervals in seconds (initial_end_width > 0), or
/// Chebyshev-spaced intervals per phase.
Mesh initial_mesh(const PlannerSettings& settings, const std::vector<double>& durations, double tf_guess, const PlanStart* from);

}  // namespace quadjoule::detail
