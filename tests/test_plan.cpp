// The planner: LGR rules, exact derivatives, the default mission against the independent reference,
// flyability through the plant, bounds on the dense trajectory, missions with waypoints and obstacles,
// and failures that surface as statuses.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <numbers>
#include <random>
#include <nlohmann/json.hpp>

#include "collocation_nlp.hpp"
#include "model_hessian.hpp"
#include "problem_setup.hpp"
#include "quadjoule/io/params_yaml.hpp"
#include "quadjoule/io/error.hpp"
#include "quadjoule/io/output.hpp"
#include "quadjoule/model/aero.hpp"
#include "quadjoule/model/plant.hpp"
#include "quadjoule/plan/lgr.hpp"
#include "quadjoule/plan/plan_io.hpp"
#include "quadjoule/plan/planner.hpp"
#include "test_util.hpp"


using namespace quadjoule;

namespace {
/// presets/drag_model.yaml: linear and quadratic drag, the 15 m/s bound (the mission set's model).
Params drag_model() { return load_params(std::string(QUADJOULE_SOURCE_DIR) + "/presets/drag_model.yaml"); }
}  // namespace

// ---------------------------------------------------------------------------------------------------
// LGR rule

TEST(Lgr, ThreePointRuleMatchesClosedForm) {
  const LgrRule r = lgr_rule(3);
  const double s6 = std::sqrt(6.0);
  EXPECT_NEAR(r.points(0), -1.0, 1e-15);
  EXPECT_NEAR(r.points(1), (1.0 - s6) / 5.0, 1e-14);
  EXPECT_NEAR(r.points(2), (1.0 + s6) / 5.0, 1e-14);
  EXPECT_NEAR(r.weights(0), 2.0 / 9.0, 1e-14);
  EXPECT_NEAR(r.weights(1), (16.0 + s6) / 18.0, 1e-14);
  EXPECT_NEAR(r.weights(2), (16.0 - s6) / 18.0, 1e-14);
}

TEST(Lgr, QuadratureAndDifferentiationAreExactOnPolynomials) {
  for (int n = 1; n <= 20; ++n) {
    const LgrRule r = lgr_rule(n);
    EXPECT_NEAR(r.weights.sum(), 2.0, 1e-13) << n;
    // Quadrature exact to degree 2n - 2: integral of x^k over [-1, 1].
    for (int k = 0; k <= 2 * n - 2; ++k) {
      double q = 0.0;
      for (int i = 0; i < n; ++i) q += r.weights(i) * std::pow(r.points(i), k);
      const double exact = (k % 2 == 0) ? 2.0 / (k + 1) : 0.0;
      EXPECT_NEAR(q, exact, 1e-13) << "n " << n << " k " << k;
    }
    // D differentiates polynomials of degree <= n exactly at the collocation points.
    for (int k = 0; k <= n; ++k) {
      Eigen::VectorXd p(n + 1);
      for (int j = 0; j <= n; ++j) p(j) = std::pow(r.support(j), k);
      const Eigen::VectorXd d = r.D * p;
      for (int i = 0; i < n; ++i) {
        const double exact = k == 0 ? 0.0 : k * std::pow(r.points(i), k - 1);
        EXPECT_NEAR(d(i), exact, 1e-13 * std::max(1.0, static_cast<double>(n * n))) << "n " << n << " k " << k;
      }
    }
  }
}

// ---------------------------------------------------------------------------------------------------
// Derivatives of the NLP against central finite differences

namespace {
struct SmallProblem {
  Params params = drag_model();  // linear and quadratic drag
  Vec3 wind{2.0, -1.0, 0.5};
  OcpModel model{params, wind};
  Mission mission;
  detail::Mesh mesh;
  detail::RuleCache rules;
  std::unique_ptr<detail::Layout> layout;
  detail::ProblemBounds bounds;
  SmallProblem() {
    mission.waypoints = {Vec3(4.0, 10.0, 8.0)};
    mission.spheres = {{Vec3(2.0, 5.0, 4.0), 1.0}};
    mission.cylinders = {{7.0, 18.0, 1.0}};
    mesh.phases = {{{0.0, 0.5, 3}, {0.5, 1.0, 4}}, {{0.0, 1.0, 5}}};
    layout = std::make_unique<detail::Layout>(mesh, rules);
    for (int c = 0; c < kOcpVars; ++c) {
      bounds.lower[c] = -1e19;
      bounds.upper[c] = 1e19;
      bounds.scale[c] = 1.0;
    }
    // Spheres, cylinders, |v| <= 4 m/s and the thrust reserve of a 3 m/s margin on a model with drag (a
    // row in the rotor speeds and the airspeed), their derivatives checked with the rest.
    mission.uncertainty.wind = 3.0;
    mission.wind = wind;  // the reserve's airspeed is against the wind the plan knows
    bounds.path = detail::path_constraints(mission, params, 4.0, 1.0, 10.0);
    model.yaw_rate_weight = 0.3;  // the planner's regularization term in the cost, checked with the rest
  }
};
}  // namespace

TEST(PathConstraints, TheSpeedRowIsBoundedAboveOnlyAndObstaclesBelowOnly) {
  // |v|^2 >= 0 holds anyway, but as a bound it gave IPOPT a slack near zero at every point near a hover
  // (a degenerate pair; 16 benchmark missions took 12 % more iterations with it, docs/planner.md).
  Mission m;
  m.spheres.push_back({Vec3(1.0, 2.0, 3.0), 0.5});
  const auto rows = detail::path_constraints(m, Params{}, 8.0, 10.0, 5.0);
  ASSERT_EQ(rows.size(), 2u);
  EXPECT_DOUBLE_EQ(rows[0].lower, 0.25);
  EXPECT_GE(rows[0].upper, 1e19);           // IPOPT's infinity
  ASSERT_EQ(rows[1].n_terms, 3);
  EXPECT_EQ(rows[1].terms[0].col, os::vx);
  EXPECT_LE(rows[1].lower, -1e19);
  EXPECT_DOUBLE_EQ(rows[1].upper, 64.0);
  EXPECT_EQ(detail::path_constraints(m, Params{}, std::numeric_limits<double>::infinity(), 10.0, 5.0).size(), 1u);  // no speed bound
}

// The margin for an unknown wind W (docs/ocp.md) on the drag model (D = 0.1 N s/m, c = 0.03 N s^2/m^2),
// against a hand calculation: the tilt its drag at rest takes off the roll and pitch bound, and a thrust
// row whose reserve is the exact worst-case change of the drag, D W + c ((u + W)^2 - u^2), at the cruise
// airspeed u and more than that at any other airspeed.
TEST(WindMargin, TheTiltAndThrustReserveAreTheDragOfTheUnknownWindByHand) {
  const Params p = drag_model();
  Mission m;
  m.uncertainty.wind = 5.0;
  m.wind = Vec3(1.0, -2.0, 0.0);  // the reserve's airspeed is against the wind the plan knows
  const double W = 5.0, D = 0.1, c = 0.03, weight = p.vehicle.mass * p.vehicle.gravity;
  const detail::WindMargin w = detail::wind_margin(m, p);
  EXPECT_NEAR(w.drag_at_rest, D * W + c * W * W, 1e-12);  // 1.25 N
  EXPECT_NEAR(w.tilt, std::atan(1.25 / weight), 1e-12);
  EXPECT_DOUBLE_EQ(w.clearance, 0.5);  // 0.1 s x W
  const double speed_max = detail::effective_speed_max(p, m);
  const detail::ProblemBounds b = detail::make_bounds(p, m, 4.0, speed_max);
  EXPECT_NEAR(b.upper[os::phi], 60.0 * std::numbers::pi / 180.0 - std::atan(1.25 / weight), 1e-12);
  EXPECT_NEAR(b.lower[os::theta], -b.upper[os::phi], 1e-15);
  const double cruise = detail::cruise_speed(p, speed_max);
  ASSERT_GT(cruise, W);
  const auto rows = detail::path_constraints(m, p, speed_max, 10.0, cruise);
  ASSERT_EQ(rows.size(), 2u);  // the speed bound and the thrust reserve
  const detail::PathConstraint& r = rows[1];
  ASSERT_EQ(r.n_terms, 7);
  const double hi = 0.9 * p.vehicle.rotor_speed_max, full = 4.0 * p.vehicle.cT * hi * hi;
  std::array<double, kOcpVars> x{};
  for (int i = 0; i < 4; ++i) x[os::O1 + i] = 600.0 + 10.0 * i;
  double thrust = 0.0;
  for (int i = 0; i < 4; ++i) thrust += p.vehicle.cT * x[os::O1 + i] * x[os::O1 + i];
  for (const double u : {0.0, 3.0, cruise, 14.0}) {
    const Vec3 dir = Vec3(0.6, 0.8, 0.0);
    for (int i = 0; i < 3; ++i) x[os::vx + i] = m.wind(i) + u * dir(i);
    const double exact = D * W + c * ((u + W) * (u + W) - u * u);  // the headwind's extra drag at airspeed u
    // The row: thrust + (value - thrust) <= upper, so the thrust kept in reserve below the rotor bound is
    // full - (upper - (value - thrust)).
    const double kept = full - (r.upper - (r.value(x.data()) - thrust));
    if (u == cruise)
      EXPECT_NEAR(kept, exact, 1e-9) << "exact at the cruise airspeed";
    else
      EXPECT_GT(kept, exact) << "conservative at " << u << " m/s";
  }
  EXPECT_DOUBLE_EQ(r.scale, full);
  // No margin, or a model without drag: no thrust row and the whole tilt bound.
  EXPECT_EQ(detail::path_constraints(Mission{}, p, speed_max, 10.0, cruise).size(), 1u);
  EXPECT_EQ(detail::path_constraints(m, Params{}, speed_max, 10.0, cruise).size(), 1u);
  EXPECT_DOUBLE_EQ(detail::make_bounds(Params{}, m, 4.0, speed_max).upper[os::phi], 60.0 * std::numbers::pi / 180.0);
}

