#include "quadjoule/sim/open_loop.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>

#include "quadjoule/io/error.hpp"

namespace quadjoule {

Vec4 RotorProfile::at(double time) const {
  if (t.empty()) return Vec4::Zero();
  if (time <= t.front()) return speed.front();
  if (time >= t.back()) return speed.back();
  const auto it = std::upper_bound(t.begin(), t.end(), time);
  const std::size_t i = static_cast<std::size_t>(it - t.begin());
  const double s = (time - t[i - 1]) / (t[i] - t[i - 1]);
  return (1.0 - s) * speed[i - 1] + s * speed[i];
}

RotorProfile RotorProfile::from_table(const Table& table, const std::string& origin) {
  const auto find = [&](std::initializer_list<const char*> names) -> std::size_t {
    for (const char* n : names)
      for (std::size_t c = 0; c < table.columns().size(); ++c)
        if (table.columns()[c] == n) return c;
    throw InputError(fmt::format("{}:1: missing column {}", origin, *names.begin()));
  };
  const std::size_t ct = find({"t_s", "t"});
  const std::size_t co[4] = {find({"O1_radps", "O1"}), find({"O2_radps", "O2"}), find({"O3_radps", "O3"}),
                             find({"O4_radps", "O4"})};
  RotorProfile p;
  for (std::size_t r = 0; r < table.rows(); ++r) {
    const double time = table.at(r, ct);
    if (!p.t.empty() && time <= p.t.back())
      throw InputError(fmt::format("{}:{}: t {} is not after the previous row's {}", origin, r + 2, time, p.t.back()));
    p.t.push_back(time);
    p.speed.emplace_back(table.at(r, co[0]), table.at(r, co[1]), table.at(r, co[2]), table.at(r, co[3]));
  }
  if (p.t.empty()) throw InputError(fmt::format("{}:2: the profile has no rows", origin));
  return p;
}

std::vector<std::string> plant_series_columns() {
  return {"t_s",      "x_m",      "y_m",      "z_m",      "u_mps",    "v_mps",   "w_mps",   "phi_rad",
          "theta_rad", "psi_rad", "p_radps",  "q_radps",  "r_radps",  "O1_radps", "O2_radps", "O3_radps",
          "O4_radps", "U1_N",     "U2_Nm",    "U3_Nm",    "U4_Nm",    "power_W", "energy_J"};
}

OpenLoopResult simulate_open_loop(const Params& params, const RotorProfile& profile, const OpenLoopOptions& opt) {
  if (!(opt.dt > 0) || !(opt.duration >= 0) || !(opt.record_period > 0))
    throw InputError(fmt::format("open-loop sim: need dt > 0, duration >= 0 and record period > 0 (got {}, {}, {})",
                                 opt.dt, opt.duration, opt.record_period));
  Plant plant(params);
  plant.set_command_period(opt.dt);
  OpenLoopResult res;
  res.series = Table(plant_series_columns());
  PlantState x = plant.hover_state(opt.start_position, opt.start_yaw);
  const long steps = std::lround(opt.duration / opt.dt);
  const long record_every = std::max(1L, std::lround(opt.record_period / opt.dt));
  PlantInput in;
  std::vector<double> row(plant_series_columns().size());
  const auto record = [&](double t, double power) {
    row[0] = t;
    for (int i = 0; i < ps::size; ++i) row[1 + i] = x(i);
    const Vec4 U = plant_wrench(params.vehicle, x);
    for (int i = 0; i < 4; ++i) row[17 + i] = U(i);
    row[21] = power;
    row[22] = res.energy;
    res.series.add_row(row);
  };
  for (long k = 0; k <= steps; ++k) {
    const double t = static_cast<double>(k) * opt.dt;
    in.rotor_speed_cmd = profile.t.empty() ? Vec4::Constant(params.hover_speed()) : profile.at(t);
    if (k % record_every == 0 || k == steps) record(t, plant.rate(x, in).power);
    if (k == steps) break;
    res.energy += plant.step(x, in, opt.dt);
    if (!x.allFinite()) throw std::runtime_error(fmt::format("open-loop sim: state became non-finite at t = {} s", t));
  }
  res.final_state = x;
  res.duration = static_cast<double>(steps) * opt.dt;
  return res;
}

}  // namespace quadjoule
