#pragma once
// The closed loop in parts (docs/tracker.md, "The flight loop"). Each control step:
//
//   truth  = vehicle.state()
//   meas   = navigation.measure(k, truth)        truth, or the Kalman filter's estimate from the sensors
//   out    = controller.step(meas)               the MPC cascade, or any FlightController
//   measures.control_step(...), recorder.add(...)   errors, completion, divergence; the per-step table
//   vehicle.hold(out.rotor_speed_cmd, ...)       the plant with wind and drag for one control period,
//                                                the IMU sampled after every plant step
//
// track_plan (closed_loop.hpp) composes the parts for one plan; a re-planner or a baseline trajectory
// swaps the controller (and the reference it tracks) and keeps the rest.

#include <atomic>
#include <chrono>
#include <memory>
#include <optional>
#include <vector>

#include "quadjoule/control/controller.hpp"
#include "quadjoule/estimate/ekf.hpp"
#include "quadjoule/io/output.hpp"
#include "quadjoule/model/plant.hpp"
#include "quadjoule/sim/closed_loop.hpp"
#include "quadjoule/sim/sensors.hpp"
#include "quadjoule/sim/wind.hpp"

namespace quadjoule {

/// The simulated vehicle: the plant of docs/model.md in the plan's steady wind plus the simulator's wind
/// (turbulence, gusts), with the aerodynamic force of the plant's parameters at every plant step, and its
/// energy meter (the whole flight, and the part inside the plan's duration).
class FlightVehicle {
 public:
  FlightVehicle(const Params& plant_params, const Vec3& plan_wind, const std::optional<WindSettings>& wind,
                double plant_dt, double command_period, double plan_duration);
  /// Hovering at `position` with heading `yaw`.
  void start_at_hover(const Vec3& position, double yaw) { x_ = plant_.hover_state(position, yaw); }

  /// Holds the rotor command for `substeps` plant steps from time t; after each step the IMU (when there
  /// is one) samples the state under the external force.
  template <typename ImuSink>
  void hold(const Vec4& rotor_speed_cmd, double t, long substeps, ImuSink&& imu);

  [[nodiscard]] const PlantState& state() const { return x_; }
  [[nodiscard]] const Plant& plant() const { return plant_; }
  [[nodiscard]] const Params& params() const { return params_; }
  [[nodiscard]] double energy() const { return energy_; }                  ///< whole flight so far [J]
  [[nodiscard]] double energy_within_plan() const { return energy_plan_; } ///< over [0, plan duration] [J]
  /// The fastest air the vehicle met: the largest |wind| over the plant steps so far [m/s].
  [[nodiscard]] double peak_wind() const { return peak_wind_; }

 private:
  Params params_;
  Plant plant_;
  PlantState x_ = PlantState::Zero();
  PlantInput in_;
  std::optional<Wind> wind_;
  Vec3 plan_wind_, wind_now_;
  bool aero_;
  double dt_, tf_;
  double energy_ = 0.0, energy_plan_ = 0.0;
  double peak_wind_ = 0.0;
};

/// What the controller measures: the true state, or with sensors the error-state Kalman filter's estimate
/// (aligned on the pad first). Keeps the estimator's measures against the truth.
class Navigation {
 public:
  /// Without sensors: the truth. With them, the filter is aligned on the pad at `x0` before step 0.
  Navigation(const std::optional<SensorSettings>& sensors, const Params& plant_params, const Params& controller_params,
             double Ts, double plant_dt, const PlantState& x0);
  /// The measurement at control step k of the vehicle in state x.
  Measurement measure(long k, const PlantState& x);
  /// One IMU sample after a plant step under the external force (nothing without sensors).
  void operator()(const PlantState& x, const Vec3& external_force) {
    if (sensors_) sensors_->sample_imu(x, external_force);
  }
  [[nodiscard]] bool uses_sensors() const { return sensors_.has_value(); }
  /// The estimator's measures over `steps` control steps (used = false without sensors).
  [[nodiscard]] EstimationMetrics finish(long steps) const;

 private:
  std::optional<Sensors> sensors_;
  std::optional<Ekf> ekf_;
  std::vector<PositionFix> fixes_;
  ImuOutput imu_;
  double Ts_;
  long last_fused_ = 0, last_resets_ = 0;  ///< health: fixes fused and filter resets seen so far
  double since_fused_ = 0.0;               ///< time since a fix was last fused [s]
  EstimationMetrics E_;
  double est_sq_ = 0.0, vel_sq_ = 0.0, att_sq_ = 0.0;
};

/// Whatever flies the vehicle: one step per control period, and the reference it tracks.
class FlightController {
 public:
  virtual ~FlightController() = default;
  virtual ControlOutput step(const Measurement& m) noexcept = 0;
  /// The reference the last step tracked (the errors are measured against it).
  [[nodiscard]] virtual const ReferencePoint& reference() const = 0;
  /// Where the flight must end now, when the controller knows better than the first plan (a goal moved
  /// in flight); the measures' completion follows it.
  [[nodiscard]] virtual std::optional<Vec3> goal() const { return std::nullopt; }
  /// True while the flight must go on even if the vehicle has settled at the goal (a mission event, or a
  /// re-plan, is still to come).
  [[nodiscard]] virtual bool holds_flight() const { return false; }
  /// When the plan being flown ends [s] (a re-plan's end may lie past the first plan's); 0: the first
  /// plan's, which the caller's step limit already covers.
  [[nodiscard]] virtual double plan_end() const { return 0.0; }
  /// Where the plan flown puts the vehicle at its own clock, which the recovery holds and a rejoin
  /// blends away from (the maximum deviation is measured against it); by default the tracked reference.
  [[nodiscard]] virtual Vec3 plan_position() const { return reference().position; }
};

/// The MPC cascade (Controller) on a reference table.
class CascadeController final : public FlightController {
 public:
  CascadeController(const Params& params, const ControllerSettings& settings, ReferenceTable reference)
      : c_(params, settings, std::move(reference)) {}
  ControlOutput step(const Measurement& m) noexcept override { return c_.step(m); }
  [[nodiscard]] const ReferencePoint& reference() const override { return c_.tracked(); }
  [[nodiscard]] Vec3 plan_position() const override { return c_.planned_position(); }
  [[nodiscard]] const Controller& controller() const { return c_; }