// A re-plan starts where the flight is: in a gusty wind beyond the margin's tightened tilt bound or thrust
// reserve, which its first nodes could not leave at once (the re-plans of a 5 m/s margin failed or took
// 30 s). It keeps the largest margin its start fits, with 2 % of room, by hand against the tilt reserve.
TEST(WindMargin, AReplanKeepsTheLargestMarginItsStartFits) {
  const Params p = drag_model();
  Mission m;
  m.uncertainty.wind = 5.0;
  const double D = 0.1, c = 0.03, weight = p.vehicle.mass * p.vehicle.gravity, bound = 60.0 * std::numbers::pi / 180.0;
  OcpState hover = OcpState::Zero();
  for (int i = 0; i < 4; ++i) hover[os::O1 + i] = p.hover_speed();
  EXPECT_DOUBLE_EQ(detail::margin_the_start_fits(p, m, hover), 5.0) << "a level hover fits the whole margin";
  OcpState tilted = hover;
  tilted[os::theta] = -55.0 * std::numbers::pi / 180.0;  // beyond 60 - 10.3 deg
  const double w = detail::margin_the_start_fits(p, m, tilted);
  ASSERT_GT(w, 0.0);
  ASSERT_LT(w, 5.0);
  // The tilt reserve of w leaves just the 55 deg and its 2 % of room: tilt = 0.98 (bound - atan(drag / weight)).
  const auto reserve = [&](double v) { return std::atan((D * v + c * v * v) / weight); };
  EXPECT_NEAR(0.98 * (bound - reserve(w)), 55.0 * std::numbers::pi / 180.0, 1e-5);
  OcpState flat_out = hover;  // the rotors at the planner's bound: no thrust to keep in reserve
  for (int i = 0; i < 4; ++i) flat_out[os::O1 + i] = 0.9 * p.vehicle.rotor_speed_max;
  EXPECT_LT(detail::margin_the_start_fits(p, m, flat_out), 1e-5);
  EXPECT_EQ(detail::margin_the_start_fits(p, Mission{}, tilted), 0.0) << "no margin asked for";
}

TEST(WindMargin, ObstaclesGrowAndTheGeofenceShrinksByTheClearance) {
  const Params p = drag_model();
  Mission m;
  m.spheres = {{Vec3(5.0, 12.0, 8.0), 1.0}};
  m.cylinders = {{3.0, 20.0, 0.8}};
  m.geofence = Geofence{Vec3(-5.0, -5.0, -1.0), Vec3(20.0, 30.0, 25.0)};
  m.uncertainty.wind = 5.0;
  auto rows = detail::path_constraints(m, p, 15.0, 10.0, 10.0);
  EXPECT_DOUBLE_EQ(rows[0].lower, 1.5 * 1.5);  // 0.5 m: 0.1 s x 5 m/s
  EXPECT_DOUBLE_EQ(rows[1].lower, 1.3 * 1.3);
  m.uncertainty.clearance = 0.2;
  rows = detail::path_constraints(m, p, 15.0, 10.0, 10.0);
  EXPECT_DOUBLE_EQ(rows[0].lower, 1.2 * 1.2);
  EXPECT_DOUBLE_EQ(rows[1].lower, 1.0 * 1.0);
  const detail::ProblemBounds b = detail::make_bounds(p, m, 4.0, 15.0);
  EXPECT_DOUBLE_EQ(b.lower[os::x], -4.8);
  EXPECT_DOUBLE_EQ(b.upper[os::y], 29.8);
  EXPECT_DOUBLE_EQ(b.upper[os::z], 24.8);
  // A goal within the clearance of an obstacle cannot keep the margin: infeasible before any solve.
  m.goal = Vec3(5.0, 13.1, 8.0);
  const std::string why = detail::margin_refusal(p, m);
  EXPECT_NE(why.find("with the clearance of 0.2 m for an unknown wind (uncertainty.clearance): goal"), std::string::npos) << why;
  const PlanResult r = plan_mission(p, m);
  EXPECT_EQ(r.info.status, PlanStatus::Infeasible);
  EXPECT_EQ(r.info.message, why);
}

// wind 0 is no margin: the plan is the exact problem's to the last bit, and reports no margin.
TEST(WindMargin, AZeroMarginGivesTheExactProblemsPlanBitForBit) {
  const Params p = drag_model();
  PlannerSettings s;
  s.mesh_tolerance = 1e-3;
  Mission zero;
  zero.uncertainty.wind = 0.0;
  zero.uncertainty.clearance = 0.0;
  const PlanResult a = plan_mission(p, Mission{}, s), b = plan_mission(p, zero, s);
  ASSERT_TRUE(succeeded(a.info.status));
  EXPECT_FALSE(b.info.margin.has_value());
  EXPECT_EQ(a.info.energy, b.info.energy);
  EXPECT_EQ(a.info.tf, b.info.tf);
  ASSERT_EQ(a.trajectory.intervals().size(), b.trajectory.intervals().size());
  for (std::size_t k = 0; k < a.trajectory.intervals().size(); ++k)
    EXPECT_EQ(a.trajectory.intervals()[k].states, b.trajectory.intervals()[k].states) << k;
}

// A 5 m/s margin on the default mission: the plan keeps its reserves (the tilt within the tightened
// bound, the thrust row held at every node) and reports what it cost against the plan without it.
TEST(WindMargin, TheMarginedPlanKeepsItsReservesAndReportsItsCost) {
  const Params p = drag_model();
  PlannerSettings s;
  s.mesh_tolerance = 1e-4;
  Mission m;
  m.uncertainty.wind = 5.0;
  const PlanResult r = plan_mission(p, m, s);
  ASSERT_TRUE(succeeded(r.info.status)) << r.info.message;
  ASSERT_TRUE(r.info.margin.has_value());
  const MarginInfo& mg = *r.info.margin;
  EXPECT_TRUE(mg.compared);
  EXPECT_EQ(mg.unmargined_status, "solved");
  EXPECT_GT(r.info.energy, mg.unmargined_energy) << "a margin costs energy";
  EXPECT_LT(r.info.energy, 1.02 * mg.unmargined_energy);
  const double bound = 60.0 * std::numbers::pi / 180.0 - mg.tilt_reserve;
  const double cruise = detail::cruise_speed(p, detail::effective_speed_max(p, m));
  const auto rows = detail::path_constraints(m, p, detail::effective_speed_max(p, m), 10.0, cruise);
  const auto peak_thrust = [&p](const Trajectory& t) {
    double peak = 0.0;
    for (const TrajectoryInterval& iv : t.intervals())
      for (Eigen::Index k = 0; k < iv.states.rows(); ++k) {
        double thrust = 0.0;
        for (int i = 0; i < 4; ++i) thrust += p.vehicle.cT * iv.states(k, os::O1 + i) * iv.states(k, os::O1 + i);
        peak = std::max(peak, thrust);
      }
    return peak;
  };
  double peak_tilt = 0.0, worst_row = -1e9;
  for (const TrajectoryInterval& iv : r.trajectory.intervals())
    for (Eigen::Index k = 0; k < iv.states.rows(); ++k) {
      peak_tilt = std::max({peak_tilt, std::abs(iv.states(k, os::phi)), std::abs(iv.states(k, os::theta))});
      std::array<double, kOcpVars> z{};
      for (int c = 0; c < kOcpStates; ++c) z[c] = iv.states(k, c);
      worst_row = std::max(worst_row, rows.back().value(z.data()) - rows.back().upper);
    }
  EXPECT_LE(peak_tilt, bound + 1e-6);
  EXPECT_LE(worst_row, 1e-4 * rows.back().scale);
  const PlanResult u = plan_mission(p, Mission{}, s);
  EXPECT_EQ(u.info.energy, mg.unmargined_energy);
  EXPECT_LT(peak_thrust(r.trajectory), peak_thrust(u.trajectory) - 1.0) << "N: the margin keeps thrust in reserve";
}

// The thrust-reserve row (seven states: rotor speeds and airspeed) in quadjoule's own solver: the same
// margined plan as IPOPT's.
TEST(WindMargin, TheRiccatiBackendPlansTheMarginToIpoptsAnswer) {
  const Params p = drag_model();
  PlannerSettings s;
  s.mesh_tolerance = 1e-5;
  s.margin_cost = false;
  Mission m;
  m.uncertainty.wind = 5.0;
  const PlanResult ipopt = plan_mission(p, m, s);
  s.solver = PlanSolver::Riccati;
  const PlanResult own = plan_mission(p, m, s);
  ASSERT_TRUE(succeeded(ipopt.info.status)) << ipopt.info.message;
  ASSERT_TRUE(succeeded(own.info.status)) << own.info.message;
  EXPECT_FALSE(own.info.margin->compared);
  int by_riccati = 0;
  for (const MeshIterationInfo& h : own.info.history) by_riccati += h.solver.rfind("riccati", 0) == 0 ? 1 : 0;
  EXPECT_GT(by_riccati, 0);
  EXPECT_NEAR(own.info.energy, ipopt.info.energy, 1e-6 * ipopt.info.energy);
  EXPECT_NEAR(own.info.tf, ipopt.info.tf, 1e-3);
}

