#pragma once
// `quadjoule compare` (docs/compare.md): the least-energy plan beside the planners people use today, each
// flown by the same controller on the nominal plant and in a small seeded Monte Carlo of the robustness
// case, with the joules metered in closed loop.
//
// Rows: least energy (free final time T*), minimum time, minimum snap and the trapezoid each at T* and at
// their own natural duration, and least energy at each natural duration (equal-duration comparisons).
// The energy-against-final-time front of the least-energy planner is swept beside them.

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "quadjoule/control/controller.hpp"
#include "quadjoule/io/output.hpp"
#include "quadjoule/plan/baselines.hpp"
#include "quadjoule/plan/planner.hpp"
#include "quadjoule/sim/monte_carlo.hpp"

namespace quadjoule {

struct CompareSettings {
  PlannerSettings planner;            ///< the least-energy plans (mesh tolerance 1e-5 from the CLI)
  double min_time_tolerance = 1e-4;   ///< mesh tolerance of the minimum-time plan and of the front's points
  double mean_speed = 5.0;            ///< m/s: minimum snap's natural leg times, distance / this
  double cruise_speed = 5.0;          ///< m/s: the trapezoid's natural cruise
  double acceleration = 2.0;          ///< m/s^2: the trapezoid's natural acceleration and braking
  int front_points = 9;               ///< fixed final times on the energy front, the free-time optimum's among them
                                      ///< and the others dense around it (front_times; 0: none)
  int mc_runs = 20;                   ///< Monte Carlo flights per row (0: nominal flight only)
  McSettings robustness;              ///< the Monte Carlo case (its runs are mc_runs)
  TrackOptions track;                 ///< the nominal flight
  /// Raised (Ctrl-C) to stop: the plans and Monte Carlo in progress stop at their next step and the result
  /// comes back with `interrupted` set (compare writes nothing then).
  const std::atomic<bool>* stop = nullptr;
};

struct CompareRow {
  std::string name;     ///< e.g. least_energy, min_snap_at_T_star
  std::string planner;  ///< least_energy, min_time, min_snap, trapezoid
  std::string note;     ///< why the row was not planned or not flown; empty when it was
  /// The mission's speed bound (or the vehicle's) that the trajectory breaks, with by how much; empty when
  /// it keeps it (the least-energy plans do; a baseline may not: it is a point outside their problem).
  std::string breaks;
  bool planned = false, flown = false;
  double planned_energy = 0.0;        ///< J, metered on the reference (ReferenceStats::energy)
  ReferenceStats stats;
  TrackMetrics nominal;               ///< the nominal flight
  McResult mc;                        ///< the Monte Carlo flights (empty without)
  std::shared_ptr<const ReferenceTrajectory> reference;
  /// The battery a flight used to get there: energy drawn until it arrived at the goal to stay (its
  /// completion time; the whole flight's when it never settled) [J].
  [[nodiscard]] double flown_energy() const { return nominal.energy_at_completion; }
};

struct CompareResult {
  std::vector<CompareRow> rows;
  std::vector<SweepPoint> front;
  double wall_time = 0.0;  ///< s
  bool interrupted = false;  ///< CompareSettings::stop was raised; the rows are incomplete
  [[nodiscard]] const CompareRow* find(const std::string& name) const;
  [[nodiscard]] nlohmann::json to_json() const;
  /// One row per compared trajectory (index in `rows`, numeric columns; names are in compare.json).
  [[nodiscard]] Table table() const;
  /// Least energy's saving over a baseline of equal duration, planned and flown [%]: (E_b - E_le) / E_b.
  [[nodiscard]] nlohmann::json savings() const;
};

/// `count` final times in [lo, hi] for the energy front: lo, hi and `optimum` (the free-time optimum's
/// duration) among them, the others closer together near the optimum (at quadratically growing
/// distances); evenly spaced when the optimum is not inside (lo, hi). Ascending.
std::vector<double> front_times(double lo, double optimum, double hi, int count);

/// Plans and flies every row. `progress` is told what is being done. Planner failures are rows with a
/// note, not exceptions; a malformed mission or settings throw InputError.
CompareResult compare_planners(const Params& params, const ControllerSettings& controller, const Mission& mission,
                               const CompareSettings& settings,
                               const std::function<void(const std::string&)>& progress = {});

/// Stages compare.json, compare.csv, compare_front.csv (when there is a front) and compare_ROW.csv (each
/// planned row's reference, reference_series) into `files` (docs/formats.md).
void add_compare_outputs(OutputSet& files, const CompareResult& result);

/// The reference sampled every `dt` for the figures: t_s, x_m, y_m, z_m, speed_mps, tilt_deg, power_W.
Table reference_series(const ReferenceTrajectory& reference, double dt = 0.02);

}  // namespace quadjoule
