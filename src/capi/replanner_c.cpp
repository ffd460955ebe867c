// The C API's re-planner (include/quadjoule/capi/quadjoule_replan_c.h): InFlightPlanner behind a handle.
#include "quadjoule/capi/quadjoule_replan_c.h"

#include <exception>
#include <memory>
#include <optional>
#include <string>

#include "capi_impl.hpp"
#include "quadjoule/io/params_yaml.hpp"
#include "quadjoule/plan/trajectory_io.hpp"
#include "quadjoule/replan/replan.hpp"

using quadjoule::capi::set_error;

struct qj_replanner {
  quadjoule::Params params;
  quadjoule::Mission mission;
  quadjoule::ControllerSettings settings;  ///< for the sample time and horizon of the new reference table
  std::shared_ptr<const quadjoule::Trajectory> current;
  quadjoule::InFlightPlanner planner;
  std::optional<quadjoule::ReplanOutcome> ready;
  quadjoule::ReplanSettings replan;
};

extern "C" {

qj_replanner* qj_replanner_create(const char* plan_dir, const char* mission_yaml, const char* params_yaml, char* error,
                                  size_t error_size) {
  using namespace quadjoule;
  try {
    if (!plan_dir) throw std::invalid_argument("plan_dir is NULL");
    const Params params = params_yaml ? load_params(params_yaml) : Params{};
    auto plan = std::make_shared<const Trajectory>(load_plan(plan_dir, params));
    Mission mission = mission_yaml ? load_mission(mission_yaml) : Mission{};
    if (!mission_yaml) {
      mission.start = plan->state(0.0).segment<3>(os::x);
      mission.goal = plan->state(plan->duration()).segment<3>(os::x);
    }
    auto* r = new qj_replanner{params, mission, default_preset(), std::move(plan), InFlightPlanner(params), std::nullopt, ReplanSettings{}};
    return r;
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
  if (r->planner.busy() || r->ready) return QJ_REPLAN_BUSY;
  try {
    const Vec3 w = wind ? Vec3(wind[0], wind[1], wind[2]) : r->current->wind();
    const double margin = r->mission.bounds.rotor_margin;
    const OcpState x = predicted_state(capi::to_measurement(*m), *r->current, tau, tau_switch, r->params, w,
                                       (1.0 + margin) * r->params.vehicle.rotor_speed_min,
                                       (1.0 - margin) * r->params.vehicle.rotor_speed_max);
    ReplanRequest req = make_replan_request(r->mission, r->current, tau_switch, tau_switch, x, w);
    if (!r->planner.start(std::move(req), r->replan.planner, r->settings.Ts, r->settings.horizon + 2)) return QJ_REPLAN_BUSY;
    return QJ_REPLAN_STARTED;
  } catch (const std::exception& e) {
    set_error(error, error_size, e.what());
    return QJ_REPLAN_ERROR;
  }
}

int qj_replanner_poll(qj_replanner* r, double* solve_seconds, char* error, size_t error_size) {
  using namespace quadjoule;
  if (!r) return QJ_REPLAN_ERROR;
  if (r->ready) return QJ_REPLAN_READY;
  if (!r->planner.busy()) return QJ_REPLAN_IDLE;
  std::optional<ReplanOutcome> out = r->planner.poll();
  if (!out) return QJ_REPLAN_SOLVING;
  if (solve_seconds) *solve_seconds = out->latency;
  if (!succeeded(out->plan.info.status) || !out->table) {
    set_error(error, error_size, std::string(to_string(out->plan.info.status)) + ": " + out->plan.info.message);
    return QJ_REPLAN_FAILED;
  }
  r->ready = std::move(out);
  return QJ_REPLAN_READY;
}

int qj_replanner_switch(qj_replanner* r, qj_controller* c) {
  using namespace quadjoule;
  if (!r || !c || !r->ready) return -1;
  if (std::abs(c->controller.settings().Ts - r->settings.Ts) > 1e-12) return -1;
  if (!c->controller.replace_reference(std::move(*r->ready->table))) return -1;
  r->current = std::make_shared<const Trajectory>(std::move(r->ready->plan.trajectory));
  c->plan_duration = r->current->duration();
  r->mission.waypoints = r->planner.request().mission.waypoints;
  r->ready.reset();
  return 0;
}

double qj_replanner_plan_duration(const qj_replanner* r) { return r ? r->current->duration() : 0.0; }

void qj_replanner_destroy(qj_replanner* r) { delete r; }

}  // extern "C"
