#pragma once
// Monte Carlo over wind, turbulence, gusts and model mismatch (docs/robustness.md). Run i draws its wind
// direction, gust timing and turbulence from seed + i, so every run is reproducible on its own and the
// table does not depend on the number of threads.

#include <atomic>
#include <functional>
#include <optional>
#include <nlohmann/json.hpp>

#include "quadjoule/sim/closed_loop.hpp"

namespace quadjoule {

struct McRun;

/// How one run is flown: the plant, the controller's parameters and settings, the run's options (wind,
/// sensors, seeds); fills the run's extra figures. Empty: track_plan on the Monte Carlo's plan.
using McFlight = std::function<TrackResult(const Params& plant, const Params& params, const ControllerSettings& controller,
                                           const TrackOptions& options, McRun& run)>;

struct McSettings {
  int runs = 200;
  double wind_speed = 0.0;            ///< steady horizontal wind [m/s], direction uniform per run
  Turbulence turbulence = Turbulence::None;
  double gust = 0.0;                  ///< 1-cosine gust amplitude [m/s], random direction and time per run
  double mass_scale = 1.0;            ///< plant mass / controller's
  double inertia_scale = 1.0;         ///< plant Ix, Iy, Iz / controller's
  double cT_scale = 1.0, cQ_scale = 1.0;
  double motor_lag = -1.0;            ///< plant rotor time constant [s]; < 0: the nominal one
  /// Linear drag the plant has beyond the model's aero.linear_drag (unmodelled drag) [N s/m]
  Vec3 unmodelled_drag = Vec3::Constant(0.1);
  /// A run whose maximum deviation from its plan exceeds this counts as straying (TrackOptions) [m]
  double deviation_limit = 1.0;
  unsigned seed = 1;
  int threads = 0;                    ///< 0: hardware threads
  int rank = 0, ranks = 1;            ///< fly only the runs i with i mod ranks == rank (MPI; the table keeps run order)
  /// Sensors and the Kalman filter (their noise seeded per run); empty: the true state is measured.
  std::optional<SensorSettings> sensors;
  McFlight flight;                    ///< how each run is flown (re-planning, docs/replan.md); empty: track_plan
  /// Called with each finished run in run order (under a lock, from the thread that completes the order),
  /// so mc.csv can be streamed row by row. On a stop, the runs finished beyond a gap follow, still in order.
  std::function<void(const McRun&)> on_run;
  /// false: the result keeps only the runs' tally (McTally, a few numbers a run), not the runs, so a
  /// Monte Carlo of 100,000 runs that streams its table through `on_run` holds no table.
  bool keep_runs = true;
};

/// A re-planning run's figures (mc --replan).
struct McReplanStats {
  int requested = 0, switched = 0, failed = 0, late = 0, dropped = 0;
  std::vector<double> latencies;      ///< s, wall, of the finished solves
  double energy_once = 0.0;           ///< J: the plan made once, flown on the same run, to its completion
  double completion_once = -1.0;      ///< s (-1: it never completed)
  double energy_at_arrival_once = 0.0; ///< J: the plan made once, to its arrival (TrackMetrics::arrival_time)
  bool diverged_once = false;
};

struct McRun {
  int index = 0;
  unsigned long seed = 0;
  double wind_direction = 0.0;        ///< rad from +x
  TrackMetrics metrics;
  std::optional<McReplanStats> replan;
};

/// What the summary reads from the runs, added one run at a time: the counts, and the handful of numbers
/// a run whose percentiles it reports (6 doubles a run, 8 more with re-planning). The exact p50 and p95
/// need every value, so it grows by about 50 bytes a run (5 MB for 100,000 runs) against the 0.45 kB of
/// a McRun and the table's row.
class McTally {
 public:
  void add(const McRun& r);
  int runs = 0;
  int failures = 0;     ///< never completed (includes divergences)
  int divergences = 0;
  int recovered = 0;    ///< runs whose controller entered its recovery mode at least once
  /// Runs whose maximum deviation from the plan exceeded 0.25, 0.5 and 1 m, and their limit
  /// (McSettings::deviation_limit).
  int deviation_over[3] = {0, 0, 0};
  int deviation_exceeded = 0;
  static constexpr double kDeviationLevels[3] = {0.25, 0.5, 1.0};  ///< m
  /// runs, failures, divergences, p50/p95/max of the RMS and max error, the maximum deviation with its
  /// counts, completion, energy, estimation; the re-planning figures when the runs re-planned.
  [[nodiscard]] nlohmann::json summary(double wall_time) const;

