// Off the nominal model: Dryden turbulence statistics, the gust shape, drag, and the Monte Carlo table.
#include <gtest/gtest.h>

#include <algorithm>
#include <fstream>
#include <iterator>
#include <tuple>
#include <cmath>
#include <nlohmann/json.hpp>

#include "quadjoule/io/error.hpp"
#include "quadjoule/io/output.hpp"
#include "quadjoule/model/aero.hpp"
#include "quadjoule/plan/planner.hpp"
#include "quadjoule/sim/monte_carlo.hpp"
#include "fixture_plan.hpp"
#include "test_util.hpp"

using namespace quadjoule;

TEST(Wind, DrydenIntensitiesMatchTheSpec) {
  // Moderate turbulence at 20 ft (6.1 m): sigma_w = 0.1 W20 = 1.543 m/s, sigma_u = sigma_w / 0.1935^0.4 = 2.97.
  WindSettings s;
  s.turbulence = Turbulence::Moderate;
  s.steady = Vec3(5.0, 0.0, 0.0);
  s.seed = 42;
  Wind w(s);
  const double dt = 1e-3;
  double su = 0, sv = 0, sw = 0, mu = 0;
  const int n = 3'000'000;  // 3000 s, many correlation times (L/V ~ 10 s)
  for (int k = 0; k < n; ++k) {
    const Vec3 v = w.step(k * dt, dt, 6.096, 5.0) - s.steady;
    su += v.x() * v.x();
    sv += v.y() * v.y();
    sw += v.z() * v.z();
    mu += v.x();
  }
  const double sigma_w = 0.1 * 30.0 * 0.514444, sigma_u = sigma_w / std::pow(0.177 + 0.000823 * 20.0, 0.4);
  EXPECT_NEAR(std::sqrt(su / n), sigma_u, 0.15 * sigma_u);
  EXPECT_NEAR(std::sqrt(sv / n), sigma_u, 0.15 * sigma_u);
  EXPECT_NEAR(std::sqrt(sw / n), sigma_w, 0.15 * sigma_w);
  EXPECT_LT(std::abs(mu / n), 1.0);  // 4 standard errors: ~170 independent samples of sigma 3 m/s
  // Seeded: the same seed gives the same sequence.
  Wind a(s), b(s);
  for (int k = 0; k < 100; ++k) EXPECT_EQ(a.step(k * dt, dt, 5.0, 5.0), b.step(k * dt, dt, 5.0, 5.0));
}

TEST(Wind, TheTurbulenceAxesFollowTheMeanWindTheFlightIsIn) {
  // The plan's own wind (a background that step() does not return) turns the axes as the simulator's
  // steady wind does: the same seed gives the same gusts about the same mean wind, whoever knew of it.
  WindSettings known, unknown;
  known.turbulence = unknown.turbulence = Turbulence::Moderate;
  known.seed = unknown.seed = 7;
  unknown.steady = Vec3(-3.0, 4.0, 0.0);
  Wind a(known, unknown.steady), b(unknown), c(known);
  const double dt = 1e-3;
  double differs = 0.0;
  for (int k = 0; k < 2000; ++k) {
    const Vec3 ga = a.step(k * dt, dt, 10.0, 5.0), gb = b.step(k * dt, dt, 10.0, 5.0) - unknown.steady, gc = c.step(k * dt, dt, 10.0, 5.0);
    EXPECT_LT((ga - gb).norm(), 1e-12);
    differs = std::max(differs, (gc - gb).norm());  // without the background: the axes along x
  }
  EXPECT_GT(differs, 0.1);
}

TEST(Wind, TheGustRisesAsOneMinusCosineAndDragIsLinearPlusQuadratic) {
  WindSettings s;
  s.gust_amplitude = 4.0;
  s.gust_direction = Vec3(0.0, 2.0, 0.0);
  s.gust_start = 1.0;
  s.gust_length = 0.5;
  Wind w(s);
  EXPECT_NEAR(w.step(0.9, 1e-3, 5, 0).norm(), 0.0, 1e-12);
  EXPECT_NEAR(w.step(1.5, 1e-3, 5, 0).y(), 4.0, 1e-9);   // peak at start + length
  EXPECT_NEAR(w.step(1.25, 1e-3, 5, 0).y(), 2.0, 1e-9);  // half way up
  EXPECT_NEAR(w.step(2.01, 1e-3, 5, 0).norm(), 0.0, 1e-12);
  // Linear drag alone, then with the quadratic term: air velocity (1, -3, 0), |v - w| = sqrt(10).
  AeroParams linear;
  linear.linear_drag = {0.1, 0.1, 0.1};
  linear.quadratic_drag = 0.0;
  EXPECT_LT((aero_force(linear, Vec3(1.0, 0.0, 0.0), Vec3(0.0, 3.0, 0.0)) - Vec3(-0.1, 0.3, 0.0)).norm(), 1e-12);
  AeroParams both = linear;
  both.quadratic_drag = 0.03;
  const double k = 0.1 + 0.03 * std::sqrt(10.0);
  EXPECT_LT((aero_force(both, Vec3(1.0, 0.0, 0.0), Vec3(0.0, 3.0, 0.0)) - Vec3(-k, 3.0 * k, 0.0)).norm(), 1e-9);
  EXPECT_THROW(parse_turbulence("strong"), InputError);
}

TEST(MonteCarlo, SteadyWindAndMassErrorAreRejectedAndRunsAreReproducible) {
  const PlanResult& plan = qjtest::default_mission_plan_1e5();
  ASSERT_TRUE(succeeded(plan.info.status));
  McSettings s;
  s.runs = 24;
  s.wind_speed = 3.0;
  s.mass_scale = 1.1;
  s.seed = 9;
  std::atomic<bool> stop{false};
  const McResult a = monte_carlo(Params{}, default_preset(), plan.trajectory, plan.info.energy, s, {}, stop);
  s.threads = 1;
  const McResult b = monte_carlo(Params{}, default_preset(), plan.trajectory, plan.info.energy, s, {}, stop);
  ASSERT_EQ(a.runs.size(), 24u);
  for (std::size_t i = 0; i < a.runs.size(); ++i) EXPECT_EQ(a.runs[i].metrics.rms_pos_err, b.runs[i].metrics.rms_pos_err);
  // Offset-free: the outer loop's integral action holds the track in steady wind with 10 % more mass.
  EXPECT_EQ(a.divergences, 0);
  EXPECT_EQ(a.failures, 0);
  const auto j = a.summary();
  EXPECT_LE(j["rms_pos_err_m"]["p95"].get<double>(), 0.10);
  EXPECT_LE(j["completion_time_s"]["p95"].get<double>(), plan.info.tf + 1.0);
  for (const char* key : {"rms_pos_err_m", "completion_time_s", "energy_J"})
    for (const char* q : {"p50", "p95", "max"}) EXPECT_TRUE(j[key].contains(q)) << key << q;
  // Without the integral action (and the disturbance observer) the vehicle settles off the goal and misses
  // the completion window.
  ControllerSettings no_ki = default_preset();
  no_ki.position_integral_gain = 0.0;
  no_ki.disturbance_observer_time = 0.0;
  const McResult c = monte_carlo(Params{}, no_ki, plan.trajectory, plan.info.energy, s, {}, stop);
  EXPECT_GT(c.summary()["rms_pos_err_m"]["p50"].get<double>(), j["rms_pos_err_m"]["p50"].get<double>());
}