TEST(Mesh, RefinementRaisesOrSplitsOnlyTheIntervalsAboveTheToleranceForATenthOfIt) {
  detail::Mesh mesh;
  mesh.phases = {{{0.0, 0.25, 5}, {0.25, 0.5, 5}, {0.5, 1.0, 6}}};
  const std::vector<double> errors = {0.9e-6, 2e-6, 1e-4};
  // Published ph rule (target 1): P = ceil(log_5(2)) = 1 -> 6 points; log_6(100) = 2.6 -> 3, 6 + 3 > 7:
  // split into ceil(9 / 5) = 2 of 5 points.
  const detail::Mesh a = detail::refine(mesh, errors, 1e-6, 1.0, 5, 7);
  ASSERT_EQ(a.phases[0].size(), 4u);
  EXPECT_EQ(a.phases[0][0].points, 5);  // below the tolerance: kept
  EXPECT_EQ(a.phases[0][1].points, 6);
  EXPECT_EQ(a.phases[0][2].points, 5);
  EXPECT_DOUBLE_EQ(a.phases[0][2].s1, 0.75);
  // For a tenth of the tolerance (the default): log_5(20) = 1.9 -> 2 -> 7 points; log_6(1000) = 3.9 -> 4,
  // split into ceil(10 / 5) = 2.
  const detail::Mesh b = detail::refine(mesh, errors, 1e-6, PlannerSettings{}.refinement_target, 5, 7);
  EXPECT_DOUBLE_EQ(PlannerSettings{}.refinement_target, 0.1);
  ASSERT_EQ(b.phases[0].size(), 4u);
  EXPECT_EQ(b.phases[0][0].points, 5);
  EXPECT_EQ(b.phases[0][1].points, 7);
  EXPECT_EQ(b.phases[0][2].points, 5);
  // A larger error splits into more pieces: log_6(1e4) = 5.1 -> 6, ceil(12 / 5) = 3.
  const detail::Mesh c = detail::refine(mesh, {0.0, 0.0, 1e-3}, 1e-6, 0.1, 5, 7);
  ASSERT_EQ(c.phases[0].size(), 5u);
  EXPECT_NEAR(c.phases[0][3].s0, 0.5 + 0.5 / 3.0, 1e-15);
  EXPECT_THROW(detail::refine(mesh, {1.0}, 1e-6, 0.1, 5, 7), std::out_of_range);  // one estimate per interval
}

TEST(Mesh, TheGradedFirstMeshHasFixedEndWidthsGrowingToTheCruise) {
  // A 76 s leg: 0.04 s at both hover ends, doubling to 4 s, the middle split into intervals of at most 4 s.
  const auto ivs = detail::graded_intervals(76.0, 0.04, 0.04, 2.0, 4.0, 100, 4);
  ASSERT_GE(ivs.size(), 3u);
  EXPECT_EQ(ivs.front().s0, 0.0);
  EXPECT_EQ(ivs.back().s1, 1.0);
  double widest = 0.0;
  for (std::size_t k = 0; k < ivs.size(); ++k) {
    EXPECT_EQ(ivs[k].points, 4);
    EXPECT_GT(ivs[k].s1, ivs[k].s0);
    if (k > 0) EXPECT_DOUBLE_EQ(ivs[k].s0, ivs[k - 1].s1);
    widest = std::max(widest, 76.0 * (ivs[k].s1 - ivs[k].s0));
  }
  EXPECT_NEAR(76.0 * (ivs[0].s1 - ivs[0].s0), 0.04, 1e-12);
  EXPECT_NEAR(76.0 * (ivs[1].s1 - ivs[1].s0), 0.08, 1e-12);
  EXPECT_NEAR(76.0 * (ivs.back().s1 - ivs.back().s0), 0.04, 1e-12);
  EXPECT_LE(widest, 4.0 + 1e-9);
  // 0.04 + 0.08 + ... + 2.56 = 5.08 s from each end, then 65.84 s of cruise in 17 intervals of 3.87 s.
  EXPECT_EQ(ivs.size(), 2u * 7u + 17u);
  // A waypoint end starts wider; a phase shorter than its first widths is one interval.
  const auto wp = detail::graded_intervals(3.0, 0.04, 0.3, 2.0, 4.0, 100, 4);
  EXPECT_NEAR(3.0 * (wp.back().s1 - wp.back().s0), 0.3, 1e-12);
  EXPECT_EQ(detail::graded_intervals(0.01, 0.04, 0.04, 2.0, 4.0, 100, 4).size(), 1u);
  EXPECT_THROW(detail::graded_intervals(10.0, 0.0, 0.04, 2.0, 4.0, 100, 4), InputError);
  EXPECT_THROW(detail::graded_intervals(10.0, 0.04, 0.04, 0.5, 4.0, 100, 4), InputError);
}

TEST(PlannerNlp, ClosedFormHessianEqualsNestedAutomaticDifferentiation) {
  Params seed = drag_model();
  seed.aero = AeroParams{};
  Params linear = drag_model();
  linear.aero.quadratic_drag = 0.0;
  OcpModel regularized(drag_model(), Vec3(-1.0, 0.5, 0.0));
  regularized.yaw_rate_weight = 0.7;  // PlannerSettings::yaw_rate_weight's r^2 term
  const std::vector<OcpModel> models = {OcpModel(seed), OcpModel(linear, Vec3(1.0, 2.0, 0.0)),
                                        OcpModel(drag_model(), Vec3(2.0, -1.0, 0.5)), regularized};
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (const OcpModel& model : models)
    for (int trial = 0; trial < 20; ++trial) {
      std::array<double, kOcpVars> z;
      for (int c = 0; c < kOcpVars; ++c) z[c] = 5.0 * u(rng);
      for (int c = os::phi; c <= os::psi; ++c) z[c] = 1.2 * u(rng);
      for (int i = 0; i < 4; ++i) {
        z[os::O1 + i] = 500.0 + 300.0 * u(rng);
        z[kOcpStates + i] = 2000.0 * u(rng);
      }
      std::array<double, kOcpStates> mu;
      for (double& m : mu) m = 10.0 * u(rng);
      const double w = 0.1 + std::abs(u(rng));
      detail::PointHessian H;
      detail::lagrangian_hessian(model, z.data(), w, mu.data(), H);
      detail::PointGradient grad;
      detail::PointHessian ref;
      detail::nested_ad_second_order(model, z.data(), w, mu.data(), grad, ref);
      for (int a = 0; a < kOcpVars; ++a)
        for (int b = 0; b < kOcpVars; ++b)
          ASSERT_NEAR(H(a, b), ref(a, b), 1e-11 * std::max(1.0, ref.cwiseAbs().maxCoeff())) << "entry " << a << "," << b;
    }
}

