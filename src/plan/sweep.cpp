// Energy against a fixed final time: the mission planned once per final time (planner.hpp).
#include <fmt/format.h>

#include <algorithm>
#include <cmath>

#include "quadjoule/io/error.hpp"
#include "quadjoule/plan/planner.hpp"

namespace quadjoule {

std::vector<SweepPoint> sweep_final_time(const Params& params, const Mission& mission, const PlannerSettings& settings,
                                         double tf_from, double tf_to, int count) {
  if (count < 1 || !(tf_from > 0.0) || !(tf_to >= tf_from))
    throw InputError(fmt::format("sweep: need 0 < A <= B and N >= 1 (got {}:{}:{})", tf_from, tf_to, count));
  std::vector<double> tfs;
  for (int i = 0; i < count; ++i) tfs.push_back(count == 1 ? tf_from : tf_from + (tf_to - tf_from) * i / (count - 1));
  return sweep_final_times(params, mission, settings, tfs);
}

std::vector<SweepPoint> sweep_final_times(const Params& params, const Mission& mission, const PlannerSettings& settings,
                                          const std::vector<double>& final_times) {
  std::vector<SweepPoint> out;
  for (const double tf : final_times) {
    if (!(tf > 0.0 && std::isfinite(tf))) throw InputError(fmt::format("sweep: final time {} s is not positive", tf));
    Mission m = mission;
    m.final_time = tf;
    // The bounds on the final time widened to hold tf, so that a very short or long tf is a planner
    // status, not a bad mission (a tf_max of 0, "from the route", already makes room for final_time).
    m.tf_min = std::min(m.tf_min, 0.5 * tf);
    if (m.tf_max > 0.0) m.tf_max = std::max(m.tf_max, tf);
    const PlanResult r = plan_mission(params, m, settings);
    out.push_back({tf, r.info.status, succeeded(r.info.status) ? r.info.energy : std::nan(""), r.info.mesh_error, r.info.nodes,
                   r.info.message});
  }
  return out;
}

}  // namespace quadjoule
