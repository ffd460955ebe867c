#include "quadjoule/estimate/ekf.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace quadjoule {

namespace {
Eigen::Matrix3d skew(const Vec3& v) {
  Eigen::Matrix3d S;
  S << 0.0, -v(2), v(1), v(2), 0.0, -v(0), -v(1), v(0), 0.0;
  return S;
}
bool finite(const NavState& x) {
  return x.position.allFinite() && x.velocity.allFinite() && x.attitude.coeffs().allFinite() && x.accel_bias.allFinite() &&
         x.gyro_bias.allFinite();
}
}  // namespace

Vec3 euler_of(const Eigen::Matrix3d& R) {
  return Vec3(std::atan2(R(2, 1), R(2, 2)), std::asin(std::clamp(-R(2, 0), -1.0, 1.0)), std::atan2(R(1, 0), R(0, 0)));
}

Eigen::Quaterniond exp_rotation(const Vec3& rv) {
  const double angle = rv.norm();
  // sin(a/2)/a by its series below 1e-4 rad, where the quotient loses digits.
  const double k = angle < 1e-4 ? 0.5 - angle * angle / 48.0 : std::sin(0.5 * angle) / angle;
  return Eigen::Quaterniond(std::cos(0.5 * angle), k * rv(0), k * rv(1), k * rv(2));
}

Mat15 Ekf::initial_covariance(const EkfSettings& s) {
  Eigen::Matrix<double, 15, 1> sigma;
  sigma << Vec3::Constant(s.position_sigma), Vec3::Constant(s.initial_velocity_sigma),
      Vec3(s.initial_tilt_sigma, s.initial_tilt_sigma, s.yaw_sigma), Vec3::Constant(s.imu.accel_bias_sigma),
      Vec3::Constant(s.imu.gyro_bias_sigma);
  return sigma.cwiseAbs2().asDiagonal();
}

Ekf::Ekf(const EkfSettings& settings, const NavState& initial, double gravity, const Mat15& P0)
    : s_(settings), gravity_(gravity), x_(initial), P_(P0.isZero(0.0) ? initial_covariance(settings) : P0),
      history_(static_cast<std::size_t>(std::max(1, settings.history))), last_accel_(0.0, 0.0, gravity) {
  x_.attitude.normalize();
}

void Ekf::propagate(const Vec3& gyro, const Vec3& accel, double dt) {
  const Vec3 w = gyro - x_.gyro_bias, f = accel - x_.accel_bias;
  const Eigen::Matrix3d R = x_.attitude.toRotationMatrix();
  const Eigen::Quaterniond half = x_.attitude * exp_rotation(0.5 * dt * w);
  const Vec3 a = half.toRotationMatrix() * f - Vec3(0.0, 0.0, gravity_);
  x_.position += dt * x_.velocity + 0.5 * dt * dt * a;
  x_.velocity += dt * a;
  const Eigen::Quaterniond dq = exp_rotation(dt * w);
  x_.attitude = (x_.attitude * dq).normalized();

  // P+ = F P F^T + Qd with F = I + A dt (the attitude block exactly). F is sparse, so F P F^T is formed
  // from its blocks: rows 0..2 (dp), 3..5 (dv), 6..8 (dth); the bias rows are the identity.
  Mat15 F = Mat15::Identity();
  F.block<3, 3>(0, 3) = dt * Eigen::Matrix3d::Identity();
  F.block<3, 3>(3, 6) = -dt * R * skew(f);
  F.block<3, 3>(3, 9) = -dt * R;
  F.block<3, 3>(6, 6) = dq.toRotationMatrix().transpose();
  F.block<3, 3>(6, 12) = -dt * Eigen::Matrix3d::Identity();
  P_ = F * P_ * F.transpose();
  const ImuNoise& n = s_.imu;
  for (int i = 0; i < 3; ++i) {
    P_(3 + i, 3 + i) += dt * n.accel_noise_density * n.accel_noise_density;
    P_(6 + i, 6 + i) += dt * n.gyro_noise_density * n.gyro_noise_density;
    P_(9 + i, 9 + i) += dt * n.accel_bias_walk * n.accel_bias_walk;
    P_(12 + i, 12 + i) += dt * n.gyro_bias_walk * n.gyro_bias_walk;
  }
  P_ = 0.5 * (P_ + P_.transpose());
}

ImuStatus Ekf::predict(const Vec3& gyro, const Vec3& accel, double dt) {
  ImuStatus status = ImuStatus::Ok;
  Vec3 g = gyro, f = accel;
  if (!gyro.allFinite() || !accel.allFinite() || !std::isfinite(dt) || dt <= 0.0) {
    // Refused: dead-reckon on the last good sample so a dropped sample costs one step of drift.
    status = ImuStatus::NonFinite;
    ++counters_.imu_refused;
    g = last_gyro_;
    f = last_accel_;
    if (!std::isfinite(dt) || dt <= 0.0) return status;
  } else {
    last_gyro_ = gyro;
    last_accel_ = accel;
  }
  Step& h = history_[static_cast<std::size_t>(head_)];
  h.x = x_;
  h.P = P_;
  h.gyro = g;
  h.accel = f;
  h.dt = dt;
  head_ = (head_ + 1) % static_cast<int>(history_.size());
  filled_ = std::min(filled_ + 1, static_cast<int>(history_.size()));
  propagate(g, f, dt);
  ++counters_.predictions;
  return status;
}

