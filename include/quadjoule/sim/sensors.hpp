#pragma once
// Simulated sensors (docs/estimation.md), all drawn from one seeded generator:
//  - IMU sampled at the plant step: gyro = body rate + b_g + white noise, accelerometer = specific force
//    (thrust / m along body z plus the external force, in the body frame) + b_a + white noise; each bias
//    starts at a seeded draw of its turn-on sigma and walks. Per sample, a noise density s gives
//    sigma = s / sqrt(dt). At each control step the IMU hands over the mean of its samples since the
//    last one (for the filter) and its latest gyro sample (for the attitude loop).
//  - a position and heading fix (GNSS + compass or motion capture like) every 1/rate seconds, taken
//    from the true state with white noise and delivered `delay` seconds later. Rate and delay are rounded
//    to whole control steps.
//  - rotor speeds from the ESCs, with optional white noise.
// `fault_probability` replaces an IMU output or a fix with NaN at that rate (fault injection for tests).

#include <deque>
#include <random>

#include "quadjoule/estimate/ekf.hpp"
#include "quadjoule/model/plant.hpp"

namespace quadjoule {

struct SensorSettings {
  ImuNoise imu;                       ///< the IMU's noise and biases
  double position_rate = 50.0;        ///< fixes per second [Hz]
  double position_sigma = 0.02;       ///< m, per axis
  double position_delay = 0.02;       ///< s from the instant a fix describes to its arrival
  double yaw_sigma = 0.0175;          ///< rad (1 deg)
  double rotor_speed_sigma = 0.0;     ///< rad/s, ESC telemetry noise
  double fault_probability = 0.0;     ///< share of IMU outputs and fixes replaced by NaN
  /// s the filter runs on the pad (vehicle at rest, level, at the start point) before the flight, as a
  /// flight stack does before arming. It learns the tilt and accelerometer-bias combination there; with 0
  /// it starts from independent tilt and bias errors (0.5 deg and 5 mg), and the 0.1 m/s^2 acceleration
  /// error they make costs centimetres of tracking.
  double alignment_time = 5.0;
  unsigned long seed = 1;
};

/// What the IMU hands over at one control step.
struct ImuOutput {
  Vec3 gyro_mean = Vec3::Zero();      ///< rad/s, mean over the last control interval
  Vec3 accel_mean = Vec3::Zero();     ///< m/s^2
  Vec3 gyro_latest = Vec3::Zero();    ///< rad/s, the newest sample
};

struct PositionFix {
  long stamp_step = 0;                ///< control step the fix describes
  Vec3 position = Vec3::Zero();       ///< m
  double yaw = 0.0;                   ///< rad
};

class Sensors {
 public:
  /// `control_period` and `plant_dt` in seconds; `params` are the true plant's.
  Sensors(const SensorSettings& s, const Params& params, double control_period, double plant_dt);

  /// One IMU sample of the state `x` under the external inertial force [N] (call after each plant step).
  void sample_imu(const PlantState& x, const Vec3& external_force);
  /// The IMU's output for the interval since the last call.
  ImuOutput imu_output();
  /// At control step k (negative on the pad before the flight): takes a fix if one is due and returns
  /// (in `out`) those that arrive now.
  void position_fixes(long k, const PlantState& x, std::vector<PositionFix>& out);
  /// ESC rotor-speed telemetry [rad/s].
  Vec4 rotor_speeds(const PlantState& x);
  /// Filter settings that match these sensors.
  [[nodiscard]] EkfSettings matching_filter() const;
  /// A navigation state drawn about the truth with the filter's initial covariance (seeded).
  NavState initial_estimate(const PlantState& x, const Mat15& P0);

  [[nodiscard]] const Vec3& gyro_bias() const { return gyro_bias_; }
  [[nodiscard]] const Vec3& accel_bias() const { return accel_bias_; }
  [[nodiscard]] long delay_steps() const { return delay_steps_; }
  [[nodiscard]] const SensorSettings& settings() const { return s_; }

 private:
  double gauss() { return n01_(rng_); }
  Vec3 gauss3() { return Vec3(gauss(), gauss(), gauss()); }
  bool fault() { return s_.fault_probability > 0.0 && u01_(rng_) < s_.fault_probability; }

  SensorSettings s_;
  double mass_, cT_, dt_;
  long period_steps_, delay_steps_;
  std::mt19937_64 rng_;
  std::normal_distribution<double> n01_{0.0, 1.0};
  std::uniform_real_distribution<double> u01_{0.0, 1.0};
  Vec3 gyro_bias_, accel_bias_;
  Vec3 gyro_sum_ = Vec3::Zero(), accel_sum_ = Vec3::Zero(), gyro_latest_ = Vec3::Zero();
  int samples_ = 0;
  std::deque<PositionFix> pending_;
};

}  // namespace quadjoule