TEST(MonteCarlo, AStreamedTableIsTheKeptOneAndHoldsNoRuns) {
  // mc streams mc.csv through on_run and keeps no runs (100,000 runs hold their tally, not a table): the
  // streamed rows, in run order on two threads, and the summary must be those of the kept runs.
  const PlanResult& plan = qjtest::default_mission_plan_1e5();
  ASSERT_TRUE(succeeded(plan.info.status));
  McSettings s;
  s.runs = 16;
  s.wind_speed = 4.0;
  s.turbulence = Turbulence::Light;
  s.seed = 77;
  s.threads = 2;
  std::atomic<bool> stop{false};
  const McResult kept = monte_carlo(Params{}, default_preset(), plan.trajectory, plan.info.energy, s, {}, stop);
  std::vector<std::vector<double>> rows;
  s.keep_runs = false;
  s.on_run = [&rows](const McRun& r) { rows.push_back(mc_row(r)); };
  const McResult streamed = monte_carlo(Params{}, default_preset(), plan.trajectory, plan.info.energy, s, {}, stop);
  EXPECT_TRUE(streamed.runs.empty());
  EXPECT_EQ(streamed.run_count(), 16);
  const Table t = kept.table();
  ASSERT_EQ(rows.size(), t.rows());
  for (std::size_t r = 0; r < rows.size(); ++r) {
    ASSERT_EQ(rows[r].size(), t.columns().size());
    for (std::size_t c = 0; c < rows[r].size(); ++c) EXPECT_EQ(rows[r][c], t.at(r, c)) << "row " << r << " " << t.columns()[c];
  }
  nlohmann::json a = kept.summary(), b = streamed.summary();
  a.erase("wall_time_s");
  b.erase("wall_time_s");
  EXPECT_EQ(a, b);
  EXPECT_EQ(streamed.failures, kept.failures);
  // A stop: the runs that finished come out in order and the tally counts exactly those.
  std::atomic<bool> stop_now{false};
  rows.clear();
  s.on_run = [&](const McRun& r) {
    rows.push_back(mc_row(r));
    if (rows.size() == 5) stop_now = true;
  };
  const McResult part = monte_carlo(Params{}, default_preset(), plan.trajectory, plan.info.energy, s, {}, stop_now);
  EXPECT_GE(rows.size(), 5u);
  EXPECT_LT(rows.size(), 16u);
  EXPECT_EQ(part.run_count(), static_cast<int>(rows.size()));
  for (std::size_t r = 1; r < rows.size(); ++r) EXPECT_LT(rows[r - 1][0], rows[r][0]) << "in run order";
}

TEST(MonteCarloCli, WritesTheTablesAndRejectsBadFlags) {
  qjtest::ScratchDir dir("mc-cli");
  const auto plan = dir.path / "plan";
  ASSERT_EQ(qjtest::run_quadjoule("plan --tolerance 1e-4 --out " + plan.string()).exit_code, 0);
  const auto r = qjtest::run_quadjoule("mc -n 6 --wind 2 --turbulence light --plan " + plan.string() + " --json --out " + (dir.path / "mc").string());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const auto j = nlohmann::json::parse(r.output.substr(r.output.find('{')));
  EXPECT_EQ(j["runs"].get<int>(), 6);
  for (const char* key : {"failures", "divergences", "rms_pos_err_m", "completion_time_s", "energy_J"}) EXPECT_TRUE(j.contains(key)) << key;
  EXPECT_TRUE(std::filesystem::exists(dir.path / "mc" / "mc.csv"));
  EXPECT_EQ(qjtest::run_quadjoule("mc --turbulence strong --out " + (dir.path / "bad").string()).exit_code, 2);
  EXPECT_FALSE(std::filesystem::exists(dir.path / "bad"));
}

namespace {
/// The default mission at 1e-5, planned once per test suite run (tests/fixture_plan.hpp).
const PlanResult& default_plan() { return qjtest::default_mission_plan_1e5(); }
}  // namespace

TEST(Sensors, FilterFedFlightTracksTheNominalPlanAndIsReproducible) {
  const PlanResult& plan = default_plan();
  ASSERT_TRUE(succeeded(plan.info.status));
  SensorSettings ss;
  ss.seed = 5;
  TrackOptions opt;
  opt.sensors = ss;
  const TrackResult a = track_plan(Params{}, Params{}, default_preset(), plan.trajectory, plan.info.energy, opt);
  const TrackMetrics& m = a.metrics;
  EXPECT_FALSE(m.diverged);
  EXPECT_GE(m.completion_time, 0.0);
  EXPECT_LE(m.completion_time, plan.info.tf + 1.0);
  EXPECT_LT(m.rms_pos_err, 0.03);  // 2 cm fixes: centimetres, against 0.05 cm on the true state
  ASSERT_TRUE(m.estimation.used);
  EXPECT_LT(m.estimation.rms_position_error, 0.015);
  EXPECT_LT(m.estimation.rms_attitude_error, 0.5 * 3.14159 / 180);
  EXPECT_GT(m.estimation.fixes_fused, 400);  // 5 s of alignment and the flight at 50 Hz
  EXPECT_EQ(m.estimation.fixes_refused, 0);
  EXPECT_NEAR(m.estimation.nis_mean, 4.0, 0.6);
  // Seeded: the same seed flies the same flight; another seed another one.
  const TrackResult b = track_plan(Params{}, Params{}, default_preset(), plan.trajectory, plan.info.energy, opt);
  EXPECT_EQ(a.metrics.rms_pos_err, b.metrics.rms_pos_err);
  EXPECT_EQ(a.metrics.estimation.nis_mean, b.metrics.estimation.nis_mean);
  opt.sensors->seed = 6;
  const TrackResult c = track_plan(Params{}, Params{}, default_preset(), plan.trajectory, plan.info.energy, opt);
  EXPECT_NE(a.metrics.rms_pos_err, c.metrics.rms_pos_err);
  // The recorded estimate differs from the truth, by about the filter's error.
  const Table& t = a.series;
  const auto col = [&](const char* name) {
    const auto& names = t.columns();
    return static_cast<std::size_t>(std::find(names.begin(), names.end(), name) - names.begin());
  };
  double diff = 0.0;
  for (std::size_t i = 0; i < t.rows(); ++i) diff = std::max(diff, std::abs(t.at(i, col("x_est_m")) - t.at(i, col("x_m"))));
  EXPECT_GT(diff, 1e-4);
  EXPECT_LT(diff, 0.1);
}

TEST(Sensors, InnovationsAreConsistentOverManyFlights) {
  // On the nominal model the mean NIS over every fix of 16 seeded flights lies within 10 % of its
  // dimension 4 (the filter's 100 Hz discretisation of the flip adds a little; a filter told its fixes are
  // half as noisy as they are reads about 10, see the next check).
  const PlanResult& plan = default_plan();
  ASSERT_TRUE(succeeded(plan.info.status));
  McSettings s;
  s.runs = 16;
  s.sensors = SensorSettings{};
  std::atomic<bool> stop{false};
  const McResult r = monte_carlo(Params{}, default_preset(), plan.trajectory, plan.info.energy, s, {}, stop);
  double nis = 0.0, fixes = 0.0;
  for (const McRun& run : r.runs) {
    nis += run.metrics.estimation.nis_mean * static_cast<double>(run.metrics.estimation.fixes_fused);
    fixes += static_cast<double>(run.metrics.estimation.fixes_fused);
    EXPECT_FALSE(run.metrics.diverged);
  }
  EXPECT_NEAR(nis / fixes, 4.0, 0.4) << fixes << " fixes";
}