Eigen::Matrix<double, 4, 15> Ekf::fix_jacobian() const {
  Eigen::Matrix<double, 4, 15> H = Eigen::Matrix<double, 4, 15>::Zero();
  H.block<3, 3>(0, 0).setIdentity();
  // psi = atan2(R10, R00) with R -> R (I + [dth]x): dR00 = R01 dth2 - R02 dth1, dR10 = R11 dth2 - R12 dth1.
  const Eigen::Matrix3d R = x_.attitude.toRotationMatrix();
  const double den = R(0, 0) * R(0, 0) + R(1, 0) * R(1, 0);
  H(3, 7) = (R(1, 0) * R(0, 2) - R(0, 0) * R(1, 2)) / den;
  H(3, 8) = (R(0, 0) * R(1, 1) - R(1, 0) * R(0, 1)) / den;
  return H;
}

FixInfo Ekf::update(const Vec3& position, double yaw) {
  FixInfo info;
  const Eigen::Matrix<double, 4, 15> H = fix_jacobian();
  info.innovation.head<3>() = position - x_.position;
  info.innovation(3) = std::remainder(yaw - euler()(2), 2.0 * std::numbers::pi);
  Eigen::Matrix4d Rm = Eigen::Matrix4d::Zero();
  Rm.diagonal() << Vec3::Constant(s_.position_sigma * s_.position_sigma), s_.yaw_sigma * s_.yaw_sigma;
  const Eigen::Matrix<double, 15, 4> PHt = P_ * H.transpose();
  const Eigen::Matrix4d S = H * PHt + Rm;
  const Eigen::LLT<Eigen::Matrix4d> llt(S);
  info.nis = info.innovation.dot(llt.solve(info.innovation));
  if (llt.info() != Eigen::Success || !std::isfinite(info.nis) || info.nis > s_.gate) {
    info.status = FixStatus::Outlier;
    return info;
  }
  const Eigen::Matrix<double, 15, 4> K = llt.solve(PHt.transpose()).transpose();
  const Eigen::Matrix<double, 15, 1> dx = K * info.innovation;
  const Mat15 IKH = Mat15::Identity() - K * H;
  P_ = IKH * P_ * IKH.transpose() + K * Rm * K.transpose();
  P_ = 0.5 * (P_ + P_.transpose());
  x_.position += dx.segment<3>(0);
  x_.velocity += dx.segment<3>(3);
  x_.attitude = (x_.attitude * exp_rotation(dx.segment<3>(6))).normalized();
  x_.accel_bias += dx.segment<3>(9);
  x_.gyro_bias += dx.segment<3>(12);
  return info;
}

void Ekf::reset_to(const Vec3& position, double yaw) {
  x_.position = position;
  const Vec3 e = euler();
  x_.attitude = Eigen::Quaterniond(Eigen::AngleAxisd(yaw, Vec3::UnitZ()) * Eigen::AngleAxisd(e(1), Vec3::UnitY()) *
                                   Eigen::AngleAxisd(e(0), Vec3::UnitX()));
  // Forget what the position and heading were correlated with, and allow 1 m/s of velocity error.
  for (int i : {0, 1, 2, 8}) {
    P_.row(i).setZero();
    P_.col(i).setZero();
  }
  P_.block<3, 3>(0, 0) = s_.position_sigma * s_.position_sigma * Eigen::Matrix3d::Identity();
  P_(8, 8) = s_.yaw_sigma * s_.yaw_sigma;
  for (int i = 3; i < 6; ++i) P_(i, i) = std::max(P_(i, i), 1.0);
}

FixInfo Ekf::fuse_fix(const Vec3& position, double yaw, int steps_ago) {
  FixInfo info;
  if (!position.allFinite() || !std::isfinite(yaw)) {
    info.status = FixStatus::NonFinite;
    ++counters_.fixes_nonfinite;
    return info;
  }
  if (steps_ago < 0 || steps_ago > filled_) {
    info.status = FixStatus::TooOld;
    ++counters_.fixes_too_old;
    return info;
  }
  const int n = static_cast<int>(history_.size());
  const int first = (head_ - steps_ago + n) % n;  // slot holding the state at the fix's time
  const NavState now = x_;
  const Mat15 P_now = P_;
  if (steps_ago > 0) {
    x_ = history_[static_cast<std::size_t>(first)].x;
    P_ = history_[static_cast<std::size_t>(first)].P;
  }
  info = update(position, yaw);
  if (info.status != FixStatus::Fused) {
    if (++outliers_in_a_row_ < s_.reset_after) {
      x_ = now;
      P_ = P_now;
      ++counters_.fixes_outlier;
      return info;
    }
    reset_to(position, yaw);
    info.status = FixStatus::Reset;
    ++counters_.resets;
  }
  outliers_in_a_row_ = 0;
  // Propagate again over the kept steps, refreshing their stored states for later delayed fixes.
  for (int i = 0; i < steps_ago; ++i) {
    Step& h = history_[static_cast<std::size_t>((first + i) % n)];
    h.x = x_;
    h.P = P_;
    propagate(h.gyro, h.accel, h.dt);
  }
  if (!finite(x_) || !P_.allFinite()) {  // never hand on a broken estimate
    x_ = now;
    P_ = P_now;
    info.status = FixStatus::NonFinite;
    ++counters_.fixes_nonfinite;
    return info;
  }
  if (info.status == FixStatus::Fused) {
    ++counters_.fixes_fused;
    counters_.nis_sum += info.nis;
  }
  return info;
}

}  // namespace quadjoule
