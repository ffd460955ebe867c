// The C API's re-planner (include/quadjoule/capi/quadjoule_replan_c.h): InFlightPlanner behind a handle.
#include "quadjoule/capi/quadjoule_replan_c.h"

#include <exception>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>

#include "capi_impl.hpp"
#include "quadjoule/io/params_yaml.hpp"
#include "quadjoule/plan/plan_set.hpp"
#include "quadjoule/plan/trajectory_io.hpp"
#include "quadjoule/replan/replan.hpp"

using quadjoule::capi::set_error;

struct qj_replanner {
  quadjoule::FlightReplanner replanner;
};

extern "C" {

qj_replanner* qj_replanner_create(const char* plan_dir, const char* mission_yaml, const char* params_yaml, char* error,
                                  size_t error_size) {
  using namespace quadjoule;
  try {
    if (!plan_dir) throw std::invalid_argument("plan_dir is NULL");
    // As qj_controller_create: the plan's own parameters unless a file is given, which must equal them.
    const std::optional<Params> given = params_yaml ? std::optional<Params>(load_params(params_yaml)) : std::nullopt;
    PlanSet set = load_plan_set(plan_dir, given, params_yaml ? params_yaml : "params_yaml");
    auto plan = std::make_shared<const Trajectory>(std::move(set.trajectory));
    Mission mission = mission_yaml ? load_mission(mission_yaml) : FlightReplanner::mission_of(*plan);
    return new qj_replanner{FlightReplanner(set.params, std::move(plan), std::move(mission))};
  } catch (const std::exception& e) {
    set_error(error, error_size, e.what());
    return nullptr;
  }
}

int qj_replanner_request(qj_replanner* r, const qj_measurement* m, double tau, double tau_switch, const double wind[3],
                         char* error, size_t error_size) {
  using namespace quadjoule;
  if (!r || !m || !(tau_switch > tau)) {
    set_error(error, error_size, "qj_replanner_request: null pointer, or tau_switch not after tau");
    return QJ_REPLAN_ERROR;
  }
  try {
    const std::optional<Vec3> w = wind ? std::optional<Vec3>(Vec3(wind[0], wind[1], wind[2])) : std::nullopt;
    return r->replanner.request(capi::to_measurement(*m), tau, tau_switch, w) ? QJ_REPLAN_STARTED : QJ_REPLAN_BUSY;
  } catch (const std::exception& e) {
    set_error(error, error_size, e.what());
    return QJ_REPLAN_ERROR;
  }
}

int qj_replanner_poll(qj_replanner* r, double* solve_seconds, char* error, size_t error_size) {
  using namespace quadjoule;
  if (!r) return QJ_REPLAN_ERROR;
  std::string why;
  switch (r->replanner.poll(solve_seconds, &why)) {
    case FlightReplanner::Poll::Idle: return QJ_REPLAN_IDLE;
    case FlightReplanner::Poll::Solving: return QJ_REPLAN_SOLVING;
    case FlightReplanner::Poll::Ready: return QJ_REPLAN_READY;
    case FlightReplanner::Poll::Failed: set_error(error, error_size, why); return QJ_REPLAN_FAILED;
  }
  return QJ_REPLAN_ERROR;
}

int qj_replanner_switch(qj_replanner* r, qj_controller* c) {
  if (!r || !c || !r->replanner.switch_to(c->controller)) return -1;
  c->plan_duration = r->replanner.current().duration();
  return 0;
}

double qj_replanner_plan_duration(const qj_replanner* r) { return r ? r->replanner.current().duration() : 0.0; }

void qj_replanner_destroy(qj_replanner* r) { delete r; }

}  // extern "C"