TEST(Sensors, NonFiniteSamplesAreRefusedAndNeverReachTheRotors) {
  const PlanResult& plan = default_plan();
  ASSERT_TRUE(succeeded(plan.info.status));
  SensorSettings ss;
  ss.fault_probability = 0.05;  // one IMU output and one fix in twenty are NaN
  TrackOptions opt;
  opt.sensors = ss;
  const TrackResult r = track_plan(Params{}, Params{}, default_preset(), plan.trajectory, plan.info.energy, opt);
  EXPECT_FALSE(r.metrics.diverged);
  EXPECT_GE(r.metrics.completion_time, 0.0);
  EXPECT_GT(r.metrics.estimation.imu_refused, 10);
  EXPECT_GT(r.metrics.estimation.fixes_refused, 10);
  const auto& names = r.series.columns();
  for (std::size_t i = 0; i < r.series.rows(); ++i)
    for (std::size_t c = 0; c < names.size(); ++c)
      if (names[c].find("_cmd_") != std::string::npos || names[c].find("est") != std::string::npos)
        ASSERT_TRUE(std::isfinite(r.series.at(i, c))) << names[c];
}

TEST(MonteCarlo, TheRobustnessCaseMeetsItsTrackingAndCompletionTargetsWithoutADivergence) {
  // The robustness target: 200 seeds, 3 m/s wind from a random direction, moderate Dryden turbulence,
  // 2 cm position fixes, a MEMS IMU, mass +10 %: p95 RMS <= 10 cm, p95 completion <= tf* + 1 s, no
  // divergence.
  const PlanResult& plan = default_plan();
  ASSERT_TRUE(succeeded(plan.info.status));
  McSettings s = robustness_case(1);
  s.runs = 200;
  std::atomic<bool> stop{false};
  const McResult r = monte_carlo(Params{}, default_preset(), plan.trajectory, plan.info.energy, s, {}, stop);
  const auto j = r.summary();
  EXPECT_EQ(r.divergences, 0);
  EXPECT_EQ(r.failures, 0);
  EXPECT_LE(j["rms_pos_err_m"]["p95"].get<double>(), 0.10);
  EXPECT_LE(j["completion_time_s"]["p95"].get<double>(), plan.info.tf + 1.0);
}

// --- Recovery mode (docs/tracker.md, "Recovery") -----------------------------------------------------------

// Single runs of the Monte Carlo cases, flown alone, sit in suites named Regression... (label
// `regression`) beside the tests of the same mechanism.

TEST(RegressionRecovery, TheFlightsTheCascadeLostAreRecoveredAndComplete) {
  // The default preset without its disturbance observer, without the slew bound on the attitude offset
  // and with a linear hover loop past the plan's end (the observer, the bound and the square-root hover
  // loop each keep some of these flights from the limit cycle: with the last alone run 990 below is not
  // lost), with and without its recovery mode, on the default plan.
  const PlanResult& plan = qjtest::default_mission_plan();
  ASSERT_TRUE(succeeded(plan.info.status));
  ControllerSettings on = default_preset();
  on.disturbance_observer_time = 0.0;
  on.offset_rate_max = 0.0;
  on.hover_jerk_max = 0.0;
  ControllerSettings off = on;
  off.recovery.enabled = false;
  // Runs of the robustness case (`mc --wind 3 --turbulence moderate --mass-scale 1.1 --sensors`) that the
  // cascade without recovery lost in the braking to hover after the final flip: seed 5151 run 919, seed
  // 6262 runs 551 and 1299. Their gusts were the Dryden filters' artefact (states whose variance followed
  // the airspeed, docs/robustness.md): with the variance kept, none of 6000 runs of those seeds is lost
  // even without the recovery mode and the observer.
  for (const auto& [seed, run] : {std::pair{5151u, 919}, std::pair{6262u, 551}, std::pair{6262u, 1299}}) {
    const McSettings s = robustness_case(seed);
    const Params plant = mismatched_plant(Params{}, s);
    const McRun flown = mc_run(plant, Params{}, off, plan.trajectory, plan.info.energy, s, run, false).first;
    EXPECT_FALSE(flown.metrics.diverged) << seed << "/" << run;
    EXPECT_GE(flown.metrics.completion_time, 0.0) << seed << "/" << run;
  }
  // 10 m/s wind, moderate turbulence, sensors (`mc --wind 10 --turbulence moderate --sensors --seed 4711`,
  // with `disturbance_observer_time: 0`): without the recovery mode 37 of 1000 runs pitch into an
  // oscillation and are lost; with it all 37 complete, each after one entry. Three of them:
  McSettings w;
  w.wind_speed = 10.0;
  w.turbulence = Turbulence::Moderate;
  w.sensors = SensorSettings{};
  w.seed = 4711;
  const Params plant = mismatched_plant(Params{}, w);
  for (const int run : {10, 306, 990}) {
    EXPECT_TRUE(mc_run(plant, Params{}, off, plan.trajectory, plan.info.energy, w, run, false).first.metrics.diverged) << run;
    const McRun kept = mc_run(plant, Params{}, on, plan.trajectory, plan.info.energy, w, run, false).first;
    EXPECT_FALSE(kept.metrics.diverged) << run;
    EXPECT_GE(kept.metrics.completion_time, 0.0) << run;
    EXPECT_GE(kept.metrics.recovery_entries, 1) << run;
    EXPECT_FALSE(kept.metrics.recovering_at_end) << run;
    EXPECT_LE(kept.metrics.rms_pos_err, 0.10) << run;
    // With the slew bound (2 rad/s, the default) and still no recovery mode nor observer,
    // the pitch demand no longer outruns the rotors: each completes on time, without an entry.
    ControllerSettings slewed = off;
    slewed.offset_rate_max = default_preset().offset_rate_max;
    const McRun bounded = mc_run(plant, Params{}, slewed, plan.trajectory, plan.info.energy, w, run, false).first;
    EXPECT_FALSE(bounded.metrics.diverged) << run;
    EXPECT_GE(bounded.metrics.completion_time, 0.0) << run;
    EXPECT_LE(bounded.metrics.completion_time, plan.info.tf + 0.5) << run;
    EXPECT_LT(bounded.metrics.completion_time, kept.metrics.completion_time - 2.0) << run << ": the recovery costs seconds";
  }
}

TEST(Recovery, NoDivergenceInSeededDisturbedFlights) {
  // 300 flights of the robustness case on the default plan; seed 6262 also holds run 526, which enters the
  // recovery mode. No flight is lost, none fails to complete, and the recovery mode stays out of nearly all.
  const PlanResult& plan = qjtest::default_mission_plan();
  McSettings s = robustness_case(6262);
  s.runs = 300;
  std::atomic<bool> stop{false};
  const McResult r = monte_carlo(Params{}, default_preset(), plan.trajectory, plan.info.energy, s, {}, stop);
  EXPECT_EQ(r.divergences, 0);
  EXPECT_EQ(r.failures, 0);
  EXPECT_LE(r.recovered, 3);
  EXPECT_EQ(r.summary()["runs_with_recovery"].get<int>(), r.recovered);
}

