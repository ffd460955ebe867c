#pragma once
// Error-state Kalman filter: an inertial navigator driven by the IMU and corrected by delayed position and
// heading fixes (docs/estimation.md). It knows nothing of the vehicle's dynamics, so wind, drag and model
// mismatch cannot make it inconsistent; only the sensors' noise models enter.
//
// Nominal state: position p and velocity v (inertial, z up), attitude q (body -> inertial), accelerometer
// bias b_a, gyro bias b_g. Error state (15): dp, dv, dth (body-frame rotation, R_true = R Exp(dth)), db_a, db_g.
// Propagation over dt with the IMU's mean rate w and mean specific force f over the interval:
//   R+ = R Exp((w - b_g) dt),  a = R Exp((w - b_g) dt/2) (f - b_a) + [0 0 -g],  p+ = p + v dt + a dt^2/2,
//   v+ = v + a dt;   F = I + A dt with dp'/dv = I, dv'/dth = -R [f - b_a]x, dv'/db_a = -R,
//   dth'/dth = -[w - b_g]x (taken exactly, Exp(-(w - b_g) dt)), dth'/db_g = -I;
//   Qd = dt diag(sa^2 I, sg^2 I, sba^2 I, sbg^2 I) on (dv, dth, db_a, db_g), s* the noise densities.
// Fix z = [p; psi]: H = [I 0 0 0 0; 0 0 dpsi/dth 0 0], Joseph-form update, injection, then dth reset.
// A fix stamped d steps back is fused on the state of that time and the d steps are propagated again from
// the kept IMU data, which is exact (the filter keeps `history` steps; older fixes are refused).

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <vector>

namespace quadjoule {

using Vec3 = Eigen::Matrix<double, 3, 1>;
using Mat15 = Eigen::Matrix<double, 15, 15>;

/// Noise of a MEMS IMU. The defaults are datasheet figures of a current consumer part (ICM-42688 / BMI088
/// class) after a ground calibration; vibration is not included.
struct ImuNoise {
  double gyro_noise_density = 1.75e-4;   ///< rad/s/sqrt(Hz) (0.01 deg/s/sqrt(Hz))
  double gyro_bias_walk = 2e-5;          ///< rad/s^2/sqrt(Hz), bias random walk
  double gyro_bias_sigma = 1.75e-3;      ///< rad/s, residual turn-on bias (0.1 deg/s), 1 sigma
  double accel_noise_density = 2e-3;     ///< m/s^2/sqrt(Hz) (~200 ug/sqrt(Hz))
  double accel_bias_walk = 5e-4;         ///< m/s^3/sqrt(Hz)
  double accel_bias_sigma = 0.05;        ///< m/s^2, residual turn-on bias (~5 mg), 1 sigma
};

/// What the filter assumes. Its sensor figures should match the sensors it fuses.
struct EkfSettings {
  ImuNoise imu;
  double position_sigma = 0.02;          ///< m, per axis, of a position fix
  double yaw_sigma = 0.0175;             ///< rad, of a heading fix (1 deg)
  double initial_velocity_sigma = 0.05;  ///< m/s
  double initial_tilt_sigma = 0.0087;    ///< rad, roll and pitch (0.5 deg)
  int history = 16;                      ///< steps kept for delayed fixes; a fix older than this is refused
  double gate = 50.0;                    ///< NIS above this refuses a fix as an outlier (chi^2, 4 dof: p ~ 1e-9)
  int reset_after = 10;                  ///< after this many outliers in a row the filter trusts the fixes
                                         ///< again: position and heading reset to the fix, their covariance
                                         ///< and the velocity's inflated (a filter that refuses every fix
                                         ///< would dead-reckon away for good)
};

/// Nominal navigation state.
struct NavState {
  Vec3 position = Vec3::Zero();          ///< m, inertial
  Vec3 velocity = Vec3::Zero();          ///< m/s, inertial
  Eigen::Quaterniond attitude = Eigen::Quaterniond::Identity();  ///< body -> inertial
  Vec3 accel_bias = Vec3::Zero();        ///< m/s^2
  Vec3 gyro_bias = Vec3::Zero();         ///< rad/s
};

enum class ImuStatus : int { Ok = 0, NonFinite = -1 };  ///< NonFinite: refused, the last good sample was used
enum class FixStatus : int { Fused = 0, Outlier = 1, TooOld = 2, Reset = 3, NonFinite = -1 };

struct FixInfo {
  FixStatus status = FixStatus::Fused;
  double nis = 0.0;                      ///< normalized innovation squared y^T S^-1 y (4 dof)
  Eigen::Matrix<double, 4, 1> innovation = Eigen::Matrix<double, 4, 1>::Zero();  ///< m, m, m, rad
};

struct EkfCounters {
  long predictions = 0, imu_refused = 0, fixes_fused = 0, fixes_outlier = 0, fixes_too_old = 0, fixes_nonfinite = 0, resets = 0;
  double nis_sum = 0.0;                  ///< over fused fixes
};

/// ZYX Euler angles (phi, theta, psi) of a body -> inertial rotation.
Vec3 euler_of(const Eigen::Matrix3d& R);
/// Rotation of a rotation vector (Rodrigues), exact for small and large angles.
Eigen::Quaterniond exp_rotation(const Vec3& rotation_vector);

class Ekf {
 public:
  /// Allocates the history; nothing is allocated afterwards. `initial_covariance` defaults to the
  /// settings' initial sigmas when empty (all zero).
  Ekf(const EkfSettings& settings, const NavState& initial, double gravity, const Mat15& initial_covariance = Mat15::Zero());

