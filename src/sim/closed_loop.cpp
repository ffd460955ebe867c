#include "quadjoule/sim/closed_loop.hpp"

#include <fmt/format.h>

#include <cmath>
#include <optional>

#include "quadjoule/io/error.hpp"
#include "quadjoule/model/dynamics.hpp"
#include "quadjoule/sim/flight_loop.hpp"

namespace quadjoule {

ReferenceTable make_reference(const ReferenceTrajectory& plan, double Ts, int extra) {
  ReferenceTable table;
  table.Ts = Ts;
  table.wind = plan.wind();
  table.duration = plan.duration();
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
          "z_est_m",    "phi_est_rad", "theta_est_rad", "psi_est_rad",
          "recovering"};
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
  j["wind_peak_mps"] = wind_peak;
  j["max_deviation"] = {{"distance_m", max_deviation}, {"t_s", max_deviation_time}, {"limit_m", deviation_limit},
                        {"exceeded", deviation_exceeded()}};
  j["energy_J"] = energy;
  j["energy_window"] = "[0, tf_plan]";
  j["energy_to_completion_J"] = energy_to_completion;
  j["energy_at_completion_J"] = energy_at_completion;
  j["arrival_time_s"] = arrival_time >= 0.0 ? nlohmann::json(arrival_time) : nlohmann::json(nullptr);
  j["energy_at_arrival_J"] = energy_at_arrival;
  // null where the plan's energy is not known (a plan directory without its plan.json), not a ratio of 0
  j["energy_plan_J"] = energy_plan > 0 ? nlohmann::json(energy_plan) : nlohmann::json(nullptr);
  j["energy_ratio"] = energy_plan > 0 ? nlohmann::json(energy / energy_plan) : nlohmann::json(nullptr);
  j["saturation_fraction"] = saturation_fraction;
  j["diverged"] = diverged;
  j["recovery"] = {{"entries", recovery_entries}, {"time_s", recovery_time}, {"at_end", recovering_at_end}};
  if (interrupted) j["interrupted"] = true;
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

TrackResult track_plan(const Params& plant_params, const Params& controller_params, const ControllerSettings& settings,
                       const ReferenceTrajectory& plan, double energy_plan, const TrackOptions& opt) {
  const long ratio = std::lround(settings.Ts / opt.plant_dt);
  if (ratio < 1 || std::abs(ratio * opt.plant_dt - settings.Ts) > 1e-9)
    throw InputError(fmt::format("track: the inner sample time {} s must be a multiple of the plant step {} s", settings.Ts, opt.plant_dt));
  const double tf = plan.duration();
  CascadeController controller(controller_params, settings, make_reference(plan, settings.Ts, settings.horizon + 2));
  FlightVehicle vehicle(plant_params, plan.wind(), opt.wind, opt.plant_dt, settings.Ts, tf);
  {
    const OcpState s0 = plan.state(0.0);
    vehicle.start_at_hover(s0.segment<3>(os::x), s0(os::psi));
  }
  Navigation navigation(opt.sensors, plant_params, controller_params, settings.Ts, opt.plant_dt, vehicle.state());
  const long max_steps = static_cast<long>(std::ceil((tf + opt.max_extra_time) / settings.Ts));
  FlightMeasures measures(opt, tf, energy_plan, plan.state(tf).segment<3>(os::x), plant_params.vehicle, max_steps);
  std::optional<FlightRecorder> recorder;
  if (opt.record) recorder.emplace();

  const long steps = fly(vehicle, navigation, controller, measures, recorder ? &*recorder : nullptr, settings.Ts, ratio, max_steps, opt.stop);
  TrackResult res;
  res.metrics = measures.finish(steps, settings.Ts, vehicle, navigation.finish(steps));
  res.metrics.interrupted = opt.stop && opt.stop->load();
  if (recorder) res.series = recorder->take();
  return res;
}

}  // namespace quadjoule
