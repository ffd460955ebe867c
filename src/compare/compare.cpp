#include "quadjoule/compare/compare.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <fmt/format.h>

#include "quadjoule/io/error.hpp"

namespace quadjoule {
namespace {

/// A row's Monte Carlo in three figures (zeros without flights), for compare.json and compare.csv.
struct McDigest {
  double energy_p50 = 0.0;      ///< energy at completion [J]
  double rms_p95 = 0.0;         ///< RMS position error [m]
  double completion_p95 = 0.0;  ///< completion time, the whole flight for a run that never completed [s]
  double deviation_p95 = 0.0, deviation_max = 0.0;  ///< maximum deviation from the plan [m]
};
McDigest digest(const McResult& mc) {
  if (mc.runs.empty()) return {};
  std::vector<double> energy, rms, completion, deviation;
  for (const McRun& run : mc.runs) {
    energy.push_back(run.metrics.energy_at_completion);
    rms.push_back(run.metrics.rms_pos_err);
    deviation.push_back(run.metrics.max_deviation);
    completion.push_back(run.metrics.completion_time >= 0.0 ? run.metrics.completion_time : run.metrics.flight_time);
  }
  for (auto* v : {&energy, &rms, &completion, &deviation}) std::sort(v->begin(), v->end());
  return {nearest_rank(energy, 0.5), nearest_rank(rms, 0.95), nearest_rank(completion, 0.95), nearest_rank(deviation, 0.95), deviation.back()};
}

/// Plans the least-energy problem (or minimum time) and wraps the result as a row.
CompareRow plan_row(const std::string& name, const std::string& planner, const Params& params, Mission mission,
                    std::optional<double> final_time, const PlannerSettings& settings) {
  CompareRow row;
  row.name = name;
  row.planner = planner;
  mission.final_time = final_time;  // tf_min and tf_max stay the mission's: a duration outside them is refused
  PlanResult r = plan_mission(params, mission, settings);
  if (!succeeded(r.info.status)) {
    row.note = fmt::format("{}: {}", to_string(r.info.status), r.info.message);
    return row;
  }
  if (r.info.status == PlanStatus::MeshToleranceNotMet) row.note = r.info.message;
  row.planned = true;
  row.reference = std::make_shared<Trajectory>(std::move(r.trajectory));
  return row;
}

CompareRow baseline_row(const std::string& name, const std::string& planner, const Params& params, const Mission& mission,
                        const PolynomialPath& path) {
  CompareRow row;
  row.name = name;
  row.planner = planner;
  row.planned = true;
  row.reference = std::make_shared<FlatTrajectory>(params, path, mission.wind);
  return row;
}

}  // namespace

const CompareRow* CompareResult::find(const std::string& name) const {
  for (const CompareRow& r : rows)
    if (r.name == name) return &r;
  return nullptr;
}

std::vector<double> front_times(double lo, double optimum, double hi, int count) {
  // The ends and the optimum, then the rest split between its sides at quadratically growing distances
  // from it: dense where the curve bends, so the line through the points passes through its minimum.
  if (count <= 0) return {};
  if (count == 1 || !(lo < optimum && optimum < hi)) {
    std::vector<double> even;
    for (int i = 0; i < count; ++i) even.push_back(count == 1 ? optimum : lo + (hi - lo) * i / (count - 1));
    return even;
  }
  std::vector<double> tfs{optimum};
  if (count >= 2) tfs.push_back(hi);
  if (count >= 3) tfs.push_back(lo);
  const int inner = std::max(0, count - 3), left = inner / 2, right = inner - left;
  for (int k = 1; k <= left; ++k) tfs.push_back(optimum - (optimum - lo) * std::pow(double(k) / (left + 1), 2));
  for (int k = 1; k <= right; ++k) tfs.push_back(optimum + (hi - optimum) * std::pow(double(k) / (right + 1), 2));
  std::sort(tfs.begin(), tfs.end());
  return tfs;
}

CompareResult compare_planners(const Params& params, const ControllerSettings& controller, const Mission& mission,
                               const CompareSettings& s, const std::function<void(const std::string&)>& progress) {
  const auto t0 = std::chrono::steady_clock::now();
  const auto tell = [&](const std::string& what) {
    if (progress) progress(what);
  };
  if (!(s.mean_speed > 0.0) || !(s.cruise_speed > 0.0) || !(s.acceleration > 0.0))
    throw InputError("compare: mean speed, cruise speed and acceleration must be positive");
  CompareResult out;
  const std::atomic<bool> never{false};
  const std::atomic<bool>& stop = s.stop ? *s.stop : never;
  const auto stopped = [&] {
    out.interrupted = out.interrupted || stop.load();
    return out.interrupted;
  };
  PlannerSettings planner = s.planner;
  planner.stop = &stop;
  const std::vector<Vec3> route = mission.route();
  const double yaw = mission.start_yaw;

  tell("least energy, free final time");
  out.rows.push_back(plan_row("least_energy", "least_energy", params, mission, mission.final_time, planner));
  const CompareRow& le = out.rows.back();
  if (stopped()) return out;
  if (!le.planned)  // nothing to compare against: the mission itself has no least-energy plan
    throw PlanningError(fmt::format("compare: the least-energy plan failed: {}", le.note));
  const double T_star = le.reference->duration();

  tell("minimum time");
  PlannerSettings mt = planner;
  mt.objective = PlanObjective::Time;
  mt.mesh_tolerance = std::max(s.planner.mesh_tolerance, s.min_time_tolerance);
  if (mission.final_time) {
    CompareRow row;
    row.name = row.planner = "min_time";
    row.note = "not planned: the mission fixes final_time";
    out.rows.push_back(row);
  } else {
    out.rows.push_back(plan_row("min_time", "min_time", params, mission, std::nullopt, mt));
  }

  const PolynomialPath snap = minimum_snap(route, allocate_leg_times(route, s.mean_speed), yaw);
  const PolynomialPath trap = trapezoid_path(route, s.cruise_speed, s.acceleration, yaw);
  out.rows.push_back(baseline_row("min_snap_at_T_star", "min_snap", params, mission, snap.rescaled(T_star)));
  out.rows.push_back(baseline_row("trapezoid_at_T_star", "trapezoid", params, mission, trap.rescaled(T_star)));
  out.rows.push_back(baseline_row("min_snap", "min_snap", params, mission, snap));
  tell(fmt::format("least energy at minimum snap's {:.2f} s", snap.duration()));
  out.rows.push_back(plan_row("least_energy_at_T_min_snap", "least_energy", params, mission, snap.duration(), planner));
  out.rows.push_back(baseline_row("trapezoid", "trapezoid", params, mission, trap));
  tell(fmt::format("least energy at the trapezoid's {:.2f} s", trap.duration()));
  out.rows.push_back(plan_row("least_energy_at_T_trapezoid", "least_energy", params, mission, trap.duration(), planner));

  for (CompareRow& row : out.rows) {
    if (stopped()) return out;
    if (!row.planned) continue;
    row.stats = reference_stats(*row.reference, params, mission);
    row.planned_energy = row.stats.energy;
    const double speed_max = effective_speed_max(params, mission);  // the planner's: infinity for none
    if (row.stats.peak_speed > speed_max * (1.0 + 1e-3))
      row.breaks = fmt::format("peak speed {:.2f} m/s above the bound of {:g} m/s", row.stats.peak_speed, speed_max);
    if (!row.stats.path_violation.empty()) {
      row.note = "not flown: the path " + row.stats.path_violation;
      continue;
    }
    tell(fmt::format("flying {}", row.name));
    row.nominal = track_plan(params, params, controller, *row.reference, row.planned_energy, [&] {
      TrackOptions o = s.track;
      o.record = false;
      return o;
    }()).metrics;
    row.flown = true;
    if (s.mc_runs > 0) {
      McSettings mc = s.robustness;
      mc.runs = s.mc_runs;
      row.mc = monte_carlo(params, controller, *row.reference, row.planned_energy, mc, {}, stop);
    }
  }

  if (s.front_points > 0 && !mission.final_time && !stopped()) {
    const CompareRow* fastest = out.find("min_time");
    double lo = fastest && fastest->planned ? 1.02 * fastest->reference->duration() : 0.8 * T_star;
    double hi = std::max({1.5 * T_star, snap.duration(), trap.duration()});
    tell(fmt::format("energy front, {} final times in [{:.2f}, {:.2f}] s around the optimum's {:.2f} s", s.front_points, lo, hi, T_star));
    PlannerSettings fs = planner;
    fs.mesh_tolerance = std::max(s.planner.mesh_tolerance, s.min_time_tolerance);
    out.front = sweep_final_times(params, mission, fs, front_times(lo, T_star, hi, s.front_points));
    stopped();
  }
  out.wall_time = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return out;
}

nlohmann::json CompareResult::savings() const {
  nlohmann::json j = nlohmann::json::object();
  const auto pct = [](double base, double ours) { return 100.0 * (base - ours) / base; };
  for (const auto& [key, ours, base] : std::vector<std::tuple<std::string, std::string, std::string>>{
           {"min_snap_at_T_star", "least_energy", "min_snap_at_T_star"},
           {"trapezoid_at_T_star", "least_energy", "trapezoid_at_T_star"},
           {"min_snap", "least_energy_at_T_min_snap", "min_snap"},
           {"trapezoid", "least_energy_at_T_trapezoid", "trapezoid"},
           {"min_snap_free_time", "least_energy", "min_snap"},
           {"trapezoid_free_time", "least_energy", "trapezoid"}}) {
    const CompareRow *a = find(ours), *b = find(base);
    if (!a || !b || !a->planned || !b->planned) continue;
    nlohmann::json e = {{"least_energy_row", ours}, {"baseline_row", base},
                        {"planned_saving_pct", pct(b->planned_energy, a->planned_energy)}};
    if (a->flown && b->flown && a->nominal.completion_time >= 0.0 && b->nominal.completion_time >= 0.0)
      e["flown_saving_pct"] = pct(b->flown_energy(), a->flown_energy());
    else
      e["flown_saving_pct"] = nullptr;  // one of them was not flown or never settled
    j[key] = e;
  }
  return j;
}

nlohmann::json CompareResult::to_json() const {
  nlohmann::json j;
  j["rows"] = nlohmann::json::array();
  for (std::size_t i = 0; i < rows.size(); ++i) {
    const CompareRow& r = rows[i];
    nlohmann::json e = {{"index", i}, {"name", r.name}, {"planner", r.planner}, {"planned", r.planned}, {"flown", r.flown},
                        {"note", r.note}, {"breaks", r.breaks}};
    if (r.planned) {
      const ReferenceStats& st = r.stats;
      e["plan"] = {{"duration_s", st.duration}, {"energy_J", st.energy}, {"peak_tilt_deg", st.peak_tilt_deg},
                   {"peak_speed_mps", st.peak_speed}, {"peak_rotor_speed_radps", st.peak_rotor_speed},
                   {"min_rotor_speed_radps", st.min_rotor_speed}, {"peak_rotor_accel_radps2", st.peak_rotor_accel},
                   {"rotor_limit_violation_s", st.rotor_violation_time}, {"within_rotor_limits", st.within_rotor_limits()},
                   {"path_violation", st.path_violation}};
    }
    if (r.flown) {
      const TrackMetrics& m = r.nominal;
      e["nominal"] = {{"completed", m.completion_time >= 0.0}, {"diverged", m.diverged},
                      {"completion_time_s", m.completion_time}, {"energy_at_completion_J", m.energy_at_completion},
                      {"energy_over_plan_J", m.energy}, {"rms_pos_err_m", m.rms_pos_err}, {"max_pos_err_m", m.max_pos_err},
                      {"max_deviation_m", m.max_deviation}, {"max_deviation_t_s", m.max_deviation_time},
                      {"saturation_fraction", m.saturation_fraction}, {"recovery_entries", m.recovery_entries}};
      if (!r.mc.runs.empty()) {
        const McDigest d = digest(r.mc);
        e["monte_carlo"] = {{"runs", r.mc.runs.size()}, {"failures", r.mc.failures}, {"divergences", r.mc.divergences},
                            {"runs_with_recovery", r.mc.recovered}, {"energy_at_completion_p50_J", d.energy_p50},
                            {"rms_pos_err_p95_m", d.rms_p95}, {"completion_time_p95_s", d.completion_p95},
                            {"max_deviation_p95_m", d.deviation_p95}, {"max_deviation_max_m", d.deviation_max}};
      }
    }
    j["rows"].push_back(e);
  }
  j["front"] = nlohmann::json::array();
  for (const SweepPoint& p : front)
    j["front"].push_back({{"tf_s", p.tf}, {"status", to_string(p.status)},
                          {"energy_J", std::isfinite(p.energy) ? nlohmann::json(p.energy) : nlohmann::json(nullptr)}});
  j["savings"] = savings();
  j["wall_time_s"] = wall_time;
  return j;
}

Table CompareResult::table() const {
  Table t({"index", "planned", "flown", "duration_s", "planned_energy_J", "peak_tilt_deg", "peak_speed_mps", "peak_rotor_speed_radps",
           "peak_rotor_accel_radps2", "rotor_limit_violation_s", "completed", "completion_time_s", "flown_energy_J", "rms_pos_err_m",
           "mc_runs", "mc_failures", "mc_energy_p50_J", "mc_rms_pos_err_p95_m"});
  for (std::size_t i = 0; i < rows.size(); ++i) {
    const CompareRow& r = rows[i];
    const McDigest d = digest(r.mc);
    t.add_row({static_cast<double>(i), r.planned ? 1.0 : 0.0, r.flown ? 1.0 : 0.0, r.stats.duration, r.planned_energy,
               r.stats.peak_tilt_deg, r.stats.peak_speed, r.stats.peak_rotor_speed, r.stats.peak_rotor_accel,
               r.stats.rotor_violation_time, r.flown && r.nominal.completion_time >= 0.0 ? 1.0 : 0.0,
               r.flown ? r.nominal.completion_time : -1.0, r.flown ? r.flown_energy() : 0.0, r.flown ? r.nominal.rms_pos_err : 0.0,
               static_cast<double>(r.mc.runs.size()), static_cast<double>(r.mc.failures), d.energy_p50, d.rms_p95});
  }
  return t;
}

void add_compare_outputs(OutputSet& files, const CompareResult& result) {
  files.add("compare.json", result.to_json().dump(2) + "\n");
  files.add("compare.csv", result.table().to_csv());
  Table front({"tf_s", "energy_J"});
  for (const SweepPoint& p : result.front)
    if (succeeded(p.status)) front.add_row({p.tf, p.energy});
  if (front.rows() > 0) files.add("compare_front.csv", front.to_csv());
  for (const CompareRow& r : result.rows)
    if (r.planned) files.add("compare_" + r.name + ".csv", reference_series(*r.reference).to_csv());
}

Table reference_series(const ReferenceTrajectory& reference, double dt) {
  Table t({"t_s", "x_m", "y_m", "z_m", "speed_mps", "tilt_deg", "power_W"});
  const double T = reference.duration();
  const int n = std::max(1, static_cast<int>(std::ceil(T / dt)));
  for (int i = 0; i <= n; ++i) {
    const double time = std::min(i * T / n, T - 1e-12);
    const TrajectorySample s = reference.sample(time);
    const OcpState& x = s.state;
    t.add_row({i * T / n, x(os::x), x(os::y), x(os::z), x.segment<3>(os::vx).norm(), tilt_deg(x), s.power});
  }
  return t;
}

}  // namespace quadjoule