TEST(RegressionRecovery, AHoverInModerateTurbulenceCanLeaveTheRecoveryMode) {
  // Run 23 of seed 1616 of the 5 m/s unknown-wind case, flown without the slew bound on the attitude offset
  // and with the recovery's tilt bound at 0.6 rad throughout: it enters the recovery mode after the plan's
  // final flip. Gusts of several m/s on the quadratic drag keep the hover's speed above 0.3 m/s and its
  // attitude error above 0.05 rad most of the time, so with exit thresholds of 0.3 m/s and 0.05 rad it is
  // still recovering 15 s later and never completes; with 0.5 m/s and 0.1 rad (the defaults) it leaves and
  // completes.
  qjtest::ScratchDir dir("recovery-exit");
  const std::string unslewed = qjtest::kWithoutSlewBoundOrStagedRecoveryTilt;
  const qjtest::Replay now = qjtest::replay_unknown_wind_run(1616, 23, dir.path / "now", " --controller " + dir.file("unslewed.yaml", unslewed));
  ASSERT_EQ(now.exit_code, 0) << now.output;
  EXPECT_EQ(now.outcome(), "completed") << now.output;
  EXPECT_EQ(now.recovery_entries(), 1) << now.output;
  const std::string tight_exit = "offset_rate_max: 0\nrecovery: {tilt_limit: 0.6, hold_tilt_limit: 0.6, exit_speed: 0.3, exit_attitude_error: 0.05}\n";
  const qjtest::Replay tight = qjtest::replay_unknown_wind_run(1616, 23, dir.path / "tight", " --controller " + dir.file("tight_exit.yaml", tight_exit));
  EXPECT_EQ(tight.outcome(), "not completed") << tight.output;
  EXPECT_TRUE(tight.recovering_at_end()) << tight.output;
  // Even with those tight exit thresholds, a recovery tilt bound of 0.9 rad throughout (not the default:
  // docs/robustness.md) holds the hover in those gusts closely enough to leave (speed median 0.26 m/s
  // while recovering; 0.74 m/s at 0.6 rad).
  const qjtest::Replay tilted = qjtest::replay_unknown_wind_run(1616, 23, dir.path / "tilted",
      " --controller " + dir.file("tilted.yaml", "offset_rate_max: 0\nrecovery: {tilt_limit: 0.9, exit_speed: 0.3, exit_attitude_error: 0.05}\n"));
  EXPECT_EQ(tilted.outcome(), "completed") << tilted.output;
  EXPECT_EQ(tilted.recovery_entries(), 1) << tilted.output;
  // With the slew bound (the default) the flip is flown without entering the recovery.
  const qjtest::Replay slewed = qjtest::replay_unknown_wind_run(1616, 23, dir.path / "slewed");
  EXPECT_EQ(slewed.outcome(), "completed") << slewed.output;
  EXPECT_EQ(slewed.recovery_entries(), 0) << slewed.output;
}

TEST(ThrustHeadroom, TheCollectiveIsCappedBelowTheFullRangeAndTheSeedPresetKeepsIt) {
  // A vehicle 20 m below its reference asks for more thrust than the rotors give. With thrust_headroom h
  // the collective stops at (1 - h) 4 cT O_max^2, so every rotor keeps room for roll and pitch; the seed
  // preset (h = 0) and the setting at 0 keep the full range.
  const PlanResult& plan = qjtest::default_mission_plan();
  const VehicleParams v = Params{}.vehicle;
  const double full = 4.0 * v.cT * v.rotor_speed_max * v.rotor_speed_max;
  EXPECT_EQ(seed_preset().thrust_headroom, 0.0);
  EXPECT_EQ(default_preset().thrust_headroom, 0.07);
  for (const double h : {0.0, 0.07, 0.2}) {
    ControllerSettings s = default_preset();
    s.thrust_headroom = h;
    s.recovery.enabled = false;
    Controller c(Params{}, s, make_reference(plan.trajectory, s.Ts, s.horizon + 2));
    Measurement m = measure(Plant(Params{}).hover_state());
    m.position.z() -= 20.0;
    const ControlOutput out = c.step(m);
    EXPECT_NEAR(out.wrench(0), (1.0 - h) * full, 1e-9 * full) << h;
  }
}

// The thrust headroom in the 5 m/s unknown-wind case (seed 1616, its first 60 runs, plan made once): with
// the default 7 % fewer flights enter the recovery mode than on the full collective range. Measured: 5
// with it, 15 without (thrust_headroom 0); no flight lost either way.
TEST(ThrustHeadroom, InTheUnknownWindCaseFewerFlightsEnterTheRecoveryWithIt) {
  qjtest::ScratchDir dir("thrust-headroom-mc");
  const qjtest::McSummary with = qjtest::unknown_wind_summary(1616, 60, dir.path / "with");
  ASSERT_EQ(with.exit_code, 0) << with.output;
  EXPECT_EQ(with.count("divergences"), 0) << with.output;
  const qjtest::McSummary without = qjtest::unknown_wind_summary(1616, 60, dir.path / "without",
                                                                 " --controller " + dir.file("full.yaml", "thrust_headroom: 0\n"));
  ASSERT_EQ(without.exit_code, 0) << without.output;
  EXPECT_GT(without.count("runs_with_recovery"), 2 * with.count("runs_with_recovery")) << with.output << without.output;
}

TEST(RegressionThrustHeadroom, ARunTheFullCollectiveLostIsFlownWithoutARecovery) {
  // Run 6 of seed 1616 of the 5 m/s unknown-wind case, flown without the slew bound on the position loop's
  // attitude offset and with the recovery's tilt bound at 0.6 rad throughout: in the plan's full-thrust
  // acceleration into the wind, the position loop asks for more than the rotors give; with the whole
  // collective range all four rotors sit at O_max, roll and pitch have no authority left, and the flight
  // enters the recovery mode twice (three times with a rejoin that decays exponentially instead of the
  // blend) and never completes. With the default 7 % headroom it completes without one
  // (docs/robustness.md).
  qjtest::ScratchDir dir("thrust-headroom");
  const std::string unslewed = qjtest::kWithoutSlewBoundOrStagedRecoveryTilt + qjtest::kLinearWhilePlanFlown;
  const qjtest::Replay with = qjtest::replay_unknown_wind_run(1616, 6, dir.path / "with", " --controller " + dir.file("unslewed.yaml", unslewed));
  ASSERT_EQ(with.exit_code, 0) << with.output;
  EXPECT_EQ(with.outcome(), "completed") << with.output;
  EXPECT_EQ(with.recovery_entries(), 0) << with.output;
  const qjtest::Replay without = qjtest::replay_unknown_wind_run(1616, 6, dir.path / "without",
                                                                 " --controller " + dir.file("full.yaml", unslewed + "thrust_headroom: 0\n"));
  EXPECT_EQ(without.outcome(), "not completed") << without.output;
  EXPECT_EQ(without.recovery_entries(), 2) << without.output;
  // With the slew bound (the default) the flight completes without a recovery even on the full collective
  // range: the gust's roll and pitch demand no longer outruns the rotors.
  const qjtest::Replay slewed = qjtest::replay_unknown_wind_run(1616, 6, dir.path / "slewed", " --controller " + dir.file("slewed.yaml", "thrust_headroom: 0\n" + qjtest::kLinearWhilePlanFlown));
  EXPECT_EQ(slewed.outcome(), "completed") << slewed.output;
  EXPECT_EQ(slewed.recovery_entries(), 0) << slewed.output;
}

