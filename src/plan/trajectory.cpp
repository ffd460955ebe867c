#include "quadjoule/plan/trajectory.hpp"

#include <unsupported/Eigen/AutoDiff>

#include <algorithm>

#include "quadjoule/model/mixer.hpp"
#include "quadjoule/plan/lgr.hpp"

namespace quadjoule {

Trajectory::Trajectory(const Params& params, std::vector<TrajectoryInterval> intervals, double control_limit,
                       const Vec3& wind)
    : model_(params, wind), control_limit_(control_limit), intervals_(std::move(intervals)) {}

std::size_t Trajectory::find(double t) const {
  const auto it = std::upper_bound(intervals_.begin(), intervals_.end(), t,
                                   [](double time, const TrajectoryInterval& iv) { return time < iv.t1; });
  if (it == intervals_.end()) return intervals_.size() - 1;
  return static_cast<std::size_t>(it - intervals_.begin());
}

OcpState Trajectory::state(double t) const {
  const TrajectoryInterval& iv = intervals_[find(t)];
  const double tc = std::clamp(t, iv.t0, iv.t1);
  const double tau = 2.0 * (tc - iv.t0) / (iv.t1 - iv.t0) - 1.0;
  return (lagrange_row(iv.state_tau, iv.state_bary, tau) * iv.states).transpose();
}

OcpControl Trajectory::control(double t) const {
  if (t >= duration()) return OcpControl::Zero();  // hover after the end
  const TrajectoryInterval& iv = intervals_[find(t)];
  const double tc = std::clamp(t, iv.t0, iv.t1);
  const double tau = 2.0 * (tc - iv.t0) / (iv.t1 - iv.t0) - 1.0;
  const OcpControl u = (lagrange_row(iv.control_tau, iv.control_bary, tau) * iv.controls).transpose();
  return u.cwiseMax(-control_limit_).cwiseMin(control_limit_);
}

TrajectorySample Trajectory::sample(double t) const {
  using AD = Eigen::AutoDiffScalar<Eigen::Matrix<double, 1, 1>>;
  TrajectorySample s;
  s.t = t;
  s.state = state(std::min(t, duration()));
  s.control = control(t);
  // Acceleration and jerk: a = f_v(X), jerk = d/dt f_v(X(t)) = (df_v/dX) X'(t) with X' = f(X, U), one
  // forward-mode directional derivative along the model's own rate.
  std::array<double, kOcpStates> xdot{};
  model_.dynamics(s.state.data(), s.control.data(), xdot.data());
  std::array<AD, kOcpStates> xa, fa;
  std::array<AD, kOcpControls> ua;
  for (int i = 0; i < kOcpStates; ++i) xa[i] = AD(s.state(i), Eigen::Matrix<double, 1, 1>(xdot[i]));
  for (int i = 0; i < kOcpControls; ++i) ua[i] = AD(s.control(i), Eigen::Matrix<double, 1, 1>(0.0));
  model_.dynamics(xa.data(), ua.data(), fa.data());
  for (int i = 0; i < 3; ++i) {
    s.acceleration(i) = fa[os::vx + i].value();
    s.jerk(i) = fa[os::vx + i].derivatives()(0);
  }
  s.wrench = mix(model_.vehicle, s.state.segment<4>(os::O1).cwiseAbs2());
  s.power = model_.running_cost(s.state.data(), s.control.data());
  return s;
}

}  // namespace quadjoule
