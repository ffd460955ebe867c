#include "quadjoule/capi/quadjoule_c.h"

#include <exception>
#include <memory>
#include <string>

#include "capi_impl.hpp"
#include "quadjoule/io/controller_yaml.hpp"
#include "quadjoule/io/params_yaml.hpp"
#include "quadjoule/plan/plan_set.hpp"
#include "quadjoule/plan/trajectory_io.hpp"
#include "quadjoule/sim/closed_loop.hpp"

using quadjoule::capi::set_error;

extern "C" {

qj_controller* qj_controller_create(const char* plan_dir, const char* controller_yaml, const char* params_yaml,
                                    char* error, size_t error_size) {
  using namespace quadjoule;
  try {
    if (!plan_dir) throw std::invalid_argument("plan_dir is NULL");
    // The plan's own parameters (the model it was solved on) unless a file is given, which must equal them.
    const std::optional<Params> given = params_yaml ? std::optional<Params>(load_params(params_yaml)) : std::nullopt;
    ControllerSettings s = default_preset();
    if (controller_yaml) s = load_controller(controller_yaml, s);
    const PlanSet set = load_plan_set(plan_dir, given, params_yaml ? params_yaml : "params_yaml");
    return new qj_controller{Controller(set.params, s, make_reference(set.trajectory, s.Ts, s.horizon + 2)), set.trajectory.duration()};
  } catch (const std::exception& e) {
    set_error(error, error_size, e.what());
    return nullptr;
  }
}

qj_status qj_controller_step(qj_controller* c, const qj_measurement* m, qj_command* out) {
  using namespace quadjoule;
  if (!c || !m || !out) return QJ_INVALID_ARGUMENT;
  const ControlOutput o = c->controller.step(capi::to_measurement(*m));
  for (int i = 0; i < 4; ++i) {
    out->rotor_speed_cmd[i] = o.rotor_speed_cmd(i);
    out->wrench[i] = o.wrench(i);
  }
  for (int i = 0; i < 3; ++i) out->attitude_ref[i] = o.attitude_ref(i);
  out->saturated = o.saturated ? 1 : 0;
  out->qp_iterations = o.qp.iterations;
  switch (o.status) {
    case ControlStatus::Ok: return QJ_OK;
    case ControlStatus::QpFallback: return QJ_QP_FALLBACK;
    case ControlStatus::BadMeasurement: return QJ_BAD_MEASUREMENT;
    case ControlStatus::NonFiniteCommand: return QJ_NONFINITE_COMMAND;
  }
  return QJ_BAD_MEASUREMENT;
}

void qj_controller_reset(qj_controller* c) {
  if (c) c->controller.reset();
}

double qj_controller_sample_time(const qj_controller* c) { return c ? c->controller.settings().Ts : 0.0; }

double qj_controller_plan_duration(const qj_controller* c) { return c ? c->plan_duration : 0.0; }

void qj_controller_destroy(qj_controller* c) { delete c; }

}  // extern "C"
