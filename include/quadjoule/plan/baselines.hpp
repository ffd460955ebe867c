#pragma once
// The trajectories people fly today, behind the same ReferenceTrajectory the tracker flies (docs/compare.md):
//   - minimum snap (Mellinger and Kumar 2011): per axis a degree-7 polynomial per leg through the route,
//     rest (zero velocity, acceleration, jerk) at both ends, position and derivatives 1..4 continuous at the
//     waypoints, minimising sum_k int (d^4 p / dt^4)^2 dt; one equality-constrained QP per axis, solved
//     through its KKT system in each leg's normalised time s = (t - t_k) / T_k;
//   - a trapezoidal-speed path: along each leg a straight line, accelerate, cruise, brake, stop at each
//     waypoint.
// Both hold the yaw. The full 16-state reference follows from differential flatness (FlatTrajectory): the
// thrust vector m (a + g e_z) - F_aero(v - w) gives the thrust and, with the yaw, roll and pitch; their rates
// and the body's angular acceleration give the moments (body-rate equations of docs/model.md, rigid-body plant, solved for
// U2..U4); the mixer inverse gives the rotor speeds and their time derivative the rotor accelerations.
// Derivatives of the attitude are taken by central differences of the exact polynomial of the leg (its
// polynomial continued past the leg's ends), so a derivative jump at a knot is not smeared.

#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "quadjoule/model/params.hpp"
#include "quadjoule/plan/mission.hpp"
#include "quadjoule/plan/trajectory.hpp"

namespace quadjoule {

/// Piecewise polynomial position: leg k spans [knots[k], knots[k+1]] and is sum_i c_ik s^i in normalised
/// time s in [0, 1] (one column of `coefficients[k]` per axis).
struct PolynomialPath {
  std::vector<double> knots;                  ///< s, knots.front() == 0
  std::vector<Eigen::Matrix<double, Eigen::Dynamic, 3>> coefficients;  ///< per leg, (degree + 1) x 3
  double yaw = 0.0;                           ///< held yaw [rad]

  [[nodiscard]] double duration() const { return knots.empty() ? 0.0 : knots.back(); }
  [[nodiscard]] int legs() const { return static_cast<int>(coefficients.size()); }
  /// The leg containing t (clamped to the path).
  [[nodiscard]] int leg_of(double t) const;
  /// d^order p / dt^order [m/s^order] at t, from the polynomial of `leg` (continued past its ends).
  [[nodiscard]] Vec3 derivative(int leg, double t, int order) const;
  /// The same path at another duration: every leg's time stretched by duration / this->duration().
  [[nodiscard]] PolynomialPath rescaled(double duration) const;
};

/// Leg durations proportional to the leg lengths at `mean_speed` [m/s], each at least `min_leg_time` [s].
std::vector<double> allocate_leg_times(const std::vector<Vec3>& route, double mean_speed, double min_leg_time = 1.0);

/// Minimum snap through `route` (at least 2 points) with the given leg durations [s]; yaw held at `yaw`.
/// Throws InputError for fewer than 2 points, a non-positive duration or a duration per leg missing.
PolynomialPath minimum_snap(const std::vector<Vec3>& route, const std::vector<double>& leg_times, double yaw = 0.0);

/// Straight legs through `route`, each flown rest to rest with a trapezoidal speed: accelerate at
/// `acceleration` [m/s^2] to `cruise_speed` [m/s], cruise, brake (a triangle where a leg is too short).
PolynomialPath trapezoid_path(const std::vector<Vec3>& route, double cruise_speed, double acceleration, double yaw = 0.0);

/// A polynomial path flown by the full vehicle state, from differential flatness (see the top of this file).
/// After its end it holds the final hover.
class FlatTrajectory : public ReferenceTrajectory {
 public:
  FlatTrajectory(const Params& params, PolynomialPath path, const Vec3& wind = Vec3::Zero());
  [[nodiscard]] double duration() const override { return path_.duration(); }
  [[nodiscard]] TrajectorySample sample(double t) const override;
  [[nodiscard]] Vec3 wind() const override { return wind_; }
  [[nodiscard]] const PolynomialPath& path() const { return path_; }

 private:
  struct Attitude {
    Vec3 euler;     ///< phi, theta, psi [rad]
    double thrust;  ///< U1 [N]
  };
  /// Attitude and thrust that give acceleration `a` at velocity `v` (in the steady wind) with the held yaw.
  [[nodiscard]] Attitude thrust_attitude(const Vec3& v, const Vec3& a) const;
  [[nodiscard]] Attitude attitude(int leg, double t) const;
  [[nodiscard]] Vec3 body_rates(int leg, double t) const;
  /// States without the rotor accelerations (rotor speeds from the wrench).
  [[nodiscard]] OcpState flat_state(int leg, double t, Vec4* wrench) const;

  Params params_;
  RigidBodyConstants body_;
  EnergyCoefficients energy_;
  PolynomialPath path_;
  Vec3 wind_;
  double step_;  ///< s, the central-difference step
};

/// Angle of the body z axis from the vertical [deg] for the state's roll and pitch.
double tilt_deg(const OcpState& x);

/// What a reference asks of the vehicle, sampled every `dt` over [0, duration] (docs/compare.md).
struct ReferenceStats {
  double duration = 0.0;           ///< s
  double energy = 0.0;             ///< J, the electrical energy of the reference's rotor speeds and accelerations
  double peak_tilt_deg = 0.0;      ///< largest angle of the body z axis from vertical [deg]
  double peak_speed = 0.0;         ///< m/s, inertial
  double peak_rotor_speed = 0.0;   ///< rad/s
  double min_rotor_speed = 0.0;    ///< rad/s
  double peak_rotor_accel = 0.0;   ///< |alpha| [rad/s^2]; a step in rotor speed counts as step / dt
  double rotor_violation_time = 0.0;  ///< s with a rotor outside [O_min, O_max] or |alpha| > alpha_max
  /// First broken mission constraint (floor, geofence, obstacle), with where and by how much; empty: none.
  std::string path_violation;
  [[nodiscard]] bool within_rotor_limits() const { return rotor_violation_time == 0.0; }
};
/// `path_tolerance` [m]: intrusions up to this deep are not reported (the least-energy plan meets its path
/// constraints at the collocation points and may cut an obstacle's edge between them by a few centimetres,
/// docs/mission.md).
ReferenceStats reference_stats(const ReferenceTrajectory& reference, const Params& params, const Mission& mission,
                               double dt = 2e-3, double path_tolerance = 0.05);

}  // namespace quadjoule