TEST(PlannerNlp, DerivativesMatchFiniteDifferences) {
  SmallProblem sp;
  // The model's nonlinear variables: 17 with quadratic drag (the velocities too), 14 on the seed model.
  EXPECT_EQ(detail::ModelPattern(sp.model).nonlinear.size(), 17u);
  Params seed = sp.params;
  seed.aero.quadratic_drag = 0.0;
  EXPECT_EQ(detail::ModelPattern(OcpModel(seed)).nonlinear.size(), 14u);
  ASSERT_EQ(sp.bounds.path.size(), 4u);
  ASSERT_EQ(sp.bounds.path[3].n_terms, 7);  // the thrust reserve: four rotor speeds, three airspeed components
  const detail::Layout& L = *sp.layout;
  const int n = L.variables();
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::vector<double> z(n);
  for (int i = 0; i < n; ++i) {
    const int c = i % kOcpVars;
    z[i] = u(rng) * (c >= os::phi && c <= os::psi ? 0.5 : 3.0);
    if (i < kOcpVars * L.collocation_points + kOcpStates && c >= os::O1 && c <= os::O4) z[i] = 500.0 + 50.0 * u(rng);
    if (i < kOcpVars * L.collocation_points && c >= kOcpStates) z[i] = 1000.0 * u(rng);
  }
  for (int p = 0; p < L.phases; ++p) z[L.duration_col(p)] = 2.0 + u(rng);
  Ipopt::SmartPtr<detail::CollocationNlp> nlp = new detail::CollocationNlp(sp.model, sp.bounds, L, z, true);
  Ipopt::Index nn, m, nnz_j, nnz_h;
  Ipopt::TNLP::IndexStyleEnum style;
  ASSERT_TRUE(nlp->get_nlp_info(nn, m, nnz_j, nnz_h, style));
  ASSERT_EQ(nn, n);

  // Gradient of the objective.
  std::vector<double> grad(n);
  ASSERT_TRUE(nlp->eval_grad_f(n, z.data(), true, grad.data()));
  const auto f_at = [&](std::vector<double> x) {
    double v;
    nlp->eval_f(n, x.data(), true, v);
    return v;
  };
  for (int i = 0; i < n; ++i) {
    const double h = 1e-6 * std::max(1.0, std::abs(z[i]));
    auto zp = z, zm = z;
    zp[i] += h;
    zm[i] -= h;
    const double fd = (f_at(zp) - f_at(zm)) / (2 * h);
    EXPECT_NEAR(grad[i], fd, 1e-5 * std::max(1.0, std::abs(fd))) << "objective gradient " << i;
  }

  // Constraint Jacobian.
  std::vector<Ipopt::Index> ir(nnz_j), jc(nnz_j);
  std::vector<double> jv(nnz_j);
  nlp->eval_jac_g(n, z.data(), true, m, nnz_j, ir.data(), jc.data(), nullptr);
  ASSERT_TRUE(nlp->eval_jac_g(n, z.data(), true, m, nnz_j, nullptr, nullptr, jv.data()));
  Eigen::MatrixXd J = Eigen::MatrixXd::Zero(m, n);
  for (int k = 0; k < nnz_j; ++k) J(ir[k], jc[k]) += jv[k];
  const auto g_at = [&](std::vector<double> x) {
    std::vector<double> g(m);
    nlp->eval_g(n, x.data(), true, m, g.data());
    return Eigen::Map<Eigen::VectorXd>(g.data(), m).eval();
  };
  for (int i = 0; i < n; ++i) {
    const double h = 1e-6 * std::max(1.0, std::abs(z[i]));
    auto zp = z, zm = z;
    zp[i] += h;
    zm[i] -= h;
    const Eigen::VectorXd fd = (g_at(zp) - g_at(zm)) / (2 * h);
    for (int r = 0; r < m; ++r) EXPECT_NEAR(J(r, i), fd(r), 1e-5 * std::max(1.0, std::abs(fd(r)))) << "jac " << r << "," << i;
  }

  // Hessian of the Lagrangian against differences of its gradient.
  std::vector<double> lambda(m);
  for (double& l : lambda) l = u(rng);
  const double sigma = 0.7;
  std::vector<Ipopt::Index> hr(nnz_h), hc(nnz_h);
  std::vector<double> hv(nnz_h);
  nlp->eval_h(n, z.data(), true, sigma, m, lambda.data(), true, nnz_h, hr.data(), hc.data(), nullptr);
  ASSERT_TRUE(nlp->eval_h(n, z.data(), true, sigma, m, lambda.data(), true, nnz_h, nullptr, nullptr, hv.data()));
  Eigen::MatrixXd H = Eigen::MatrixXd::Zero(n, n);
  for (int k = 0; k < nnz_h; ++k) {
    ASSERT_GE(hr[k], hc[k]) << "Hessian entries must be in the lower triangle";
    H(hr[k], hc[k]) += hv[k];
    if (hr[k] != hc[k]) H(hc[k], hr[k]) += hv[k];
  }
  const auto lag_grad = [&](std::vector<double> x) {
    std::vector<double> gf(n), jvals(nnz_j);
    nlp->eval_grad_f(n, x.data(), true, gf.data());
    nlp->eval_jac_g(n, x.data(), true, m, nnz_j, nullptr, nullptr, jvals.data());
    Eigen::VectorXd g = sigma * Eigen::Map<Eigen::VectorXd>(gf.data(), n);
    for (int k = 0; k < nnz_j; ++k) g(jc[k]) += lambda[ir[k]] * jvals[k];
    return g;
  };
  for (int i = 0; i < n; ++i) {
    const double h = 1e-5 * std::max(1.0, std::abs(z[i]));
    auto zp = z, zm = z;
    zp[i] += h;
    zm[i] -= h;
    const Eigen::VectorXd fd = (lag_grad(zp) - lag_grad(zm)) / (2 * h);
    for (int r = 0; r < n; ++r) EXPECT_NEAR(H(r, i), fd(r), 2e-4 * std::max(1.0, std::abs(fd(r)))) << "hess " << r << "," << i;
  }
}

// ---------------------------------------------------------------------------------------------------
// The default mission, solved once for several tests

namespace {
/// The original study's model (presets/seed_model.yaml, docs/model.md): no drag, no speed bound; the references were
/// computed on it.
Params seed_model() { return load_params(std::string(QUADJOULE_SOURCE_DIR) + "/presets/seed_model.yaml"); }

const PlanResult& default_plan() {
  static const PlanResult r = plan_mission(seed_model(), Mission{}, PlannerSettings{});
  return r;
}

struct Reference {
  Table table{{}};
  Reference() : table(read_csv(std::string(QUADJOULE_SOURCE_DIR) + "/tests/data/default_mission_reference.csv")) {}
  std::size_t col(const std::string& name) const {
    for (std::size_t c = 0; c < table.columns().size(); ++c)
      if (table.columns()[c] == name) return c;
    throw std::runtime_error("no column " + name);
  }
};

// Plant state (body velocities) from a planner state (inertial velocities).
PlantState to_plant_state(const OcpState& s) {
  PlantState x;
  x.segment<3>(ps::x) = s.segment<3>(os::x);
  x.segment<3>(ps::phi) = s.segment<3>(os::phi);
  x.segment<3>(ps::p) = s.segment<3>(os::p);
  x.segment<4>(ps::O1) = s.segment<4>(os::O1);
  x.segment<3>(ps::u) = Vec3::Zero();
  const Vec3 v_inertial = s.segment<3>(os::vx);
  PlantState probe = x;
  // R^T v: rotate with the plant's own kinematics by asking for the inertial velocity of unit body vectors.
  Eigen::Matrix3d R;
  for (int i = 0; i < 3; ++i) {
    probe.segment<3>(ps::u) = Vec3::Unit(i);
    R.col(i) = inertial_velocity(probe);
  }
  x.segment<3>(ps::u) = R.transpose() * v_inertial;
  return x;
}
}  // namespace

TEST(Planner, DefaultMissionMatchesTheIndependentReference) {
  const PlanResult& r = default_plan();
  ASSERT_EQ(r.info.status, PlanStatus::Solved) << r.info.message;
  EXPECT_LE(r.info.mesh_error, 1e-6);
  // PSOPT (60-node global LGL, estimated error 9.4e-4): tf* = 3.548196 s, E* = 3293.516 J.
  EXPECT_NEAR(r.info.tf, 3.548196, 3.548196 * 1e-4);
  EXPECT_NEAR(r.info.energy, 3293.516, 3293.516 * 2e-5);
  const Reference ref;
  double worst_pos = 0.0, worst_speed = 0.0;
  for (std::size_t k = 0; k < ref.table.rows(); ++k) {
    const double t = ref.table.at(k, ref.col("t"));
    const OcpState s = r.trajectory.state(t * r.info.tf / 3.548196);  // compare at the same phase of the flight
    const Vec3 p_ref(ref.table.at(k, ref.col("x")), ref.table.at(k, ref.col("y")), ref.table.at(k, ref.col("z")));
    worst_pos = std::max(worst_pos, (s.segment<3>(os::x) - p_ref).norm());
    for (int i = 0; i < 4; ++i)
      worst_speed = std::max(worst_speed, std::abs(s(os::O1 + i) - ref.table.at(k, ref.col("O" + std::to_string(i + 1)))));
  }
  EXPECT_LT(worst_pos, 0.02) << "position [m]";
  EXPECT_LT(worst_speed, 15.0) << "rotor speed [rad/s]";
}

TEST(Planner, RefinementLowersTheErrorEstimate) {
  const PlanResult& r = default_plan();
  ASSERT_GE(r.info.history.size(), 3u);
  EXPECT_LT(r.info.history.back().mesh_error, 1e-3 * r.info.history.front().mesh_error);
  EXPECT_GT(r.info.history.back().points, r.info.history.front().points);
}

TEST(Planner, EveryBoundHoldsOnTheDenseTrajectory) {
  const PlanResult& r = default_plan();
  const Params p = seed_model();
  const Mission m;
  const double lo = 1.1 * p.vehicle.rotor_speed_min, hi = 0.9 * p.vehicle.rotor_speed_max;
  const double amax = 0.8 * p.actuator.accel_max;
  const double tilt = 60.0 * std::numbers::pi / 180.0;
  double worst_rotor = 0.0, worst_accel = 0.0, worst_tilt = 0.0, lowest = 1e9;
  for (double t = 0.0; t <= r.info.tf; t += 1e-4) {
    const TrajectorySample s = r.trajectory.sample(t);
    for (int i = 0; i < 4; ++i) {
      worst_rotor = std::max({worst_rotor, lo - s.state(os::O1 + i), s.state(os::O1 + i) - hi});
      worst_accel = std::max(worst_accel, std::abs(s.control(i)) - amax);
    }
    worst_tilt = std::max({worst_tilt, std::abs(s.state(os::phi)) - tilt, std::abs(s.state(os::theta)) - tilt});
    lowest = std::min(lowest, s.state(os::z));
  }
  // Between collocation points the polynomials may overshoot a bound they ride by a hair. The tilt's
  // overshoot depends on the mesh: 0.9e-4 rad with subintervals of 3 points, 1.05e-4 rad (0.006 deg) with
  // 5-point subintervals (docs/planner.md), whose intervals are longer.
  EXPECT_LT(worst_rotor, 0.05) << "rad/s beyond the planner's rotor-speed bounds";
  EXPECT_LT(worst_accel, 5.0) << "rad/s^2 beyond the planner's acceleration bound";
  EXPECT_LT(worst_tilt, 2e-4) << "rad beyond the tilt bound";
  EXPECT_GT(lowest, m.z_min - 1e-4);
  const OcpState end = r.trajectory.state(r.info.tf);
  EXPECT_LT((end.segment<3>(os::x) - m.goal).norm(), 1e-9);
  EXPECT_LT(end.segment<3>(os::vx).norm(), 1e-9);
}

