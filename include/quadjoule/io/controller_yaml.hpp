#pragma once
// Controller settings files (docs/tracker.md): a preset to start from plus any overrides.
//   preset: default | seed
//   Ts, outer_every, horizon, Q: [r, p, y], S: [...], R: [...], pole1: [x, y, z], pole2: [...],
//   accel_feedforward, preview, plan_feedforward, schedule_on_attitude, lag_compensation,
//   actuator_time_constant, du_max, qp_max_iterations, warm_start

#include <string>

#include "quadjoule/control/controller.hpp"

namespace quadjoule {

ControllerSettings load_controller(const std::string& path, const ControllerSettings& base);
ControllerSettings parse_controller(const std::string& yaml_text, const std::string& origin, const ControllerSettings& base);
/// YAML that load_controller reads back.
std::string controller_to_yaml(const ControllerSettings& s);

}  // namespace quadjoule
