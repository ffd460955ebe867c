#pragma once
// A planned trajectory that can be sampled at any time: inside each mesh interval the state is the
// collocation polynomial (barycentric Lagrange interpolation through the interval's support points) and
// the control the polynomial through its collocation points. Accelerations and jerks come from the model
// evaluated on the interpolated state, not from differentiating the polynomial.

#include <Eigen/Core>
#include <vector>

#include "quadjoule/model/plant.hpp"
#include "quadjoule/plan/ocp_model.hpp"

namespace quadjoule {

using OcpState = Eigen::Matrix<double, kOcpStates, 1>;
using OcpControl = Eigen::Matrix<double, kOcpControls, 1>;

struct TrajectorySample {
  double t = 0.0;        ///< s
  OcpState state;        ///< planner state layout (os::)
  OcpControl control;    ///< rotor accelerations [rad/s^2]
  Vec3 acceleration;     ///< inertial [m/s^2]
  Vec3 jerk;             ///< inertial [m/s^3]
  Vec4 wrench;           ///< U1 [N], U2..U4 [N m]
  double power = 0.0;    ///< W
};

/// One mesh interval on the time axis.
struct TrajectoryInterval {
  double t0 = 0.0, t1 = 0.0;              ///< s
  Eigen::VectorXd state_tau, state_bary;  ///< support points on [-1, 1] and their barycentric weights
  Eigen::MatrixXd states;                 ///< (N + 1) x 16
  Eigen::VectorXd control_tau, control_bary;
  Eigen::MatrixXd controls;               ///< N x 4
};

/// What every planner's output offers a flight: its duration, a sample at any time (state, control,
/// acceleration, wrench, power) and the steady wind it was made in. After the end a reference holds the
/// final hover. The LGR planner's Trajectory is one; a baseline (minimum snap, a trapezoid) is another.
class ReferenceTrajectory {
 public:
  virtual ~ReferenceTrajectory() = default;
  [[nodiscard]] virtual double duration() const = 0;
  [[nodiscard]] virtual TrajectorySample sample(double t) const = 0;
  [[nodiscard]] virtual OcpState state(double t) const { return sample(t).state; }
  /// The steady wind the reference was made in [m/s].
  [[nodiscard]] virtual Vec3 wind() const = 0;

 protected:
  ReferenceTrajectory() = default;
  ReferenceTrajectory(const ReferenceTrajectory&) = default;
  ReferenceTrajectory& operator=(const ReferenceTrajectory&) = default;
  ReferenceTrajectory(ReferenceTrajectory&&) = default;
  ReferenceTrajectory& operator=(ReferenceTrajectory&&) = default;
};

/// The LGR planner's trajectory: the collocation polynomials of every mesh interval.
class Trajectory : public ReferenceTrajectory {
 public:
  Trajectory() = default;
  /// `control_limit` [rad/s^2]: the interpolated control is clipped to +-limit (the plan's bound), since
  /// the polynomial through the collocation values may overshoot a bound it rides between the points.
  /// `wind` [m/s]: the steady wind the plan was made in (its drag acts in that air).
  Trajectory(const Params& params, std::vector<TrajectoryInterval> intervals, double control_limit = 1e300,
             const Vec3& wind = Vec3::Zero());

  [[nodiscard]] double duration() const override { return intervals_.empty() ? 0.0 : intervals_.back().t1; }
  [[nodiscard]] bool empty() const { return intervals_.empty(); }
  /// Samples at time t, clamped to [0, duration]; after the end the vehicle holds the final hover.
  [[nodiscard]] TrajectorySample sample(double t) const override;
  [[nodiscard]] OcpState state(double t) const override;
  [[nodiscard]] OcpControl control(double t) const;
  [[nodiscard]] const std::vector<TrajectoryInterval>& intervals() const { return intervals_; }
  [[nodiscard]] const OcpModel& model() const { return model_; }
  [[nodiscard]] double control_limit() const { return control_limit_; }
  /// The steady wind the plan was made in [m/s] (zero unless the mission stated one).
  [[nodiscard]] Vec3 wind() const override { return model_.wind; }

 private:
  [[nodiscard]] std::size_t find(double t) const;
  OcpModel model_{Params{}};
  double control_limit_ = 1e300;
  std::vector<TrajectoryInterval> intervals_;
};

}  // namespace quadjoule