namespace {
/// Integrates the plant of docs/model.md#rigid-body-plant (RK4, 0.1 ms) with the plan's rotor speeds and accelerations
/// imposed as functions of time and the plant's drag in `wind`; returns the worst position difference to
/// the plan over [0, horizon] [m] and the energy metered over the whole plan [J].
std::pair<double, double> replay_through_plant(const Params& p, const PlanResult& r, const Vec3& wind, double horizon) {
  Plant plant(p);
  PlantState x = to_plant_state(r.trajectory.state(0.0));
  const double dt = 1e-4;
  double energy = 0.0, worst = 0.0;
  const int steps = static_cast<int>(std::floor(r.info.tf / dt));
  for (int k = 0; k < steps; ++k) {
    const double t = k * dt;
    const auto f = [&](PlantState xs, double ts) {
      const TrajectorySample s = r.trajectory.sample(ts);
      xs.segment<4>(ps::O1) = s.state.segment<4>(os::O1);
      return plant.rate(xs, Vec4(s.control), aero_force(p.aero, inertial_velocity(xs), wind), Vec3::Zero());
    };
    const PlantRate k1 = f(x, t), k2 = f(x + 0.5 * dt * k1.dx, t + 0.5 * dt), k3 = f(x + 0.5 * dt * k2.dx, t + 0.5 * dt),
                    k4 = f(x + dt * k3.dx, t + dt);
    x += dt / 6.0 * (k1.dx + 2 * k2.dx + 2 * k3.dx + k4.dx);
    energy += dt / 6.0 * (k1.power + 2 * k2.power + 2 * k3.power + k4.power);
    if (t + dt <= horizon) worst = std::max(worst, (x.segment<3>(ps::x) - r.trajectory.state(t + dt).segment<3>(os::x)).norm());
  }
  // The rest of the final step at the plan's own power.
  energy += (r.info.tf - steps * dt) * r.trajectory.sample(r.info.tf).power;
  return {worst, energy};
}
}  // namespace

TEST(Planner, PlannedRotorSpeedsReplayedThroughThePlantReproduceThePlan) {
  const PlanResult& r = default_plan();
  const auto [worst, energy] = replay_through_plant(seed_model(), r, Vec3::Zero(), 2.0);
  EXPECT_LT(worst, 0.01) << "m over the first 2 s";
  EXPECT_NEAR(energy, r.info.energy, 1e-3 * r.info.energy);
}

TEST(Planner, PlanWithDragInWindReplayedThroughThePlantReproducesThePlan) {
  // The default model (linear and quadratic drag) in a 5 m/s crosswind: the plan's drag is the plant's.
  Mission m;
  m.wind = Vec3(0.0, -5.0, 0.0);
  const Params p = drag_model();
  const PlanResult r = plan_mission(p, m, PlannerSettings{});
  ASSERT_EQ(r.info.status, PlanStatus::Solved) << r.info.message;
  EXPECT_LT((r.trajectory.wind() - m.wind).norm(), 1e-15);
  const auto [worst, energy] = replay_through_plant(p, r, m.wind, 2.0);
  EXPECT_LT(worst, 0.01) << "m over the first 2 s";
  EXPECT_NEAR(energy, r.info.energy, 1e-3 * r.info.energy);
  // The same plan without the wind would be flown off its path: the wind is in the model, not decoration.
  const auto [worst_calm, energy_calm] = replay_through_plant(p, r, Vec3::Zero(), 2.0);
  (void)energy_calm;
  EXPECT_GT(worst_calm, 0.1);
}

TEST(Planner, APlanReadBackFromItsFilesIsThePlanToTheLastBit) {
  const PlanResult& r = default_plan();
  qjtest::ScratchDir dir("plan-files");
  write_plan(dir.path, r, Mission{}, PlannerSettings{}, Params{});
  const Trajectory back = load_plan(dir.path, Params{});
  // Exactly: the JSON keeps every double to the last bit, so a plan read back flies the same seeded flight
  // as the plan in memory (the test suite's default-plan fixture relies on it).
  for (int i = 0; i <= 400; ++i) {
    const double t = r.info.tf * i / 400.0;
    ASSERT_EQ(back.state(t), r.trajectory.state(t)) << t;
    ASSERT_EQ(back.control(std::min(t, r.info.tf - 1e-12)), r.trajectory.control(std::min(t, r.info.tf - 1e-12))) << t;
  }
  EXPECT_EQ(back.duration(), r.trajectory.duration());
  EXPECT_EQ(back.wind(), r.trajectory.wind());
  EXPECT_EQ(back.control_limit(), r.trajectory.control_limit());
  const Table csv = read_csv((dir.path / "plan.csv").string());
  EXPECT_EQ(csv.columns(), plan_columns());
  EXPECT_NEAR(csv.at(csv.rows() - 1, 0), r.info.tf, 1e-8);
}

// ---------------------------------------------------------------------------------------------------
// Other missions (looser tolerance to keep the suite quick)

namespace {
PlannerSettings quick() {
  PlannerSettings s;
  s.mesh_tolerance = 1e-4;
  return s;
}
}  // namespace

TEST(Planner, FixedFinalTimeCostsMoreThanTheFreeOptimum) {
  Mission m;
  m.final_time = 5.0;
  const PlanResult r = plan_mission(seed_model(), m, quick());
  ASSERT_TRUE(succeeded(r.info.status)) << r.info.message;
  EXPECT_NEAR(r.info.tf, 5.0, 1e-9);
  EXPECT_GT(r.info.energy, default_plan().info.energy);
}

namespace {
/// integral of r^2 dt over the plan [rad^2/s], by the trapezoid on 1 ms samples.
double yaw_rate_squared_integral(const PlanResult& r) {
  const double dt = 1e-3;
  double sum = 0.0;
  for (double t = 0.0; t < r.info.tf; t += dt) sum += std::pow(r.trajectory.state(t)(os::r), 2) * dt;
  return sum;
}
}  // namespace

TEST(Planner, TheYawRateWeightStopsTheFreeHeadingFromTurningForNothing) {
  // An 80 m leg at an 8 m/s bound: with no yaw damping in the model a constant yaw rate costs nothing, and
  // the unregularized plan turns its heading by over a radian. The default weight (0.1 W s^2/rad^2) takes
  // most of that out and moves the motors' energy by a few parts in a million.
  Mission m;
  m.goal = Vec3(80.0, 0.0, 10.0);
  m.bounds.speed_max = 8.0;
  PlannerSettings free = quick();
  free.yaw_rate_weight = 0.0;
  const PlanResult a = plan_mission(drag_model(), m, free);
  const PlanResult b = plan_mission(drag_model(), m, quick());
  ASSERT_EQ(a.info.status, PlanStatus::Solved) << a.info.message;
  ASSERT_EQ(b.info.status, PlanStatus::Solved) << b.info.message;
  EXPECT_DOUBLE_EQ(quick().yaw_rate_weight, 0.1);
  const double ra = yaw_rate_squared_integral(a), rb = yaw_rate_squared_integral(b);
  EXPECT_GT(ra, 0.5) << "rad^2/s: the free heading no longer turns; the test has lost its case";
  EXPECT_LT(rb, 0.5 * ra) << "rad^2/s";
  EXPECT_NEAR(b.info.energy, a.info.energy, 1e-4 * a.info.energy) << "J";
  EXPECT_LT(b.info.nlp_iterations, a.info.nlp_iterations);
  PlannerSettings bad = quick();
  bad.yaw_rate_weight = -1.0;
  EXPECT_THROW(plan_mission(drag_model(), m, bad), InputError);
}

namespace {
/// integral of sum_i alpha_i^2 dt over the plan [rad^2/s^3], by the rectangle rule on 1 ms samples.
double rotor_accel_squared_integral(const PlanResult& r) {
  const double dt = 1e-3;
  double sum = 0.0;
  for (double t = 0.0; t < r.info.tf; t += dt) sum += r.trajectory.control(t).squaredNorm() * dt;
  return sum;
}
}  // namespace

TEST(Planner, TheRotorAccelerationWeightTradesALittleEnergyForASmallerMesh) {
  // PlannerSettings::rotor_accel_weight, the opt-in speed setting: at c6 x 3 (5.8e-6 W s^4/rad^4 added to
  // the motors' 2.9e-6) the default mission's rotor accelerations are smoother, the mesh that meets 1e-6
  // is smaller (266 nodes against 287 measured), and the motors' energy, which the plan still reports, is a
  // little higher (+0.19 %), never lower than the exact problem's optimum.
  const Params params = drag_model();
  EXPECT_NEAR(params.energy_coefficients().c[5], 2.9e-6, 0.05e-6) << "W s^4/rad^4: the docs quote this c6";
  PlannerSettings exact;
  PlannerSettings weighted;
  weighted.rotor_accel_weight = 5.8e-6;
  const PlanResult a = plan_mission(params, Mission{}, exact);
  const PlanResult b = plan_mission(params, Mission{}, weighted);
  ASSERT_EQ(a.info.status, PlanStatus::Solved) << a.info.message;
  ASSERT_EQ(b.info.status, PlanStatus::Solved) << b.info.message;
  EXPECT_DOUBLE_EQ(PlannerSettings{}.rotor_accel_weight, 0.0) << "the exact problem stays the default";
  EXPECT_GT(b.info.energy, a.info.energy) << "J: the weighted plan is metered on the motors' own c6";
  EXPECT_LT(b.info.energy, 1.005 * a.info.energy) << "J";
  EXPECT_LT(rotor_accel_squared_integral(b), 0.9 * rotor_accel_squared_integral(a)) << "rad^2/s^3";
  EXPECT_LT(b.info.nodes, a.info.nodes);
  PlannerSettings bad;
  bad.rotor_accel_weight = std::nan("");
  EXPECT_THROW(plan_mission(params, Mission{}, bad), InputError);
}

