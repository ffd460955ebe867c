#pragma once
// Automatic tuning of the tracking controller (docs/tuner.md): CMA-ES (pagmo2) over the controller's
// weights, horizon, sample time, loop ratio, poles and feed-forward switches, minimising a weighted sum of
// tracking measures over a scenario set. Scenarios are evaluated in parallel threads, or over MPI ranks.

#include <atomic>
#include <functional>
#include <string>
#include <vector>

#include "quadjoule/control/controller.hpp"
#include "quadjoule/plan/trajectory.hpp"
#include "quadjoule/sim/sensors.hpp"
#include "quadjoule/sim/wind.hpp"

#include <optional>

namespace quadjoule {

/// Bounds of the search space (weights in log10). Defaults are built in; a YAML file may override them.
struct TuneSpace {
  double log_q_min = -1.0, log_q_max = 5.0;   ///< roll/pitch and yaw error weights Q
  double log_s_min = -1.0, log_s_max = 6.0;   ///< terminal weights S
  double log_r_min = -2.0, log_r_max = 4.0;   ///< moment-increment weight R (all three axes)
  int horizon_min = 3, horizon_max = 20;      ///< N
  double ts_min = 0.005, ts_max = 0.05;       ///< inner sample time [s], rounded to the plant step
  int outer_min = 1, outer_max = 4;           ///< position loop every k inner steps
  double pole_min = -12.0, pole_max = -0.5;   ///< faster position pole p1 [1/s] per axis group (xy, z)
  double ratio_min = 1.0, ratio_max = 3.0;    ///< p2 = p1 / ratio (the slower pole)
  bool search_switches = true;                ///< search feed-forward and preview on/off
  /// Not searched: the recovery mode of the preset the search starts from (tune() sets it), so
  /// `--from seed` tunes a controller without one, as the seed preset is, and `--from default` one with it.
  RecoverySettings recovery{.enabled = true};
  double disturbance_observer_time = ControllerSettings{}.disturbance_observer_time;  ///< likewise the observer
};
/// Reads a YAML file of TuneSpace keys; throws InputError naming file:line.
TuneSpace load_tune_space(const std::string& path);
/// Same, from YAML text; `origin` names the text in messages.
TuneSpace parse_tune_space(const std::string& yaml_text, const std::string& origin);

/// One closed-loop test case: a plan, its energy, and the plant that flies it (which may differ from the
/// model the controller knows: mass, rotor lag).
struct TuneScenario {
  std::string name;
  Trajectory plan;
  double energy_plan = 0.0;
  Params plant;
  std::optional<WindSettings> wind;  ///< wind and drag (none when empty)
  std::optional<SensorSettings> sensors;  ///< sensors and the Kalman filter (the true state when empty)
};

struct ScenarioScore {
  std::string name;
  double score = 0.0;       ///< this scenario's objective
  double rms = 0.0, max = 0.0, completion_excess = 0.0, energy_ratio = 0.0, saturation = 0.0;
  bool failed = false;      ///< diverged or never completed
};

struct TuneSettings {
  std::string from = "seed";    ///< start point: a preset name
  long evaluations = 0;         ///< objective evaluations at most; 0: no limit
  double time_limit = 60.0;     ///< s of wall time for the whole run (setup included); 0: no limit
  unsigned seed = 1;            ///< CMA-ES and random-mission seed
  int random_missions = 2;      ///< seeded random missions besides the default mission
  int disturbed = 4;            ///< seeded flights of the robustness target case (wind, turbulence, sensors)
  int threads = 0;              ///< 0: one per hardware thread
  int population = 16;          ///< CMA-ES population per generation
  double sigma0 = 0.5;          ///< CMA-ES initial step, relative to the box
  /// Warm-up: the first `warmup_share` of the budget (evaluations, else time) scores only the leading
  /// `warmup_scenarios` scenarios (the undisturbed ones); then every scenario counts, CMA-ES restarting from
  /// the warm-up's population with half the step. From the seed preset everything diverges in wind and
  /// noise, a landscape of equal penalties; the warm-up finds the region that flies first. 0: no warm-up.
  int warmup_scenarios = 0;
  double warmup_share = 0.5;
  std::string checkpoint;       ///< file written after every generation ("" = none)
  bool resume = false;          ///< continue from `checkpoint`
};

struct ConvergenceRow {
  int generation = 0;
  long evaluations = 0;
  double wall_time = 0.0;       ///< s since start
  double best = 0.0;            ///< best objective so far
  double generation_best = 0.0; ///< best of this generation's population
  int phase = 2;                ///< 1: warm-up (leading scenarios only), 2: every scenario
};

struct TuneResult {
  ControllerSettings best;
  double best_objective = 0.0;
  std::vector<ScenarioScore> breakdown;   ///< the best settings per scenario
  std::vector<ConvergenceRow> convergence;
  long evaluations = 0;
  int generations = 0;
  double wall_time = 0.0;
  std::string stop_reason;                ///< "evaluations", "time limit", "interrupted", "converged", "stalled: ..." (a generation that evaluated nothing)
};

/// The objective of settings `s` (controller model `params`) on one scenario (docs/tuner.md); finite for
/// every input.
ScenarioScore score_scenario(const Params& params, const ControllerSettings& s, const TuneScenario& scenario);

/// Decodes a point of the search space into settings (names the result `tuned`).
ControllerSettings decode(const std::vector<double>& x, const TuneSpace& space);
/// Encodes settings into the search space, clamped to its bounds.
std::vector<double> encode(const ControllerSettings& s, const TuneSpace& space);
int tune_dimension(const TuneSpace& space);
/// The search box of `space` in encoded coordinates: lower and upper bound of each (tune_dimension of them).
std::pair<std::vector<double>, std::vector<double>> tune_bounds(const TuneSpace& space);

/// What `tune --resume` continues from: the file `tune` writes after every generation.
struct TuneCheckpoint {
  std::vector<std::vector<double>> population;  ///< encoded points, each inside `tune_bounds`
  int generations = 0;
  long evaluations = 0;
  double best = 0.0;                            ///< best objective so far
  std::vector<double> best_x;                   ///< its point
  std::vector<ConvergenceRow> convergence;
  int phase = 2;
};
/// Reads a checkpoint's text (`origin` names it in messages) and checks every field against `space`
/// before anything uses it: InputError "ORIGIN: ..." naming the field (a short `best_x` must not be read
/// out of bounds).
TuneCheckpoint parse_tune_checkpoint(const std::string& text, const std::string& origin, const TuneSpace& space);

/// Evaluates the scores of the first `count` scenarios (all if count exceeds them) for one point; the
/// default runs them on threads. MPI plugs in its own.
using ScenarioEvaluator = std::function<std::vector<ScenarioScore>(const ControllerSettings&, std::size_t count)>;
ScenarioEvaluator thread_evaluator(const Params& params, const std::vector<TuneScenario>& scenarios, int threads);

/// The default mission on the nominal plant, on two mismatched plants (mass +10 % with a 20 ms rotor lag,
/// and a 5 ms rotor lag, both unknown to the controller) and in a steady 3 m/s crosswind with light Dryden
/// turbulence and mass +10 %; `count` seeded random missions on the nominal plant; then `disturbed` flights of the robustness target case (3 m/s wind from evenly
/// spread directions, moderate turbulence, mass +10 %, 2 cm fixes and a MEMS IMU through the Kalman filter,
/// each seeded), last, so that the undisturbed ones lead (4 + count of them). Plans fail with an exception.
std::vector<TuneScenario> make_scenarios(const Params& params, int count, unsigned seed, int disturbed = 4);

/// Runs the search. `progress` (may be empty) is called after each generation; `stop` ends it cleanly.
TuneResult tune(const TuneSpace& space, const TuneSettings& settings, const ScenarioEvaluator& evaluate,
                const std::function<void(const ConvergenceRow&, const TuneSettings&)>& progress,
                const std::atomic<bool>& stop);

}  // namespace quadjoule
