#include "quadjoule/sim/sensors.hpp"

#include <cmath>
#include <limits>

#include "quadjoule/model/dynamics.hpp"

namespace quadjoule {

Sensors::Sensors(const SensorSettings& s, const Params& params, double control_period, double plant_dt)
    : s_(s), mass_(params.vehicle.mass), cT_(params.vehicle.cT), dt_(plant_dt),
      period_steps_(std::max(1L, std::lround(1.0 / (s.position_rate * control_period)))),
      delay_steps_(std::max(0L, std::lround(s.position_delay / control_period))), rng_(s.seed) {
  gyro_bias_ = s_.imu.gyro_bias_sigma * gauss3();
  accel_bias_ = s_.imu.accel_bias_sigma * gauss3();
}

void Sensors::sample_imu(const PlantState& x, const Vec3& force) {
  const EulerTrig t = EulerTrig::of(x);
  const Eigen::Matrix3d R = rotation_matrix(t.s[0], t.c[0], t.s[1], t.c[1], t.s[2], t.c[2]);
  const double thrust = cT_ * x.segment<4>(ps::O1).squaredNorm();
  const Vec3 specific_force = Vec3(0.0, 0.0, thrust / mass_) + R.transpose() * force / mass_;
  const double root_rate = 1.0 / std::sqrt(dt_);
  gyro_bias_ += s_.imu.gyro_bias_walk * std::sqrt(dt_) * gauss3();
  accel_bias_ += s_.imu.accel_bias_walk * std::sqrt(dt_) * gauss3();
  gyro_latest_ = x.segment<3>(ps::p) + gyro_bias_ + s_.imu.gyro_noise_density * root_rate * gauss3();
  gyro_sum_ += gyro_latest_;
  accel_sum_ += specific_force + accel_bias_ + s_.imu.accel_noise_density * root_rate * gauss3();
  ++samples_;
}

ImuOutput Sensors::imu_output() {
  ImuOutput out;
  const double n = std::max(1, samples_);
  out.gyro_mean = gyro_sum_ / n;
  out.accel_mean = accel_sum_ / n;
  out.gyro_latest = gyro_latest_;
  gyro_sum_.setZero();
  accel_sum_.setZero();
  samples_ = 0;
  if (fault()) out.gyro_mean(0) = out.accel_mean(2) = out.gyro_latest(1) = std::numeric_limits<double>::quiet_NaN();
  return out;
}

void Sensors::position_fixes(long k, const PlantState& x, std::vector<PositionFix>& out) {
  out.clear();
  if (((k % period_steps_) + period_steps_) % period_steps_ == 0) {
    PositionFix f;
    f.stamp_step = k;
    f.position = x.segment<3>(ps::x) + s_.position_sigma * gauss3();
    f.yaw = x(ps::psi) + s_.yaw_sigma * gauss();
    if (fault()) f.position(1) = std::numeric_limits<double>::quiet_NaN();
    pending_.push_back(f);
  }
  while (!pending_.empty() && pending_.front().stamp_step + delay_steps_ <= k) {
    out.push_back(pending_.front());
    pending_.pop_front();
  }
}

Vec4 Sensors::rotor_speeds(const PlantState& x) {
  Vec4 o = x.segment<4>(ps::O1);
  if (s_.rotor_speed_sigma > 0.0)
    for (int i = 0; i < 4; ++i) o(i) += s_.rotor_speed_sigma * gauss();
  return o;
}

EkfSettings Sensors::matching_filter() const {
  EkfSettings e;
  e.imu = s_.imu;
  e.position_sigma = s_.position_sigma;
  e.yaw_sigma = s_.yaw_sigma;
  e.history = static_cast<int>(std::max(16L, 2 * delay_steps_ + 2));
  return e;
}

NavState Sensors::initial_estimate(const PlantState& x, const Mat15& P0) {
  NavState n;
  const Eigen::Matrix<double, 15, 15> L = P0.llt().matrixL();
  Eigen::Matrix<double, 15, 1> z;
  for (int i = 0; i < 15; ++i) z(i) = gauss();
  const Eigen::Matrix<double, 15, 1> e = L * z;
  const EulerTrig t = EulerTrig::of(x);
  const Eigen::Matrix3d R = rotation_matrix(t.s[0], t.c[0], t.s[1], t.c[1], t.s[2], t.c[2]);
  // Estimate = truth - error. The biases start at zero, their error being the true turn-on bias (P0 holds
  // the same sigmas), so only position, velocity and attitude use the draw.
  n.position = x.segment<3>(ps::x) - e.segment<3>(0);
  n.velocity = inertial_velocity(x) - e.segment<3>(3);
  // R_true = R_est Exp(dth), so R_est = R_true Exp(-dth).
  n.attitude = Eigen::Quaterniond(R) * exp_rotation(-e.segment<3>(6));
  return n;
}

}  // namespace quadjoule