namespace {
struct PushedStep {
  Vec3 attitude_ref;  ///< the controller's roll, pitch, yaw reference [rad]
  Vec3 plan_euler;    ///< the plan's own attitude at that step [rad]
};
/// The default mission's plan flown by `s`'s controller on a vehicle that sits exactly on the reference,
/// until step `from`, from which on it is 3 m beside it (y): steps from .. from + steps - 1.
std::vector<PushedStep> pushed_sideways(const ControllerSettings& s, long from, int steps) {
  const PlanResult& plan = qjtest::default_mission_plan();
  const ReferenceTable table = make_reference(plan.trajectory, s.Ts, s.horizon + 2);
  Controller c(Params{}, s, table);
  Measurement m = measure(Plant(Params{}).hover_state());
  std::vector<PushedStep> out;
  for (long k = 0; k < from + steps; ++k) {
    const ReferencePoint& r = table.at(k);
    m.position = r.position;
    m.velocity = r.velocity;
    m.euler = r.euler;
    if (k >= from) m.position.y() -= 3.0;
    const ControlOutput o = c.step(m);
    if (k >= from) out.push_back({o.attitude_ref, r.euler});
  }
  return out;
}
}  // namespace

TEST(OffsetRate, TheCorrectionToThePlansAttitudeIsSlewedWhileThePlanIsFlownAndFreedPastItsEnd) {
  // A vehicle 3 m beside its reference: the position loop asks for a large roll at once. With
  // offset_rate_max r the roll reference leaves the plan's own by at most r Ts per step; with 0 (the seed
  // preset's) it jumps. Past the plan's end the bound grows by offset_rate_growth, so there the same
  // demand is met within a few steps. After a new reference the bound starts afresh (no slew across it).
  const PlanResult& plan = qjtest::default_mission_plan();
  EXPECT_EQ(seed_preset().offset_rate_max, 0.0);
  EXPECT_EQ(default_preset().offset_rate_max, 2.0);
  EXPECT_EQ(default_preset().offset_rate_growth, 100.0);
  const auto roll_offsets = [](const ControllerSettings& s, long from, int steps) {
    std::vector<double> offsets;
    for (const PushedStep& p : pushed_sideways(s, from, steps)) offsets.push_back(p.attitude_ref(0) - p.plan_euler(0));
    return offsets;
  };
  ControllerSettings s = default_preset();
  s.recovery.enabled = false;
  const long mid = static_cast<long>(1.0 / s.Ts);
  const std::vector<double> slewed = roll_offsets(s, mid, 10);
  // The first offset moves by at most r Ts from the tracked plan's (about 0); each next by at most r Ts.
  EXPECT_LE(std::abs(slewed[0]), s.offset_rate_max * s.Ts + 0.01);
  for (std::size_t i = 1; i < slewed.size(); ++i)
    EXPECT_LE(std::abs(slewed[i] - slewed[i - 1]), s.offset_rate_max * s.Ts + 1e-9) << i;
  EXPECT_GT(std::abs(slewed.back()), 5.0 * s.offset_rate_max * s.Ts) << "rad: the bound, not the loop, sets the pace";
  ControllerSettings unbounded = s;
  unbounded.offset_rate_max = 0.0;
  const std::vector<double> free = roll_offsets(unbounded, mid, 2);
  EXPECT_GT(std::abs(free[0]), 0.3) << "rad: without the bound the demand comes at once";
  // Well past the plan's end (1 s: 2 + 100 rad/s) the bound has reached offset_rate_hover_max: the
  // demand is met at 4 rad/s, twice the pace of the flight, not at once. With no such limit (0) it comes
  // at once.
  EXPECT_EQ(default_preset().offset_rate_hover_max, 4.0);
  const long past_end = static_cast<long>((plan.info.tf + 1.0) / s.Ts);
  const std::vector<double> late = roll_offsets(s, past_end, 6);
  const std::vector<double> late_free = roll_offsets(unbounded, past_end, 2);
  ASSERT_GT(std::abs(late_free[0]), 0.3);
  EXPECT_LE(std::abs(late[0]), s.offset_rate_hover_max * s.Ts + 0.01);
  for (std::size_t i = 1; i < late.size(); ++i) {
    EXPECT_LE(std::abs(late[i] - late[i - 1]), s.offset_rate_hover_max * s.Ts + 1e-9) << i;
    EXPECT_GT(std::abs(late[i] - late[i - 1]), s.offset_rate_max * s.Ts + 1e-6) << i << ": faster than in flight";
  }
  ControllerSettings no_limit = s;
  no_limit.offset_rate_hover_max = 0.0;
  EXPECT_NEAR(roll_offsets(no_limit, past_end, 2)[0], late_free[0], 1e-9);
}

// The hover limits in the 5 m/s unknown-wind case (seed 1616, its first 60 runs, plan made once): with
// them fewer flights enter the recovery mode after the plan's end. Measured: 5 with them, 22 without
// (kWithoutHoverLimits); no flight lost either way (the losses they prevent are a few in 1000: the
// replays below).
TEST(HoverLimits, InTheUnknownWindCaseFewerFlightsEnterTheRecoveryWithThem) {
  qjtest::ScratchDir dir("hover-limits-mc");
  const qjtest::McSummary with = qjtest::unknown_wind_summary(1616, 60, dir.path / "with");
  ASSERT_EQ(with.exit_code, 0) << with.output;
  EXPECT_EQ(with.count("divergences"), 0) << with.output;
  const qjtest::McSummary without = qjtest::unknown_wind_summary(1616, 60, dir.path / "without",
                                                                 " --controller " + dir.file("without.yaml", qjtest::kWithoutHoverLimits));
  ASSERT_EQ(without.exit_code, 0) << without.output;
  EXPECT_GT(without.count("runs_with_recovery"), 3 * with.count("runs_with_recovery")) << with.output << without.output;
}

// A steady 10 m/s wind unknown to the plan, on the drag model, with a 10 m/s margin (seed 7373, 30 runs, no
// turbulence): with the linear position loop the roll and pitch correction swings from one side to the
// other at the slew bound and grows, and 10 flights stray more than 1 m from their plan; with the
// square-root law while the plan is flown (plan_jerk_max, the default) none does, and fewer need the
// recovery (docs/robustness.md).
TEST(PlanJerk, InASteadyTenMetrePerSecondWindNoFlightStraysAMetreWithTheShapedLaw) {
  qjtest::ScratchDir dir("plan-jerk");
  const std::string drag = std::string(QUADJOULE_SOURCE_DIR) + "/presets/drag_model.yaml";
  const std::string mission = dir.file("mission.yaml", "goal: [10, 25, 15]\nuncertainty: {wind: 10}\n");
  const auto plan = dir.path / "plan";
  ASSERT_EQ(qjtest::run_quadjoule("plan --params " + drag + " --mission " + mission + " --tolerance 1e-4 --out " + plan.string()).exit_code, 0);
  const auto fly = [&](const std::string& name, const std::string& controller) {
    const auto out = dir.path / name;
    const auto r = qjtest::run_quadjoule("mc -n 30 --plan " + plan.string() + " --params " + drag + " --wind 10 --sensors --seed 7373" +
                                         controller + " --out " + out.string());
    EXPECT_EQ(r.exit_code, 0) << r.output;
    return qjtest::read_json(out / "mc.json");
  };
  const nlohmann::json shaped = fly("shaped", "");
  const nlohmann::json linear = fly("linear", " --controller " + dir.file("linear.yaml", "plan_jerk_max: 0\n"));
  EXPECT_EQ(shaped.at("max_deviation_over").at("1_m").get<int>(), 0) << shaped.dump();
  EXPECT_GE(linear.at("max_deviation_over").at("1_m").get<int>(), 5) << linear.dump();
  EXPECT_EQ(shaped.at("divergences").get<int>(), 0);
  EXPECT_LT(shaped.at("runs_with_recovery").get<int>(), linear.at("runs_with_recovery").get<int>());
}

