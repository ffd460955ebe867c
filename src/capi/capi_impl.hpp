#pragma once
// Private: the C API's handles, shared by its translation units (the re-planner switches a controller).
#include "quadjoule/capi/quadjoule_c.h"
#include "quadjoule/control/controller.hpp"

#include <cstring>
#include <string>

struct qj_controller {
  quadjoule::Controller controller;
  double plan_duration;
};

namespace quadjoule::capi {

inline void set_error(char* error, size_t size, const std::string& what) {
  if (!error || size == 0) return;
  std::strncpy(error, what.c_str(), size - 1);
  error[size - 1] = '\0';
}

inline Measurement to_measurement(const qj_measurement& m) {
  Measurement meas;
  for (int i = 0; i < 3; ++i) {
    meas.position(i) = m.position[i];
    meas.velocity(i) = m.velocity[i];
    meas.euler(i) = m.euler[i];
    meas.body_rate(i) = m.body_rate[i];
  }
  for (int i = 0; i < 4; ++i) meas.rotor_speed(i) = m.rotor_speed[i];
  return meas;
}

}  // namespace quadjoule::capi