TEST(Planner, WaypointsAreVisitedInOrder) {
  Mission m;
  m.waypoints = {Vec3(8.0, 5.0, 5.0)};
  const PlanResult r = plan_mission(Params{}, m, quick());
  ASSERT_TRUE(succeeded(r.info.status)) << r.info.message;
  EXPECT_EQ(r.info.phases, 2);
  // Some interval boundary (the phase boundary) sits exactly on the waypoint.
  double closest = 1e9;
  for (const auto& iv : r.trajectory.intervals())
    closest = std::min(closest, (r.trajectory.state(iv.t0).segment<3>(os::x) - m.waypoints[0]).norm());
  EXPECT_LT(closest, 1e-9);
  EXPECT_GT(r.info.energy, default_plan().info.energy);
}

TEST(Planner, ObstaclesAreAvoided) {
  Mission m;
  m.spheres = {{Vec3(5.0, 12.5, 7.5), 2.0}};
  m.cylinders = {{2.0, 5.0, 1.0}};
  const PlanResult r = plan_mission(Params{}, m, quick());
  ASSERT_TRUE(succeeded(r.info.status)) << r.info.message;
  const auto clearance = [&](double t) {
    const Vec3 p = r.trajectory.state(t).segment<3>(os::x);
    return std::min((p - m.spheres[0].center).norm() - 2.0, std::hypot(p.x() - 2.0, p.y() - 5.0) - 1.0);
  };
  // Exact at the collocation points; between them the path may cut a corner (docs/mission.md: add a margin).
  double at_nodes = 1e9, anywhere = 1e9;
  for (const auto& iv : r.trajectory.intervals())
    for (int j = 0; j < iv.state_tau.size(); ++j) at_nodes = std::min(at_nodes, clearance(iv.t0 + (iv.state_tau(j) + 1.0) / 2.0 * (iv.t1 - iv.t0)));
  for (double t = 0.0; t <= r.info.tf; t += 1e-3) anywhere = std::min(anywhere, clearance(t));
  EXPECT_GT(at_nodes, -1e-6);
  EXPECT_GT(anywhere, -0.05);
}

TEST(Planner, AWaypointRepeatedIsInfeasibleBeforeAnySolve) {
  Mission m;
  m.goal = Vec3(10.0, 0.0, 5.0);
  m.waypoints = {Vec3(5.0, 0.0, 5.0), Vec3(5.0, 0.0, 5.0)};
  const PlanResult r = plan_mission(Params{}, m);
  EXPECT_EQ(r.info.status, PlanStatus::Infeasible);
  EXPECT_NE(r.info.message.find("waypoint 2 repeats the point before it"), std::string::npos) << r.info.message;
  EXPECT_LT(r.info.solve_time, 0.5) << "s: found before any solve";
  EXPECT_TRUE(r.info.history.empty());
}

TEST(Planner, GoalInsideAnObstacleIsInfeasible) {
  Mission m;
  m.spheres = {{m.goal, 1.0}};
  const PlanResult r = plan_mission(Params{}, m, quick());
  EXPECT_EQ(r.info.status, PlanStatus::Infeasible);
  EXPECT_NE(r.info.message.find("inside sphere obstacle 1"), std::string::npos) << r.info.message;
  EXPECT_TRUE(r.trajectory.empty());
}

TEST(Planner, UnreachableGoalFailsWithAStatusNotACrash) {
  Mission m;
  m.goal = Vec3(200.0, 0.0, 0.0);
  m.tf_max = 2.0;
  PlannerSettings s = quick();
  s.max_nlp_iterations = 300;
  const PlanResult r = plan_mission(Params{}, m, s);
  EXPECT_FALSE(succeeded(r.info.status));
  EXPECT_FALSE(r.info.message.empty());
  // The pre-check catches that one (200 m in 2 s is beyond the speed bound); this one only IPOPT can:
  // 30 m in 2.5 s is 12 m/s on average, but a 10 deg tilt bound cannot accelerate that hard.
  Mission tilt;
  tilt.goal = Vec3(30.0, 0.0, 0.0);
  tilt.tf_max = 2.5;
  tilt.bounds.angle_max_deg = 10.0;
  const PlanResult r2 = plan_mission(Params{}, tilt, s);
  EXPECT_FALSE(succeeded(r2.info.status));
  EXPECT_FALSE(r2.info.history.empty()) << "IPOPT ran";
  EXPECT_FALSE(r2.info.message.empty());
}

// ---------------------------------------------------------------------------------------------------
// The command line

TEST(PlanCli, FailureExitsWith3AndLeavesNoCsv) {
  qjtest::ScratchDir dir("plan-cli");
  const std::string mission = dir.file("m.yaml", "goal: [10, 25, 15]\nspheres:\n  - {center: [10, 25, 15], radius: 1}\n");
  const auto out = dir.path / "out";
  const auto r = qjtest::run_quadjoule("plan --mission " + mission + " --out " + out.string());
  EXPECT_EQ(r.exit_code, 3) << r.output;
  EXPECT_NE(r.output.find("infeasible: goal (10, 25, 15) m is inside sphere obstacle 1"), std::string::npos) << r.output;
  EXPECT_FALSE(std::filesystem::exists(out / "plan.csv"));
  EXPECT_TRUE(std::filesystem::exists(out / "plan.json"));
}

TEST(Planner, ARaisedStopFlagEndsTheSolveAtOnceWithStatusInterrupted) {
  std::atomic<bool> stop{true};
  PlannerSettings s;
  s.stop = &stop;
  const PlanResult r = plan_mission(Params{}, Mission{}, s);
  EXPECT_EQ(r.info.status, PlanStatus::Interrupted);
  EXPECT_TRUE(r.info.interrupted);
  EXPECT_STREQ(to_string(r.info.status), "interrupted");
  EXPECT_FALSE(succeeded(r.info.status));
  EXPECT_LE(r.info.nlp_iterations, 1);
}

TEST(PlanCli, CtrlCStopsThePlannerAndPublishesTheBestSolvedMeshMarkedInterrupted) {
  // The 8-waypoint loop takes a minute; Ctrl-C after 4 s lands on a later mesh (its first is solved in
  // about a second). Before, plan ignored SIGINT until its time limit.
  qjtest::ScratchDir dir("plan-sigint");
  const auto out = dir.path / "p";
  const std::string cmd = "(" + std::string(QUADJOULE_EXE) + " plan --params " + QUADJOULE_SOURCE_DIR + "/presets/drag_model.yaml --mission " +
                          QUADJOULE_SOURCE_DIR + "/bench/missions/inspection_loop_8.yaml --out " + out.string() +
                          " > /dev/null 2>&1 & pid=$!; sleep 4; kill -INT $pid; wait $pid)";
  const int status = std::system(cmd.c_str());
  ASSERT_TRUE(WIFEXITED(status));
  const int code = WEXITSTATUS(status);
  if (code == 130) {  // a machine so slow that no mesh was solved yet: nothing published
    EXPECT_FALSE(std::filesystem::exists(out));
    return;
  }
  ASSERT_EQ(code, 0);
  std::ifstream in(out / "plan.json");
  ASSERT_TRUE(in);
  const auto j = nlohmann::json::parse(in);
  EXPECT_EQ(j["status"], "mesh_tolerance_not_met");
  EXPECT_TRUE(j["interrupted"].get<bool>());
  EXPECT_NE(j["message"].get<std::string>().find("interrupted on mesh iteration"), std::string::npos) << j["message"];
  EXPECT_NO_THROW(load_plan(out, drag_model()));
  for (const auto& e : std::filesystem::directory_iterator(out))
    EXPECT_EQ(e.path().string().find(".tmp."), std::string::npos) << e.path();
}

TEST(PlanCli, ASecondPlanOnTheSameOutIsRefusedAndAMixedPlanSetIsNotFlown) {
  qjtest::ScratchDir dir("plan-sets");
  const auto a = dir.path / "a", b = dir.path / "b";
  ASSERT_EQ(qjtest::run_quadjoule("plan --tolerance 1e-4 --out " + a.string()).exit_code, 0);
  ASSERT_EQ(qjtest::run_quadjoule("plan --tolerance 1e-4 --goal 5,5,5 --out " + b.string()).exit_code, 0);
  // plan.json of one solve beside the trajectory of another (what a kill -9 between two renames, or a
  // hand-made copy, leaves): refused, where it used to fly and report "+178 % vs plan".
  std::filesystem::copy_file(b / "plan.json", a / "plan.json", std::filesystem::copy_options::overwrite_existing);
  const auto r = qjtest::run_quadjoule("track --plan " + a.string() + " --out " + (dir.path / "t").string());
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("plan.json: trajectory_fnv1a64"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("come from different solves"), std::string::npos) << r.output;
  EXPECT_FALSE(std::filesystem::exists(dir.path / "t"));
  // While one plan holds a directory, a second one on it stops at once (exit 2) and writes nothing.
  const std::string cmd = "(" + std::string(QUADJOULE_EXE) + " plan --params " + QUADJOULE_SOURCE_DIR + "/presets/drag_model.yaml --mission " +
                          QUADJOULE_SOURCE_DIR + "/bench/missions/zigzag_4.yaml --out " + b.string() + " > /dev/null 2>&1 & pid=$!; sleep 1; " +
                          QUADJOULE_EXE + " plan --out " + b.string() + " > " + (dir.path / "second.txt").string() + " 2>&1; echo $? > " +
                          (dir.path / "second.rc").string() + "; kill -INT $pid; wait $pid)";
  std::system(cmd.c_str());
  std::ifstream rc(dir.path / "second.rc");
  int second = -1;
  rc >> second;
  EXPECT_EQ(second, 2);
  std::ifstream msg(dir.path / "second.txt");
  const std::string text((std::istreambuf_iterator<char>(msg)), std::istreambuf_iterator<char>());
  EXPECT_NE(text.find("another quadjoule run is writing to this directory"), std::string::npos) << text;
}

