#include "quadjoule/sim/closed_loop.hpp"

#include "quadjoule/model/aero.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <optional>

#include "quadjoule/io/error.hpp"
#include "quadjoule/estimate/ekf.hpp"
#include "quadjoule/model/dynamics.hpp"

namespace quadjoule {

ReferenceTable make_reference(const Trajectory& plan, double Ts, int extra) {
  ReferenceTable table;
  table.Ts = Ts;
  table.wind = plan.wind();
  const long n = static_cast<long>(std::ceil(plan.duration() / Ts)) + 1 + extra;
  table.points.reserve(static_cast<std::size_t>(n));
  for (long k = 0; k < n; ++k) {
    const double t = static_cast<double>(k) * Ts;
    const TrajectorySample s = plan.sample(t);
    ReferencePoint p;
    p.position = s.state.segment<3>(os::x);
    p.velocity = s.state.segment<3>(os::vx);
    p.acceleration = t <= plan.duration() ? s.acceleration : Vec3::Zero();
    p.euler = s.state.segment<3>(os::phi);
    const double sp = std::sin(p.euler(0)), cp = std::cos(p.euler(0)), st = std::sin(p.euler(1)), ct = std::cos(p.euler(1));
    p.euler_rate = euler_rates(sp, cp, st, ct, s.state(os::p), s.state(os::q), s.state(os::r));
    p.wrench = s.wrench;
    p.rotor_speed = s.state.segment<4>(os::O1);
    p.rotor_accel = s.control;
    table.points.push_back(p);
  }
  return table;
}

std::vector<std::string> track_columns() {
  return {"t_s",        "x_ref_m",    "y_ref_m",    "z_ref_m",    "x_m",        "y_m",       "z_m",
          "vx_ref_mps", "vy_ref_mps", "vz_ref_mps", "vx_mps",     "vy_mps",     "vz_mps",    "phi_ref_rad",
          "theta_ref_rad", "psi_ref_rad", "phi_rad",  "theta_rad",  "psi_rad",    "p_radps",   "q_radps",
          "r_radps",    "U1_N",       "U2_Nm",      "U3_Nm",      "U4_Nm",      "O1_radps",  "O2_radps",
          "O3_radps",   "O4_radps",   "O1_cmd_radps", "O2_cmd_radps", "O3_cmd_radps", "O4_cmd_radps",
          "power_W",    "energy_J",   "pos_err_m",  "qp_status",  "qp_iterations", "x_est_m", "y_est_m",
          "z_est_m",    "phi_est_rad", "theta_est_rad", "psi_est_rad"};
}

nlohmann::json TrackMetrics::to_json() const {
  nlohmann::json j;
  j["completion_time_s"] = completion_time >= 0.0 ? nlohmann::json(completion_time) : nlohmann::json(nullptr);
  j["completed"] = completion_time >= 0.0;
  j["tf_plan_s"] = tf_plan;
  j["completion_excess_s"] = completion_time >= 0.0 ? nlohmann::json(completion_time - tf_plan) : nlohmann::json(nullptr);
  j["flight_time_s"] = flight_time;
  j["rms_pos_err_m"] = rms_pos_err;
  j["max_pos_err_m"] = max_pos_err;
  j["rms_pos_err_all_m"] = rms_pos_err_all;
  j["max_pos_err_all_m"] = max_pos_err_all;
  j["energy_J"] = energy;
  j["energy_window"] = "[0, tf_plan]";
  j["energy_to_completion_J"] = energy_to_completion;
  j["energy_plan_J"] = energy_plan;
  j["energy_ratio"] = energy_plan > 0 ? energy / energy_plan : 0.0;
  j["saturation_fraction"] = saturation_fraction;
  j["diverged"] = diverged;
  j["control_steps"] = steps;
  j["bad_measurements"] = bad_measurements;
  j["nonfinite_commands"] = nonfinite_commands;
  j["qp"] = {{"solves", qp_solves}, {"failures", qp_failures}, {"median_us", qp_median_us}, {"p99_us", qp_p99_us}, {"max_us", qp_max_us}};
  j["controller_step"] = {{"median_us", step_median_us}, {"p99_us", step_p99_us}, {"max_us", step_max_us}};
  j["estimation"] = estimation.to_json();
  return j;
}

nlohmann::json EstimationMetrics::to_json() const {
  if (!used) return {{"used", false}};
  return {{"used", true},
          {"rms_position_error_m", rms_position_error},
          {"max_position_error_m", max_position_error},
          {"rms_velocity_error_mps", rms_velocity_error},
          {"rms_attitude_error_rad", rms_attitude_error},
          {"nis_mean", nis_mean},
          {"fixes_fused", fixes_fused},
          {"fixes_refused", fixes_refused},
          {"resets", resets},
          {"imu_refused", imu_refused}};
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

TrackResult track_plan(const Params& plant_params, const Params& controller_params, const ControllerSettings& settings,
                       const Trajectory& plan, double energy_plan, const TrackOptions& opt) {
  const long ratio = std::lround(settings.Ts / opt.plant_dt);
  if (ratio < 1 || std::abs(ratio * opt.plant_dt - settings.Ts) > 1e-9)
    throw InputError(fmt::format("track: the inner sample time {} s must be a multiple of the plant step {} s", settings.Ts, opt.plant_dt));
  const double tf = plan.duration();
  Controller controller(controller_params, settings, make_reference(plan, settings.Ts, settings.horizon + 2));
  Plant plant(plant_params);
  plant.set_command_period(settings.Ts);
  PlantState x = PlantState::Zero();
  {
    const OcpState s0 = plan.state(0.0);
    x = plant.hover_state(s0.segment<3>(os::x), s0(os::psi));
  }
  const Vec3 goal = plan.state(tf).segment<3>(os::x);
  TrackResult res;
  TrackMetrics& M = res.metrics;
  M.tf_plan = tf;
  M.energy_plan = energy_plan;
  if (opt.record) res.series = Table(track_columns());
  const long max_steps = static_cast<long>(std::ceil((tf + opt.max_extra_time) / settings.Ts));
  std::vector<double> qp_us, step_us;
  qp_us.reserve(static_cast<std::size_t>(max_steps));
  step_us.reserve(static_cast<std::size_t>(max_steps));
  double energy = 0.0, sum_sq = 0.0, sum_sq_all = 0.0;
  long n_in = 0, n_all = 0, saturated = 0;
  double settled_since = -1.0;
  std::vector<double> row(track_columns().size());
  PlantInput in;
  std::optional<Wind> wind;
  if (opt.wind) wind.emplace(*opt.wind);
  // The steady wind the plan was made in blows in every flight of it; the simulator's wind adds to it.
  const Vec3 plan_wind = plan.wind();
  Vec3 wind_now = plan_wind + (opt.wind ? opt.wind->steady : Vec3::Zero());
  // Drag acts at every plant step, held over the step like the rest of the external force.
  const bool aero = !plant_params.aero.none();
  // Sensors and filter: the filter starts from a draw about the truth with its own initial covariance.
  std::optional<Sensors> sensors;
  std::optional<Ekf> ekf;
  std::vector<PositionFix> fixes;
  fixes.reserve(8);
  ImuOutput imu;
  EstimationMetrics& E = M.estimation;
  double est_sq = 0.0, vel_sq = 0.0, att_sq = 0.0;
  if (opt.sensors) {
    sensors.emplace(*opt.sensors, plant_params, settings.Ts, opt.plant_dt);
    const EkfSettings es = sensors->matching_filter();
    const Mat15 P0 = Ekf::initial_covariance(es);
    ekf.emplace(es, sensors->initial_estimate(x, P0), controller_params.vehicle.gravity, P0);
    // Alignment on the pad: the vehicle at rest at the start (specific force g up, as in hover).
    const long pad_steps = std::lround(opt.sensors->alignment_time / settings.Ts);
    for (long j = -pad_steps; j < 0; ++j) {
      for (long i = 0; i < ratio; ++i) sensors->sample_imu(x, Vec3::Zero());
      imu = sensors->imu_output();
      ekf->predict(imu.gyro_mean, imu.accel_mean, settings.Ts);
      sensors->position_fixes(j, x, fixes);
      for (const PositionFix& f : fixes) ekf->fuse_fix(f.position, f.yaw, static_cast<int>(j - f.stamp_step));
    }
    sensors->sample_imu(x, Vec3::Zero());
    imu = sensors->imu_output();
    E.used = true;
  }
  long k = 0;
  for (; k < max_steps; ++k) {
    const double t = static_cast<double>(k) * settings.Ts;
    const Measurement truth = measure(x);
    Measurement meas = truth;
    if (sensors) {
      if (k > 0) {
        imu = sensors->imu_output();
        ekf->predict(imu.gyro_mean, imu.accel_mean, settings.Ts);
      }
      sensors->position_fixes(k, x, fixes);
      for (const PositionFix& f : fixes) ekf->fuse_fix(f.position, f.yaw, static_cast<int>(k - f.stamp_step));
      const NavState& n = ekf->state();
      meas.position = n.position;
      meas.velocity = n.velocity;
      meas.euler = ekf->euler();
      meas.body_rate = ekf->body_rate(imu.gyro_latest);
      meas.rotor_speed = sensors->rotor_speeds(x);
      est_sq += (n.position - truth.position).squaredNorm();
      E.max_position_error = std::max(E.max_position_error, (n.position - truth.position).norm());
      vel_sq += (n.velocity - truth.velocity).squaredNorm();
      const EulerTrig tr = EulerTrig::of(x);
      const Eigen::Quaterniond q_true(rotation_matrix(tr.s[0], tr.c[0], tr.s[1], tr.c[1], tr.s[2], tr.c[2]));
      const double angle = q_true.angularDistance(n.attitude);
      att_sq += angle * angle;
    }
    const auto c0 = std::chrono::steady_clock::now();
    const ControlOutput out = controller.step(meas);
    const auto c1 = std::chrono::steady_clock::now();
    step_us.push_back(std::chrono::duration<double, std::micro>(c1 - c0).count());
    ++M.qp_solves;
    if (out.status == ControlStatus::QpFallback) ++M.qp_failures;
    if (out.status == ControlStatus::BadMeasurement) ++M.bad_measurements;
    if (out.status == ControlStatus::NonFiniteCommand) ++M.nonfinite_commands;
    qp_us.push_back(out.qp_seconds * 1e6);
    const ReferencePoint& ref = controller.reference().at(k);
    const double err = (truth.position - ref.position).norm();
    const bool at_bound = out.saturated || (x.segment<4>(ps::O1).array() <= plant_params.vehicle.rotor_speed_min + 1e-9).any() ||
                          (x.segment<4>(ps::O1).array() >= plant_params.vehicle.rotor_speed_max - 1e-9).any();
    saturated += at_bound ? 1 : 0;
    if (t <= tf + 1e-9) {
      sum_sq += err * err;
      ++n_in;
      M.max_pos_err = std::max(M.max_pos_err, err);
    }
    sum_sq_all += err * err;
    ++n_all;
    M.max_pos_err_all = std::max(M.max_pos_err_all, err);
    // Completion: the first time after which the vehicle stays near the goal, slowly, for settle_time.
    const bool near = (truth.position - goal).norm() < opt.goal_radius && truth.velocity.norm() < opt.goal_speed;
    if (near && settled_since < 0.0) settled_since = t;
    if (!near) settled_since = -1.0;
    if (opt.record) {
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
      row[c++] = plant.rate(x, PlantInput{out.rotor_speed_cmd, Vec3::Zero(), Vec3::Zero()}).power;
      row[c++] = energy;
      row[c++] = err;
      row[c++] = static_cast<double>(static_cast<int>(out.qp.status));
      row[c++] = out.qp.iterations;
      for (int i = 0; i < 3; ++i) row[c++] = meas.position(i);
      for (int i = 0; i < 3; ++i) row[c++] = meas.euler(i);
      res.series.add_row(row);
    }
    if (settled_since >= 0.0 && t - settled_since >= opt.settle_time - 1e-9) {
      M.completion_time = settled_since;
      break;
    }
    if (!x.allFinite() || err > opt.divergence_distance || std::abs(x(ps::phi)) > 1.55 || std::abs(x(ps::theta)) > 1.55) {
      M.diverged = true;
      break;
    }
    in.rotor_speed_cmd = out.rotor_speed_cmd;
    for (long j = 0; j < ratio; ++j) {
      const double tj = t + static_cast<double>(j) * opt.plant_dt;
      if (wind || aero) {
        const Vec3 v = inertial_velocity(x);
        if (wind) wind_now = plan_wind + wind->step(tj, opt.plant_dt, x(ps::z), (v - wind_now).norm());
        in.force = aero_force(plant_params.aero, v, wind_now);
      }
      const double e = plant.step(x, in, opt.plant_dt);
      if (sensors) sensors->sample_imu(x, in.force);
      if (tj < tf - 1e-12) M.energy += tj + opt.plant_dt <= tf ? e : e * (tf - tj) / opt.plant_dt;
      energy += e;
    }
  }
  M.steps = std::min(k + 1, max_steps);
  M.flight_time = static_cast<double>(M.steps) * settings.Ts;
  M.energy_to_completion = energy;
  M.rms_pos_err = n_in ? std::sqrt(sum_sq / n_in) : 0.0;
  M.rms_pos_err_all = n_all ? std::sqrt(sum_sq_all / n_all) : 0.0;
  M.saturation_fraction = n_all ? static_cast<double>(saturated) / n_all : 0.0;
  if (ekf) {
    const EkfCounters& c = ekf->counters();
    const double n = static_cast<double>(M.steps);
    E.rms_position_error = std::sqrt(est_sq / n);
    E.rms_velocity_error = std::sqrt(vel_sq / n);
    E.rms_attitude_error = std::sqrt(att_sq / n);
    E.fixes_fused = c.fixes_fused;
    E.fixes_refused = c.fixes_outlier + c.fixes_too_old + c.fixes_nonfinite;
    E.resets = c.resets;
    E.imu_refused = c.imu_refused;
    E.nis_mean = c.fixes_fused ? c.nis_sum / static_cast<double>(c.fixes_fused) : 0.0;
  }
  percentiles(qp_us, M.qp_median_us, M.qp_p99_us, M.qp_max_us);
  percentiles(step_us, M.step_median_us, M.step_p99_us, M.step_max_us);
  return res;
}

}  // namespace quadjoule