  /// Advances by dt [s] with the IMU's mean body rate [rad/s] and specific force [m/s^2] over the interval.
  ImuStatus predict(const Vec3& gyro, const Vec3& accel, double dt);
  /// Fuses a position [m] and heading [rad] fix taken `steps_ago` predictions ago (0: now).
  FixInfo fuse_fix(const Vec3& position, double yaw, int steps_ago = 0);

  [[nodiscard]] const NavState& state() const { return x_; }
  [[nodiscard]] const Mat15& covariance() const { return P_; }
  [[nodiscard]] Vec3 euler() const { return euler_of(x_.attitude.toRotationMatrix()); }
  /// Body rate from a raw gyro sample, bias removed [rad/s].
  [[nodiscard]] Vec3 body_rate(const Vec3& gyro) const { return gyro - x_.gyro_bias; }
  [[nodiscard]] const EkfCounters& counters() const { return counters_; }
  [[nodiscard]] const EkfSettings& settings() const { return s_; }
  /// The 4 x 15 measurement Jacobian of a fix at the current state (exposed for the derivative test).
  [[nodiscard]] Eigen::Matrix<double, 4, 15> fix_jacobian() const;
  /// Initial covariance from the settings' sigmas (position, velocity, tilt, yaw, biases).
  static Mat15 initial_covariance(const EkfSettings& s);

 private:
  struct Step {
    NavState x;                          ///< state before the prediction
    Mat15 P;                             ///< covariance before the prediction
    Vec3 gyro, accel;
    double dt = 0.0;
  };
  void propagate(const Vec3& gyro, const Vec3& accel, double dt);
  FixInfo update(const Vec3& position, double yaw);
  void reset_to(const Vec3& position, double yaw);

  EkfSettings s_;
  double gravity_;
  NavState x_;
  Mat15 P_;
  std::vector<Step> history_;            ///< ring buffer
  int head_ = 0, filled_ = 0;            ///< next slot, kept steps
  Vec3 last_gyro_ = Vec3::Zero(), last_accel_ = Vec3::Zero();
  int outliers_in_a_row_ = 0;
  EkfCounters counters_;
};

}  // namespace quadjoule