 private:
  Controller c_;
};

/// The measures of docs/controller.md (measures of a tracked mission) over one flight, taken on the true state.
class FlightMeasures {
 public:
  FlightMeasures(const TrackOptions& opt, double plan_duration, double energy_plan, const Vec3& goal,
                 const VehicleParams& plant_vehicle, long max_steps);
  /// After the controller's step at time t, with `energy` [J] drawn so far; returns the position error
  /// against the reference [m]. `plan_position` (FlightController::plan_position) is what the maximum
  /// deviation is measured against.
  double control_step(double t, const Measurement& truth, const PlantState& x, const ReferencePoint& ref,
                      const Vec3& plan_position, const ControlOutput& out, double step_us, double energy);
  /// True once the vehicle has stayed at the goal for the settle time (sets the completion time).
  bool settled(double t);
  /// The goal moved (a mission event in flight): completion is measured against the new one from now, and
  /// a completion at the old goal no longer counts.
  void set_goal(const Vec3& goal) {
    if (goal == goal_) return;
    goal_ = goal;
    settled_since_ = M_.completion_time = M_.arrival_time = -1.0;
    M_.energy_at_completion = M_.energy_at_arrival = 0.0;
  }
  /// Diverged: a non-finite state, too far off or tilted past 89 degrees.
  bool diverged(const PlantState& x, double err);
  /// The metrics after `steps` control steps of Ts.
  [[nodiscard]] TrackMetrics finish(long steps, double Ts, const FlightVehicle& vehicle, EstimationMetrics estimation);

 private:
  const TrackOptions& opt_;
  VehicleParams vehicle_;
  Vec3 goal_;
  TrackMetrics M_;
  std::vector<double> qp_us_, step_us_;
  double sum_sq_ = 0.0, sum_sq_all_ = 0.0, settled_since_ = -1.0, energy_at_settle_ = 0.0;
  long n_in_ = 0, n_all_ = 0, saturated_ = 0, recovery_steps_ = 0;
  bool recovering_ = false;
};

/// The per-step table of track.csv (track_columns()).
class FlightRecorder {
 public:
  /// Past kMaxCsvRows rows (io/output.hpp), add() throws InputError.
  FlightRecorder() : table_(track_columns()), row_(track_columns().size()) {}
  void add(double t, const ReferencePoint& ref, const Measurement& truth, const Measurement& meas,
           const ControlOutput& out, double power, double energy, double err);
  [[nodiscard]] Table take() { return std::move(table_); }

 private:
  Table table_;
  std::vector<double> row_;
};

/// The loop itself: one control step of Ts every iteration (navigation, controller, measures, recorder,
/// then the vehicle for `substeps` plant steps), until the vehicle has settled at the goal, diverged, or
/// `max_steps` steps have passed (or, later, `extra_time` [s] past the controller's plan_end()), or `stop`
/// (may be null) is set. Returns the control steps flown.
/// `recorder` may be null. Any FlightController flies here: the MPC cascade, a re-planner's, a baseline
/// trajectory's.
long fly(FlightVehicle& vehicle, Navigation& navigation, FlightController& controller, FlightMeasures& measures,
         FlightRecorder* recorder, double Ts, long substeps, long max_steps, const std::atomic<bool>* stop = nullptr,
         double extra_time = 0.0);

template <typename ImuSink>
void FlightVehicle::hold(const Vec4& rotor_speed_cmd, double t, long substeps, ImuSink&& imu) {
  in_.rotor_speed_cmd = rotor_speed_cmd;
  for (long j = 0; j < substeps; ++j) {
    const double tj = t + static_cast<double>(j) * dt_;
    if (wind_ || aero_) {
      const Vec3 v = inertial_velocity(x_);
      if (wind_) {
        wind_now_ = plan_wind_ + wind_->step(tj, dt_, x_(ps::z), (v - wind_now_).norm());
        peak_wind_ = std::max(peak_wind_, wind_now_.norm());
      }
      in_.force = aero_force(params_.aero, v, wind_now_);
    }
    const double e = plant_.step(x_, in_, dt_);
    imu(x_, in_.force);
    if (tj < tf_ - 1e-12) energy_plan_ += tj + dt_ <= tf_ ? e : e * (tf_ - tj) / dt_;
    energy_ += e;
  }
}

}  // namespace quadjoule
