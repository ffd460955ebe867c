#pragma once
// Private: what the planner reads off a solved mesh: the trajectory, each interval's error estimate, the
// energy by the mesh's quadrature, and the multipliers as densities in time for the next mesh's warm start.

#include <array>
#include <vector>

#include "collocation_nlp.hpp"
#include "quadjoule/model/params.hpp"
#include "quadjoule/plan/ocp_model.hpp"
#include "quadjoule/plan/trajectory.hpp"
#include "transcription.hpp"

namespace quadjoule::detail {

/// The solution `z` on `layout` as a trajectory (rotor accelerations bounded by `control_limit` rad/s^2).
Trajectory make_trajectory(const Params& params, const Layout& layout, const std::vector<double>& z, double control_limit,
                           const Vec3& wind);

/// Relative error of interval `iv` (GPOPS-II's estimate): the state polynomial against the integral of the
/// dynamics at N+1 LGR points, divided by 1 + the largest magnitude of each state in the interval.
double interval_error(const OcpModel& model, const IntervalLayout& iv, const Layout& layout,
                      const std::vector<double>& z, RuleCache& rules);

/// The energy [J] of `z` by the mesh's own quadrature of the model's running cost.
double mesh_energy(const OcpModel& model, const Layout& layout, const std::vector<double>& z);

/// The solved NLP's multipliers as densities in time, to start the next mesh's NLP (warm start). A
/// collocation point's defect and bound multipliers scale with its quadrature weight, (T h / 2) w_l, so
/// divided by it they are samples of continuous functions (the costate, the bound and path multipliers'
/// densities); the next mesh multiplies the interpolated density by its own weights.
class MultiplierDensity {
 public:
  MultiplierDensity(const Layout& layout, const std::vector<double>& z, const Multipliers& mult, int path_families);

  /// Starting multipliers for `layout` whose phase durations are `durations`.
  [[nodiscard]] Multipliers on(const Layout& layout, const std::vector<double>& durations) const;

 private:
  struct Sample {
    double t = 0.0;
    int phase = 0;
    std::array<double, kOcpVars> zl{}, zu{};
    std::array<double, kOcpStates> costate{};
    std::vector<double> path;
  };
  /// Linear interpolation in time between the samples of the same phase around t.
  [[nodiscard]] Sample at(double t, int phase) const;

  int families_ = 0;
  std::vector<Sample> samples_;
  std::vector<double> durations_zl_, durations_zu_;
  double total_time_lambda_ = 0.0;
};

}  // namespace quadjoule::detail