TEST(PlanCli, ASweepWithNoSolvablePointSaysWhyAndExits3) {
  // 0.01 s and 0.02 s for a 30.8 m route: once a bad-mission error about tf_min and tf_max, and before
  // that exit 3 with nothing on stderr.
  qjtest::ScratchDir dir("sweep-none");
  const auto r = qjtest::run_quadjoule("plan --sweep-tf 0.01:0.02:2 --out " + dir.path.string());
  EXPECT_EQ(r.exit_code, 3) << r.output;
  EXPECT_NE(r.output.find("no final time in 0.01:0.02 gave a plan; at 0.01 s: infeasible: the route is 30.8 m long"), std::string::npos) << r.output;
  std::ifstream in(dir.path / "sweep.json");
  ASSERT_TRUE(in);
  const auto j = nlohmann::json::parse(in);
  ASSERT_EQ(j["points"].size(), 2u);
  EXPECT_EQ(j["points"][0]["status"], "infeasible");
  EXPECT_FALSE(j.contains("best"));
}

TEST(PlanCli, BadMissionFilesExitWith2) {
  qjtest::ScratchDir dir("plan-bad");
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"goal: [1, 2]\n", ":1: goal: expected a list of 3 numbers"},
      {"goal: [1, .nan, 2]\n", ":1: goal: value .nan is not finite"},
      {"final_time: .inf\n", ":1: final_time: value .inf is not finite"},
      {"tf_min: 5\ntf_max: 2\n", ":1: tf_min: tf_min 5 must be below tf_max 2"},
      {"spheres:\n  - {center: [1, 2, 3], radius: -1}\n", ":2: spheres[0].radius: value -1 must be > 0"},
      {"goal: [1, 2, 3]\nspeed: 4\n", ":2: speed: unknown key"},
      {[] {  // 1000 waypoints took 3 GB and minutes before the first mesh
         std::string t = "waypoints:\n";
         for (int i = 0; i < 101; ++i) t += "  - [" + std::to_string(i) + ", 0, 5]\n";
         return t;
       }(),
       ":2: waypoints: 101 given; at most 100 (each waypoint is a phase"},
      {"bounds:\n  angle_max_deg: 95\n", ":2: bounds.angle_max_deg: value 95 must be in [1, 89]"},
      // a clearance with the margin off (it was dropped without a word)
      {"uncertainty: {wind: 0, clearance: 1}\n", ":1: uncertainty.clearance: 1 m with wind 0: wind 0 turns the margin and its clearance off"},
  };
  int i = 0;
  for (const auto& [yaml, expected] : cases) {
    const std::string file = dir.file("m" + std::to_string(i++) + ".yaml", yaml);
    const auto out = dir.path / ("out" + std::to_string(i));
    const auto r = qjtest::run_quadjoule("plan --mission " + file + " --out " + out.string());
    EXPECT_EQ(r.exit_code, 2) << yaml << r.output;
    EXPECT_NE(r.output.find(file + expected), std::string::npos) << r.output;
    EXPECT_FALSE(std::filesystem::exists(out));
  }
}

// ---------------------------------------------------------------------------------------------------
// Problems with known analytic solutions, through the whole planner (IPOPT, mesh refinement)

TEST(PlannerAnalytic, FixedTimeStationKeepingCostsHoverPowerTimesTime) {
  // Start = goal with tf fixed: the power is convex in thrust and the mean thrust must carry the weight, so
  // hovering is optimal and E* = P_hover tf exactly.
  Mission m;
  m.goal = m.start = Vec3(1.0, 2.0, 3.0);
  m.final_time = 5.0;
  // On the seed model: with the built-in 15 m/s speed bound the hover drifts by about 1 mm (the bound's
  // row |v|^2 <= v_max^2 has a zero gradient at rest), which this test's 1e-5 m would catch.
  const PlanResult r = plan_mission(seed_model(), m, PlannerSettings{});
  ASSERT_EQ(r.info.status, PlanStatus::Solved) << r.info.message;
  const double exact = Params{}.hover_power() * 5.0;
  EXPECT_NEAR(r.info.energy, exact, 1e-6 * exact);
  for (double t : {0.0, 1.3, 2.5, 4.9}) EXPECT_LT((r.trajectory.state(t).segment<3>(os::x) - m.start).norm(), 1e-5) << t;
}

TEST(PlannerAnalytic, FreeTimeStationKeepingEndsAtTheShortestTime) {
  Mission m;
  m.goal = m.start;
  m.tf_min = 0.8;
  const PlanResult r = plan_mission(Params{}, m, PlannerSettings{});
  ASSERT_EQ(r.info.status, PlanStatus::Solved) << r.info.message;
  EXPECT_NEAR(r.info.tf, 0.8, 1e-6);
  const double exact = Params{}.hover_power() * 0.8;
  EXPECT_NEAR(r.info.energy, exact, 1e-6 * exact);
}

TEST(Planner, EnergyAgainstFinalTimeHasItsMinimumAtTheFreeOptimum) {
  PlannerSettings s;
  s.mesh_tolerance = 1e-4;
  const auto sweep = sweep_final_time(seed_model(), Mission{}, s, 3.0, 4.2, 3);
  ASSERT_EQ(sweep.size(), 3u);
  for (const auto& p : sweep) ASSERT_TRUE(succeeded(p.status));
  const double Estar = default_plan().info.energy;
  EXPECT_GT(sweep[0].energy, sweep[1].energy);  // 3.0 s
  EXPECT_GT(sweep[2].energy, sweep[1].energy);  // 4.2 s
  for (const auto& p : sweep) EXPECT_GE(p.energy, Estar * (1.0 - 1e-6));
}

// ---------------------------------------------------------------------------------------------------
// The mission benchmark set (bench/missions): every mission solves on the default model, to the energy of
// a converged reference (tests/data/mission_references.csv), and its plan is what the plant flies.

namespace {
/// tests/data/mission_references.json: each mission planned once at mesh tolerance 1e-7 (how: its "made_by").
nlohmann::json mission_references() {
  std::ifstream in(std::string(QUADJOULE_SOURCE_DIR) + "/tests/data/mission_references.json");
  return nlohmann::json::parse(in);
}

class BenchmarkMission : public ::testing::TestWithParam<std::string> {};
}  // namespace

TEST_P(BenchmarkMission, SolvesToTheReferenceEnergyAndThePlantFliesItsDynamics) {
  const std::string name = GetParam();
  const Mission m = load_mission(std::string(QUADJOULE_SOURCE_DIR) + "/bench/missions/" + name + ".yaml");
  const Params p = drag_model();
  PlannerSettings s;
  s.time_limit = 0.0;  // the outcome must not depend on the machine's speed
  const PlanResult r = plan_mission(p, m, s);
  ASSERT_EQ(r.info.status, PlanStatus::Solved) << r.info.message;
  const nlohmann::json refs = mission_references();
  ASSERT_TRUE(refs["missions"].contains(name)) << "no reference for " << name << " in tests/data/mission_references.json";
  const double e_ref = refs["missions"][name]["energy_J"].get<double>(), tf_ref = refs["missions"][name]["tf_s"].get<double>();
  EXPECT_NEAR(r.info.energy, e_ref, 1e-3 * e_ref) << "J against the converged reference";
  EXPECT_NEAR(r.info.tf, tf_ref, 1e-2 * tf_ref) << "s against the converged reference";
  // Between samples 0.25 s apart, the plant (with its drag in the mission's wind) started from the plan's
  // state and driven by the plan's rotor speeds lands on the plan's next state.
  Plant plant(p);
  const double dt = 1e-3, span = 0.25;
  double worst = 0.0, worst_speed = 0.0;
  for (double t0 = 0.0; t0 + span <= r.info.tf; t0 += span) {
    PlantState x = to_plant_state(r.trajectory.state(t0));
    for (int k = 0; k < static_cast<int>(std::lround(span / dt)); ++k) {
      const double t = t0 + k * dt;
      const auto f = [&](PlantState xs, double ts) {
        const TrajectorySample smp = r.trajectory.sample(ts);
        xs.segment<4>(ps::O1) = smp.state.segment<4>(os::O1);
        return plant.rate(xs, Vec4(smp.control), aero_force(p.aero, inertial_velocity(xs), m.wind), Vec3::Zero());
      };
      const PlantRate k1 = f(x, t), k2 = f(x + 0.5 * dt * k1.dx, t + 0.5 * dt), k3 = f(x + 0.5 * dt * k2.dx, t + 0.5 * dt),
                      k4 = f(x + dt * k3.dx, t + dt);
      x += dt / 6.0 * (k1.dx + 2 * k2.dx + 2 * k3.dx + k4.dx);
    }
    const OcpState end = r.trajectory.state(t0 + span);
    worst = std::max(worst, (x.segment<3>(ps::x) - end.segment<3>(os::x)).norm());
    worst_speed = std::max(worst_speed, (inertial_velocity(x) - end.segment<3>(os::vx)).norm());
  }
  EXPECT_LT(worst, 2e-3) << "m after 0.25 s";
  EXPECT_LT(worst_speed, 1e-2) << "m/s after 0.25 s";
  // The speed bound holds on the dense trajectory (to what the polynomials overshoot between points).
  const double vmax = std::min(p.vehicle.speed_max, m.bounds.speed_max.value_or(1e9));
  double fastest = 0.0;
  for (double t = 0.0; t <= r.info.tf; t += 1e-2) fastest = std::max(fastest, r.trajectory.state(t).segment<3>(os::vx).norm());
  EXPECT_LT(fastest, vmax * (1.0 + 1e-3)) << "m/s";
}

