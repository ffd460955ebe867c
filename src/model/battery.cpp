// The pack's discharge under the motors' power (model/battery.hpp states the model).
#include "quadjoule/model/battery.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>

namespace quadjoule {

namespace {
constexpr double kSecondsPerHour = 3600.0;
}  // namespace

double open_circuit_voltage(const BatteryParams& b, double soc) {
  const auto& c = b.ocv_curve;
  const double s = std::clamp(soc, 0.0, 1.0) * static_cast<double>(c.size() - 1);
  const std::size_t i = std::min(static_cast<std::size_t>(s), c.size() - 2);
  const double f = s - static_cast<double>(i);
  return b.cells * (c[i] + f * (c[i + 1] - c[i]));
}

std::pair<double, double> battery_load(const BatteryParams& b, double soc, double power) {
  const double e = open_circuit_voltage(b, soc), r = b.internal_resistance;
  if (r == 0.0) return {power / e, e};
  const double disc = e * e - 4.0 * r * power;
  if (disc < 0.0) return {std::numeric_limits<double>::quiet_NaN(), e / 2.0};
  // The smaller root, written without the cancellation of e - sqrt(disc) at small power.
  const double current = 2.0 * power / (e + std::sqrt(disc));
  return {current, e - r * current};
}

BatteryResult discharge(const BatteryParams& b, const std::vector<double>& time, const std::vector<double>& power,
                        double reserve_pct, double soc_start) {
  BatteryResult r;
  r.reserve_pct = reserve_pct;
  r.soc_start_pct = 100.0 * soc_start;
  const double capacity_As = b.capacity * kSecondsPerHour / 1000.0;  // mAh -> A s
  double charge = 0.0;  // A s
  const auto soc_at = [&](double q) { return soc_start - q / capacity_As; };
  const auto add = [&](double t, double p, double current, double voltage) {
    r.series.add_row({t, p, current, voltage, 100.0 * soc_at(charge), charge * 1000.0 / kSecondsPerHour});
    r.min_voltage = r.series.rows() == 1 ? voltage : std::min(r.min_voltage, voltage);
    r.max_current = std::max(r.max_current, current);
  };
  double collapse_t = -1.0, collapse_p = 0.0;
  for (std::size_t k = 0; k < time.size(); ++k) {
    if (k > 0) {
      // Midpoint rule: the current at the middle of the step, at the charge half a step on.
      const double dt = time[k] - time[k - 1], p_mid = 0.5 * (power[k - 1] + power[k]);
      const double i0 = battery_load(b, soc_at(charge), p_mid).first;
      const double i_mid = std::isnan(i0) ? i0 : battery_load(b, soc_at(charge + 0.5 * dt * i0), p_mid).first;
      if (std::isnan(i_mid)) {
        collapse_t = time[k];
        collapse_p = p_mid;
        break;
      }
      charge += dt * i_mid;
    }
    const auto [current, voltage] = battery_load(b, soc_at(charge), power[k]);
    if (std::isnan(current)) {
      collapse_t = time[k];
      collapse_p = power[k];
      break;
    }
    add(time[k], power[k], current, voltage);
  }
  r.charge_mAh = charge * 1000.0 / kSecondsPerHour;
  r.used_pct = 100.0 * charge / capacity_As;
  r.soc_end_pct = 100.0 * soc_at(charge);
  r.deliverable = collapse_t < 0.0;
  const double cutoff = b.cells * b.cutoff_voltage;
  if (!r.deliverable) {
    r.reason = fmt::format("the pack cannot give {:.0f} W at {:.2f} s (its voltage would collapse)", collapse_p, collapse_t);
  } else if (r.soc_end_pct < 0.0) {
    r.reason = fmt::format("it needs {:.0f} mAh of a {:.0f} mAh pack", r.charge_mAh, b.capacity);
  } else if (r.series.rows() > 0 && r.min_voltage < cutoff) {
    r.reason = fmt::format("the voltage under load falls to {:.2f} V, below the {:.2f} V cut-off", r.min_voltage, cutoff);
  } else if (r.soc_end_pct < reserve_pct) {
    r.reason = fmt::format("it cuts {:.1f} % into the {:g} % reserve", reserve_pct - r.soc_end_pct, reserve_pct);
  }
  r.fits = r.reason.empty();
  return r;
}

BatteryResult discharge(const BatteryParams& b, const Table& table, double reserve_pct) {
  const auto& cols = table.columns();
  const auto column = [&](const char* name) {
    const auto it = std::find(cols.begin(), cols.end(), name);
    if (it == cols.end()) throw std::logic_error(std::string("discharge: the table has no column ") + name);
    std::vector<double> v(table.rows());
    for (std::size_t i = 0; i < v.size(); ++i) v[i] = table.at(i, static_cast<std::size_t>(it - cols.begin()));
    return v;
  };
  return discharge(b, column("t_s"), column("power_W"), reserve_pct);
}

double soc_left_at_mean_power(const BatteryParams& b, double energy, double duration) {
  if (!(duration > 0.0)) return 100.0;
  std::vector<double> t, p;
  for (int k = 0; k <= 50; ++k) {  // 50 steps: the midpoint rule's error is then below 1e-4 % of charge
    t.push_back(duration * k / 50.0);
    p.push_back(energy / duration);
  }
  const BatteryResult r = discharge(b, t, p, 0.0);
  return r.deliverable ? r.soc_end_pct : -std::numeric_limits<double>::infinity();
}

std::string battery_line(const BatteryResult& r) {
  std::string line = fmt::format("battery: {:.0f} % used, {:.0f} % left, reserve {:g} %: {}", r.used_pct, std::max(0.0, r.soc_end_pct),
                                 r.reserve_pct, r.fits ? "fits" : "does not fit");
  line += r.fits ? fmt::format(" ({:.0f} mAh, lowest {:.2f} V under load)", r.charge_mAh, r.min_voltage) : " (" + r.reason + ")";
  return line;
}

nlohmann::json battery_json(const BatteryResult& r, const BatteryParams& b) {
  return {{"cells", b.cells},
          {"capacity_mAh", b.capacity},
          {"charge_mAh", r.charge_mAh},
          {"used_pct", r.used_pct},
          {"soc_end_pct", r.soc_end_pct},
          {"min_voltage_V", r.min_voltage},
          {"cutoff_voltage_V", b.cells * b.cutoff_voltage},
          {"max_current_A", r.max_current},
          {"reserve_pct", r.reserve_pct},
          {"fits", r.fits},
          {"reason", r.reason}};
}

}  // namespace quadjoule
