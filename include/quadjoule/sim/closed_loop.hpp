#pragma once
// Closed-loop flight: the controller flies a plan on the plant of docs/model.md, and the measures of
// docs/controller.md (measures of a tracked mission) are taken (docs/tracker.md).

#include <nlohmann/json.hpp>
#include <atomic>
#include <optional>

#include "quadjoule/control/controller.hpp"
#include "quadjoule/io/output.hpp"
#include "quadjoule/plan/trajectory.hpp"
#include "quadjoule/sim/sensors.hpp"
#include "quadjoule/sim/wind.hpp"

namespace quadjoule {

/// The plan sampled every Ts (plus `extra` samples past its end, which hold the final hover).
ReferenceTable make_reference(const ReferenceTrajectory& plan, double Ts, int extra = 0);

struct TrackOptions {
  double plant_dt = 1e-3;            ///< plant RK4 step [s]; the inner sample time must be a multiple
  double max_extra_time = 15.0;      ///< fly at most this long past the plan flown [s] (a re-plan's end, where one switched), waiting for completion
  double goal_radius = 0.05;         ///< completion: within this distance of the goal [m] ...
  double goal_speed = 0.1;           ///< ... slower than this [m/s] ...
  double settle_time = 1.0;          ///< ... for at least this long [s]
  double divergence_distance = 50.0; ///< stop and flag divergence beyond this position error [m]
  /// A flight whose maximum deviation from the plan it flies exceeds this is reported as straying
  /// (TrackMetrics::deviation_exceeded: a warning, the exit code unchanged; docs/tracker.md) [m]
  double deviation_limit = 1.0;
  bool record = true;                ///< keep the per-step table
  std::optional<WindSettings> wind;  ///< turbulence, gusts and steady wind on the plant (none when empty)
  /// Sensors and the error-state Kalman filter between plant and controller; empty: the controller
  /// measures the true state. The measures (errors, completion) always use the true state.
  std::optional<SensorSettings> sensors;
  /// Checked every control step: once set, the flight stops there (TrackMetrics::interrupted). `track`
  /// points it at its Ctrl-C flag.
  const std::atomic<bool>* stop = nullptr;
};

/// How the estimator did over one flight (only with sensors).
struct EstimationMetrics {
  bool used = false;
  double rms_position_error = 0.0;   ///< estimate vs truth, whole flight [m]
  double max_position_error = 0.0;   ///< m
  double rms_velocity_error = 0.0;   ///< m/s
  double rms_attitude_error = 0.0;   ///< rad, rotation angle between estimate and truth
  double nis_mean = 0.0;             ///< mean NIS of the fused fixes (4 for a consistent filter)
  long fixes_fused = 0, fixes_refused = 0, imu_refused = 0, resets = 0;  ///< counts include the alignment
  [[nodiscard]] nlohmann::json to_json() const;
};

struct TrackMetrics {
  double tf_plan = 0.0;              ///< s
  double completion_time = -1.0;     ///< s; -1 when the vehicle never settled at the goal
  double flight_time = 0.0;          ///< s simulated
  double rms_pos_err = 0.0, max_pos_err = 0.0;            ///< over [0, tf_plan] [m]
  double rms_pos_err_all = 0.0, max_pos_err_all = 0.0;    ///< over the whole flight [m]
  /// The maximum deviation, the safety measure: the largest distance over the whole flight from the plan
  /// flown (a re-plan's once switched, the hover at the goal past its end) at the plan's clock. Unlike
  /// the position error it is not measured against the recovery's hover point or a rejoin's blend: a
  /// flight the recovery caught still counts its distance from the plan (docs/tracker.md).
  double max_deviation = 0.0;        ///< m
  double max_deviation_time = 0.0;   ///< flight time it happened [s]
  double deviation_limit = 1.0;      ///< TrackOptions::deviation_limit [m]
  [[nodiscard]] bool deviation_exceeded() const { return max_deviation > deviation_limit; }
  double energy = 0.0;               ///< drawn over [0, tf_plan] [J]
  double energy_to_completion = 0.0; ///< drawn until the flight stopped: completion plus the settle time, or the end [J]
  double energy_at_completion = 0.0; ///< drawn until the completion time (the end of the flight if it never completed) [J]
  /// Arrival: the first time the vehicle is within the completion radius of the goal, at any speed (-1:
  /// never). Unlike completion it does not wait for a settled hover, which turbulence makes a matter of
  /// chance, so energy_at_arrival is the energy of the flown path (docs/tracker.md).
  double arrival_time = -1.0;        ///< s
  double energy_at_arrival = 0.0;    ///< drawn until the arrival time (0 if it never arrived) [J]
  double energy_plan = 0.0;          ///< E* [J]
  /// The fastest wind the vehicle met over the flight, steady wind, turbulence and gusts together [m/s]:
  /// what a flight that strays from its plan was up against (docs/robustness.md).
  double wind_peak = 0.0;
  double saturation_fraction = 0.0;  ///< share of control steps with a rotor at its bound
  bool diverged = false;
  int recovery_entries = 0;          ///< times the controller's recovery mode took over
  double recovery_time = 0.0;        ///< s spent in it
  bool recovering_at_end = false;    ///< still recovering (or holding) when the flight ended
  bool interrupted = false;          ///< stopped by TrackOptions::stop before it ended
  long steps = 0;
  long qp_solves = 0, qp_failures = 0, bad_measurements = 0, nonfinite_commands = 0;
  double qp_median_us = 0.0, qp_p99_us = 0.0, qp_max_us = 0.0;      ///< QP solve time
  double step_median_us = 0.0, step_p99_us = 0.0, step_max_us = 0.0; ///< whole controller step
  EstimationMetrics estimation;
  [[nodiscard]] nlohmann::json to_json() const;
};

struct TrackResult {
  TrackMetrics metrics;
  Table series{{}};  ///< one row per control step (see track_columns())
};

std::vector<std::string> track_columns();

/// Flies `plan` with a controller using `controller_params` on a plant with `plant_params` (pass the same
/// for the nominal case). `energy_plan` is E* for the report.
TrackResult track_plan(const Params& plant_params, const Params& controller_params,
                       const ControllerSettings& settings, const ReferenceTrajectory& plan, double energy_plan,
                       const TrackOptions& options = {});

}  // namespace quadjoule