 private:
  std::vector<double> rms_, completion_, energy_, maxerr_, deviation_, est_, nis_, wind_peak_;
  double deviation_limit_ = 1.0;  ///< m, of the last run added
  bool replan_ = false;
  int requested_ = 0, switched_ = 0, failed_ = 0, late_ = 0, dropped_ = 0, once_failures_ = 0, once_divergences_ = 0;
  std::vector<double> latency_, ratio_;
  double sum_ = 0.0, sum_once_ = 0.0, time_ = 0.0, time_once_ = 0.0;  ///< over the runs both completed [J], [s]
  double arrival_ = 0.0, arrival_once_ = 0.0;  ///< energy to arrival over the same runs [J]
};

/// The columns of mc.csv (with the re-planning columns when `replan`) and one run's row.
std::vector<std::string> mc_columns(bool replan);
std::vector<double> mc_row(const McRun& r);

struct McResult {
  std::vector<McRun> runs;  ///< in run order; empty when McSettings::keep_runs is false
  McTally tally;            ///< of every finished run, kept or not
  int failures = 0;     ///< never completed (includes divergences)
  int divergences = 0;
  int recovered = 0;    ///< runs whose controller entered its recovery mode at least once
  double wall_time = 0.0;
  /// One finished run, in run order: into the tally and the counts, then `on_run`, then (if `keep`) `runs`.
  void record(McRun run, const std::function<void(const McRun&)>& on_run, bool keep);
  [[nodiscard]] int run_count() const { return tally.runs; }
  [[nodiscard]] nlohmann::json summary() const { return tally.summary(wall_time); }
  [[nodiscard]] Table table() const;             ///< one row per kept run
};

/// Nearest-rank percentile q in (0, 1] of `sorted` (ascending, not empty): the table's p50 and p95.
double nearest_rank(const std::vector<double>& sorted, double q);

/// The robustness case of docs/robustness.md: 3 m/s wind from a random direction, moderate turbulence,
/// mass +10 %, sensors and the Kalman filter (runs: the McSettings default).
McSettings robustness_case(unsigned seed = 1);

/// The plant of one run: the controller's parameters with the mismatch of `s` applied.
Params mismatched_plant(const Params& nominal, const McSettings& s);

/// Run i of a Monte Carlo on its own (`plant` = mismatched_plant(params, s)); with `record` the result holds
/// the per-step table, so one run of a table can be flown again and looked at.
std::pair<McRun, TrackResult> mc_run(const Params& plant, const Params& params, const ControllerSettings& controller,
                                      const ReferenceTrajectory& plan, double energy_plan, const McSettings& s, int i, bool record);

McResult monte_carlo(const Params& params, const ControllerSettings& controller, const ReferenceTrajectory& plan, double energy_plan,
                     const McSettings& s, const std::function<void(int done, int total)>& progress, const std::atomic<bool>& stop);

/// The robustness envelope (docs/robustness.md): one disturbance axis swept, a Monte Carlo of the same
/// runs and seed at each value.
enum class SweepAxis { Wind, Gust, PositionNoise, MassScale };
struct SweepSpec {
  SweepAxis axis = SweepAxis::Wind;
  double lo = 0.0, hi = 12.0;
  int points = 7;
  [[nodiscard]] double value(int i) const { return points == 1 ? lo : lo + (hi - lo) * i / (points - 1); }
};
/// "AXIS=LO:HI:N", AXIS one of wind [m/s], gust [m/s], position-noise [m], mass-scale; throws InputError.
SweepSpec parse_sweep(const std::string& text);
const char* to_string(SweepAxis a);
const char* unit_of(SweepAxis a);
/// `base` with the axis set to `value` (position noise turns the sensors on).
McSettings at_sweep_value(const McSettings& base, SweepAxis axis, double value);

/// Wilson score interval of k successes in n trials at 95 % (lower, upper).
std::pair<double, double> wilson_interval(int k, int n);

struct EnvelopePoint {
  double value = 0.0;
  McResult result;
};
/// One Monte Carlo per value; stops early (the points done so far) when `stop` is raised.
std::vector<EnvelopePoint> mc_sweep(const Params& params, const ControllerSettings& controller, const ReferenceTrajectory& plan,
                                 double energy_plan, const McSettings& base, const SweepSpec& spec,
                                 const std::function<void(int done, int total)>& progress, const std::atomic<bool>& stop);
/// One row per swept value: the divergence rate with its 95 % interval, recoveries, p50/p95 RMS error,
/// p95 completion and energy.
Table sweep_table(const std::vector<EnvelopePoint>& points, SweepAxis axis);

}  // namespace quadjoule
