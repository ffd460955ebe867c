// The error-state Kalman filter on a synthetic flight whose truth and IMU data are known in closed form:
// a horizontal circle flown with the nose along the path, so the body rate and the body-frame specific
// force are constant. Checks the fix Jacobian against finite differences, delayed fusion against fusing at
// the right time, convergence from large initial errors, consistency (NIS and NEES against their chi^2
// bounds over many seeds), and the refusal of non-finite data and outliers.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <numbers>
#include <random>

#include "quadjoule/estimate/ekf.hpp"

namespace quadjoule {
namespace {

constexpr double kG = 9.81;

/// Circle of radius r at angular rate w, heading along the path (yaw = w t + pi/2), level attitude.
struct Circle {
  double r = 2.0, w = 0.8, z = 1.0;
  [[nodiscard]] Vec3 position(double t) const { return Vec3(r * std::cos(w * t), r * std::sin(w * t), z); }
  [[nodiscard]] Vec3 velocity(double t) const { return Vec3(-r * w * std::sin(w * t), r * w * std::cos(w * t), 0.0); }
  [[nodiscard]] double yaw(double t) const { return w * t + 0.5 * std::numbers::pi; }
  [[nodiscard]] Eigen::Quaterniond attitude(double t) const {
    return Eigen::Quaterniond(Eigen::AngleAxisd(yaw(t), Vec3::UnitZ()));
  }
  [[nodiscard]] Vec3 gyro() const { return Vec3(0.0, 0.0, w); }
  /// Centripetal acceleration points to the centre, which is the body's +y (left) with this heading.
  [[nodiscard]] Vec3 specific_force() const { return Vec3(0.0, r * w * w, kG); }
};

/// A flight of `steps` steps with noisy sensors matched to the filter. Returns the mean NIS and NEES.
struct Flight {
  double nis_mean = 0.0, nees_mean = 0.0;
  double position_error = 0.0, velocity_error = 0.0, attitude_error = 0.0;  ///< at the end
  Vec3 accel_bias_error = Vec3::Zero(), gyro_bias_error = Vec3::Zero();
  Vec3 accel_bias_sigma = Vec3::Zero(), gyro_bias_sigma = Vec3::Zero();  ///< the filter's, at the end
  long fixes = 0;
};

/// `es` describes the sensors; the filter uses `filter_settings` (the same unless a test says otherwise).
Flight fly(unsigned seed, int steps, const EkfSettings& es, const Mat15& P0, const EkfSettings* filter_settings = nullptr,
           int delay = 2) {
  const Circle c;
  const double dt = 0.01;
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> n01;
  const auto g3 = [&] { return Vec3(n01(rng), n01(rng), n01(rng)); };
  Vec3 ba = es.imu.accel_bias_sigma * g3(), bg = es.imu.gyro_bias_sigma * g3();
  NavState x0;
  Eigen::Matrix<double, 15, 1> e;
  const Eigen::Matrix<double, 15, 15> L = P0.llt().matrixL();
  for (int i = 0; i < 15; ++i) e(i) = n01(rng);
  e = L * e;
  x0.position = c.position(0) - e.segment<3>(0);
  x0.velocity = c.velocity(0) - e.segment<3>(3);
  x0.attitude = c.attitude(0) * exp_rotation(-e.segment<3>(6));
  Ekf f(filter_settings ? *filter_settings : es, x0, kG, P0);
  struct Fix {
    int stamp;
    Vec3 p;
    double yaw;
  };
  std::vector<Fix> pending;
  Flight out;
  double nees_sum = 0.0;
  for (int k = 1; k <= steps; ++k) {
    const Vec3 gyro = c.gyro() + bg + es.imu.gyro_noise_density / std::sqrt(dt) * g3();
    const Vec3 accel = c.specific_force() + ba + es.imu.accel_noise_density / std::sqrt(dt) * g3();
    f.predict(gyro, accel, dt);
    bg += es.imu.gyro_bias_walk * std::sqrt(dt) * g3();
    ba += es.imu.accel_bias_walk * std::sqrt(dt) * g3();
    const double t = k * dt;
    if (k % 2 == 0) pending.push_back({k, c.position(t) + es.position_sigma * g3(), c.yaw(t) + es.yaw_sigma * n01(rng)});
    while (!pending.empty() && pending.front().stamp + delay <= k) {
      const FixInfo info = f.fuse_fix(pending.front().p, pending.front().yaw, k - pending.front().stamp);
      if (!filter_settings) EXPECT_EQ(info.status, FixStatus::Fused);
      pending.erase(pending.begin());
    }
    // NEES over position, velocity and attitude (9 dof).
    Eigen::Matrix<double, 9, 1> err;
    err << c.position(t) - f.state().position, c.velocity(t) - f.state().velocity,
        [&] {
          const Eigen::AngleAxisd d(f.state().attitude.conjugate() * c.attitude(t));
          return Vec3(d.angle() * d.axis());
        }();
    nees_sum += err.dot(f.covariance().topLeftCorner<9, 9>().llt().solve(err));
    if (k == steps) {
      out.position_error = err.head<3>().norm();
      out.velocity_error = err.segment<3>(3).norm();
      out.attitude_error = err.tail<3>().norm();
      out.accel_bias_error = ba - f.state().accel_bias;
      out.gyro_bias_error = bg - f.state().gyro_bias;
      out.accel_bias_sigma = f.covariance().diagonal().segment<3>(9).cwiseSqrt();
      out.gyro_bias_sigma = f.covariance().diagonal().segment<3>(12).cwiseSqrt();
    }
  }
  out.fixes = f.counters().fixes_fused;
  out.nis_mean = f.counters().nis_sum / static_cast<double>(out.fixes);
  out.nees_mean = nees_sum / steps;
  return out;
}

TEST(Ekf, RotationExpMatchesAngleAxis) {
  for (const Vec3& v : {Vec3(1e-9, -2e-9, 3e-9), Vec3(0.01, -0.02, 0.03), Vec3(1.0, 2.0, -0.5)}) {
    const Eigen::Quaterniond q(Eigen::AngleAxisd(v.norm(), v.normalized()));
    EXPECT_LT(exp_rotation(v).angularDistance(q), 1e-14) << v.transpose();
  }
}

TEST(Ekf, FixJacobianMatchesFiniteDifferences) {
  NavState x;
  x.attitude = Eigen::Quaterniond(Eigen::AngleAxisd(0.7, Vec3::UnitZ()) * Eigen::AngleAxisd(0.4, Vec3::UnitY()) *
                                  Eigen::AngleAxisd(-0.3, Vec3::UnitX()));
  const Ekf f(EkfSettings{}, x, kG);
  const Eigen::Matrix<double, 4, 15> H = f.fix_jacobian();
  const double h = 1e-7;
  for (int j = 0; j < 3; ++j) {
    const Vec3 d = h * Vec3::Unit(j);
    const double yp = euler_of((x.attitude * exp_rotation(d)).toRotationMatrix())(2);
    const double ym = euler_of((x.attitude * exp_rotation(-d)).toRotationMatrix())(2);
    EXPECT_NEAR(H(3, 6 + j), (yp - ym) / (2 * h), 1e-7) << j;
  }
  EXPECT_TRUE((H.block<3, 3>(0, 0).isIdentity()));
}

TEST(Ekf, DelayedFixEqualsFixFusedOnTime) {
  // Filter a fuses a fix stamped 3 steps back; filter b fuses it at its time and then predicts: the same.
  NavState x;
  x.position = Vec3(1, 2, 3);
  Ekf a(EkfSettings{}, x, kG), b(EkfSettings{}, x, kG);
  const Vec3 gyro(0.1, -0.2, 0.3), accel(0.2, 0.1, 9.9);
  for (int i = 0; i < 5; ++i) {
    a.predict(gyro, accel, 0.01);
    b.predict(gyro, accel, 0.01);
  }
  EXPECT_EQ(b.fuse_fix(Vec3(1.01, 2.0, 2.98), 0.02, 0).status, FixStatus::Fused);
  for (int i = 0; i < 3; ++i) {
    a.predict(gyro * (1 + i), accel, 0.01);
    b.predict(gyro * (1 + i), accel, 0.01);
  }
  EXPECT_EQ(a.fuse_fix(Vec3(1.01, 2.0, 2.98), 0.02, 3).status, FixStatus::Fused);
  EXPECT_LT((a.state().position - b.state().position).norm(), 1e-12);
  EXPECT_LT((a.state().velocity - b.state().velocity).norm(), 1e-12);
  EXPECT_LT(a.state().attitude.angularDistance(b.state().attitude), 1e-12);
  EXPECT_LT((a.covariance() - b.covariance()).norm(), 1e-12);
  // Older than the history: refused, nothing changed.
  const NavState before = a.state();
  EXPECT_EQ(a.fuse_fix(Vec3::Zero(), 0.0, 1000).status, FixStatus::TooOld);
  EXPECT_EQ(a.state().position, before.position);
}

TEST(Ekf, RefusesNonFiniteDataAndOutliers) {
  Ekf f(EkfSettings{}, NavState{}, kG);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(f.predict(Vec3(nan, 0, 0), Vec3(0, 0, kG), 0.01), ImuStatus::NonFinite);
  EXPECT_EQ(f.predict(Vec3::Zero(), Vec3(0, 0, std::numeric_limits<double>::infinity()), 0.01), ImuStatus::NonFinite);
  EXPECT_TRUE(f.state().position.allFinite() && f.covariance().allFinite());
  EXPECT_EQ(f.counters().imu_refused, 2);
  EXPECT_EQ(f.fuse_fix(Vec3(nan, 0, 0), 0.0).status, FixStatus::NonFinite);
  EXPECT_EQ(f.fuse_fix(Vec3::Zero(), nan).status, FixStatus::NonFinite);
  const FixInfo far = f.fuse_fix(Vec3(10, 0, 0), 0.0);
  EXPECT_EQ(far.status, FixStatus::Outlier);
  EXPECT_GT(far.nis, EkfSettings{}.gate);
  EXPECT_TRUE((f.state().position.isZero(1e-3)));
  EXPECT_EQ(f.fuse_fix(Vec3(0.01, 0, 0), 0.0).status, FixStatus::Fused);
}

TEST(Ekf, TrustsTheFixesAgainAfterTooManyOutliers) {
  // The vehicle really is 10 m away (say the filter was started at the wrong place): the first fixes are
  // refused as outliers, then the filter resets to them and fuses the ones that follow.
  EkfSettings es;
  Ekf f(es, NavState{}, kG);
  const Vec3 there(10.0, 0.0, 0.0);
  for (int i = 1; i < es.reset_after; ++i) {
    f.predict(Vec3::Zero(), Vec3(0, 0, kG), 0.01);
    EXPECT_EQ(f.fuse_fix(there, 0.0).status, FixStatus::Outlier) << i;
  }
  f.predict(Vec3::Zero(), Vec3(0, 0, kG), 0.01);
  EXPECT_EQ(f.fuse_fix(there, 0.0).status, FixStatus::Reset);
  EXPECT_LT((f.state().position - there).norm(), 1e-9);
  for (int i = 0; i < 5; ++i) {
    f.predict(Vec3::Zero(), Vec3(0, 0, kG), 0.01);
    EXPECT_EQ(f.fuse_fix(there + Vec3(0.01, 0, 0), 0.0).status, FixStatus::Fused) << i;
  }
  EXPECT_EQ(f.counters().resets, 1);
  EXPECT_EQ(f.counters().fixes_outlier, es.reset_after - 1);
}

TEST(Ekf, ConvergesFromLargeInitialErrors) {
  // Initial errors at 10x the nominal sigmas (20 cm, 0.5 m/s, 5 deg tilt, 10 deg yaw) with a covariance
  // that says so. After 30 s on the circle position, velocity and attitude are at the noise level.
  EkfSettings es;
  Mat15 P0 = Ekf::initial_covariance(es);
  P0.topLeftCorner<9, 9>() *= 100.0;
  for (unsigned seed = 1; seed <= 5; ++seed) {
    const Flight fl = fly(seed, 3000, es, P0);
    EXPECT_LT(fl.position_error, 0.03) << seed;
    EXPECT_LT(fl.velocity_error, 0.05) << seed;
    EXPECT_LT(fl.attitude_error, 0.0087) << seed;
    // The vertical biases are well observed; the horizontal ones only weakly on this flight, so they are
    // held to the filter's own sigma, which must have shrunk below the turn-on sigma.
    EXPECT_LT(fl.accel_bias_sigma(2), 0.1 * es.imu.accel_bias_sigma) << seed;
    EXPECT_LT(fl.gyro_bias_sigma(2), 0.1 * es.imu.gyro_bias_sigma) << seed;
    for (int i = 0; i < 3; ++i) {
      EXPECT_LT(fl.accel_bias_sigma(i), es.imu.accel_bias_sigma) << seed;
      EXPECT_LT(fl.gyro_bias_sigma(i), es.imu.gyro_bias_sigma) << seed;
      EXPECT_LT(std::abs(fl.accel_bias_error(i)), 3.5 * fl.accel_bias_sigma(i)) << seed << " axis " << i;
      EXPECT_LT(std::abs(fl.gyro_bias_error(i)), 3.5 * fl.gyro_bias_sigma(i)) << seed << " axis " << i;
    }
  }
}

TEST(Ekf, InnovationsAndErrorsAreConsistent) {
  // Over 20 seeds of 20 s each (about 20 000 fixes), the mean NIS must lie in the two-sided 99 % interval
  // of chi^2(4 n)/n, and the mean NEES near 9 (its samples are correlated in time, so the band is wider).
  EkfSettings es;
  const Mat15 P0 = Ekf::initial_covariance(es);
  double nis = 0.0, nees = 0.0;
  long n = 0;
  const int seeds = 20;
  for (unsigned seed = 100; seed < 100 + seeds; ++seed) {
    const Flight fl = fly(seed, 2000, es, P0);
    nis += fl.nis_mean * static_cast<double>(fl.fixes);
    n += fl.fixes;
    nees += fl.nees_mean / seeds;
  }
  nis /= static_cast<double>(n);
  const double band = 2.576 * std::sqrt(8.0 / static_cast<double>(n));
  EXPECT_NEAR(nis, 4.0, band) << "fixes " << n;
  EXPECT_GT(nees, 9.0 * 0.8);
  EXPECT_LT(nees, 9.0 * 1.2);
}

TEST(Ekf, InconsistentFilterIsDetected) {
  // The same statistic flags a filter that believes its fixes are 3x better than they are.
  const EkfSettings es;
  EkfSettings wrong = es;
  wrong.position_sigma /= 3.0;
  const Mat15 P0 = Ekf::initial_covariance(es);
  double nis = 0.0;
  long n = 0;
  for (unsigned seed = 100; seed < 105; ++seed) {
    const Flight fl = fly(seed, 2000, es, P0, &wrong);
    nis += fl.nis_mean * static_cast<double>(fl.fixes);
    n += fl.fixes;
  }
  EXPECT_GT(nis / static_cast<double>(n), 4.0 + 20.0 * std::sqrt(8.0 / static_cast<double>(n)));
}

}  // namespace
}  // namespace quadjoule
