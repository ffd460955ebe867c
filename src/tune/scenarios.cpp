// The tuner's scenarios and their scores, without its optimizer (no pagmo: the quadjoule program's mc on
// MPI ranks uses the evaluators, tuner.cpp's CMA-ES is in quadjoule-tune alone): the 14-dimensional
// encoding of the controller settings, a scenario's score, the thread evaluator, the seeded scenarios.
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <future>
#include <random>
#include <thread>

#include "quadjoule/io/error.hpp"
#include "quadjoule/plan/planner.hpp"
#include "quadjoule/sim/closed_loop.hpp"
#include "quadjoule/tune/tuner.hpp"

namespace quadjoule {

namespace {
// Encoding: [log Q_rp, log Q_yaw, log S_rp, log S_yaw, log R, N, Ts, outer, p1_xy, ratio_xy, p1_z, ratio_z,
//            feedforward switch, preview switch]
constexpr int kDim = 14;
double clampd(double v, double lo, double hi) { return std::min(hi, std::max(lo, v)); }
}  // namespace

int tune_dimension(const TuneSpace&) { return kDim; }

ControllerSettings decode(const std::vector<double>& x, const TuneSpace& sp) {
  ControllerSettings s = default_preset();
  s.name = "tuned";
  s.recovery = sp.recovery;
  s.disturbance_observer_time = sp.disturbance_observer_time;
  const auto p10 = [](double v) { return std::pow(10.0, v); };
  s.Q = Vec3(p10(x[0]), p10(x[0]), p10(x[1]));
  s.S = Vec3(p10(x[2]), p10(x[2]), p10(x[3]));
  s.R = Vec3::Constant(p10(x[4]));
  s.horizon = static_cast<int>(std::lround(clampd(x[5], sp.horizon_min, sp.horizon_max)));
  s.Ts = std::max(1e-3, std::round(clampd(x[6], sp.ts_min, sp.ts_max) * 1000.0) / 1000.0);  // multiple of 1 ms
  s.outer_every = static_cast<int>(std::lround(clampd(x[7], sp.outer_min, sp.outer_max)));
  s.pole1 = Vec3(x[8], x[8], x[10]);
  s.pole2 = Vec3(x[8] / x[9], x[8] / x[9], x[10] / x[11]);
  const bool ff = !sp.search_switches || x[12] >= 0.5;
  const bool preview = !sp.search_switches || x[13] >= 0.5;
  s.accel_feedforward = ff;
  s.plan_feedforward = ff;
  s.lag_compensation = ff;
  s.schedule_on_attitude = true;
  s.preview = preview;
  return s;
}

std::vector<double> encode(const ControllerSettings& s, const TuneSpace& sp) {
  std::vector<double> x(kDim);
  x[0] = clampd(std::log10(s.Q(0)), sp.log_q_min, sp.log_q_max);
  x[1] = clampd(std::log10(s.Q(2)), sp.log_q_min, sp.log_q_max);
  x[2] = clampd(std::log10(s.S(0)), sp.log_s_min, sp.log_s_max);
  x[3] = clampd(std::log10(s.S(2)), sp.log_s_min, sp.log_s_max);
  x[4] = clampd(std::log10(s.R(0)), sp.log_r_min, sp.log_r_max);
  x[5] = clampd(s.horizon, sp.horizon_min, sp.horizon_max);
  x[6] = clampd(s.Ts, sp.ts_min, sp.ts_max);
  x[7] = clampd(s.outer_every, sp.outer_min, sp.outer_max);
  x[8] = clampd(std::min(s.pole1(0), s.pole2(0)), sp.pole_min, sp.pole_max);
  x[9] = clampd(std::min(s.pole1(0), s.pole2(0)) / std::max(s.pole1(0), s.pole2(0)), sp.ratio_min, sp.ratio_max);
  x[10] = clampd(std::min(s.pole1(2), s.pole2(2)), sp.pole_min, sp.pole_max);
  x[11] = clampd(std::min(s.pole1(2), s.pole2(2)) / std::max(s.pole1(2), s.pole2(2)), sp.ratio_min, sp.ratio_max);
  x[12] = s.plan_feedforward ? 0.75 : 0.25;
  x[13] = s.preview ? 0.75 : 0.25;
  return x;
}

ScenarioScore score_scenario(const Params& params, const ControllerSettings& s, const TuneScenario& sc) {
  ScenarioScore out;
  out.name = sc.name;
  TrackOptions opt;
  opt.record = false;
  opt.max_extra_time = 5.0;
  opt.wind = sc.wind;
  opt.sensors = sc.sensors;
  TrackMetrics m;
  try {
    m = track_plan(sc.plant, params, s, sc.plan, sc.energy_plan, opt).metrics;
  } catch (const InputError&) {
    // Settings the loop refuses (an inner step that is no multiple of the plant step, a horizon below 1)
    // are a failed candidate; anything else (out of memory, a bug) is not the candidate's fault and
    // propagates to the command.
    out.failed = true;
    out.score = 1e3;
    return out;
  }
  out.rms = m.rms_pos_err;
  out.max = m.max_pos_err;
  out.energy_ratio = m.energy_plan > 0 ? m.energy / m.energy_plan : 1.0;
  out.saturation = m.saturation_fraction;
  const double tf = m.tf_plan;
  if (m.diverged) {
    // Finite penalty, smaller the longer the flight held together.
    out.failed = true;
    out.completion_excess = opt.max_extra_time;
    out.score = 100.0 + 100.0 * std::max(0.0, 1.0 - m.flight_time / std::max(tf, 1e-3)) + std::min(100.0, m.rms_pos_err_all);
    return out;
  }
  // A flight that held together but never settled counts its whole extra time as completion excess.
  out.failed = m.completion_time < 0.0;
  out.completion_excess = out.failed ? opt.max_extra_time : m.completion_time - tf;
  const double fail_fraction = m.qp_solves ? static_cast<double>(m.qp_failures) / m.qp_solves : 0.0;
  // Each term is 1 at the tracker issue's target: RMS 2 cm, max 5 cm, completion tf + 0.3 s, energy +2 %.
  // The computing cost is a deterministic proxy, (N / Ts) relative to N = 10 at 10 ms, lightly weighted.
  const double cost_proxy = (s.horizon * s.horizon / s.Ts) / (100.0 / 0.01);
  out.score = m.rms_pos_err / 0.02 + 0.5 * m.max_pos_err / 0.05 + std::max(0.0, out.completion_excess) / 0.3 +
              std::max(0.0, out.energy_ratio - 1.0) / 0.02 + 10.0 * m.saturation_fraction + 10.0 * fail_fraction +
              0.05 * cost_proxy;
  if (!std::isfinite(out.score)) {
    out.failed = true;
    out.score = 1e3;
  }
  return out;
}

ScenarioEvaluator thread_evaluator(const Params& params, const std::vector<TuneScenario>& scenarios, int threads) {
  const int n = threads > 0 ? threads : std::max(1u, std::thread::hardware_concurrency());
  return [params, &scenarios, n](const ControllerSettings& s, std::size_t count) {
    const std::size_t m = std::min(count, scenarios.size());
    std::vector<ScenarioScore> scores(m);
    std::atomic<std::size_t> next{0};
    const auto worker = [&] {
      for (std::size_t i = next++; i < m; i = next++) scores[i] = score_scenario(params, s, scenarios[i]);
    };
    std::vector<std::thread> pool;
    for (int t = 1; t < std::min<int>(n, static_cast<int>(m)); ++t) pool.emplace_back(worker);
    worker();
    for (auto& t : pool) t.join();
    return scores;
  };
}

std::vector<TuneScenario> make_scenarios(const Params& params, int count, unsigned seed, int disturbed) {
  std::vector<TuneScenario> out;
  PlannerSettings ps;
  ps.mesh_tolerance = 1e-4;  // plenty for tuning, and ~4x faster to set up than 1e-6
  const auto add = [&](const std::string& name, const Mission& m) {
    const PlanResult r = plan_mission(params, m, ps);
    if (!succeeded(r.info.status)) throw PlanningError(fmt::format("tune: planning scenario {} failed: {}: {}", name, to_string(r.info.status), r.info.message));
    out.push_back({name, r.trajectory, r.info.energy, params, std::nullopt, std::nullopt});
  };
  add("default", Mission{});
  TuneScenario heavy = out.back(), quick = out.back();
  heavy.name = "heavy-slow";  // mass +10 %, rotor lag 20 ms
  heavy.plant.vehicle.mass *= 1.1;
  heavy.plant.actuator.time_constant = 0.02;
  quick.name = "fast-rotor";  // rotor lag 5 ms
  quick.plant.actuator.time_constant = 0.005;
  TuneScenario windy = out.back();
  windy.name = "windy";  // 3 m/s steady crosswind, light turbulence, mass +10 %
  windy.plant.vehicle.mass *= 1.1;
  for (double& d : windy.plant.aero.linear_drag) d += 0.1;  // unmodelled drag, as in the robustness case
  WindSettings w;
  w.steady = Vec3(-3.0 * std::sqrt(0.5), 3.0 * std::sqrt(0.5), 0.0);
  w.turbulence = Turbulence::Light;
  w.seed = seed;
  windy.wind = w;
  out.push_back(heavy);
  out.push_back(quick);
  out.push_back(windy);
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> horizontal(-15.0, 15.0), vertical(0.0, 12.0);
  for (int i = 0; i < count; ++i) {
    Mission m;
    do {
      m.goal = Vec3(horizontal(rng), horizontal(rng), vertical(rng));
    } while (m.goal.norm() < 5.0);
    add(fmt::format("random{}", i + 1), m);
  }
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  const double turn = u01(rng);
  for (int i = 0; i < disturbed; ++i) {
    TuneScenario d = out.front();
    d.name = fmt::format("disturbed{}", i + 1);
    d.plant.vehicle.mass *= 1.1;
    for (double& dd : d.plant.aero.linear_drag) dd += 0.1;  // unmodelled drag, as in the robustness case
    const double a = 2.0 * 3.141592653589793 * (turn + static_cast<double>(i) / disturbed);
    WindSettings dw;
    dw.steady = 3.0 * Vec3(std::cos(a), std::sin(a), 0.0);
    dw.turbulence = Turbulence::Moderate;
    dw.seed = rng();
    d.wind = dw;
    SensorSettings ss;
    ss.seed = rng();
    d.sensors = ss;
    out.push_back(d);
  }
  return out;
}

}  // namespace quadjoule
