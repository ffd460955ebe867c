// Re-planning in flight (docs/replan.md): mission events, the re-plan problem, the switch, the triggers.
#include <fmt/format.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <memory>
#include <numbers>
#include <thread>

#include "fixture_plan.hpp"
#include "test_util.hpp"
#include "quadjoule/io/error.hpp"
#include "quadjoule/io/params_yaml.hpp"
#include "quadjoule/model/aero.hpp"
#include "quadjoule/plan/mission.hpp"
#include "quadjoule/capi/quadjoule_replan_c.h"
#include "quadjoule/plan/plan_io.hpp"
#include "quadjoule/replan/replan.hpp"
#include "quadjoule/sim/monte_carlo.hpp"

using namespace quadjoule;

namespace {

Params drag_model() { return load_params(std::string(QUADJOULE_SOURCE_DIR) + "/presets/drag_model.yaml"); }

std::shared_ptr<const Trajectory> default_plan() {
  static const auto plan = std::make_shared<const Trajectory>(qjtest::default_mission_plan().trajectory);
  return plan;
}

/// A plan's energy over [a, b] of its clock [J] (trapezoid, 1 ms).
double energy_between(const Trajectory& plan, double a, double b) {
  const int n = static_cast<int>(std::ceil((b - a) / 1e-3));
  const double h = (b - a) / n;
  double e = 0.0;
  for (int i = 0; i < n; ++i) e += 0.5 * h * (plan.sample(a + i * h).power + plan.sample(a + (i + 1) * h).power);
  return e;
}

std::string error_of(const std::string& yaml) {
  try {
    parse_mission(yaml, "m.yaml");
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

double cell(const Table& t, std::size_t row, const std::string& column) {
  const auto& c = t.columns();
  return t.at(row, static_cast<std::size_t>(std::find(c.begin(), c.end(), column) - c.begin()));
}

// A wind trigger that asks later and may switch later than the default (ReplanSettings: the estimate
// settled within 0.6 m/s for 0.3 s, no switch with less than 1.3 s left): settled within 0.4 m/s for 0.5 s,
// switches up to 0.6 s before the plan's end. The replays below that pin a mechanism on a run whose
// re-plan this trigger asks for at the moment that shows it fly with it.
const std::string kTightSettleTestShortCutoff = " --replan-wind-settled 0.4 --replan-wind-dwell 0.5 --replan-min-remaining 0.6";
/// Run `run` of the 5 m/s unknown-wind case (qjtest::unknown_wind_mc) of `seed`, re-planning, replayed
/// into `out` with `flags`.
qjtest::Replay replanning_replay(int seed, int run, const std::filesystem::path& out, const std::string& flags = "") {
  return qjtest::replay_unknown_wind_run(seed, run, out, " --replan" + flags);
}
TrackOptions quiet() {
  TrackOptions o;
  o.record = true;
  return o;
}

}  // namespace

TEST(MissionEvents, ParseWithTheirTimesGoalsAndWaypoints) {
  const Mission m = parse_mission("goal: [10, 25, 15]\nevents:\n  - {t: 1.5, goal: [12, 25, 15]}\n"
                                  "  - t: 2.5\n    waypoints: [[5, 5, 5], [6, 6, 6]]\n",
                                  "m.yaml");
  ASSERT_EQ(m.events.size(), 2u);
  EXPECT_EQ(m.events[0].t, 1.5);
  ASSERT_TRUE(m.events[0].goal.has_value());
  EXPECT_EQ(*m.events[0].goal, Vec3(12, 25, 15));
  EXPECT_FALSE(m.events[0].waypoints.has_value());
  ASSERT_TRUE(m.events[1].waypoints.has_value());
  EXPECT_EQ(m.events[1].waypoints->size(), 2u);
  EXPECT_EQ((*m.events[1].waypoints)[1], Vec3(6, 6, 6));
}

TEST(MissionEvents, BadEventsNameTheFileLineAndKey) {
  EXPECT_NE(error_of("events:\n  - {goal: [1, 2, 3]}\n").find("m.yaml:2"), std::string::npos);
  EXPECT_NE(error_of("events:\n  - {goal: [1, 2, 3]}\n").find("events[0].t"), std::string::npos);
  EXPECT_NE(error_of("events:\n  - {t: 2, goal: [1, 2, 3]}\n  - {t: 1, goal: [1, 2, 3]}\n").find("increasing"), std::string::npos);
  EXPECT_NE(error_of("events:\n  - {t: 2}\n").find("needs a goal"), std::string::npos);
  EXPECT_NE(error_of("events:\n  - {t: 2, goal: [1, 2]}\n").find("events[0].goal"), std::string::npos);
  EXPECT_NE(error_of("events:\n  - {t: 2, goal: [1, 2, .nan]}\n").find("m.yaml:2"), std::string::npos);
  EXPECT_NE(error_of("events:\n  - {t: 2, wind: [1, 2, 3]}\n").find("wind"), std::string::npos);
  EXPECT_NE(error_of("events:\n  - {t: 2, waypoints: [[1, 2]]}\n").find("events[0].waypoints[0]"), std::string::npos);
  EXPECT_NE(error_of("events: {t: 2}\n").find("events"), std::string::npos);
}

TEST(Replan, WaypointTimesFindWhereThePlanPassesEachWaypoint) {
  Mission m;
  m.goal = Vec3(10, 0, 5);
  m.waypoints = {Vec3(5, 3, 3)};
  PlannerSettings ps;
  ps.mesh_tolerance = 1e-4;
  const PlanResult r = plan_mission(Params{}, m, ps);
  ASSERT_TRUE(succeeded(r.info.status)) << r.info.message;
  const std::vector<double> t = waypoint_times(r.trajectory, m.waypoints);
  ASSERT_EQ(t.size(), 1u);
  EXPECT_GT(t[0], 0.2 * r.info.tf);
  EXPECT_LT(t[0], 0.8 * r.info.tf);
  EXPECT_LT((r.trajectory.state(t[0]).segment<3>(os::x) - m.waypoints[0]).norm(), 1e-9);
}

// The principle of optimality: the remainder of the least-energy plan is the least-energy plan from its
// state. A re-plan from the plan's own state at 1.5 s must find the same remainder: the same duration
// and energy, and start exactly at that state.
TEST(Replan, FromThePlansOwnStateItFindsThePlansRemainder) {
  const auto plan = default_plan();
  const double tau = 1.5, tf = plan->duration();
  const OcpState x = plan->state(tau);
  const ReplanRequest req = make_replan_request(Mission{}, plan, tau, tau, x, Vec3::Zero());
  EXPECT_EQ(req.mission.start, Vec3(x.segment<3>(os::x)));
  ASSERT_EQ(req.start.phase_durations.size(), 1u);
  EXPECT_NEAR(req.start.phase_durations[0], tf - tau, 1e-12);
  ASSERT_EQ(req.start.interval_edges.size(), 1u);
  EXPECT_GE(req.start.interval_edges[0].size(), 3u);
  PlannerSettings ps = ReplanSettings::default_planner();
  const PlanResult r = plan_mission(Params{}, req.mission, ps, req.start);
  ASSERT_EQ(r.info.status, PlanStatus::Solved) << r.info.message;
  EXPECT_NEAR(r.info.tf, tf - tau, 2e-3);
  const double remainder = energy_between(*plan, tau, tf);
  EXPECT_NEAR(r.info.energy, remainder, 1e-3 * remainder) << "remainder of the plan " << remainder << " J";
  EXPECT_LT((r.trajectory.state(0.0) - x).cwiseAbs().maxCoeff(), 1e-9);  // starts where the old plan is
}

TEST(Replan, AMovedGoalIsPlannedFromTheStateInFlight) {
  const auto plan = default_plan();
  Mission m;
  m.goal = Vec3(14, 22, 15);
  const OcpState x = plan->state(1.5);
  const ReplanRequest req = make_replan_request(m, plan, 1.5, 1.5, x, Vec3::Zero());
  EXPECT_NEAR((req.start.goal_shift - Vec3(4, -3, 0)).norm(), 0.0, 1e-6);
  const PlanResult r = plan_mission(Params{}, req.mission, ReplanSettings::default_planner(), req.start);
  // The old plan's mesh suits the new route less: five meshes may end a little above the re-plan's 1e-4
  // (measured 2e-4), and the flight uses that best mesh.
  ASSERT_TRUE(succeeded(r.info.status)) << r.info.message;
  EXPECT_LT(r.info.mesh_error, 1e-3);
  EXPECT_LT((r.trajectory.state(r.info.tf).segment<3>(os::x) - m.goal).norm(), 1e-6);
  EXPECT_LT((r.trajectory.state(0.0) - x).cwiseAbs().maxCoeff(), 1e-9);
  // The same problem solved to the planner's default 1e-6 from the route's own guess: the same answer.
  PlanStart cold;
  cold.state = x;
  const PlanResult ref = plan_mission(Params{}, req.mission, PlannerSettings{}, cold);
  ASSERT_EQ(ref.info.status, PlanStatus::Solved) << ref.info.message;
  EXPECT_NEAR(r.info.energy, ref.info.energy, 1e-3 * ref.info.energy);
  EXPECT_NEAR(r.info.tf, ref.info.tf, 1e-2);
}

TEST(Replan, AGoalMovedEarlyIsSolvedInAFewIterations) {
  // At 0.25 s, 5 m further along x: the old plan's remainder is a far guess. With MUMPS's weighted
  // matching (PlannerSettings::kkt_matching, IPOPT's default) the first mesh ran 77 iterations into the
  // 5 s time limit; the re-planner turns it off and solves it in 17.
  const auto plan = default_plan();
  Mission m;
  m.goal.x() += 5.0;
  const ReplanRequest req = make_replan_request(m, plan, 0.25, 0.25, plan->state(0.25), Vec3::Zero());
  PlannerSettings ps = ReplanSettings::default_planner();
  EXPECT_FALSE(ps.kkt_matching);
  ps.time_limit = 0.0;  // iterations, not the machine's speed, decide
  const PlanResult r = plan_mission(Params{}, req.mission, ps, req.start);
  ASSERT_TRUE(succeeded(r.info.status)) << r.info.message;
  ASSERT_FALSE(r.info.history.empty());
  EXPECT_LE(r.info.history.front().nlp_iterations, 30);
  EXPECT_LT(r.info.mesh_error, 1e-3);
  EXPECT_LT((r.trajectory.state(r.info.tf).segment<3>(os::x) - m.goal).norm(), 1e-6);
}

TEST(Replan, TheOwnSolverReplansInAWindThePlanDidNotKnowToIpoptsAnswer) {
  // The first mesh of such a re-plan starts cold from the flown plan's remainder (mu = 0.1; its
  // multipliers are not known): the same answer as IPOPT's adaptive barrier.
  const Params p = drag_model();
  const PlanResult first = plan_mission(p, Mission{}, PlannerSettings{});
  ASSERT_EQ(first.info.status, PlanStatus::Solved) << first.info.message;
  const auto plan = std::make_shared<const Trajectory>(first.trajectory);
  const ReplanRequest req = make_replan_request(Mission{}, plan, 1.0, 1.0, plan->state(1.0), Vec3(5.0, 0.0, 0.0));
  EXPECT_FALSE(req.start.near);  // a new wind: the old plan's remainder is a guess, not the answer
  PlannerSettings ipopt = ReplanSettings::default_planner();
  ipopt.time_limit = 0.0;  // iterations, not the machine's speed, decide
  PlannerSettings riccati = ipopt;
  riccati.solver = PlanSolver::Riccati;
  const PlanResult a = plan_mission(p, req.mission, ipopt, req.start);
  const PlanResult b = plan_mission(p, req.mission, riccati, req.start);
  ASSERT_EQ(a.info.status, PlanStatus::Solved) << a.info.message;
  ASSERT_EQ(b.info.status, PlanStatus::Solved) << b.info.message;
  ASSERT_FALSE(b.info.history.empty());
  EXPECT_EQ(b.info.history.front().solver, "riccati");
  EXPECT_NEAR(b.info.energy, a.info.energy, 1e-5 * a.info.energy);
  EXPECT_NEAR(b.info.tf, a.info.tf, 1e-3);
  fmt::print("wind re-plan at 1 s: IPOPT {:.4f} J, {:.5f} s, {} iterations; riccati {:.4f} J, {:.5f} s, {} iterations ({} on the first mesh)\n",
             a.info.energy, a.info.tf, a.info.nlp_iterations, b.info.energy, b.info.tf, b.info.nlp_iterations, b.info.history.front().nlp_iterations);
}

TEST(Replan, TheWindEstimateInvertsTheDragModel) {
  const Params p = drag_model();
  const Vec3 v(8, 2, 1), assumed(0, 0, 0), truth(3, -4, 0);
  const Vec3 d = (aero_force(p.aero, v, truth) - aero_force(p.aero, v, assumed)) / p.vehicle.mass;
  EXPECT_LT((estimate_wind(p, v, d, assumed) - truth).norm(), 1e-6);
  EXPECT_EQ(estimate_wind(Params{}, v, d, assumed), assumed);  // no drag, no wind to see
}

TEST(InFlightPlanner, SolvesOnItsOwnThreadAndCanBeCancelled) {
  const auto plan = default_plan();
  InFlightPlanner planner{Params{}};
  ReplanRequest req = make_replan_request(Mission{}, plan, 1.0, 1.0, plan->state(1.0), Vec3::Zero());
  ASSERT_TRUE(planner.start(req, ReplanSettings::default_planner()));
  EXPECT_TRUE(planner.busy());
  EXPECT_FALSE(planner.start(req, ReplanSettings::default_planner()));  // one at a time
  EXPECT_FALSE(planner.poll().has_value());  // a solve takes longer than this call
  const std::optional<ReplanOutcome> out = planner.wait(-1.0);
  ASSERT_TRUE(out.has_value());
  EXPECT_FALSE(planner.busy());
  EXPECT_EQ(out->plan.info.status, PlanStatus::Solved);
  EXPECT_GT(out->latency, 0.0);
  ASSERT_TRUE(planner.start(req, ReplanSettings::default_planner()));
  planner.cancel();
  EXPECT_FALSE(planner.busy());
}

// Periodic re-plans on the nominal plant: every one switches, each new plan starts where the vehicle is
// at the switch (so the reference moves no further than the plan's own motion plus the centimetres the
// vehicle was off it), and two runs are the same to the last bit.
TEST(ReplanFlight, PeriodicReplansStartWhereTheVehicleIs) {
  const auto plan = default_plan();
  ReplanSettings rs;
  rs.period = 0.8;
  rs.min_remaining = 0.6;  // the third re-plan switches 0.8 s before the plan's end
  const ControllerSettings s = default_preset();
  const ReplanFlight f = track_replan(Params{}, Params{}, s, plan, Mission{}, 3293.5, quiet(), rs);
  EXPECT_EQ(f.replan.requested, 3);
  EXPECT_EQ(f.replan.switched, 3);
  ASSERT_EQ(f.plans.size(), 4u);
  const Table& tr = f.track.series;
  for (std::size_t i = 1; i < f.plans.size(); ++i) {
    const auto& [t_prev, prev] = f.plans[i - 1];
    const auto& [t_new, next] = f.plans[i];
    EXPECT_LT((next->state(0.0).segment<3>(os::x) - prev->state(t_new - t_prev).segment<3>(os::x)).norm(), 0.01) << "switch " << i;
    const auto k = static_cast<std::size_t>(std::lround(t_new / s.Ts));
    const Vec3 ref(cell(tr, k, "x_ref_m"), cell(tr, k, "y_ref_m"), cell(tr, k, "z_ref_m"));
    const Vec3 pos(cell(tr, k, "x_m"), cell(tr, k, "y_m"), cell(tr, k, "z_m"));
    EXPECT_NEAR(cell(tr, k, "t_s"), t_new, 1e-9);
    EXPECT_LT((ref - pos).norm(), 0.005) << "switch " << i;  // the new plan starts on the vehicle
  }
  double peak = 0.0, step = 0.0;
  for (std::size_t k = 0; k + 1 < tr.rows(); ++k) {
    const Vec3 a(cell(tr, k, "x_ref_m"), cell(tr, k, "y_ref_m"), cell(tr, k, "z_ref_m"));
    const Vec3 b(cell(tr, k + 1, "x_ref_m"), cell(tr, k + 1, "y_ref_m"), cell(tr, k + 1, "z_ref_m"));
    const Vec3 v(cell(tr, k, "vx_ref_mps"), cell(tr, k, "vy_ref_mps"), cell(tr, k, "vz_ref_mps"));
    step = std::max(step, (b - a).norm());
    peak = std::max(peak, v.norm());
  }
  EXPECT_LT(step, 1.1 * peak * s.Ts + 0.01);
  EXPECT_GE(f.track.metrics.completion_time, 0.0);
  EXPECT_FALSE(f.track.metrics.diverged);
  // Re-planning the plan from its own state changes nothing worth a joule.
  const TrackResult once = track_plan(Params{}, Params{}, s, *plan, 3293.5, quiet());
  EXPECT_NEAR(f.track.metrics.energy_at_completion, once.metrics.energy_at_completion, 2.0);
  const ReplanFlight again = track_replan(Params{}, Params{}, s, plan, Mission{}, 3293.5, quiet(), rs);
  EXPECT_EQ(again.track.metrics.energy_at_completion, f.track.metrics.energy_at_completion);
  EXPECT_EQ(again.track.metrics.rms_pos_err, f.track.metrics.rms_pos_err);
  EXPECT_EQ(again.replan.planned_energy, f.replan.planned_energy);
}

// No periodic (nor wind or tracking-error) re-plan switches with less than ReplanSettings::min_remaining
// (1.3 s) of its plan left: of the three requests every 0.8 s on the 3.5 s default plan, the third, which
// would switch at 2.7 s, is not made (with 0.6 s it is: the test above).
TEST(ReplanFlight, NoReplanSwitchesInThePlansLastSeconds) {
  const auto plan = default_plan();
  ReplanSettings rs;
  rs.period = 0.8;
  ASSERT_EQ(rs.min_remaining, 1.3);
  const ReplanFlight f = track_replan(Params{}, Params{}, default_preset(), plan, Mission{}, 3293.5, quiet(), rs);
  EXPECT_EQ(f.replan.requested, 2);
  EXPECT_EQ(f.replan.switched, 2);
  ASSERT_EQ(f.plans.size(), 3u);
  for (std::size_t i = 1; i < f.plans.size(); ++i) {
    const auto& [t_prev, prev] = f.plans[i - 1];
    EXPECT_GE(prev->duration() - (f.plans[i].first - t_prev), rs.min_remaining) << "switch " << i;
  }
  // The third request, 0.8 s after the second, would switch with less than that left.
  ASSERT_EQ(f.replan.records.size(), 2u);
  const double t_third = f.replan.records[1].t_request + rs.period + rs.lead;
  const auto& [t_last, current] = f.plans.back();
  EXPECT_LT(current->duration() - (t_third - t_last), rs.min_remaining);
  EXPECT_GE(f.track.metrics.completion_time, 0.0);
}

// A re-plan that fails keeps the old plan: the flight is the plan-made-once flight to the last bit.
TEST(ReplanFlight, AFailedReplanKeepsTheOldPlan) {
  const auto plan = default_plan();
  ReplanSettings rs;
  rs.period = 1.0;
  rs.min_remaining = 0.6;             // the second request switches 1.2 s before the plan's end
  rs.planner.max_nlp_iterations = 1;  // no NLP solves in one iteration
  const ControllerSettings s = default_preset();
  const ReplanFlight f = track_replan(Params{}, Params{}, s, plan, Mission{}, 3293.5, quiet(), rs);
  EXPECT_GE(f.replan.requested, 2);
  EXPECT_EQ(f.replan.failed, f.replan.requested);
  EXPECT_EQ(f.replan.switched, 0);
  EXPECT_EQ(f.plans.size(), 1u);
  for (const ReplanRecord& r : f.replan.records) EXPECT_EQ(r.outcome.rfind("failed: iteration_limit", 0), 0u) << r.outcome;
  const TrackResult once = track_plan(Params{}, Params{}, s, *plan, 3293.5, quiet());
  EXPECT_EQ(f.track.metrics.energy_at_completion, once.metrics.energy_at_completion);
  EXPECT_EQ(f.track.metrics.rms_pos_err, once.metrics.rms_pos_err);
}

// With the wall clock deciding, a solve not done within the lead is dropped as late and the old plan
// flies on. A lead of one control step (15 ms) is shorter than any re-plan solve (the first IPOPT
// iteration alone takes about 10 ms on the 2-core machine; a re-plan 150 ms).
TEST(ReplanFlight, ALateReplanIsDropped) {
  const auto plan = default_plan();
  ReplanSettings rs;
  rs.period = 1.0;
  rs.lead = 0.015;
  rs.wall_clock = true;
  const ReplanFlight f = track_replan(Params{}, Params{}, default_preset(), plan, Mission{}, 3293.5, quiet(), rs);
  EXPECT_GE(f.replan.requested, 2);
  EXPECT_EQ(f.replan.late, f.replan.requested);
  EXPECT_EQ(f.plans.size(), 1u);
  EXPECT_GE(f.track.metrics.completion_time, 0.0);
}

// The operator moves the goal at 1.5 s: the vehicle re-plans from where it is and settles at the new goal.
TEST(ReplanFlight, AGoalMovedInFlightIsReached) {
  const auto plan = default_plan();
  const Mission m = parse_mission("events:\n  - {t: 1.5, goal: [14, 22, 15]}\n", "m.yaml");
  const ReplanFlight f = track_replan(Params{}, Params{}, default_preset(), plan, m, 3293.5, quiet(), ReplanSettings{});
  ASSERT_EQ(f.replan.records.size(), 1u);
  EXPECT_EQ(f.replan.records[0].trigger, ReplanTrigger::Event);
  EXPECT_EQ(f.replan.records[0].outcome, "switched");
  EXPECT_GE(f.track.metrics.completion_time, 0.0);
  const Table& tr = f.track.series;
  const std::size_t last = tr.rows() - 1;
  EXPECT_LT((Vec3(cell(tr, last, "x_m"), cell(tr, last, "y_m"), cell(tr, last, "z_m")) - Vec3(14, 22, 15)).norm(), 0.05);
}

// A goal moved 100 m farther in flight: the re-plan is longer than the first plan and its extra time,
// and the flight ends after the plan flown (plus --max-extra-time), not after the first plan.
TEST(ReplanFlight, AFarGoalMovedInFlightIsFlownToItsEnd) {
  const auto plan = default_plan();
  const Mission m = parse_mission("events:\n  - {t: 1.0, goal: [10, 125, 15]}\n", "m.yaml");
  TrackOptions o = quiet();
  o.max_extra_time = 5.0;
  const ReplanFlight f = track_replan(Params{}, Params{}, default_preset(), plan, m, 3293.5, o, ReplanSettings{});
  ASSERT_EQ(f.replan.records.size(), 1u);
  EXPECT_EQ(f.replan.records[0].outcome, "switched");
  ASSERT_EQ(f.plans.size(), 2u);
  const double end = f.plans[1].first + f.plans[1].second->duration();
  EXPECT_GT(end, plan->duration() + 1.0 + o.max_extra_time);  // past what the first plan's limit allowed
  EXPECT_GE(f.track.metrics.completion_time, 0.0) << "completed";
  EXPECT_LE(f.track.metrics.completion_time, end + o.max_extra_time);
  const Table& tr = f.track.series;
  const std::size_t last = tr.rows() - 1;
  EXPECT_LT((Vec3(cell(tr, last, "x_m"), cell(tr, last, "y_m"), cell(tr, last, "z_m")) - Vec3(10, 125, 15)).norm(), 0.05);
  fmt::print("far goal: first plan {:.2f} s, re-plan ends at {:.2f} s, completion {:.2f} s\n", plan->duration(), end,
             f.track.metrics.completion_time);
}

/// `mission` planned on the drag model at 1e-5, and the options of a flight in a steady `wind` [m/s] that
/// the plan does not know.
struct WindyCase {
  Params params;
  PlanResult first;
  std::shared_ptr<const Trajectory> plan;
  TrackOptions options;
};
WindyCase windy_case(const Mission& mission, const Vec3& wind) {
  WindyCase c;
  c.params = drag_model();
  PlannerSettings ps;
  ps.mesh_tolerance = 1e-5;
  c.first = plan_mission(c.params, mission, ps);
  c.plan = std::make_shared<const Trajectory>(c.first.trajectory);
  c.options = quiet();
  WindSettings w;
  w.steady = wind;
  c.options.wind = w;
  return c;
}

/// Energy drawn until flight time t [J] (the series' last row at or before t).
double energy_until(const Table& series, double t) {
  double e = 0.0;
  for (std::size_t k = 0; k < series.rows() && cell(series, k, "t_s") <= t + 1e-9; ++k) e = cell(series, k, "energy_J");
  return e;
}

// The goal moved after the vehicle has already settled at the first one: the flight goes on for the
// event, re-plans from the hover and settles at the new goal (its completion is the new one's).
TEST(ReplanFlight, AGoalMovedAfterArrivalIsFlownFromTheHover) {
  const auto plan = default_plan();
  const Mission m = parse_mission("events:\n  - {t: 5.5, goal: [12, 28, 15]}\n", "m.yaml");
  const ReplanFlight f = track_replan(Params{}, Params{}, default_preset(), plan, m, 3293.5, quiet(), ReplanSettings{});
  ASSERT_EQ(f.replan.records.size(), 1u);
  EXPECT_EQ(f.replan.records[0].outcome, "switched");
  EXPECT_GT(f.track.metrics.completion_time, 5.5);
  const Table& tr = f.track.series;
  const std::size_t last = tr.rows() - 1;
  EXPECT_LT((Vec3(cell(tr, last, "x_m"), cell(tr, last, "y_m"), cell(tr, last, "z_m")) - Vec3(12, 28, 15)).norm(), 0.05);
}

// 5 m/s of wind the first plan does not know, on the drag model: the observer's wind estimate settles, a
// re-plan is made in it, and the flight finishes. (On this 4 s mission the stale plan costs only about
// 0.5 % more than one made knowing the wind, so the energies are not compared here; the long leg below.)
TEST(ReplanFlight, AnUnknownWindIsEstimatedAndPlannedFor) {
  const WindyCase c = windy_case(Mission{}, Vec3(-5, 0, 0));
  ASSERT_TRUE(succeeded(c.first.info.status));
  const ReplanFlight f = track_replan(c.params, c.params, default_preset(), c.plan, Mission{}, c.first.info.energy, c.options, ReplanSettings{});
  ASSERT_GE(f.replan.switched, 1);
  EXPECT_EQ(f.replan.records[0].trigger, ReplanTrigger::Wind);
  EXPECT_LT((f.replan.records[0].wind - c.options.wind->steady).head<2>().norm(), 0.5) << f.replan.records[0].wind.transpose();
  EXPECT_NEAR(f.plans.back().second->wind().x(), -5.0, 0.5);
  EXPECT_GE(f.track.metrics.completion_time, 0.0);
  EXPECT_FALSE(f.track.metrics.diverged);
}

// The energy targets of re-planning where re-planning alone sets them: a steady 5 m/s wind the first plan
// does not know, from four directions, no turbulence, exact measurements (drag model). Summed over the four,
// re-planning draws less to completion than the plan made once, and is within 2 % of a plan made knowing
// the wind from the start. Measured: +0.83 % re-planning, +2.08 % the plan made once; in the turbulent
// 5 m/s unknown-wind case the gap is the turbulence's (docs/replan.md).
TEST(ReplanFlight, InASteadyWindItFliesWithinTwoPercentOfAPlanMadeKnowingTheWind) {
  const Params p = drag_model();
  PlannerSettings ps;
  ps.mesh_tolerance = 1e-5;
  const PlanResult first = plan_mission(p, Mission{}, ps);
  ASSERT_TRUE(succeeded(first.info.status)) << first.info.message;
  const auto plan = std::make_shared<const Trajectory>(first.trajectory);
  const ControllerSettings s = default_preset();
  double known = 0.0, replanned = 0.0, once = 0.0;  // J to completion, summed
  for (int k = 0; k < 4; ++k) {
    const double a = k * std::numbers::pi / 2.0;
    const Vec3 w(5.0 * std::cos(a), 5.0 * std::sin(a), 0.0);
    SCOPED_TRACE(fmt::format("wind ({:.1f}, {:.1f}) m/s", w.x(), w.y()));
    TrackOptions windy;
    windy.wind = WindSettings{};
    windy.wind->steady = w;
    const ReplanFlight f = track_replan(p, p, s, plan, Mission{}, first.info.energy, windy, ReplanSettings{});
    ASSERT_GE(f.replan.switched, 1);
    EXPECT_EQ(f.replan.records[0].trigger, ReplanTrigger::Wind);
    const TrackResult stale = track_plan(p, p, s, *plan, first.info.energy, windy);
    Mission m;
    m.wind = w;  // the plan's own wind blows on the plant of its flight
    const PlanResult k_plan = plan_mission(p, m, ps);
    ASSERT_TRUE(succeeded(k_plan.info.status)) << k_plan.info.message;
    const TrackResult knowing = track_plan(p, p, s, k_plan.trajectory, k_plan.info.energy, TrackOptions{});
    for (const TrackMetrics* fm : {&f.track.metrics, &stale.metrics, &knowing.metrics}) {
      ASSERT_GE(fm->completion_time, 0.0);
      EXPECT_FALSE(fm->diverged);
    }
    replanned += f.track.metrics.energy_at_completion;
    once += stale.metrics.energy_at_completion;
    known += knowing.metrics.energy_at_completion;
  }
  EXPECT_LT(replanned, once) << "J";
  EXPECT_LT(replanned, 1.02 * known) << "J";
  EXPECT_GT(once, 1.015 * known) << "J: the stale plan's own gap, which re-planning closes";
}

// With ReplanSettings::wind_angle_max_deg (40 deg by default) the re-plan made in the estimated wind keeps
// roll and pitch within the bound (or the tilt at the switch + 5 deg); without it (0) the same re-plan
// tilts further.
TEST(ReplanFlight, AReplanInANewWindKeepsItsTiltBound) {
  const WindyCase c = windy_case(Mission{}, Vec3(-5, 0, 0));
  ASSERT_TRUE(succeeded(c.first.info.status));
  const auto max_tilt_deg = [](const ReferenceTrajectory& plan) {
    double most = 0.0;
    for (int k = 0; k <= 400; ++k) {
      const OcpState x = plan.state(plan.duration() * k / 400.0);
      most = std::max({most, std::abs(x(os::phi)), std::abs(x(os::theta))});
    }
    return most * 180.0 / std::numbers::pi;
  };
  const double start_tilt = [&] {
    ReplanSettings free;
    free.wind_angle_max_deg = 0.0;
    const ReplanFlight f = track_replan(c.params, c.params, default_preset(), c.plan, Mission{}, c.first.info.energy, c.options, free);
    EXPECT_GE(f.replan.switched, 1);
    EXPECT_GT(max_tilt_deg(*f.plans.back().second), 40.0);  // the least-energy re-plan tilts past 40 deg
    const OcpState x0 = f.plans.back().second->state(0.0);
    return std::max(std::abs(x0(os::phi)), std::abs(x0(os::theta))) * 180.0 / std::numbers::pi;
  }();
  ReplanSettings bounded;
  EXPECT_EQ(bounded.wind_angle_max_deg, 40.0);
  const ReplanFlight f = track_replan(c.params, c.params, default_preset(), c.plan, Mission{}, c.first.info.energy, c.options, bounded);
  ASSERT_GE(f.replan.switched, 1);
  EXPECT_EQ(f.replan.records[0].trigger, ReplanTrigger::Wind);
  EXPECT_LE(max_tilt_deg(*f.plans.back().second), std::max(40.0, start_tilt + 5.0) + 0.5);
  EXPECT_FALSE(f.track.metrics.diverged);
}

// A 200 m leg into a 6 m/s headwind the plan does not know (drag model): the plan made once is flown too
// fast into it (measured: three recovery entries, then the hover is held 140 m short of the goal).
// Re-planning in the estimated wind finishes the leg; had the stale flight finished, with less energy.
TEST(ReplanFlight, OnALongLegAnUnknownHeadwindIsPlannedFor) {
  Mission m;
  m.goal = Vec3(200, 0, 15);
  m.tf_max = 300;
  const WindyCase c = windy_case(m, Vec3(-6, 0, 0));
  ASSERT_TRUE(succeeded(c.first.info.status));
  const ControllerSettings s = default_preset();
  const ReplanFlight f = track_replan(c.params, c.params, s, c.plan, m, c.first.info.energy, c.options, ReplanSettings{});
  std::string log;
  for (const ReplanRecord& rec : f.replan.records) log += fmt::format("{} at {:.3f} s: {} ({:.0f} ms)\n", to_string(rec.trigger), rec.t_request, rec.outcome, 1e3 * rec.latency);
  SCOPED_TRACE(log);
  ASSERT_GE(f.replan.switched, 1);
  EXPECT_GE(f.track.metrics.completion_time, 0.0);
  EXPECT_FALSE(f.track.metrics.diverged);
  EXPECT_GT(f.replan.planned_energy, 1.3 * c.first.info.energy);  // what the headwind costs, planned
  const TrackResult once = track_plan(c.params, c.params, s, *c.plan, c.first.info.energy, c.options);
  if (once.metrics.completion_time >= 0.0) {
    // Both at the goal by the later completion: compare what each drew until then.
    const double t = std::max(once.metrics.completion_time, f.track.metrics.completion_time);
    EXPECT_LT(energy_until(f.track.series, t), energy_until(once.series, t));
  }
}

// mc --replan: each run re-plans and flies the plan made once on the same disturbances; the table is the
// same on one thread and on two.
TEST(McReplan, EveryRunCarriesItsReplansAndThePlanMadeOnce) {
  const auto plan = default_plan();
  ReplanSettings rs;
  rs.period = 1.0;
  rs.min_remaining = 0.6;  // both periodic re-plans (the second switches 1.2 s before the plan's end)
  McSettings ms;
  ms.runs = 4;
  ms.wind_speed = 3.0;
  ms.turbulence = Turbulence::Moderate;
  ms.flight = replanning_mc_flight(plan, Mission{}, 3293.5, rs);
  ms.threads = 1;
  const std::atomic<bool> stop{false};
  const McResult one = monte_carlo(Params{}, default_preset(), *plan, 3293.5, ms, {}, stop);
  ms.threads = 2;
  const McResult two = monte_carlo(Params{}, default_preset(), *plan, 3293.5, ms, {}, stop);
  ASSERT_EQ(one.runs.size(), 4u);
  for (const McRun& r : one.runs) {
    ASSERT_TRUE(r.replan.has_value());
    EXPECT_EQ(r.replan->requested, 2);
    EXPECT_EQ(r.replan->switched, 2);
    EXPECT_GE(r.replan->completion_once, 0.0);
    EXPECT_GE(r.metrics.completion_time, 0.0);
    // Re-planning from the plan's own remainder changes the energy by little.
    EXPECT_NEAR(r.metrics.energy_at_completion, r.replan->energy_once, 0.02 * r.replan->energy_once);
  }
  const nlohmann::json j = one.summary();
  ASSERT_TRUE(j.contains("replan"));
  EXPECT_EQ(j["replan"]["switched"].get<int>(), 8);
  EXPECT_EQ(j["replan"]["runs_compared"].get<int>(), 4);
  double t = 0.0, t_once = 0.0;  // every run compared: the summed completion times
  for (const McRun& r : one.runs) {
    t += r.metrics.completion_time;
    t_once += r.replan->completion_once;
  }
  EXPECT_NEAR(j["replan"]["completion_time_s"].get<double>(), t, 1e-9);
  EXPECT_NEAR(j["replan"]["completion_time_once_s"].get<double>(), t_once, 1e-9);
  double e_arr = 0.0, e_arr_once = 0.0;  // and the energies to arrival, each below its energy to completion
  for (const McRun& r : one.runs) {
    EXPECT_GT(r.metrics.arrival_time, 0.0);
    EXPECT_LE(r.metrics.arrival_time, r.metrics.completion_time);
    EXPECT_LE(r.metrics.energy_at_arrival, r.metrics.energy_at_completion);
    EXPECT_LE(r.replan->energy_at_arrival_once, r.replan->energy_once);
    EXPECT_GT(r.replan->energy_at_arrival_once, 0.5 * r.replan->energy_once);
    e_arr += r.metrics.energy_at_arrival;
    e_arr_once += r.replan->energy_at_arrival_once;
  }
  EXPECT_NEAR(j["replan"]["energy_at_arrival_J"].get<double>(), e_arr, 1e-6);
  EXPECT_NEAR(j["replan"]["energy_at_arrival_change_vs_once"].get<double>(), e_arr / e_arr_once - 1.0, 1e-12);
  // The same table on two threads, but for the measured solve latencies.
  const Table a = one.table(), b = two.table();
  ASSERT_EQ(a.rows(), b.rows());
  for (std::size_t r = 0; r < a.rows(); ++r)
    for (std::size_t c = 0; c < a.columns().size(); ++c)
      if (a.columns()[c] != "replan_latency_max_s") EXPECT_EQ(a.at(r, c), b.at(r, c)) << a.columns()[c] << " row " << r;
}

TEST(ReplanCli, TrackReplanWritesItsFilesAndFiguresAndRefusesAPlanWithoutItsMission) {
  qjtest::ScratchDir dir("replan-cli");
  const auto out = dir.path / "track";
  const auto r = qjtest::run_quadjoule("track --replan --replan-period 1 --replan-min-remaining 0.6 --out " + out.string());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("re-plans: 2 requested, 2 switched"), std::string::npos) << r.output;
  for (const char* f : {"track.json", "track.csv", "replan_plans.csv", "controller.yaml"}) EXPECT_TRUE(std::filesystem::exists(out / f)) << f;
  std::ifstream in(out / "track.json");
  const nlohmann::json j = nlohmann::json::parse(in);
  EXPECT_EQ(j["replan"]["switched"].get<int>(), 2);
  EXPECT_TRUE(j["replan"]["once"].contains("energy_at_completion_J"));
  // The report draws the plans against the flown path and the latency of each re-plan.
  const auto rep = qjtest::run_quadjoule("report " + out.string());
  ASSERT_EQ(rep.exit_code, 0) << rep.output;
  for (const char* f : {"replan_paths.png", "replan_latency.png", "replan_latency.csv"})
    EXPECT_TRUE(std::filesystem::exists(out / "report" / f)) << f;
  // A plan directory does not hold the mission's waypoints: --replan needs --mission beside it.
  const auto plan_dir = dir.path / "plan";
  ASSERT_EQ(qjtest::run_quadjoule("plan --tolerance 1e-4 --out " + plan_dir.string()).exit_code, 0);
  const auto bad = qjtest::run_quadjoule("track --replan --plan " + plan_dir.string() + " --out " + (dir.path / "bad").string());
  EXPECT_EQ(bad.exit_code, 2) << bad.output;
  EXPECT_NE(bad.output.find("--replan with --plan needs --mission"), std::string::npos) << bad.output;
  EXPECT_FALSE(std::filesystem::exists(dir.path / "bad"));
}

// The C API: a flight loop in C terms re-plans mid-flight from its own measurement, polls without
// blocking, and switches its controller at the switch time; the vehicle then settles at the goal.
TEST(ReplanCapi, AFlightLoopRequestsPollsAndSwitches) {
  qjtest::ScratchDir dir("replan-capi");
  const auto plan_dir = dir.path / "plan";
  write_plan(plan_dir, qjtest::default_mission_plan(), Mission{}, PlannerSettings{}, Params{});
  char err[256] = "";
  qj_controller* c = qj_controller_create(plan_dir.c_str(), nullptr, nullptr, err, sizeof err);
  ASSERT_NE(c, nullptr) << err;
  qj_replanner* r = qj_replanner_create(plan_dir.c_str(), nullptr, nullptr, err, sizeof err);
  ASSERT_NE(r, nullptr) << err;
  EXPECT_EQ(qj_replanner_poll(r, nullptr, err, sizeof err), QJ_REPLAN_IDLE);
  const Params p;
  Plant plant(p);
  PlantState x = plant.hover_state(Vec3::Zero(), 0.0);
  const double Ts = qj_controller_sample_time(c);
  const long ratio = std::lround(Ts / 1e-3);
  const long k_request = std::lround(1.5 / Ts), k_switch = k_request + 20;
  double plan_clock = 0.0, solve = 0.0;
  int status = QJ_REPLAN_IDLE;
  for (long k = 0; k < std::lround(6.0 / Ts); ++k) {
    const Measurement m = measure(x);
    qj_measurement qm;
    for (int i = 0; i < 3; ++i) {
      qm.position[i] = m.position(i);
      qm.velocity[i] = m.velocity(i);
      qm.euler[i] = m.euler(i);
      qm.body_rate[i] = m.body_rate(i);
    }
    for (int i = 0; i < 4; ++i) qm.rotor_speed[i] = m.rotor_speed(i);
    if (k == k_request) {
      ASSERT_EQ(qj_replanner_request(r, &qm, plan_clock, plan_clock + (k_switch - k) * Ts, nullptr, err, sizeof err), QJ_REPLAN_STARTED) << err;
      EXPECT_EQ(qj_replanner_request(r, &qm, plan_clock, plan_clock + 1.0, nullptr, err, sizeof err), QJ_REPLAN_BUSY);
    }
    if (k == k_switch) {
      // A simulation runs faster than the solve: wait for it here (a flight stack would drop it as late).
      while ((status = qj_replanner_poll(r, &solve, err, sizeof err)) == QJ_REPLAN_SOLVING) std::this_thread::sleep_for(std::chrono::milliseconds(1));
      ASSERT_EQ(status, QJ_REPLAN_READY) << err;
      ASSERT_EQ(qj_replanner_switch(r, c), 0);
      plan_clock = 0.0;
      EXPECT_GT(solve, 0.0);
    }
    qj_command cmd;
    ASSERT_GE(qj_controller_step(c, &qm, &cmd), 0);
    plan_clock += Ts;
    PlantInput in;
    in.rotor_speed_cmd = Vec4(cmd.rotor_speed_cmd[0], cmd.rotor_speed_cmd[1], cmd.rotor_speed_cmd[2], cmd.rotor_speed_cmd[3]);
    for (long j = 0; j < ratio; ++j) plant.step(x, in, 1e-3);
  }
  EXPECT_EQ(qj_replanner_poll(r, nullptr, err, sizeof err), QJ_REPLAN_IDLE);
  EXPECT_NEAR(qj_replanner_plan_duration(r), qjtest::default_mission_plan().info.tf - 1.8, 0.05);
  EXPECT_LT((x.segment<3>(ps::x) - Vec3(10, 25, 15)).norm(), 0.05);
  qj_replanner_destroy(r);
  qj_controller_destroy(c);
}

// The C API reads a plan as track --plan does: it flies on the parameters the plan records (its model), and
// a params file that differs from them is refused, naming the key. It used to fly every plan on the
// built-in model unless told otherwise.
TEST(ReplanCapi, APlanIsFlownOnTheParametersItRecordsAndADifferentParamsFileIsRefused) {
  qjtest::ScratchDir dir("capi-params");
  Params heavy;
  heavy.vehicle.mass *= 1.2;
  const auto nominal_dir = dir.path / "nominal", heavy_dir = dir.path / "heavy";
  write_plan(nominal_dir, qjtest::default_mission_plan(), Mission{}, PlannerSettings{}, Params{});
  write_plan(heavy_dir, qjtest::default_mission_plan(), Mission{}, PlannerSettings{}, heavy);
  const auto first_command = [](const std::filesystem::path& plan_dir) {
    char err[256] = "";
    qj_controller* c = qj_controller_create(plan_dir.c_str(), nullptr, nullptr, err, sizeof err);
    EXPECT_NE(c, nullptr) << err;
    if (!c) return 0.0;
    qj_measurement m{};  // hovering 0.5 m below the plan's start: the position loop asks for m (g + a)
    m.position[2] = -0.05;
    for (int i = 0; i < 4; ++i) m.rotor_speed[i] = Params{}.hover_speed();
    qj_command cmd{};
    for (int k = 0; k < 5; ++k) EXPECT_GE(qj_controller_step(c, &m, &cmd), 0);
    qj_controller_destroy(c);
    return cmd.rotor_speed_cmd[0] + cmd.rotor_speed_cmd[1] + cmd.rotor_speed_cmd[2] + cmd.rotor_speed_cmd[3];
  };
  EXPECT_GT(first_command(heavy_dir), first_command(nominal_dir) + 10.0) << "the heavier recorded vehicle needs more thrust";
  const std::string built_in = dir.file("built_in.yaml", params_to_yaml(Params{}));
  char err[512] = "";
  EXPECT_EQ(qj_controller_create(heavy_dir.c_str(), nullptr, built_in.c_str(), err, sizeof err), nullptr);
  EXPECT_NE(std::string(err).find("differs from the parameters"), std::string::npos) << err;
  EXPECT_NE(std::string(err).find("vehicle.mass"), std::string::npos) << err;
  err[0] = '\0';
  EXPECT_EQ(qj_replanner_create(heavy_dir.c_str(), nullptr, built_in.c_str(), err, sizeof err), nullptr);
  EXPECT_NE(std::string(err).find("vehicle.mass"), std::string::npos) << err;
  qj_replanner* r = qj_replanner_create(heavy_dir.c_str(), nullptr, nullptr, err, sizeof err);
  EXPECT_NE(r, nullptr) << err;
  qj_replanner_destroy(r);
}

// Re-planning every 0.3 s (the lead) on the nominal default mission: each re-plan starts where the position
// loop will have the vehicle, so the flight stays on its plans. With the start taken from the measured
// state moved on by the plan's change alone, the starts swung by 0.5 m/s around the vehicle and this
// flight strayed 16 m into the recovery (7.4 m RMS, +247 % energy).
TEST(ReplanFlight, PeriodicReplanningAtTheLeadStaysOnItsPlans) {
  qjtest::ScratchDir dir("replan-period");
  const auto r = qjtest::run_quadjoule("track --json --replan --replan-period 0.3 --out " + (dir.path / "t").string());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const nlohmann::json j = qjtest::read_json(dir.path / "t" / "track.json");
  EXPECT_LT(j["max_deviation"]["distance_m"].get<double>(), 0.02) << r.output;
  EXPECT_EQ(j["recovery"]["entries"].get<int>(), 0);
  EXPECT_GE(j["replan"]["switched"].get<int>(), 5);
  EXPECT_LT(std::abs(j["rms_pos_err_m"].get<double>() - j["replan"]["once"]["rms_pos_err_m"].get<double>()), 0.01);
  const auto old = qjtest::run_quadjoule("track --json --replan --replan-period 0.3 --replan-predict-plan-change --out " + (dir.path / "old").string());
  EXPECT_GT(qjtest::read_json(dir.path / "old" / "track.json")["max_deviation"]["distance_m"].get<double>(), 1.0) << old.output;
}

// Goals moved in flight that the least-energy re-plan could not be flown to (docs/replan.md, "Re-plans the
// cascade can fly"): 5 m down while climbing, back and sideways. Shaped (roll and pitch within 50 deg,
// body rates within 2 rad/s, rotors at half the hover speed or more) every flight keeps within 0.5 m of
// its plan without the recovery; unshaped, the first two strayed 10 and 16 m.
TEST(ReplanFlight, AGoalMovedDownBackOrSidewaysIsFlownOnItsShapedReplan) {
  qjtest::ScratchDir dir("replan-shaped");
  int i = 0;
  for (const char* event : {"{t: 1.5, goal: [10, 25, 10]}", "{t: 1.2, goal: [12, 20, 14]}", "{t: 1.0, goal: [10, 17, 15]}", "{t: 2.0, goal: [5, 25, 15]}"}) {
    const std::string mission = dir.file("m" + std::to_string(i) + ".yaml", std::string("goal: [10, 25, 15]\nevents:\n  - ") + event + "\n");
    const auto out = dir.path / ("t" + std::to_string(i++));
    const auto r = qjtest::run_quadjoule("track --json --replan --mission " + mission + " --out " + out.string());
    ASSERT_EQ(r.exit_code, 0) << event << ": " << r.output;
    const nlohmann::json j = qjtest::read_json(out / "track.json");
    EXPECT_LT(j["max_deviation"]["distance_m"].get<double>(), 0.5) << event;
    EXPECT_EQ(j["recovery"]["entries"].get<int>(), 0) << event;
    EXPECT_EQ(j["replan"]["switched"].get<int>(), 1) << event;
  }
  // The first unshaped: into the recovery, metres from its plan.
  const auto u = qjtest::run_quadjoule("track --json --replan --replan-event-angle 0 --replan-rate-max 0 --replan-rotor-floor 0 --mission " +
                                       (dir.path / "m0.yaml").string() + " --out " + (dir.path / "unshaped").string());
  const nlohmann::json j = qjtest::read_json(dir.path / "unshaped" / "track.json");
  EXPECT_GT(j["max_deviation"]["distance_m"].get<double>(), 1.0) << u.output;
  EXPECT_GT(j["recovery"]["entries"].get<int>(), 0);
}

TEST(ReplanShape, AnEventReplansBoundsAreNeverTighterThanItsStart) {
  Mission m;
  OcpState x = OcpState::Zero();
  x.segment<4>(os::O1).setConstant(200.0);
  x(os::phi) = 55.0 * std::numbers::pi / 180.0;
  x(os::r) = 3.0;
  ReplanSettings rs;
  shape_event_replan(m, x, rs, 496.0);
  EXPECT_NEAR(m.bounds.angle_max_deg, 60.0, 1e-9);     // min(60, max(50, 55 + 5))
  EXPECT_DOUBLE_EQ(*m.bounds.rate_max, 3.5);            // the start's yaw rate + 0.5
  EXPECT_DOUBLE_EQ(*m.bounds.rotor_speed_min, 199.0);   // below the start's slowest rotor
  Mission calm;
  OcpState h = OcpState::Zero();
  h.segment<4>(os::O1).setConstant(496.0);
  shape_event_replan(calm, h, rs, 496.0);
  EXPECT_DOUBLE_EQ(calm.bounds.angle_max_deg, 50.0);
  EXPECT_DOUBLE_EQ(*calm.bounds.rate_max, 2.0);
  EXPECT_DOUBLE_EQ(*calm.bounds.rotor_speed_min, 248.0);
  rs.event_angle_max_deg = rs.rate_max = rs.rotor_floor = 0.0;
  Mission off;
  shape_event_replan(off, h, rs, 496.0);
  EXPECT_DOUBLE_EQ(off.bounds.angle_max_deg, 60.0);
  EXPECT_FALSE(off.bounds.rate_max.has_value());
  EXPECT_FALSE(off.bounds.rotor_speed_min.has_value());
}

TEST(ReplanShape, TheLoopsErrorTransitionIsTheClosedLoopsExponential) {
  // e'' = -kd e' - kp e: against a fine Euler integration, distinct and double poles.
  for (const auto& [p1, p2] : std::vector<std::pair<double, double>>{{-6.379461762, -4.9094544}, {-3.0, -3.0}}) {
    const Eigen::Matrix2d P = error_after(p1, p2, 0.3);
    for (const Eigen::Vector2d e0 : {Eigen::Vector2d(1.0, 0.0), Eigen::Vector2d(0.0, 1.0)}) {
      Eigen::Vector2d e = e0;
      const double kp = p1 * p2, kd = -(p1 + p2), h = 1e-6;
      for (int k = 0; k < 300000; ++k) e += h * Eigen::Vector2d(e(1), -kd * e(1) - kp * e(0));
      EXPECT_NEAR((P * e0 - e).norm(), 0.0, 1e-5) << p1 << " " << p2;
    }
  }
  EXPECT_NEAR(error_after(-6.379461762, -4.9094544, 0.3)(0, 0), 0.502, 1e-3);  // half of a position error left after the lead
}

// --- Single runs of the 5 m/s unknown-wind case, replayed (label `regression`) --------------------------
// Each pins a mechanism on one run of `mc --replan` of qjtest::unknown_wind_mc and checks the fields of
// the track.json it writes. No seeded Monte Carlo of these mechanisms sits beside them: their rates
// (docs/replan.md) show over hundreds of re-planning runs, and 100 of them take about 30 s.

// --replan-after-recovery: a recovery ends in a re-plan from the hover where the vehicle settled, planned
// gentler (roll and pitch within 30 deg). Run 65 of seed 1616: blending back into the old plan (the
// default), it enters the recovery mode twice and completes 4 s later than with the re-plan from the hover.
// (With a rejoin that decays exponentially instead of the blend, which reaches the plan in seconds, it
// entered three times and never completed.)
TEST(RegressionReplan, ARecoveryEndsInAReplanFromTheHover) {
  // Flown without the slew bound on the attitude offset (with it most such runs stay out of the recovery
  // mode altogether), the recovery's tilt bound at 0.6 rad throughout, and the late wind trigger.
  qjtest::ScratchDir dir("replan-recovery");
  const std::string flags = kTightSettleTestShortCutoff + " --controller " +
                            dir.file("unslewed.yaml", qjtest::kWithoutSlewBoundOrStagedRecoveryTilt + qjtest::kLinearWhilePlanFlown);
  const qjtest::Replay on = replanning_replay(1616, 65, dir.path / "on", flags + " --replan-after-recovery");
  ASSERT_EQ(on.exit_code, 0) << on.output;
  EXPECT_EQ(on.outcome(), "completed") << on.output;
  EXPECT_EQ(on.recovery_entries(), 1) << on.output;
  EXPECT_EQ(on.replans("switched"), 1) << on.output;
  EXPECT_LT(on.completion_time(), on.completion_time_once() - 3.0) << on.output;
  const qjtest::Replay off = replanning_replay(1616, 65, dir.path / "off", flags);
  ASSERT_EQ(off.exit_code, 0) << off.output;
  EXPECT_EQ(off.recovery_entries(), 2) << off.output;
  EXPECT_GT(off.completion_time(), on.completion_time() + 3.0) << off.output;
}

// The recovery's tilt bound in two stages: 0.6 rad while it levels the vehicle, 0.9 once it holds the
// hover. Seed 1717 run 577, re-planning: its re-plan's final flip enters the recovery at 5.8 rad/s of pitch
// rate, and 0.9 rad from the entry on tips it over; the staged bound recovers it and completes. Both are
// flown without the hover limits past the plan's end (kWithoutHoverLimits: with them the flip enters the
// recovery more gently and 0.9 rad no longer tips it over), with the re-plan switched in whatever its start
// (--replan-start-error 0: by default this one is dropped, its start more than 1 m/s off the vehicle's
// velocity) and asked for by the late wind trigger. The defaults complete it too. The re-plan's start is
// predicted as it was when this run was found (--replan-predict-plan-change): with the position loop's
// prediction (the default) the flip no longer enters the recovery (0 entries, completed).
TEST(RegressionReplan, TheRecoverysTiltBoundIsTightWhileItLevelsTheVehicle) {
  qjtest::ScratchDir dir("replan-staged-tilt");
  const std::string flags = kTightSettleTestShortCutoff + " --replan-predict-plan-change --replan-start-error 0 --controller ";
  const qjtest::Replay staged = replanning_replay(1717, 577, dir.path / "staged", flags + dir.file("staged.yaml", qjtest::kWithoutHoverLimits + qjtest::kLinearWhilePlanFlown));
  ASSERT_EQ(staged.exit_code, 0) << staged.output;
  EXPECT_EQ(staged.outcome(), "completed") << staged.output;
  EXPECT_EQ(staged.recovery_entries(), 1) << staged.output;
  const qjtest::Replay defaults = replanning_replay(1717, 577, dir.path / "defaults");
  ASSERT_EQ(defaults.exit_code, 0) << defaults.output;
  EXPECT_EQ(defaults.outcome(), "completed") << defaults.output;
  const qjtest::Replay loose = replanning_replay(1717, 577, dir.path / "loose",
                                                 flags + dir.file("loose.yaml", qjtest::kWithoutHoverLimits + qjtest::kLinearWhilePlanFlown + "recovery: {tilt_limit: 0.9}\n"));
  EXPECT_EQ(loose.outcome(), "diverged") << loose.output;
}

// Seed 1818 run 930, re-planning with the late wind trigger: its one re-plan, asked for in a gust, finds
// the vehicle 1.8 m/s off its predicted start at the switch. Switched in, it steps the pitch reference by
// 1.9 rad, the recovery enters at once, and the flight is lost in a second recovery 6 s later. With
// ReplanSettings::start_speed_error_max (1 m/s by default) the re-plan is dropped, the old plan is kept,
// and the flight completes (docs/replan.md). Measured with the default trigger, not asserted: its re-plan
// is still dropped, and switched in (0) it does not lose the flight (completed at 13.095 s, as the plan
// made once). Both with the start predicted as when the run was found (--replan-predict-plan-change): the
// position loop's prediction (the default) misses by less, the re-plan is switched in and the flight
// completes.
TEST(RegressionReplan, AReplanThatMissesItsStartIsDropped) {
  EXPECT_EQ(ReplanSettings{}.start_speed_error_max, 1.0);
  qjtest::ScratchDir dir("replan-start-error");
  const std::string kOld = kTightSettleTestShortCutoff + " --replan-predict-plan-change --controller " + dir.file("linear.yaml", qjtest::kLinearWhilePlanFlown);
  const qjtest::Replay kept = replanning_replay(1818, 930, dir.path / "kept", kOld);
  ASSERT_EQ(kept.exit_code, 0) << kept.output;
  EXPECT_EQ(kept.outcome(), "completed") << kept.output;
  EXPECT_EQ(kept.replans("requested"), 1) << kept.output;
  EXPECT_EQ(kept.replans("switched"), 0) << kept.output;
  EXPECT_EQ(kept.replans("failed"), 0) << kept.output;
  EXPECT_EQ(kept.replans("late"), 0) << kept.output;
  EXPECT_EQ(kept.replans("dropped"), 1) << kept.output;
  const qjtest::Replay switched = replanning_replay(1818, 930, dir.path / "switched", kOld + " --replan-start-error 0");
  EXPECT_EQ(switched.outcome(), "diverged") << switched.output;
  EXPECT_EQ(switched.replans("requested"), 1) << switched.output;
  EXPECT_EQ(switched.replans("switched"), 1) << switched.output;
}

// Seed 1616 run 187, re-planning. With the late wind trigger (the settle test at 0.4 m/s for 0.5 s, no
// re-plan in the last 0.6 s) its one re-plan is asked for at 2.85 s of a 3.9 s plan and switched in the
// final flip, whose new shape, in a gust, tips the vehicle into the recovery 0.1 s later (completed at
// 8.37 s; the plan made once at 4.335 s). With the default trigger (0.6 m/s, 0.3 s, and 1.3 s left at the
// least) the wind is planned for earlier, the flip is not re-made, and the flight completes before the
// plan made once without a recovery (docs/replan.md). The late trigger's flight with the start predicted
// as when the run was found (--replan-predict-plan-change); with the position loop's prediction (the
// default) its reshaped flip no longer enters the recovery (completed at 3.945 s).
TEST(RegressionReplan, NoReplanReshapesTheFinalFlip) {
  EXPECT_EQ(ReplanSettings{}.min_remaining, 1.3);
  qjtest::ScratchDir dir("replan-final-flip");
  const qjtest::Replay defaults = replanning_replay(1616, 187, dir.path / "defaults");
  ASSERT_EQ(defaults.exit_code, 0) << defaults.output;
  EXPECT_EQ(defaults.outcome(), "completed") << defaults.output;
  EXPECT_EQ(defaults.recovery_entries(), 0) << defaults.output;
  EXPECT_EQ(defaults.replans("requested"), 1) << defaults.output;
  EXPECT_EQ(defaults.replans("switched"), 1) << defaults.output;
  const double once = defaults.completion_time_once();
  ASSERT_GT(once, 0.0) << defaults.output;
  EXPECT_LT(defaults.completion_time(), once) << defaults.output;
  const qjtest::Replay late = replanning_replay(1616, 187, dir.path / "late", kTightSettleTestShortCutoff + " --replan-predict-plan-change --controller " +
                                                                                    dir.file("linear.yaml", qjtest::kLinearWhilePlanFlown));
  ASSERT_EQ(late.exit_code, 0) << late.output;
  EXPECT_EQ(late.recovery_entries(), 1) << late.output;
  EXPECT_GT(late.completion_time(), once + 3.0) << late.output;
}
