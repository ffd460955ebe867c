#include "lpv_mpc.hpp"

#include <chrono>
#include <cmath>

#include "quadjoule/model/dynamics.hpp"
#include "quadjoule/model/mixer.hpp"

namespace quadjoule {

namespace {
int constraint_rows(const ControllerSettings& s) {
  return 8 * s.horizon + (s.du_max > 0.0 ? 6 * s.horizon : 0) + (s.rotor_accel_limit && s.lag_compensation ? 8 * s.horizon : 0);
}
QpSettings qp_settings(const ControllerSettings& s) {
  QpSettings qs;
  qs.warm_start = s.warm_start;
  qs.max_iterations = s.qp_max_iterations;
  return qs;
}
}  // namespace

LpvMpc::LpvMpc(const Params& params, const ControllerSettings& settings)
    : params_(params),
      s_(settings),
      N_(settings.horizon),
      rows_(constraint_rows(settings)),
      qp_(3 * settings.horizon, constraint_rows(settings), qp_settings(settings)) {
  if (s_.rotor_accel_limit && s_.lag_compensation) {
    const double tau = s_.actuator_time_constant;
    reach_ = params_.actuator.accel_max * tau * (1.0 - std::exp(-s_.Ts / tau));
  }
  const int n = 3 * N_;
  ref.setZero(3, N_);
  u_ff.setZero(3, N_);
  offset.setZero(6, N_);
  QS_.setZero(3, n);
  H_.setZero(n, n);
  Aqp_.setZero(rows_, n);
  f_.setZero(n);
  yfree_.setZero(n);
  qbar_.setZero(n);
  bqp_.setZero(rows_);
  dw_.setZero(n);
  S_.setZero(3, n);
  for (int k = 0; k < N_; ++k) qbar_.segment<3>(3 * k) = (k + 1 == N_) ? s_.S : s_.Q;
}

void LpvMpc::discretise(double phi_rate, double theta_rate, double Or, double phi, double theta) {
  const VehicleParams& v = params_.vehicle;
  Mat6 A = Mat6::Zero();
  A(0, 1) = 1.0;
  A(1, 3) = -Or * v.Jtp / v.Ix;
  A(1, 5) = theta_rate * (v.Iy - v.Iz) / v.Ix;
  A(2, 3) = 1.0;
  A(3, 1) = Or * v.Jtp / v.Iy;
  A(3, 5) = phi_rate * (v.Iz - v.Ix) / v.Iy;
  A(4, 5) = 1.0;
  A(5, 1) = 0.5 * theta_rate * (v.Ix - v.Iy) / v.Iz;
  A(5, 3) = 0.5 * phi_rate * (v.Ix - v.Iy) / v.Iz;
  const Eigen::Matrix3d T = s_.schedule_on_attitude ? euler_rate_matrix(phi, theta) : Eigen::Matrix3d::Identity();
  Mat63 B = Mat63::Zero();
  const Eigen::Vector3d inv_I(1.0 / v.Ix, 1.0 / v.Iy, 1.0 / v.Iz);
  for (int r = 0; r < 3; ++r) B.row(2 * r + 1) = (T.row(r).transpose().cwiseProduct(inv_I)).transpose();
  // Zero-order hold: Ad = sum (A Ts)^j / j!, Bd = sum A^j Ts^(j+1)/(j+1)! B; |A Ts| is small, 14 terms
  // reach rounding.
  const double Ts = s_.Ts;
  Mat6 term = Mat6::Identity();
  Mat6 ad = Mat6::Identity();
  Mat6 phi1 = Mat6::Identity() * Ts;
  for (int j = 1; j < 14; ++j) {
    term = term * A * (Ts / j);
    ad += term;
    phi1 += term * (Ts / (j + 1));
  }
  Ad_ = ad;
  Bd_ = phi1 * B;
}

void LpvMpc::condense() {
  // Output blocks S_m = C (sum_{l<=m} Ad^l) Bd, with C picking the angles (rows 0, 2, 4).
  Mat63 power = Bd_, sum = Bd_;
  for (int m = 0; m < N_; ++m) {
    for (int r = 0; r < 3; ++r) S_.block<1, 3>(r, 3 * m) = sum.row(2 * r);
    power = Ad_ * power;
    sum += power;
  }
  // Free response with dw = 0: e_k = y_free,k - r_k.
  Vec6 x = x0;
  for (int k = 0; k < N_; ++k) {
    x = Ad_ * x + Bd_ * (u_ff.col(k) + w_prev) + offset.col(k);
    const Vec3 y(x(0), x(2), x(4));
    yfree_.segment<3>(3 * k) = y - ref.col(k);
  }
  // H = Theta' Qbar Theta + Rbar without forming Theta: with Theta_{r,i} = S_{r-i} (Toeplitz, lower),
  //   H_ij = sum_{m=0}^{N-2-i} S_m' Q S_{m+d} + S_{N-1-i}' S_w S_{N-1-j},  d = i - j >= 0,
  // accumulated along each block diagonal d from the bottom-right corner: O(N^2) 3x3 products.
  for (int m = 0; m < N_; ++m) QS_.block<3, 3>(0, 3 * m) = s_.Q.asDiagonal() * S_.block<3, 3>(0, 3 * m);
  for (int d = 0; d < N_; ++d) {
    Eigen::Matrix3d acc = Eigen::Matrix3d::Zero();
    for (int i = N_ - 1; i >= d; --i) {
      const int M = N_ - 2 - i;
      if (M >= 0) acc.noalias() += QS_.block<3, 3>(0, 3 * M).transpose() * S_.block<3, 3>(0, 3 * (M + d));
      const int j = i - d;
      const Eigen::Matrix3d block =
          acc + S_.block<3, 3>(0, 3 * (N_ - 1 - i)).transpose() * s_.S.asDiagonal() * S_.block<3, 3>(0, 3 * (N_ - 1 - j));
      H_.block<3, 3>(3 * i, 3 * j) = block;
      if (d > 0) H_.block<3, 3>(3 * j, 3 * i) = block.transpose();
    }
  }
  for (int k = 0; k < N_; ++k) H_.diagonal().segment<3>(3 * k) += s_.R;
  // f_i = sum_{r >= i} S_{r-i}' Qbar_r e_r.
  for (int i = 0; i < N_; ++i) {
    Vec3 fi = Vec3::Zero();
    for (int r = i; r < N_; ++r) {
      const Vec3 qe = (r + 1 == N_ ? s_.S : s_.Q).cwiseProduct(yfree_.segment<3>(3 * r));
      fi.noalias() += S_.block<3, 3>(0, 3 * (r - i)).transpose() * qe;
    }
    f_.segment<3>(3 * i) = fi;
  }
}

void LpvMpc::rotor_constraints() {
  const int n = 3 * N_;
  // Rotor-speed bounds through the mixer inverse: O_i^2 = U1/(4 cT) + m_i . u.
  const VehicleParams& v = params_.vehicle;
  const MixerInverse inv = mixer_inverse(v);
  const double a = inv.thrust_gain;
  const Eigen::Matrix<double, 4, 3>& M = inv.moments;
  const double lo2 = v.rotor_speed_min * v.rotor_speed_min, hi2 = v.rotor_speed_max * v.rotor_speed_max;
  Aqp_.setZero();
  int row = 0;
  for (int k = 0; k < N_; ++k) {
    const Vec3 u0 = u_ff.col(k) + w_prev;
    for (int i = 0; i < 4; ++i) {
      const double base = a * thrust + M.row(i).dot(u0);
      for (int j = 0; j <= k; ++j) {
        Aqp_.block<1, 3>(row, 3 * j) = M.row(i);
        Aqp_.block<1, 3>(row + 1, 3 * j) = -M.row(i);
      }
      bqp_(row) = hi2 - base;
      bqp_(row + 1) = base - lo2;
      row += 2;
    }
  }
  if (s_.du_max > 0.0)
    for (int j = 0; j < n; ++j) {
      Aqp_(row, j) = 1.0;
      bqp_(row++) = s_.du_max;
      Aqp_(row, j) = -1.0;
      bqp_(row++) = s_.du_max;
    }
  if (reach_ > 0.0) {
    const double d = reach_;
    for (int i = 0; i < 4; ++i) {
      const double O = rotor_speed(i);
      // Step 0, on the absolute squares, relaxed to contain dw_0 = 0 (hold the moments).
      const double base = a * thrust + M.row(i).dot(u_ff.col(0) + w_prev);
      const double up = std::pow(std::max(O + d - rotor_offset(i), v.rotor_speed_min), 2);
      const double dn = std::pow(std::max(O - d - rotor_offset(i), v.rotor_speed_min), 2);
      Aqp_.block<1, 3>(row, 0) = M.row(i);
      bqp_(row++) = std::max(up - base, 0.0);
      Aqp_.block<1, 3>(row, 0) = -M.row(i);
      bqp_(row++) = std::max(base - dn, 0.0);
      // Later steps, on the change of the squares: m_i . (du_ff_k + dw_k).
      const double grow = (O + d) * (O + d) - O * O, shrink = O * O - std::pow(std::max(O - d, 0.0), 2);
      for (int k = 1; k < N_; ++k) {
        const double ff = M.row(i).dot(u_ff.col(k) - u_ff.col(k - 1));
        Aqp_.block<1, 3>(row, 3 * k) = M.row(i);
        bqp_(row++) = std::max(grow - ff, 0.0);
        Aqp_.block<1, 3>(row, 3 * k) = -M.row(i);
        bqp_(row++) = std::max(shrink + ff, 0.0);
      }
    }
  }
}

QpInfo LpvMpc::solve() {
  condense();
  rotor_constraints();
  const auto t0 = std::chrono::steady_clock::now();
  const QpInfo info = qp_.solve(H_, f_, Aqp_, bqp_, dw_);
  qp_seconds_ = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (info.status == QpStatus::Optimal) w_prev += dw_.head<3>();
  return info;
}

}  // namespace quadjoule