TEST(RegressionHoverLimits, TheFlightsLostAtThePlansEndWithoutThemComplete) {
  // Flights of the 5 m/s unknown-wind case (plan made once) lost at the plan's end:
  // - seed 1818 run 345 and seed 2020 run 592, lost without the hover limits (kWithoutHoverLimits). Each
  //   ends its final flip off the goal and moving away; past the plan's end the unlimited slew bound let
  //   the hover loop's roll demand through within 50 ms (0.3 -> 1.2 rad), the MPC rolled at 9-10 rad/s,
  //   and the recovery could not stop the roll;
  // - seed 2525 run 694, lost with the slew bound limited to 4 rad/s alone: the hover loop's references
  //   swing from roll to pitch and back at up to 0.9 rad, each swing larger.
  // With both hover limits (offset_rate_hover_max 4 rad/s, hover_tilt_limit 0.9 rad; the defaults) all
  // three complete (docs/robustness.md).
  qjtest::ScratchDir dir("hover-limit");
  const std::string without_limits = dir.file("without_hover_limits.yaml", qjtest::kWithoutHoverLimits + qjtest::kLinearWhilePlanFlown);
  const std::string rate_only = dir.file("rate_only.yaml", "hover_tilt_limit: 0\nhover_jerk_max: 0\n" + qjtest::kLinearWhilePlanFlown);
  for (const auto& [seed, run, lost_with] : {std::tuple{1818, 345, without_limits}, std::tuple{2020, 592, without_limits},
                                            std::tuple{2525, 694, rate_only}}) {
    const qjtest::Replay limited = qjtest::replay_unknown_wind_run(seed, run, dir.path / "limited");
    ASSERT_EQ(limited.exit_code, 0) << limited.output;
    EXPECT_EQ(limited.outcome(), "completed") << limited.output;
    const qjtest::Replay lost = qjtest::replay_unknown_wind_run(seed, run, dir.path / "lost", " --controller " + lost_with);
    EXPECT_EQ(lost.outcome(), "diverged") << lost.output;
  }
}

TEST(HoverTilt, PastThePlansEndTheTiltReferenceStaysWithinTheHoverBound) {
  // A vehicle 3 m beside the goal after the plan's end, the slew bound off so the demand comes at once:
  // the position loop asks for a large lean, and hover_tilt_limit scales the horizontal demand down to
  // it. Without the bound (0, the seed preset's) the same demand leans further. While the plan is flown the
  // bound does not apply.
  const PlanResult& plan = qjtest::default_mission_plan();
  EXPECT_EQ(default_preset().hover_tilt_limit, 0.9);
  EXPECT_EQ(seed_preset().hover_tilt_limit, 0.0);
  ControllerSettings s = default_preset();
  s.recovery.enabled = false;
  s.offset_rate_max = 0.0;
  const auto tilt_ref = [](const ControllerSettings& cs, long k_push) {
    const Vec3 a = pushed_sideways(cs, k_push, 1).front().attitude_ref;
    return std::acos(std::cos(a(0)) * std::cos(a(1)));
  };
  const long past_end = static_cast<long>((plan.info.tf + 0.5) / s.Ts);
  ControllerSettings unbounded = s;
  unbounded.hover_tilt_limit = 0.0;
  EXPECT_GT(tilt_ref(unbounded, past_end), 1.0) << "rad: the demand without the bound";
  EXPECT_LE(tilt_ref(s, past_end), s.hover_tilt_limit + 1e-9);
  EXPECT_GT(tilt_ref(s, past_end), s.hover_tilt_limit - 1e-6) << "rad: the bound binds, the demand is not cut further";
  const long mid = static_cast<long>(1.0 / s.Ts);
  EXPECT_NEAR(tilt_ref(s, mid), tilt_ref(unbounded, mid), 1e-12) << "rad: in flight the bound is off";
}

TEST(RegressionHoverLimits, WithTheShapedHoverLoopTheHoverAtTheGoalDoesNotSwingAtTheTiltBound) {
  // Seed 1818 run 345 of the 5 m/s unknown-wind case (plan made once; one of the flights the hover limits
  // save, above) ends its final flip 0.6 m past the goal and moving on. With a linear hover loop
  // (hover_jerk_max 0) the demand reverses later than the 4 rad/s slew bound lets the tilt follow: the
  // roll reference swings between the +-0.9 rad tilt bound for three seconds and the flight completes at
  // 7.725 s. With the square-root shaping (the default, 40 m/s^3) the first swing is the last one, and the
  // flight completes at 5.70 s (docs/robustness.md).
  EXPECT_EQ(default_preset().hover_jerk_max, 40.0);
  EXPECT_EQ(seed_preset().hover_jerk_max, 0.0);
  qjtest::ScratchDir dir("hover-jerk");
  // Completion [s] and the largest roll reference [rad] from 1 s past the plan's end on.
  const auto fly = [&](const std::string& name, const std::string& controller) {
    const qjtest::Replay r = qjtest::replay_unknown_wind_run(1818, 345, dir.path / name, controller.empty() ? "" : " --controller " + controller);
    EXPECT_EQ(r.exit_code, 0) << r.output;
    const nlohmann::json& j = r.track;
    EXPECT_TRUE(j["completed"].get<bool>()) << name;
    const double completion = j["completion_time_s"].get<double>(), tf = completion - j["completion_excess_s"].get<double>();
    const Table csv = read_csv((dir.path / name / "track.csv").string());
    const auto& cols = csv.columns();
    const std::size_t t_col = std::find(cols.begin(), cols.end(), "t_s") - cols.begin(),
                      phi_col = std::find(cols.begin(), cols.end(), "phi_ref_rad") - cols.begin();
    double swing = 0.0;
    if (t_col >= cols.size() || phi_col >= cols.size()) {
      ADD_FAILURE() << name << ": track.csv has no t_s or phi_ref_rad column";
      return std::pair{completion, swing};
    }
    for (std::size_t i = 0; i < csv.rows(); ++i)
      if (csv.at(i, t_col) >= tf + 1.0) swing = std::max(swing, std::abs(csv.at(i, phi_col)));
    return std::pair{completion, swing};
  };
  const auto [shaped_done, shaped_swing] = fly("shaped", dir.file("shaped.yaml", qjtest::kLinearWhilePlanFlown));
  const auto [linear_done, linear_swing] = fly("linear", dir.file("linear.yaml", "hover_jerk_max: 0\n" + qjtest::kLinearWhilePlanFlown));
  EXPECT_GT(linear_swing, 0.85) << "rad: the linear hover loop still swings at the bound a second past the end";
  EXPECT_GT(linear_done, 7.5) << "s";
  EXPECT_LT(shaped_swing, 0.3) << "rad";
  EXPECT_LT(shaped_done, 6.0) << "s";
}