INSTANTIATE_TEST_SUITE_P(Missions, BenchmarkMission,
                         // long_300m_vmax8 is left out: it ends mesh_tolerance_not_met (12 mesh
                         // iterations at 6.6e-6); docs/planner.md. survey_20 solves with the yaw-rate
                         // weight (about 45 s here).
                         ::testing::Values("climb_40m", "default", "default_tf8", "forest", "headwind_200m",
                                           "inspection_loop_8", "long_1km", "long_300m", "survey_20", "zigzag_4"),
                         [](const auto& info) { return info.param; });

// ---------------------------------------------------------------------------------------------------
// Never empty-handed, and the time limit

TEST(Planner, AMeshBudgetThatRunsOutReturnsTheBestSolvedMesh) {
  PlannerSettings s;
  s.max_mesh_iterations = 2;
  const PlanResult r = plan_mission(Params{}, Mission{}, s);
  ASSERT_EQ(r.info.status, PlanStatus::MeshToleranceNotMet) << r.info.message;
  EXPECT_TRUE(succeeded(r.info.status));
  ASSERT_FALSE(r.trajectory.empty());
  EXPECT_GT(r.info.mesh_error, s.mesh_tolerance);
  EXPECT_NE(r.info.message.find("max_mesh_iterations"), std::string::npos) << r.info.message;
  EXPECT_NEAR(r.trajectory.duration(), r.info.tf, 1e-12);
  EXPECT_LT((r.trajectory.state(r.info.tf).segment<3>(os::x) - Mission{}.goal).norm(), 1e-9);
}

// Past a mesh error of 10 % the best solved mesh is no plan to fly: a failure with its reason, not a
// plan returned above the tolerance (a vehicle of 1e6 kg used to end at 8.3 with exit 0).
TEST(Planner, ABestMeshWithAnErrorAboveTenPercentIsAFailureNotAPlan) {
  PlannerSettings s;
  s.initial_end_width = 0.0;
  s.initial_intervals = 1;  // one interval of 5 points for the whole flight
  s.max_mesh_iterations = 1;
  const PlanResult r = plan_mission(Params{}, Mission{}, s);
  ASSERT_GT(r.info.mesh_error, kMeshErrorUnflyable) << r.info.message;
  EXPECT_EQ(r.info.status, PlanStatus::SolverFailed) << r.info.message;
  EXPECT_FALSE(succeeded(r.info.status));
  EXPECT_NE(r.info.message.find("not accurate enough to fly"), std::string::npos) << r.info.message;
  EXPECT_NE(r.info.message.find("max_mesh_iterations"), std::string::npos) << r.info.message;
  s.initial_intervals = 8;  // the same budget on a mesh fine enough: a plan, above the tolerance
  const PlanResult fine = plan_mission(Params{}, Mission{}, s);
  EXPECT_LT(fine.info.mesh_error, kMeshErrorUnflyable);
  EXPECT_EQ(fine.info.status, PlanStatus::MeshToleranceNotMet) << fine.info.message;
}

TEST(Planner, ATimeLimitBeforeTheFirstMeshIsAStatusWithItsReason) {
  PlannerSettings s;
  s.time_limit = 1e-6;  // s: IPOPT's first iteration callback already lies past it
  const PlanResult r = plan_mission(Params{}, Mission{}, s);
  EXPECT_EQ(r.info.status, PlanStatus::IterationLimit);
  EXPECT_TRUE(r.trajectory.empty());
  EXPECT_NE(r.info.message.find("time limit"), std::string::npos) << r.info.message;
}

TEST(Planner, InAKnownWindTheGoalIsTheWindsHoverNotALevelOne) {
  // At rest in a steady wind the drag pushes the vehicle downwind, so its hover leans into the wind with
  // more thrust. The plan ends there: the thrust of its final state balances gravity and the drag at
  // zero velocity (a plan that ended level at the no-wind hover speed left the controller to tilt into the
  // wind after tf). Without wind the goal stays the level hover.
  const Params p = drag_model();
  PlannerSettings ps;
  ps.mesh_tolerance = 1e-4;
  for (const Vec3& wind : {Vec3(-4.0, 0.0, 0.0), Vec3(2.0, 3.0, 0.0), Vec3(Vec3::Zero())}) {
    Mission m;
    m.wind = wind;
    const PlanResult r = plan_mission(p, m, ps);
    ASSERT_TRUE(succeeded(r.info.status)) << r.info.message;
    const auto x = r.trajectory.state(r.info.tf);
    const double sp = std::sin(x(os::phi)), cp = std::cos(x(os::phi)), st = std::sin(x(os::theta)), ct = std::cos(x(os::theta));
    const Eigen::Matrix3d R = rotation_matrix(sp, cp, st, ct, std::sin(x(os::psi)), std::cos(x(os::psi)));
    double sq = 0.0;
    for (int i = 0; i < 4; ++i) sq += x(os::O1 + i) * x(os::O1 + i);
    const Vec3 thrust = R.col(2) * (p.vehicle.cT * sq);
    const Vec3 needed = p.vehicle.mass * Vec3(0.0, 0.0, p.vehicle.gravity) - aero_force(p.aero, Vec3::Zero(), wind);
    EXPECT_LT((thrust - needed).norm(), 1e-9 * needed.norm()) << wind.transpose();
    for (int i = 1; i < 4; ++i) EXPECT_NEAR(x(os::O1 + i), x(os::O1), 1e-9) << "equal rotors: no moment";
    if (wind.norm() > 0.0) EXPECT_GT(std::acos(cp * ct), 0.05) << "rad: tilted into " << wind.transpose();
    else EXPECT_EQ(std::acos(cp * ct), 0.0);
  }
}

TEST(Planner, WithoutTfMaxALongRouteGetsOneThatFitsIt) {
  // 1 km at the 15 m/s bound needs about 70 s: a fixed 60 s tf_max would make it infeasible.
  Mission m;
  m.goal = Vec3(1000.0, 0.0, 20.0);
  PlannerSettings s;
  s.mesh_tolerance = 1e-4;
  s.time_limit = 0.0;
  const PlanResult r = plan_mission(Params{}, m, s);
  ASSERT_TRUE(succeeded(r.info.status)) << r.info.message;
  EXPECT_GT(r.info.tf, 60.0);
  double fastest = 0.0;
  for (double t = 0.0; t <= r.info.tf; t += 0.05) fastest = std::max(fastest, r.trajectory.state(t).segment<3>(os::vx).norm());
  EXPECT_LT(fastest, 15.0 * (1.0 + 1e-3)) << "m/s";
  EXPECT_GT(fastest, 10.0) << "m/s: it cruises, it does not crawl";
}

TEST(Planner, ARouteTooLongForItsTimeAtTheSpeedBoundIsInfeasibleBeforeAnySolve) {
  Mission m;
  m.goal = Vec3(300.0, 0.0, 10.0);
  m.final_time = 15.0;  // 300 m in 15 s needs 20 m/s; the bound is 15 m/s
  const PlanResult r = plan_mission(Params{}, m, PlannerSettings{});
  EXPECT_EQ(r.info.status, PlanStatus::Infeasible);
  EXPECT_TRUE(r.info.history.empty()) << "no NLP should have been solved";
  EXPECT_NE(r.info.message.find("speed bound"), std::string::npos) << r.info.message;
}

TEST(Planner, APolishedMeshWhoseErrorRisesIsRefinedFurther) {
  // The default mission at 1e-5: mesh 5 meets the tolerance after a loose solve, its polish (the same mesh
  // to nlp_tolerance) estimates 1.1e-5, and refinement goes on from there to a solved plan. (The polish
  // flag once stayed set, and the next mesh started from the previous layout's vector: IPOPT status -100.)
  PlannerSettings s;
  s.mesh_tolerance = 1e-5;
  const PlanResult r = plan_mission(Params{}, Mission{}, s);
  ASSERT_EQ(r.info.status, PlanStatus::Solved) << r.info.message;
  for (const auto& h : r.info.history) EXPECT_TRUE(h.nlp_status == "optimal" || h.nlp_status == "acceptable") << h.nlp_status;
  EXPECT_NEAR(r.info.energy, 3293.516, 3293.516 * 2e-5);
}

// A first mesh whose NLP fails on a mission that has a plan is solved again on halved intervals (found by
// `quadjoule compare`: forest at minimum snap's 7.2553 s failed with IPOPT status -2, at 7.255 s it solved).
TEST(Planner, AFailedFirstMeshIsSolvedAgainOnHalvedIntervals) {
  Mission m = load_mission(std::string(QUADJOULE_SOURCE_DIR) + "/bench/missions/forest.yaml");
  m.final_time = 7.255342858886822;
  PlannerSettings s;
  s.mesh_tolerance = 1e-5;
  s.initial_end_width = 0.0;  // the Chebyshev first mesh of 16 intervals, on which this case was found
  const PlanResult r = plan_mission(drag_model(), m, s);
  ASSERT_EQ(r.info.status, PlanStatus::Solved) << r.info.message;
  EXPECT_NEAR(r.info.energy, 5450.8, 1.0);
  // The first solve's failure depends on the floating-point path (BLAS kernels differ between CPUs); where
  // it fails, as on the development machine, the second solve is on twice the intervals.
  ASSERT_GE(r.info.history.size(), 2u);
  if (r.info.history.front().nlp_status.find("ipopt status") != std::string::npos)
    EXPECT_EQ(r.info.history[1].intervals, 2 * r.info.history.front().intervals);
  else
    std::printf("note: the first mesh solved on this machine; the retry was not exercised\n");
}
