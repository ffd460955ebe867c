#include "quadjoule/sim/monte_carlo.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <map>
#include <mutex>
#include <numbers>
#include <random>
#include <thread>

#include <fmt/format.h>

#include "quadjoule/io/error.hpp"

namespace quadjoule {

McSettings robustness_case(unsigned seed) {
  McSettings s;
  s.wind_speed = 3.0;
  s.turbulence = Turbulence::Moderate;
  s.mass_scale = 1.1;
  s.sensors = SensorSettings{};
  s.seed = seed;
  return s;
}

Params mismatched_plant(const Params& nominal, const McSettings& s) {
  Params p = nominal;
  p.vehicle.mass *= s.mass_scale;
  p.vehicle.Ix *= s.inertia_scale;
  p.vehicle.Iy *= s.inertia_scale;
  p.vehicle.Iz *= s.inertia_scale;
  p.vehicle.cT *= s.cT_scale;
  p.vehicle.cQ *= s.cQ_scale;
  if (s.motor_lag > 0.0) p.actuator.time_constant = s.motor_lag;
  for (int i = 0; i < 3; ++i) p.aero.linear_drag[i] += s.unmodelled_drag(i);
  return p;
}

std::pair<McRun, TrackResult> mc_run(const Params& plant, const Params& params, const ControllerSettings& controller,
                                      const ReferenceTrajectory& plan, double energy_plan, const McSettings& s, int i, bool record) {
  McRun run;
  run.index = i;
  run.seed = static_cast<unsigned long>(s.seed) * 1000003ul + static_cast<unsigned long>(i);
  std::mt19937_64 rng(run.seed);
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  run.wind_direction = 2.0 * std::numbers::pi * u01(rng);
  WindSettings w;
  w.steady = s.wind_speed * Vec3(std::cos(run.wind_direction), std::sin(run.wind_direction), 0.0);
  w.turbulence = s.turbulence;
  w.seed = rng();
  if (s.gust != 0.0) {
    const double a = 2.0 * std::numbers::pi * u01(rng);
    w.gust_amplitude = s.gust;
    w.gust_direction = Vec3(std::cos(a), std::sin(a), 0.0);
    w.gust_start = u01(rng) * plan.duration();
    w.gust_length = 0.25 + 0.5 * u01(rng);
  }
  TrackOptions opt;
  opt.record = record;
  opt.deviation_limit = s.deviation_limit;
  opt.wind = w;
  opt.sensors = s.sensors;
  if (opt.sensors) opt.sensors->seed = rng();
  TrackResult r = s.flight ? s.flight(plant, params, controller, opt, run) : track_plan(plant, params, controller, plan, energy_plan, opt);
  run.metrics = r.metrics;
  return {run, std::move(r)};
}

McResult monte_carlo(const Params& params, const ControllerSettings& controller, const ReferenceTrajectory& plan, double energy_plan,
                     const McSettings& s, const std::function<void(int, int)>& progress, const std::atomic<bool>& stop) {
  const auto t0 = std::chrono::steady_clock::now();
  const Params plant = mismatched_plant(params, s);
  McResult res;
  const int ranks = std::max(1, s.ranks), rank = std::clamp(s.rank, 0, ranks - 1);
  const int mine = std::max(0, (s.runs - rank + ranks - 1) / ranks);  // runs rank, rank + ranks, ...
  // Finished runs wait here until every earlier one has finished, then go to the tally, `on_run` and the
  // kept runs in run order: the table does not depend on the number of threads.
  std::map<int, McRun> pending;
  int next_out = 0;
  std::mutex out_mutex;
  const auto emit = [&](McRun& run) { res.record(std::move(run), s.on_run, s.keep_runs); };
  std::atomic<int> next{0}, finished{0};
  std::mutex progress_mutex;
  const auto worker = [&] {
    for (int j = next++; j < mine && !stop.load(); j = next++) {
      McRun run = mc_run(plant, params, controller, plan, energy_plan, s, rank + j * ranks, false).first;
      {
        std::lock_guard<std::mutex> lock(out_mutex);
        pending.emplace(j, std::move(run));
        for (auto it = pending.begin(); it != pending.end() && it->first == next_out; it = pending.erase(it), ++next_out) emit(it->second);
      }
      const int f = ++finished;
      if (progress) {
        std::lock_guard<std::mutex> lock(progress_mutex);
        progress(f, mine);
      }
    }
  };
  const int n = s.threads > 0 ? s.threads : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  std::vector<std::thread> pool;
  for (int t = 1; t < n; ++t) pool.emplace_back(worker);
  worker();
  for (auto& t : pool) t.join();
  // Interrupted: the runs that finished after a gap, in order.
  for (auto& [j, run] : pending) emit(run);
  res.wall_time = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return res;
}

double nearest_rank(const std::vector<double>& sorted, double q) {
  return sorted[std::min(sorted.size() - 1, static_cast<std::size_t>(std::ceil(q * sorted.size())) - 1)];
}

namespace {
nlohmann::json percentiles(std::vector<double> v) {
  if (v.empty()) return {{"p50", nullptr}, {"p95", nullptr}, {"max", nullptr}};
  std::sort(v.begin(), v.end());
  return {{"p50", nearest_rank(v, 0.5)}, {"p95", nearest_rank(v, 0.95)}, {"max", v.back()}};
}
}  // namespace

void McResult::record(McRun run, const std::function<void(const McRun&)>& on_run, bool keep) {
  tally.add(run);
  failures = tally.failures;
  divergences = tally.divergences;
  recovered = tally.recovered;
  if (on_run) on_run(run);
  if (keep) runs.push_back(std::move(run));
}

void McTally::add(const McRun& r) {
  ++runs;
  if (r.metrics.diverged) ++divergences;
  if (r.metrics.diverged || r.metrics.completion_time < 0.0) ++failures;
  if (r.metrics.recovery_entries > 0) ++recovered;
  if (r.metrics.estimation.used) {
    est_.push_back(r.metrics.estimation.rms_position_error);
    nis_.push_back(r.metrics.estimation.nis_mean);
  }
  rms_.push_back(r.metrics.rms_pos_err);
  maxerr_.push_back(r.metrics.max_pos_err);
  deviation_.push_back(r.metrics.max_deviation);
  wind_peak_.push_back(r.metrics.wind_peak);
  for (int i = 0; i < 3; ++i) deviation_over[i] += r.metrics.max_deviation > kDeviationLevels[i] ? 1 : 0;
  deviation_exceeded += r.metrics.deviation_exceeded() ? 1 : 0;
  deviation_limit_ = r.metrics.deviation_limit;
  energy_.push_back(r.metrics.energy);
  // A run that never completed counts with its whole flight time (a lower bound on its completion).
  completion_.push_back(r.metrics.completion_time >= 0.0 ? r.metrics.completion_time : r.metrics.flight_time);
  if (!r.replan) return;
  // Re-planning: what was made and dropped, how long the solves took, and the energy against the plan
  // made once on the same runs (both to their completion; runs where either never completed left out).
  replan_ = true;
  const McReplanStats& x = *r.replan;
  requested_ += x.requested;
  switched_ += x.switched;
  failed_ += x.failed;
  late_ += x.late;
  dropped_ += x.dropped;
  latency_.insert(latency_.end(), x.latencies.begin(), x.latencies.end());
  if (x.completion_once < 0.0) ++once_failures_;
  if (x.diverged_once) ++once_divergences_;
  if (x.completion_once >= 0.0 && r.metrics.completion_time >= 0.0) {
    sum_ += r.metrics.energy_at_completion;
    sum_once_ += x.energy_once;
    time_ += r.metrics.completion_time;
    time_once_ += x.completion_once;
    arrival_ += r.metrics.energy_at_arrival;
    arrival_once_ += x.energy_at_arrival_once;
    ratio_.push_back(r.metrics.energy_at_completion / x.energy_once - 1.0);
  }
}

nlohmann::json McTally::summary(double wall_time) const {
  nlohmann::json j;
  j["runs"] = runs;
  j["failures"] = failures;
  j["divergences"] = divergences;
  j["runs_with_recovery"] = recovered;
  j["rms_pos_err_m"] = percentiles(rms_);
  j["max_pos_err_m"] = percentiles(maxerr_);
  // The safety measure: each run's largest distance from its plan over the whole flight (docs/robustness.md).
  j["max_deviation_m"] = percentiles(deviation_);
  j["max_deviation_over"] = {{"0.25_m", deviation_over[0]}, {"0.5_m", deviation_over[1]}, {"1_m", deviation_over[2]},
                             {"limit_m", deviation_limit_}, {"over_limit", deviation_exceeded}};
  j["completion_time_s"] = percentiles(completion_);
  j["energy_J"] = percentiles(energy_);
  j["wind_peak_mps"] = percentiles(wind_peak_);
  if (!est_.empty()) {
    j["estimation_rms_position_error_m"] = percentiles(est_);
    j["estimation_nis_mean"] = percentiles(nis_);
  }
  if (replan_)
    j["replan"] = {{"requested", requested_}, {"switched", switched_}, {"failed", failed_}, {"late", late_}, {"dropped", dropped_},
                   {"latency_s", percentiles(latency_)},
                   {"energy_at_completion_J", sum_}, {"energy_at_completion_once_J", sum_once_},
                   {"energy_change_vs_once", sum_once_ > 0.0 ? sum_ / sum_once_ - 1.0 : 0.0},
                   {"energy_change_vs_once_per_run", percentiles(ratio_)},
                   // Energy at completion includes the hover until the vehicle counts as settled: the
                   // completion times show how much of the change is time at the goal.
                   {"completion_time_s", time_}, {"completion_time_once_s", time_once_},
                   // The energy of the flown path alone: to the first time within the goal radius.
                   {"energy_at_arrival_J", arrival_}, {"energy_at_arrival_once_J", arrival_once_},
                   {"energy_at_arrival_change_vs_once", arrival_once_ > 0.0 ? arrival_ / arrival_once_ - 1.0 : 0.0},
                   {"runs_compared", ratio_.size()}, {"once_failures", once_failures_}, {"once_divergences", once_divergences_}};
  j["wall_time_s"] = wall_time;
  return j;
}

std::vector<std::string> mc_columns(bool replan) {
  std::vector<std::string> columns = {"run", "seed", "wind_direction_rad", "completed", "diverged", "completion_time_s", "rms_pos_err_m",
                                      "max_pos_err_m", "energy_J", "saturation_fraction", "qp_failures", "est_rms_pos_err_m", "nis_mean",
                                      "recovery_entries", "recovery_time_s", "max_deviation_m", "max_deviation_t_s",
                                      "wind_peak_mps"};
  // Re-planning runs (mc --replan) carry their re-plans and the plan made once as extra columns.
  if (replan)
    columns.insert(columns.end(), {"energy_at_completion_J", "replans_requested", "replans_switched", "replans_dropped",
                                   "replan_latency_max_s", "completion_time_once_s", "energy_at_completion_once_J",
                                   "energy_at_arrival_J", "energy_at_arrival_once_J"});
  return columns;
}

std::vector<double> mc_row(const McRun& r) {
  std::vector<double> row = {double(r.index), double(r.seed % 1000000007ul), r.wind_direction, r.metrics.completion_time >= 0 ? 1.0 : 0.0,
                             r.metrics.diverged ? 1.0 : 0.0, r.metrics.completion_time, r.metrics.rms_pos_err, r.metrics.max_pos_err,
                             r.metrics.energy, r.metrics.saturation_fraction, double(r.metrics.qp_failures),
                             r.metrics.estimation.rms_position_error, r.metrics.estimation.nis_mean, double(r.metrics.recovery_entries),
                             r.metrics.recovery_time, r.metrics.max_deviation, r.metrics.max_deviation_time,
                             r.metrics.wind_peak};
  if (r.replan) {
    const McReplanStats& x = *r.replan;
    const double lmax = x.latencies.empty() ? 0.0 : *std::max_element(x.latencies.begin(), x.latencies.end());
    row.insert(row.end(), {r.metrics.energy_at_completion, double(x.requested), double(x.switched), double(x.failed + x.late + x.dropped),
                           lmax, x.completion_once, x.energy_once, r.metrics.energy_at_arrival, x.energy_at_arrival_once});
  }
  return row;
}

Table McResult::table() const {
  Table t(mc_columns(!runs.empty() && runs.front().replan.has_value()));
  for (const McRun& r : runs) t.add_row(mc_row(r));
  return t;
}

// --- the robustness envelope --------------------------------------------------------------------------

const char* to_string(SweepAxis a) {
  switch (a) {
    case SweepAxis::Wind: return "wind";
    case SweepAxis::Gust: return "gust";
    case SweepAxis::PositionNoise: return "position-noise";
    case SweepAxis::MassScale: return "mass-scale";
  }
  return "?";
}

const char* unit_of(SweepAxis a) {
  switch (a) {
    case SweepAxis::Wind: case SweepAxis::Gust: return "m/s";
    case SweepAxis::PositionNoise: return "m";
    case SweepAxis::MassScale: return "1";
  }
  return "";
}

SweepSpec parse_sweep(const std::string& text) {
  const auto fail = [&](const std::string& why) {
    throw InputError(fmt::format("--sweep {}: {} (expected AXIS=LO:HI:N, AXIS one of wind, gust, position-noise, mass-scale)", text, why));
  };
  const auto eq = text.find('=');
  if (eq == std::string::npos) fail("no '='");
  const std::string name = text.substr(0, eq), range = text.substr(eq + 1);
  SweepSpec s;
  if (name == "wind") s.axis = SweepAxis::Wind;
  else if (name == "gust") s.axis = SweepAxis::Gust;
  else if (name == "position-noise") s.axis = SweepAxis::PositionNoise;
  else if (name == "mass-scale") s.axis = SweepAxis::MassScale;
  else fail(fmt::format("unknown axis '{}'", name));
  const auto c1 = range.find(':'), c2 = range.find(':', c1 == std::string::npos ? c1 : c1 + 1);
  if (c1 == std::string::npos || c2 == std::string::npos) fail("the range needs LO:HI:N");
  const auto number = [&](const std::string& t, const char* what) {
    std::size_t used = 0;
    double v = 0.0;
    try {
      v = std::stod(t, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (used == 0 || used != t.size() || !std::isfinite(v)) fail(fmt::format("{} '{}' is not a finite number", what, t));
    return v;
  };
  s.lo = number(range.substr(0, c1), "LO");
  s.hi = number(range.substr(c1 + 1, c2 - c1 - 1), "HI");
  const double n = number(range.substr(c2 + 1), "N");
  if (n != std::floor(n) || n < 1 || n > 100) fail("N must be a whole number from 1 to 100");
  s.points = static_cast<int>(n);
  if (s.hi < s.lo) fail("HI is below LO");
  const auto within = [&](double lo, double hi) {
    if (s.lo < lo || s.hi > hi) fail(fmt::format("{} takes values in [{}, {}]", name, lo, hi));
  };
  switch (s.axis) {
    case SweepAxis::Wind: case SweepAxis::Gust: within(0.0, 30.0); break;
    case SweepAxis::PositionNoise: within(0.0, 5.0); break;
    case SweepAxis::MassScale: within(0.5, 2.0); break;
  }
  return s;
}

McSettings at_sweep_value(const McSettings& base, SweepAxis axis, double value) {
  McSettings s = base;
  switch (axis) {
    case SweepAxis::Wind: s.wind_speed = value; break;
    case SweepAxis::Gust: s.gust = value; break;
    case SweepAxis::PositionNoise:
      if (!s.sensors) s.sensors = SensorSettings{};
      s.sensors->position_sigma = value;
      break;
    case SweepAxis::MassScale: s.mass_scale = value; break;
  }
  return s;
}

std::pair<double, double> wilson_interval(int k, int n) {
  if (n <= 0) return {0.0, 1.0};
  const double z = 1.959963984540054, p = static_cast<double>(k) / n, nn = static_cast<double>(n);
  const double centre = (p + z * z / (2 * nn)) / (1 + z * z / nn);
  const double half = z / (1 + z * z / nn) * std::sqrt(p * (1 - p) / nn + z * z / (4 * nn * nn));
  return {std::max(0.0, centre - half), std::min(1.0, centre + half)};
}

std::vector<EnvelopePoint> mc_sweep(const Params& params, const ControllerSettings& controller, const ReferenceTrajectory& plan,
                                 double energy_plan, const McSettings& base, const SweepSpec& spec,
                                 const std::function<void(int, int)>& progress, const std::atomic<bool>& stop) {
  std::vector<EnvelopePoint> out;
  const int total = spec.points * base.runs;
  for (int i = 0; i < spec.points && !stop.load(); ++i) {
    const double v = spec.value(i);
    const McSettings s = at_sweep_value(base, spec.axis, v);
    McResult r = monte_carlo(params, controller, plan, energy_plan, s, [&](int done, int) {
      if (progress) progress(i * base.runs + done, total);
    }, stop);
    if (static_cast<int>(r.runs.size()) < base.runs) break;  // interrupted inside this point: not counted
    out.push_back({v, std::move(r)});
  }
  return out;
}

Table sweep_table(const std::vector<EnvelopePoint>& points, SweepAxis axis) {
  Table t({fmt::format("{}_{}", to_string(axis), axis == SweepAxis::MassScale ? "ratio" : (axis == SweepAxis::PositionNoise ? "m" : "mps")),
           "runs", "divergences", "divergence_rate", "divergence_rate_lo95", "divergence_rate_hi95", "failures", "runs_with_recovery",
           "rms_pos_err_p50_m", "rms_pos_err_p95_m", "completion_time_p95_s", "energy_p95_J"});
  for (const EnvelopePoint& p : points) {
    const nlohmann::json j = p.result.summary();
    const int n = p.result.run_count();
    const auto [lo, hi] = wilson_interval(p.result.divergences, n);
    t.add_row({p.value, double(n), double(p.result.divergences), n ? double(p.result.divergences) / n : 0.0, lo, hi,
               double(p.result.failures), double(p.result.recovered), j["rms_pos_err_m"]["p50"].get<double>(),
               j["rms_pos_err_m"]["p95"].get<double>(), j["completion_time_s"]["p95"].get<double>(), j["energy_J"]["p95"].get<double>()});
  }
  return t;
}

}  // namespace quadjoule
