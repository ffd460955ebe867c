#pragma once
// Open-loop flight of the plant: hover, or a rotor-speed command profile read from a table.

#include <string>
#include <vector>

#include "quadjoule/io/output.hpp"
#include "quadjoule/model/plant.hpp"

namespace quadjoule {

/// Rotor-speed commands against time, linearly interpolated, held after the last sample.
struct RotorProfile {
  std::vector<double> t;     ///< s, strictly increasing
  std::vector<Vec4> speed;   ///< rad/s
  [[nodiscard]] Vec4 at(double time) const;
  /// From a table with columns t_s (or t) and O1..O4 (or O1_radps..O4_radps). Throws InputError.
  static RotorProfile from_table(const Table& table, const std::string& origin);
};

struct OpenLoopOptions {
  double duration = 10.0;     ///< s
  double dt = 1e-3;           ///< plant integration step [s]
  double record_period = 0.01; ///< s between rows of the output table
  Vec3 start_position = Vec3::Zero();
  double start_yaw = 0.0;     ///< rad
};

struct OpenLoopResult {
  Table series{{}};
  PlantState final_state;
  double energy = 0.0;        ///< J
  double duration = 0.0;      ///< s
};

/// Column names of a recorded plant time series (t, 16 states, U1..U4, power, energy).
std::vector<std::string> plant_series_columns();

/// Flies the plant from hover at the start position; with an empty profile the rotors hold hover speed.
OpenLoopResult simulate_open_loop(const Params& params, const RotorProfile& profile, const OpenLoopOptions& opt);

}  // namespace quadjoule
