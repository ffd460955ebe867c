#pragma once
// A battery pack fed the motors' electrical power (docs/battery.md). The pack is an open-circuit voltage
// that falls with the state of charge, in series with an internal resistance R:
//   P = V I,  V = n_cells OCV(soc) - R I   =>   I = (E - sqrt(E^2 - 4 R P)) / (2 R),  E = n_cells OCV(soc),
//   d(charge)/dt = I,  soc = 1 - charge / capacity.
// (R = 0: I = P / E.) Where E^2 < 4 R P the pack cannot give the power at all (the voltage would collapse
// below E / 2); the discharge then stops there and says so. The charge is integrated by the midpoint rule
// over the given power samples, the power linear between them.

#include <array>
#include <string>
#include <vector>

#include "quadjoule/io/output.hpp"
#include "quadjoule/model/params.hpp"

namespace quadjoule {

/// The least charge a pack's state of charge may fall to, and whether a flight keeps it.
struct BatteryResult {
  double charge_mAh = 0.0;        ///< drawn [mAh]
  double used_pct = 0.0;          ///< charge drawn, % of the capacity
  double soc_start_pct = 100.0;   ///< state of charge at the start [%]
  double soc_end_pct = 100.0;     ///< at the end [%]
  double min_voltage = 0.0;       ///< lowest terminal voltage under load [V]
  double max_current = 0.0;       ///< A
  double reserve_pct = 0.0;       ///< the reserve the flight was checked against [%]
  bool deliverable = true;        ///< false: the pack could not give the power somewhere (voltage collapse)
  bool fits = true;               ///< ends at or above the reserve, never below the cut-off, deliverable
  std::string reason;             ///< why it does not fit (empty when it fits)
  /// t_s, power_W, current_A, voltage_V, soc_pct, charge_mAh: one row per power sample.
  Table series{{"t_s", "power_W", "current_A", "voltage_V", "soc_pct", "charge_mAh"}};
};

/// Open-circuit voltage of the pack at state of charge `soc` in [0, 1] (below 0: the 0 % value) [V].
double open_circuit_voltage(const BatteryParams& b, double soc);
/// Current [A] and terminal voltage [V] at which the pack gives `power` [W] at state of charge `soc`; the
/// current is NaN where it cannot (E^2 < 4 R P).
std::pair<double, double> battery_load(const BatteryParams& b, double soc, double power);

/// The discharge over power samples (`time` [s] increasing, `power` [W], the same length), from a full
/// pack (`soc_start` in [0, 1]), checked against `reserve_pct` [%] and the cut-off voltage.
BatteryResult discharge(const BatteryParams& b, const std::vector<double>& time, const std::vector<double>& power,
                        double reserve_pct, double soc_start = 1.0);
/// The same over the t_s and power_W columns of `table` (plan.csv, track.csv).
BatteryResult discharge(const BatteryParams& b, const Table& table, double reserve_pct);

/// The state of charge left [%] after drawing `energy` [J] at its mean power over `duration` [s], from a full
/// pack: what a Monte Carlo run, which keeps its energy and not its power, left of the battery.
double soc_left_at_mean_power(const BatteryParams& b, double energy, double duration);

/// "battery: 41 % used, 59 % left, reserve 20 %: fits" and, when it does not, the reason.
std::string battery_line(const BatteryResult& r);
/// The figures of `r` for a summary JSON (plan.json, track.json): charge_mAh, used_pct, soc_end_pct,
/// min_voltage_V, max_current_A, reserve_pct, fits, reason.
nlohmann::json battery_json(const BatteryResult& r, const BatteryParams& b);

}  // namespace quadjoule