// The maximum deviation in the 5 m/s unknown-wind case (seed 2412, 60 runs): mc.json's counts over
// 0.25 / 0.5 / 1 m and over the limit are those of mc.csv's per-run column, its percentiles are that
// column's, and the case has runs over each level of 0.25 and 0.5 m (so the counts are not vacuous).
TEST(MaxDeviation, MonteCarloCountsAndPercentilesAreThoseOfTheRunsTable) {
  qjtest::ScratchDir dir("max-deviation-mc");
  const qjtest::McSummary r = qjtest::unknown_wind_summary(2412, 60, dir.path / "mc", " --deviation-limit 0.4");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const Table t = read_csv((dir.path / "mc" / "mc.csv").string());
  ASSERT_EQ(t.rows(), 60u);
  std::size_t c = 0, tc = 0;
  while (c < t.columns().size() && t.columns()[c] != "max_deviation_m") ++c;
  while (tc < t.columns().size() && t.columns()[tc] != "max_deviation_t_s") ++tc;
  ASSERT_LT(c, t.columns().size());
  ASSERT_LT(tc, t.columns().size());
  std::vector<double> d;
  int over[3] = {0, 0, 0}, over_limit = 0;
  for (std::size_t i = 0; i < t.rows(); ++i) {
    d.push_back(t.at(i, c));
    EXPECT_GE(t.at(i, tc), 0.0);
    for (int k = 0; k < 3; ++k) over[k] += t.at(i, c) > McTally::kDeviationLevels[k] ? 1 : 0;
    over_limit += t.at(i, c) > 0.4 ? 1 : 0;
  }
  const nlohmann::json& o = r.mc.at("max_deviation_over");
  EXPECT_EQ(o.at("0.25_m").get<int>(), over[0]);
  EXPECT_EQ(o.at("0.5_m").get<int>(), over[1]);
  EXPECT_EQ(o.at("1_m").get<int>(), over[2]);
  EXPECT_EQ(o.at("over_limit").get<int>(), over_limit);
  EXPECT_EQ(o.at("limit_m").get<double>(), 0.4);
  EXPECT_GT(over[0], over[1]) << r.output;
  EXPECT_GT(over[1], 0) << r.output;
  std::sort(d.begin(), d.end());
  // mc.csv holds 10 significant digits.
  EXPECT_NEAR(r.mc.at("max_deviation_m").at("p95").get<double>(), nearest_rank(d, 0.95), 1e-9);
  EXPECT_NEAR(r.mc.at("max_deviation_m").at("max").get<double>(), d.back(), 1e-9);
  EXPECT_NE(r.output.find("max deviation from the plan:"), std::string::npos) << r.output;
}

// The fastest wind each flight met (TrackMetrics::wind_peak, mc.csv's wind_peak_mps): in a steady wind
// alone it is that wind's speed; moderate turbulence adds to it in every run, and mc.json's percentiles
// are those of the runs.
TEST(WindPeak, IsTheSteadyWindsSpeedAloneAndTurbulenceRaisesItInEveryRun) {
  const PlanResult& plan = qjtest::default_mission_plan_1e5();
  ASSERT_TRUE(succeeded(plan.info.status));
  McSettings s;
  s.runs = 6;
  s.wind_speed = 3.0;
  s.seed = 11;
  std::atomic<bool> stop{false};
  const McResult steady = monte_carlo(Params{}, default_preset(), plan.trajectory, plan.info.energy, s, {}, stop);
  ASSERT_EQ(steady.runs.size(), 6u);
  for (const McRun& r : steady.runs) EXPECT_NEAR(r.metrics.wind_peak, 3.0, 1e-12);
  s.turbulence = Turbulence::Moderate;
  const McResult gusty = monte_carlo(Params{}, default_preset(), plan.trajectory, plan.info.energy, s, {}, stop);
  ASSERT_EQ(gusty.runs.size(), 6u);
  std::vector<double> peaks;
  for (const McRun& r : gusty.runs) {
    EXPECT_GT(r.metrics.wind_peak, 3.0 + 0.5) << "run " << r.index;
    peaks.push_back(r.metrics.wind_peak);
  }
  std::sort(peaks.begin(), peaks.end());
  const nlohmann::json j = gusty.summary();
  EXPECT_EQ(j.at("wind_peak_mps").at("max").get<double>(), peaks.back());
  EXPECT_EQ(j.at("wind_peak_mps").at("p50").get<double>(), nearest_rank(peaks, 0.5));
  const Table t = gusty.table();
  std::size_t c = 0;
  while (c < t.columns().size() && t.columns()[c] != "wind_peak_mps") ++c;
  ASSERT_LT(c, t.columns().size());
  for (std::size_t i = 0; i < t.rows(); ++i) EXPECT_EQ(t.at(i, c), gusty.runs[i].metrics.wind_peak);
}

TEST(Recovery, EntersFarOffHoldsThePlansClockAndRejoinsWithoutAJump) {
  const PlanResult& plan = qjtest::default_mission_plan();
  for (const bool resume : {true, false}) {
    ControllerSettings s = default_preset();
    s.recovery.resume = resume;
    Controller c(Params{}, s, make_reference(plan.trajectory, s.Ts, s.horizon + 2));
    Plant plant(Params{});
    plant.set_command_period(s.Ts);
    PlantState x = plant.hover_state();
    x(ps::phi) = 0.9;  // knocked over at the start
    x(ps::p) = 8.0;
    PlantInput in;
    bool was_recovering = false, rejoined = false;
    double last_clock = 0.0;
    Vec3 last_ref = Vec3::Zero();
    for (int k = 0; k < 1000 && !rejoined; ++k) {
      const Measurement m = measure(x);
      const ControlOutput out = c.step(m);
      if (k == 0) {
        EXPECT_TRUE(out.recovering);
        EXPECT_EQ(c.recovery_entries(), 1);
      }
      if (out.recovering) {
        EXPECT_EQ(c.plan_clock(), 0.0) << "the plan's clock stands while recovering";
        // The deviation is measured against the plan where its clock stands, not the hover point.
        EXPECT_EQ(c.planned_position(), c.reference().at(0).position);
        EXPECT_EQ(c.tracked().velocity.norm(), 0.0);
        EXPECT_DOUBLE_EQ(c.tracked().euler(0), 0.0);
      } else if (was_recovering) {
        // The first step after the recovery tracks where the vehicle is, at its velocity.
        EXPECT_LT((c.tracked().position - m.position).norm(), 1e-12);
        EXPECT_LT((c.tracked().velocity - m.velocity).norm(), 1e-12);
        last_ref = c.tracked().position;
        rejoined = true;
      }
      was_recovering = out.recovering;
      in.rotor_speed_cmd = out.rotor_speed_cmd;
      for (int j = 0; j < 15; ++j) plant.step(x, in, 1e-3);
      last_clock = c.plan_clock();
    }
    if (resume) {
      ASSERT_TRUE(rejoined) << "never left the recovery mode";
      EXPECT_FALSE(c.holding());
      // The clock comes back to speed, and the reference moves on without a jump.
      double speed_max = 0.0;
      for (int k = 0; k < 400; ++k) {
        const ControlOutput out = c.step(measure(x));
        EXPECT_FALSE(out.recovering) << k;
        EXPECT_LE((c.tracked().position - last_ref).norm(), 0.25) << "m per step at " << k;
        speed_max = std::max(speed_max, (c.tracked().position - last_ref).norm() / s.Ts);
        last_ref = c.tracked().position;
        in.rotor_speed_cmd = out.rotor_speed_cmd;
        for (int j = 0; j < 15; ++j) plant.step(x, in, 1e-3);
      }
      EXPECT_GT(c.plan_clock(), last_clock + 100.0) << "the clock runs again";
      EXPECT_GT(speed_max, 1.0) << "m/s: the reference flies the plan again";
      EXPECT_LT(std::abs(x(ps::phi)), 1.2);
    } else {
      EXPECT_FALSE(rejoined);
      EXPECT_TRUE(c.holding()) << "resume: false holds the hover once calm";
      EXPECT_EQ(c.plan_clock(), 0.0);
      EXPECT_LT(std::abs(x(ps::phi)), 0.05);
    }
  }
}

