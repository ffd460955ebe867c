#pragma once
// Reading parameter overrides from YAML and printing the effective parameters.
//
// File format (every key optional; unknown keys are errors):
//   vehicle:  mass, Ix, Iy, Iz, Jtp, cT, cQ, arm_length, rotor_speed_min, rotor_speed_max, gravity
//   motor:    resistance, kv, friction_torque, viscous_damping, load_torque_coeff, shaft_inertia
//   actuator: model (lag | ideal), time_constant, accel_max
// Units as in model/params.hpp (SI, kv in rpm/V).

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "quadjoule/model/params.hpp"

namespace quadjoule {

/// Applies the overrides in `path` on top of `base`. Throws InputError naming file:line, key and value.
Params load_params(const std::string& path, const Params& base = Params{});
/// Same, from YAML text; `origin` names the text in messages.
Params parse_params(const std::string& yaml_text, const std::string& origin, const Params& base = Params{});
/// Checks physical consistency (positive mass and inertia, O_min < O_max, hover reachable ...).
/// Throws InputError with `origin` in the message.
void validate_params(const Params& p, const std::string& origin);

/// The effective parameters as YAML that `load_params` reads back, with derived values as comments.
std::string params_to_yaml(const Params& p);

/// The parameters as a JSON object with the sections and keys load_params reads (vehicle.mass, ...), every
/// number exact: what a plan records of the model it was solved on (docs/formats.md).
nlohmann::json params_to_json(const Params& p);
/// Reads such an object back (as YAML, which JSON is); an InputError names `origin`.
Params params_from_json(const nlohmann::json& j, const std::string& origin);
/// FNV-1a 64 of params_to_json(p) as 16 hex digits: the checksum a plan records beside its parameters.
std::string params_fnv1a64(const Params& p);
/// The dotted keys whose values differ between two params_to_json objects, each as
/// "KEY: A vs B" (`a`'s value first), in key order; empty when they agree.
std::vector<std::string> params_differences(const nlohmann::json& a, const nlohmann::json& b);

}  // namespace quadjoule
