#include "quadjoule/sim/flight_loop.hpp"

#include <Eigen/Geometry>
#include <fmt/format.h>

#include <algorithm>
#include <cmath>

#include "quadjoule/io/error.hpp"
#include "quadjoule/model/dynamics.hpp"

namespace quadjoule {

// --- FlightVehicle ---------------------------------------------------------------------------------------

FlightVehicle::FlightVehicle(const Params& plant_params, const Vec3& plan_wind, const std::optional<WindSettings>& wind,
                             double plant_dt, double command_period, double plan_duration)
    : params_(plant_params),
      plant_(plant_params),
      plan_wind_(plan_wind),
      // The steady wind the plan was made in blows in every flight of it; the simulator's wind adds to it.
      wind_now_(plan_wind + (wind ? wind->steady : Vec3::Zero())),
      aero_(!plant_params.aero.none()),
      dt_(plant_dt),
      tf_(plan_duration),
      peak_wind_(wind_now_.norm()) {
  // Dryden's longitudinal axis is the mean wind's: the plan's and the simulator's together.
  if (wind) wind_.emplace(*wind, plan_wind);
  plant_.set_command_period(command_period);
}

// --- Navigation ------------------------------------------------------------------------------------------

Navigation::Navigation(const std::optional<SensorSettings>& sensors, const Params& plant_params,
                       const Params& controller_params, double Ts, double plant_dt, const PlantState& x0)
    : Ts_(Ts) {
  fixes_.reserve(8);
  if (!sensors) return;
  // The filter starts from a draw about the truth with its own initial covariance.
  sensors_.emplace(*sensors, plant_params, Ts, plant_dt);
  const EkfSettings es = sensors_->matching_filter();
  const Mat15 P0 = Ekf::initial_covariance(es);
  ekf_.emplace(es, sensors_->initial_estimate(x0, P0), controller_params.vehicle.gravity, P0);
  // Alignment on the pad: the vehicle at rest at the start (specific force g up, as in hover).
  const long substeps = std::lround(Ts / plant_dt);
  const long pad_steps = std::lround(sensors->alignment_time / Ts);
  for (long j = -pad_steps; j < 0; ++j) {
    for (long i = 0; i < substeps; ++i) sensors_->sample_imu(x0, Vec3::Zero());
    imu_ = sensors_->imu_output();
    ekf_->predict(imu_.gyro_mean, imu_.accel_mean, Ts);
    sensors_->position_fixes(j, x0, fixes_);
    for (const PositionFix& f : fixes_) ekf_->fuse_fix(f.position, f.yaw, static_cast<int>(j - f.stamp_step));
  }
  sensors_->sample_imu(x0, Vec3::Zero());
  imu_ = sensors_->imu_output();
  last_fused_ = ekf_->counters().fixes_fused;
  last_resets_ = ekf_->counters().resets;
  E_.used = true;
}

Measurement Navigation::measure(long k, const PlantState& x) {
  const Measurement truth = quadjoule::measure(x);
  if (!sensors_) return truth;
  if (k > 0) {
    imu_ = sensors_->imu_output();
    ekf_->predict(imu_.gyro_mean, imu_.accel_mean, Ts_);
  }
  sensors_->position_fixes(k, x, fixes_);
  for (const PositionFix& f : fixes_) ekf_->fuse_fix(f.position, f.yaw, static_cast<int>(k - f.stamp_step));
  const NavState& n = ekf_->state();
  Measurement meas = truth;
  // Health: unhealthy after a filter reset, or when no fix has been fused for four fix periods.
  const EkfCounters& c = ekf_->counters();
  since_fused_ = c.fixes_fused > last_fused_ ? 0.0 : since_fused_ + Ts_;
  meas.navigation_healthy = c.resets == last_resets_ && since_fused_ <= 4.0 / sensors_->settings().position_rate + 1e-9;
  last_fused_ = c.fixes_fused;
  last_resets_ = c.resets;
  meas.position = n.position;
  meas.velocity = n.velocity;
  meas.euler = ekf_->euler();
  meas.body_rate = ekf_->body_rate(imu_.gyro_latest);
  meas.rotor_speed = sensors_->rotor_speeds(x);
  est_sq_ += (n.position - truth.position).squaredNorm();
  E_.max_position_error = std::max(E_.max_position_error, (n.position - truth.position).norm());
  vel_sq_ += (n.velocity - truth.velocity).squaredNorm();
  const EulerTrig tr = EulerTrig::of(x);
  const Eigen::Quaterniond q_true(rotation_matrix(tr.s[0], tr.c[0], tr.s[1], tr.c[1], tr.s[2], tr.c[2]));
  const double angle = q_true.angularDistance(n.attitude);
  att_sq_ += angle * angle;
  return meas;
}

EstimationMetrics Navigation::finish(long steps) const {
  EstimationMetrics E = E_;
  if (!ekf_) return E;
  const EkfCounters& c = ekf_->counters();
  const double n = static_cast<double>(steps);
  E.rms_position_error = std::sqrt(est_sq_ / n);
  E.rms_velocity_error = std::sqrt(vel_sq_ / n);
  E.rms_attitude_error = std::sqrt(att_sq_ / n);
  E.fixes_fused = c.fixes_fused;
  E.fixes_refused = c.fixes_outlier + c.fixes_too_old + c.fixes_nonfinite;
  E.resets = c.resets;
  E.imu_refused = c.imu_refused;
  E.nis_mean = c.fixes_fused ? c.nis_sum / static_cast<double>(c.fixes_fused) : 0.0;
  return E;
}

// --- FlightMeasures --------------------------------------------------------------------------------------

FlightMeasures::FlightMeasures(const TrackOptions& opt, double plan_duration, double energy_plan, const Vec3& goal,
                               const VehicleParams& plant_vehicle, long max_steps)
    : opt_(opt), vehicle_(plant_vehicle), goal_(goal) {
  M_.tf_plan = plan_duration;
  M_.energy_plan = energy_plan;
  M_.deviation_limit = opt.deviation_limit;
  qp_us_.reserve(static_cast<std::size_t>(max_steps));
  step_us_.reserve(static_cast<std::size_t>(max_steps));
}

double FlightMeasures::control_step(double t, const Measurement& truth, const PlantState& x, const ReferencePoint& ref,
                                    const Vec3& plan_position, const ControlOutput& out, double step_us, double energy) {
  step_us_.push_back(step_us);
  ++M_.qp_solves;
  if (out.status == ControlStatus::QpFallback) ++M_.qp_failures;
  if (out.status == ControlStatus::BadMeasurement) ++M_.bad_measurements;
  if (out.status == ControlStatus::NonFiniteCommand) ++M_.nonfinite_commands;
  qp_us_.push_back(out.qp_seconds * 1e6);
  const double err = (truth.position - ref.position).norm();
  const bool at_bound = out.saturated || (x.segment<4>(ps::O1).array() <= vehicle_.rotor_speed_min + 1e-9).any() ||
                        (x.segment<4>(ps::O1).array() >= vehicle_.rotor_speed_max - 1e-9).any();
  saturated_ += at_bound ? 1 : 0;
  if (t <= M_.tf_plan + 1e-9) {
    sum_sq_ += err * err;
    ++n_in_;
    M_.max_pos_err = std::max(M_.max_pos_err, err);
  }
  sum_sq_all_ += err * err;
  ++n_all_;
  if (out.recovering) {
    if (!recovering_) ++M_.recovery_entries;
    ++recovery_steps_;
  }
  recovering_ = out.recovering;
  M_.max_pos_err_all = std::max(M_.max_pos_err_all, err);
  if (const double deviation = (truth.position - plan_position).norm(); deviation > M_.max_deviation) {
    M_.max_deviation = deviation;
    M_.max_deviation_time = t;
  }
  // Arrival: the first time within the completion radius. Completion: the first time after which the
  // vehicle stays near the goal, slowly, for settle_time.
  const bool within = (truth.position - goal_).norm() < opt_.goal_radius;
  if (within && M_.arrival_time < 0.0) {
    M_.arrival_time = t;
    M_.energy_at_arrival = energy;
  }
  const bool near = within && truth.velocity.norm() < opt_.goal_speed;
  if (near && settled_since_ < 0.0) {
    settled_since_ = t;
    energy_at_settle_ = energy;
  }
  if (!near) settled_since_ = -1.0;
  return err;
}

bool FlightMeasures::settled(double t) {
  if (settled_since_ >= 0.0 && t - settled_since_ >= opt_.settle_time - 1e-9) {
    M_.completion_time = settled_since_;
    M_.energy_at_completion = energy_at_settle_;
    return true;
  }
  return false;
}

bool FlightMeasures::diverged(const PlantState& x, double err) {
  // The tilt of the body z axis from the vertical, cos(tilt) = cos(phi) cos(theta): the vehicle's own angle,
  // which the Euler roll is not near 90 degrees of pitch (there it swings through the kinematic coupling).
  static const double cos_limit = std::cos(1.55);  // 88.8 degrees
  if (!x.allFinite() || err > opt_.divergence_distance || std::cos(x(ps::phi)) * std::cos(x(ps::theta)) < cos_limit) {
    M_.diverged = true;
    return true;
  }
  return false;
}

namespace {
void percentiles(std::vector<double> v, double& median, double& p99, double& max) {
  if (v.empty()) return;
  std::sort(v.begin(), v.end());
  const auto at = [&](double q) { return v[static_cast<std::size_t>(std::min<double>(v.size() - 1, std::floor(q * (v.size() - 1) + 0.5)))]; };
  median = at(0.5);
  p99 = at(0.99);
  max = v.back();
}
}  // namespace

TrackMetrics FlightMeasures::finish(long steps, double Ts, const FlightVehicle& vehicle, EstimationMetrics estimation) {
  TrackMetrics M = M_;
  M.steps = steps;
  M.flight_time = static_cast<double>(steps) * Ts;
  M.energy = vehicle.energy_within_plan();
  M.energy_to_completion = vehicle.energy();
  M.wind_peak = vehicle.peak_wind();
  if (M.completion_time < 0.0) M.energy_at_completion = M.energy_to_completion;
  M.rms_pos_err = n_in_ ? std::sqrt(sum_sq_ / n_in_) : 0.0;
  M.rms_pos_err_all = n_all_ ? std::sqrt(sum_sq_all_ / n_all_) : 0.0;
  M.saturation_fraction = n_all_ ? static_cast<double>(saturated_) / n_all_ : 0.0;
  M.recovery_time = static_cast<double>(recovery_steps_) * Ts;
  M.recovering_at_end = recovering_;
  M.estimation = std::move(estimation);
  percentiles(qp_us_, M.qp_median_us, M.qp_p99_us, M.qp_max_us);
  percentiles(step_us_, M.step_median_us, M.step_p99_us, M.step_max_us);
  return M;
}

// --- the loop ----------------------------------------------------------------------------------------------

long fly(FlightVehicle& vehicle, Navigation& navigation, FlightController& controller, FlightMeasures& measures,
         FlightRecorder* recorder, double Ts, long substeps, long max_steps, const std::atomic<bool>* stop, double extra_time) {
  long k = 0, horizon = max_steps;
  for (; k < horizon; ++k) {
    if (stop && stop->load(std::memory_order_relaxed)) return k;
    const double t = static_cast<double>(k) * Ts;
    const PlantState& x = vehicle.state();
    const Measurement truth = measure(x);
    const Measurement meas = navigation.measure(k, x);
    const auto c0 = std::chrono::steady_clock::now();
    const ControlOutput out = controller.step(meas);
    const auto c1 = std::chrono::steady_clock::now();
    const ReferencePoint& ref = controller.reference();
    if (const std::optional<Vec3> goal = controller.goal()) measures.set_goal(*goal);
    const double err = measures.control_step(t, truth, x, ref, controller.plan_position(), out, std::chrono::duration<double, std::micro>(c1 - c0).count(), vehicle.energy());
    if (recorder) {
      const double power = vehicle.plant().rate(x, PlantInput{out.rotor_speed_cmd, Vec3::Zero(), Vec3::Zero()}).power;
      recorder->add(t, ref, truth, meas, out, power, vehicle.energy(), err);
    }
    if ((measures.settled(t) && !controller.holds_flight()) || measures.diverged(x, err)) break;
    vehicle.hold(out.rotor_speed_cmd, t, substeps, navigation);
    // A re-plan that lengthens the flight (a goal moved farther) moves its end with it.
    if (const double end = controller.plan_end(); end > 0.0) horizon = std::max(horizon, static_cast<long>(std::ceil((end + extra_time) / Ts)));
  }
  return std::min(k + 1, horizon);
}

// --- FlightRecorder --------------------------------------------------------------------------------------

void FlightRecorder::add(double t, const ReferencePoint& ref, const Measurement& truth, const Measurement& meas,
                         const ControlOutput& out, double power, double energy, double err) {
  std::vector<double>& row = row_;
  std::size_t c = 0;
  row[c++] = t;
  for (int i = 0; i < 3; ++i) row[c++] = ref.position(i);
  for (int i = 0; i < 3; ++i) row[c++] = truth.position(i);
  for (int i = 0; i < 3; ++i) row[c++] = ref.velocity(i);
  for (int i = 0; i < 3; ++i) row[c++] = truth.velocity(i);
  for (int i = 0; i < 3; ++i) row[c++] = out.attitude_ref(i);
  for (int i = 0; i < 3; ++i) row[c++] = truth.euler(i);
  for (int i = 0; i < 3; ++i) row[c++] = truth.body_rate(i);
  for (int i = 0; i < 4; ++i) row[c++] = out.wrench(i);
  for (int i = 0; i < 4; ++i) row[c++] = truth.rotor_speed(i);
  for (int i = 0; i < 4; ++i) row[c++] = out.rotor_speed_cmd(i);
  row[c++] = power;
  row[c++] = energy;
  row[c++] = err;
  row[c++] = static_cast<double>(static_cast<int>(out.qp.status));
  row[c++] = out.qp.iterations;
  for (int i = 0; i < 3; ++i) row[c++] = meas.position(i);
  for (int i = 0; i < 3; ++i) row[c++] = meas.euler(i);
  row[c++] = out.recovering ? 1.0 : 0.0;
  // The commands refuse a flight whose rows would pass the cap before it starts (track: Ts over the plan's
  // duration and --max-extra-time); a re-plan that lengthens the flight is held to the same cap here.
  if (static_cast<double>(table_.rows()) >= kMaxCsvRows)
    throw InputError(fmt::format("track.csv: the flight has passed {:.0f} rows of Ts = {:g} s ({:.1f} s flown), the most a CSV may have; give a longer Ts",
                                 kMaxCsvRows, t / static_cast<double>(table_.rows()), t));
  table_.add_row(row);
}

}  // namespace quadjoule