TEST(Recovery, TheRejoinBlendStartsAtTheVehicleEndsOnThePlanAndKeepsItsAccelerationBudget) {
  // The offset of the vehicle from the plan's point after a recovery: 1.2 m, drifting at 0.3 m/s.
  const Vec3 p0(0.9, -0.8, 0.05), v0(0.1, 0.25, -0.1);
  const double budget = 2.0;  // m/s^2, the default rejoin_accel
  const double T = rejoin_duration(p0, v0, budget);
  ASSERT_GE(T, 1.0);
  const RejoinBlend start = rejoin_blend(p0, v0, T, 0.0), end = rejoin_blend(p0, v0, T, T);
  EXPECT_LT((start.position - p0).norm(), 1e-12);
  EXPECT_LT((start.velocity - v0).norm(), 1e-12);
  EXPECT_LT(start.acceleration.norm(), 1e-12);
  EXPECT_LT(end.position.norm() + end.velocity.norm() + end.acceleration.norm(), 1e-12);
  // Its velocity and acceleration are the derivatives of its position (central differences), and the
  // acceleration stays within the budget, which a 5 % shorter blend would break.
  double peak = 0.0, peak_shorter = 0.0;
  const double h = 1e-5;
  for (int i = 1; i < 200; ++i) {
    const double t = T * i / 200.0;
    const RejoinBlend b = rejoin_blend(p0, v0, T, t), lo = rejoin_blend(p0, v0, T, t - h), hi = rejoin_blend(p0, v0, T, t + h);
    EXPECT_LT((b.velocity - (hi.position - lo.position) / (2 * h)).norm(), 1e-6) << t;
    EXPECT_LT((b.acceleration - (hi.velocity - lo.velocity) / (2 * h)).norm(), 1e-6) << t;
    peak = std::max(peak, b.acceleration.norm());
    peak_shorter = std::max(peak_shorter, rejoin_blend(p0, v0, T / 1.05, t / 1.05).acceleration.norm());
  }
  EXPECT_LE(peak, budget * 1.01);
  EXPECT_GT(peak_shorter, budget);
  // Within 5 cm of the plan in about two seconds; the critically damped decay it replaced (natural
  // frequency from the same budget, 1.1 rad/s here) took about 5 s.
  EXPECT_LT(T, 2.5);
  const double dp = p0.norm(), dv = v0.norm(), w = (-dv + std::sqrt(dv * dv + budget * dp)) / dp;
  Vec3 p = p0, v = v0;
  double t_damped = 0.0;
  while (p.norm() > 0.05) {
    const Vec3 a = -w * w * p - 2.0 * w * v;
    v += a * 1e-3;
    p += v * 1e-3;
    t_damped += 1e-3;
  }
  EXPECT_GT(t_damped, 2.0 * T);
  // No offset: the shortest blend, at rest.
  EXPECT_DOUBLE_EQ(rejoin_duration(Vec3::Zero(), Vec3::Zero(), budget), 1.0);
}

TEST(Envelope, WilsonIntervalsMatchTheirClosedFormAndBadSweepsAreRefused) {
  // Wilson 95 % intervals: 0 of 40 (upper 3.84 / 43.84), 5 of 100 (0.0215, 0.1118).
  EXPECT_EQ(wilson_interval(0, 40).first, 0.0);
  EXPECT_NEAR(wilson_interval(0, 40).second, 3.8415 / 43.8415, 1e-4);
  EXPECT_NEAR(wilson_interval(5, 100).first, 0.02154, 1e-4);
  EXPECT_NEAR(wilson_interval(5, 100).second, 0.11175, 1e-4);
  EXPECT_NEAR(wilson_interval(40, 40).first, 40.0 / 43.8415, 1e-4);
  const SweepSpec s = parse_sweep("position-noise=0.01:0.05:5");
  EXPECT_EQ(s.axis, SweepAxis::PositionNoise);
  EXPECT_EQ(s.points, 5);
  EXPECT_DOUBLE_EQ(s.value(0), 0.01);
  EXPECT_DOUBLE_EQ(s.value(4), 0.05);
  const McSettings m = at_sweep_value(McSettings{}, s.axis, 0.03);
  ASSERT_TRUE(m.sensors.has_value()) << "a position-noise sweep flies on sensors";
  EXPECT_EQ(m.sensors->position_sigma, 0.03);
  EXPECT_EQ(at_sweep_value(McSettings{}, SweepAxis::MassScale, 1.2).mass_scale, 1.2);
  EXPECT_EQ(parse_sweep("mass-scale=1:1:1").value(0), 1.0);
  for (const char* bad : {"", "wind", "wind=1:2", "wind=a:2:3", "wind=1:2:3.5", "wind=1:2:101", "gust=-1:2:3", "position-noise=0:6:2"})
    EXPECT_THROW(parse_sweep(bad), InputError) << bad;
}

#ifdef QUADJOULE_MPIEXEC
TEST(MonteCarloCli, TwoMpiRanksGiveTheOneProcessTable) {
  // `mpirun -n 2 quadjoule mc`: each rank flies the runs i with i mod 2 == rank, rank 0 gathers them; the
  // table and the summary are those of one process (but for the wall time and the rank count).
  qjtest::ScratchDir dir("mc-mpi");
  const auto plan = dir.path / "plan";
  ASSERT_EQ(qjtest::run_quadjoule("plan --tolerance 1e-4 --out " + plan.string()).exit_code, 0);
  const std::string common = " mc -n 9 --wind 3 --turbulence moderate --sensors --seed 5 --plan " + plan.string() + " --out ";
  ASSERT_EQ(qjtest::run_quadjoule(common + (dir.path / "one").string()).exit_code, 0);
  const std::string mpi = std::string(QUADJOULE_MPIEXEC) + " --allow-run-as-root --oversubscribe -n 2 " + QUADJOULE_EXE + common +
                          (dir.path / "two").string() + " --threads 1 > " + (dir.path / "mpi.log").string() + " 2>&1";
  ASSERT_EQ(std::system(mpi.c_str()), 0);
  const auto slurp = [](const std::filesystem::path& p) {
    std::ifstream in(p);
    return std::string(std::istreambuf_iterator<char>(in), {});
  };
  const std::string a = slurp(dir.path / "one" / "mc.csv"), b = slurp(dir.path / "two" / "mc.csv");
  ASSERT_FALSE(a.empty());
  EXPECT_EQ(a, b);
  auto ja = nlohmann::json::parse(slurp(dir.path / "one" / "mc.json")), jb = nlohmann::json::parse(slurp(dir.path / "two" / "mc.json"));
  EXPECT_EQ(jb["settings"]["mpi_ranks"].get<int>(), 2);
  for (auto* j : {&ja, &jb}) {
    j->erase("wall_time_s");
    (*j)["settings"].erase("mpi_ranks");
  }
  EXPECT_EQ(ja, jb);
}
#endif
