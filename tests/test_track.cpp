// The tracking controller: the condensed MPC against a brute-force prediction, allocation-free steps,
// faults, and the closed-loop targets of the default preset beside the seed preset's known behaviour.
#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <iterator>
#include <new>
#include <numbers>
#include <random>

#include <Eigen/Cholesky>

#include "lpv_mpc.hpp"
#include "quadjoule/control/controller.hpp"
#include "quadjoule/io/controller_yaml.hpp"
#include "quadjoule/io/error.hpp"
#include "quadjoule/io/params_yaml.hpp"
#include "quadjoule/model/mixer.hpp"
#include "quadjoule/plan/planner.hpp"
#include "quadjoule/sim/closed_loop.hpp"
#include "quadjoule/sim/flight_loop.hpp"
#include "fixture_plan.hpp"
#include "test_util.hpp"

// Counting allocator (operator new and malloc): the controller step must not touch the heap after setup.
#include "alloc_counter.hpp"

using namespace quadjoule;

namespace {
const PlanResult& free_time_plan() { return qjtest::default_mission_plan(); }
const PlanResult& gentle_plan() {
  static const PlanResult r = [] {
    Mission m;
    m.final_time = 6.0;
    return plan_mission(Params{}, m, PlannerSettings{});
  }();
  return r;
}
// Rotor speeds, actual and commanded (track.csv columns O1_radps .. O4_cmd_radps), within the plant's range.
void expect_rotor_speeds_within_limits(const Table& series) {
  const Params p;
  for (std::size_t k = 0; k < series.rows(); ++k)
    for (std::size_t c = 26; c < 34; ++c) {
      EXPECT_GE(series.at(k, c), p.vehicle.rotor_speed_min - 1e-9);
      EXPECT_LE(series.at(k, c), p.vehicle.rotor_speed_max + 1e-9);
    }
}
Params ideal_plant() {
  Params p;
  p.actuator.model = ActuatorModel::Ideal;
  return p;
}
}  // namespace

// The LPV attitude model against the plant, by finite differences. With a tiny Ts the discretised model is
// x' = (Ad x + Bd u - x) / Ts to O(Ts), x = (phi, phi', theta, theta', psi, psi'), u = (U2, U3, U4).
namespace {
struct AttitudeCheck {
  Params params;
  Plant plant{params};
  PlantState x;
  Vec3 u;
  double Or;
  AttitudeCheck(const Vec3& euler, const Vec3& body_rate) {
    x = plant.hover_state();
    x.segment<3>(ps::phi) = euler;
    x.segment<3>(ps::p) = body_rate;
    x.segment<4>(ps::O1) = Vec4(610.0, 560.0, 640.0, 590.0);
    u = mix(params.vehicle, x.segment<4>(ps::O1).cwiseAbs2()).tail<3>();
    const Vec4 O = x.segment<4>(ps::O1);
    Or = O(0) - O(1) + O(2) - O(3);
  }
  /// Euler angles' second derivative of the plant: d/dt (T(eta) w) = (dT/d eta . eta') w + T w', the first
  /// term by central differences along eta'.
  [[nodiscard]] std::pair<Vec3, Vec3> plant_accel(const Vec3& extra_moment = Vec3::Zero()) const {
    const Vec3 eta = x.segment<3>(ps::phi), w = x.segment<3>(ps::p);
    const Vec3 w_dot = plant.rate(x, Vec4::Zero(), Vec3::Zero(), extra_moment).dx.segment<3>(ps::p);
    const Eigen::Matrix3d T = euler_rate_matrix(eta(0), eta(1));
    const Vec3 eta_dot = T * w;
    const double h = 1e-6;
    const Vec3 kin = (euler_rate_matrix(eta(0) + h * eta_dot(0), eta(1) + h * eta_dot(1)) * w -
                      euler_rate_matrix(eta(0) - h * eta_dot(0), eta(1) - h * eta_dot(1)) * w) / (2.0 * h);
    return {T * w_dot, kin};
  }
  [[nodiscard]] Vec3 lpv_accel(LpvMpc& mpc, const Vec3& input) const {
    const Vec3 eta = x.segment<3>(ps::phi);
    const Vec3 eta_dot = euler_rate_matrix(eta(0), eta(1)) * x.segment<3>(ps::p);
    mpc.discretise(eta_dot(0), eta_dot(1), Or, eta(0), eta(1));
    Vec6 s;
    s << eta(0), eta_dot(0), eta(1), eta_dot(1), eta(2), eta_dot(2);
    const Vec6 ds = (mpc.Ad() * s + mpc.Bd() * input - s) / 1e-7;
    return Vec3(ds(1), ds(3), ds(5));
  }
};
ControllerSettings tiny_step() {
  ControllerSettings s = default_preset();
  s.Ts = 1e-7;
  s.horizon = 2;
  s.schedule_on_attitude = true;
  return s;
}
}  // namespace

TEST(LpvMpc, AtLevelAttitudeTheModelIsThePlantsBodyRateDynamics) {
  // Level (phi = theta = 0): Euler rates are body rates and the LPV model is the plant's body-rate
  // equations, gyroscopic and coupling terms included. What it leaves out is the kinematic term
  // (dT/dt) w of the Euler angles' acceleration, which the test takes from the plant too and reports.
  AttitudeCheck c(Vec3(0.0, 0.0, 0.7), Vec3(0.8, -0.6, 0.5));
  LpvMpc mpc(c.params, tiny_step());
  const auto [T_wdot, kinematic] = c.plant_accel();
  const Vec3 lpv = c.lpv_accel(mpc, c.u);
  EXPECT_LT((lpv - T_wdot).norm(), 1e-5 * T_wdot.norm()) << "LPV " << lpv.transpose() << " plant " << T_wdot.transpose();
  // The neglected term is second order in the rates: here theta' r, -phi' r, phi' q.
  EXPECT_NEAR(kinematic(0), -0.6 * 0.5, 1e-6);
  EXPECT_NEAR(kinematic(1), -0.8 * 0.5, 1e-6);
  EXPECT_NEAR(kinematic(2), 0.8 * -0.6, 1e-6);
}

TEST(LpvMpc, TheInputMatrixIsThePlantsByFiniteDifferencesAtAnyAttitude) {
  // B = T(phi, theta) diag(1/I): the Euler angles' acceleration per unit moment, from the plant.
  AttitudeCheck c(Vec3(0.35, -0.25, 1.2), Vec3(0.2, 0.1, -0.3));
  LpvMpc mpc(c.params, tiny_step());
  const Vec3 base = c.lpv_accel(mpc, c.u);
  for (int j = 0; j < 3; ++j) {
    // Plant: moment j raised by dU as an external body torque (the rotor speeds, and so the net rotor
    // speed the LPV model is scheduled on, unchanged), the difference of T w'.
    const double dU = 1e-4;
    const Vec3 plant_col = (c.plant_accel(dU * Vec3::Unit(j)).first - c.plant_accel().first) / dU;
    Vec3 du = c.u;
    du(j) += dU;
    const Vec3 lpv_col = (c.lpv_accel(mpc, du) - base) / dU;
    EXPECT_LT((lpv_col - plant_col).norm(), 1e-4 * plant_col.norm()) << "column " << j << ": LPV " << lpv_col.transpose()
                                                                     << " plant " << plant_col.transpose();
  }
}

TEST(LpvMpc, UnconstrainedSolutionEqualsTheClosedForm) {
  const Params params;
  ControllerSettings s = default_preset();
  s.horizon = 6;
  s.Ts = 0.01;  // moderate weights (the default preset's), so that no rotor bound is active at this state
  s.Q = Vec3(400.0, 400.0, 100.0);
  s.S = Vec3(4e4, 4e4, 1e4);
  s.R = Vec3::Constant(100.0);
  LpvMpc mpc(params, s);
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const int N = s.horizon;
  mpc.x0 << 0.1, 0.3, -0.05, -0.2, 0.2, 0.1;
  mpc.thrust = params.vehicle.mass * params.vehicle.gravity;
  for (int k = 0; k < N; ++k) {
    mpc.ref.col(k) = Vec3(0.12 + 0.01 * k, -0.04, 0.2);
    mpc.u_ff.col(k) = Vec3(1e-3 * u(rng), 1e-3 * u(rng), 1e-4 * u(rng));
    mpc.offset.col(k) = 1e-4 * Vec6::NullaryExpr([&](Eigen::Index) { return u(rng); });
  }
  mpc.w_prev = Vec3(2e-3, -1e-3, 5e-4);
  mpc.discretise(0.3, -0.2, 20.0, 0.1, -0.05);
  const Vec3 w_before = mpc.w_prev;
  const QpInfo info = mpc.solve();
  ASSERT_EQ(info.status, QpStatus::Optimal);
  ASSERT_EQ(info.active_constraints, 0);

  // Brute force: simulate the discrete model for each unit increment to get the prediction matrix.
  const auto predict = [&](const Eigen::VectorXd& dw) {
    Eigen::VectorXd y(3 * N);
    Vec6 x = mpc.x0;
    Vec3 w = w_before;
    for (int k = 0; k < N; ++k) {
      w += dw.segment<3>(3 * k);
      x = mpc.Ad() * x + mpc.Bd() * (mpc.u_ff.col(k) + w) + mpc.offset.col(k);
      y.segment<3>(3 * k) = Vec3(x(0), x(2), x(4)) - mpc.ref.col(k);
    }
    return y;
  };
  const Eigen::VectorXd y0 = predict(Eigen::VectorXd::Zero(3 * N));
  Eigen::MatrixXd G(3 * N, 3 * N);
  for (int i = 0; i < 3 * N; ++i) G.col(i) = predict(Eigen::VectorXd::Unit(3 * N, i)) - y0;
  Eigen::VectorXd q(3 * N), r(3 * N);
  for (int k = 0; k < N; ++k) {
    q.segment<3>(3 * k) = k + 1 == N ? s.S : s.Q;
    r.segment<3>(3 * k) = s.R;
  }
  const Eigen::MatrixXd H = G.transpose() * q.asDiagonal() * G + Eigen::MatrixXd(r.asDiagonal());
  const Eigen::VectorXd dw = -H.ldlt().solve(G.transpose() * q.asDiagonal() * y0);
  EXPECT_LT((mpc.increments() - dw).cwiseAbs().maxCoeff(), 1e-9 * std::max(1.0, dw.cwiseAbs().maxCoeff()));
  EXPECT_LT((mpc.w_prev - (w_before + dw.head<3>())).norm(), 1e-9);
}

TEST(Fixture, TheSharedDefaultPlanIsTheInProcessPlanToTheLastBit) {
  const PlanResult& shared = free_time_plan();
  const PlanResult own = plan_mission(Params{}, Mission{}, PlannerSettings{});
  ASSERT_TRUE(succeeded(shared.info.status) && succeeded(own.info.status));
  EXPECT_EQ(shared.info.energy, own.info.energy);
  EXPECT_EQ(shared.info.tf, own.info.tf);
  for (int i = 0; i <= 200; ++i) {
    const double t = own.info.tf * i / 200.0;
    ASSERT_EQ(shared.trajectory.state(t), own.trajectory.state(t)) << t;
  }
}

TEST(Controller, StepAllocatesNothingAfterSetup) {
  const PlanResult& plan = free_time_plan();
  ASSERT_TRUE(succeeded(plan.info.status));
  for (int N : {4, 10, 20}) {
    ControllerSettings s = default_preset();
    s.horizon = N;
    Controller c(Params{}, s, make_reference(plan.trajectory, s.Ts, N + 2));
    Plant plant(Params{});
    PlantState x = plant.hover_state();
    c.step(measure(x));  // warm-up
    long new_calls = 0, malloc_calls = 0;
    {
      AllocationCounter counter;
      for (int k = 0; k < 200; ++k) {
        const ControlOutput out = c.step(measure(x));
        PlantInput in;
        in.rotor_speed_cmd = out.rotor_speed_cmd;
        for (int j = 0; j < 10; ++j) plant.step(x, in, 1e-3);
      }
      new_calls = counter.new_calls();
      malloc_calls = counter.malloc_calls();
    }
    EXPECT_EQ(new_calls, 0) << "operator new calls in 200 steps at N = " << N;
    EXPECT_EQ(malloc_calls, 0) << "malloc calls in 200 steps at N = " << N << " (an Eigen temporary?)";
  }
}

TEST(Controller, NonFiniteMeasurementIsRefusedAndTheLastSafeCommandHeld) {
  const PlanResult& plan = free_time_plan();
  Controller c(Params{}, default_preset(), make_reference(plan.trajectory, default_preset().Ts, 12));
  Plant plant(Params{});
  const ControlOutput good = c.step(measure(plant.hover_state()));
  ASSERT_EQ(good.status, ControlStatus::Ok);
  Measurement bad = measure(plant.hover_state());
  bad.body_rate(1) = std::nan("");
  const ControlOutput out = c.step(bad);
  EXPECT_EQ(out.status, ControlStatus::BadMeasurement);
  EXPECT_TRUE(out.rotor_speed_cmd.allFinite());
  EXPECT_EQ(out.rotor_speed_cmd, good.rotor_speed_cmd);
  bad.position(0) = std::numeric_limits<double>::infinity();
  EXPECT_EQ(c.step(bad).status, ControlStatus::BadMeasurement);
}

TEST(Controller, ANonFiniteCommandFromFiniteMeasurementsIsItsOwnStatusAndNeverSent) {
  const PlanResult& plan = free_time_plan();
  ControllerSettings s = default_preset();
  ASSERT_TRUE(s.plan_feedforward && s.lag_compensation);
  ReferenceTable table = make_reference(plan.trajectory, s.Ts, s.horizon + 2);
  Controller ok(Params{}, s, table);
  for (std::size_t k = 5; k < table.points.size(); ++k) table.points[k].rotor_accel(2) = std::nan("");  // corrupt from step 5
  Controller c(Params{}, s, table);
  Plant plant(Params{});
  const Measurement m = measure(plant.hover_state());
  ControlOutput last;
  for (int k = 0; k < 5; ++k) {
    last = c.step(m);
    ASSERT_EQ(last.status, ok.step(m).status) << "step " << k;
  }
  const ControlOutput out = c.step(m);
  EXPECT_EQ(out.status, ControlStatus::NonFiniteCommand);
  EXPECT_TRUE(out.rotor_speed_cmd.allFinite());
  EXPECT_EQ(out.rotor_speed_cmd, last.rotor_speed_cmd);
}

TEST(Controller, AReferenceSampledAtAnotherTsIsRefused) {
  const PlanResult& plan = free_time_plan();
  ControllerSettings s = default_preset();
  try {
    Controller c(Params{}, s, make_reference(plan.trajectory, 2.0 * s.Ts, 12));
    FAIL() << "a reference at 2 Ts was accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("sampled every"), std::string::npos) << e.what();
  }
}

TEST(Controller, QpLimitFallsBackAndIsCounted) {
  const PlanResult& plan = free_time_plan();
  ControllerSettings s = default_preset();
  s.qp_max_iterations = 1;
  s.recovery.enabled = false;  // this far off the recovery mode would take over (Recovery tests below)
  Controller c(Params{}, s, make_reference(plan.trajectory, s.Ts, 12));
  Plant plant(Params{});
  PlantState x = plant.hover_state();
  x(ps::phi) = 0.9;  // far off: the QP needs several active rotor bounds
  x(ps::p) = 8.0;
  const ControlOutput out = c.step(measure(x));
  EXPECT_EQ(out.status, ControlStatus::QpFallback);
  EXPECT_EQ(out.qp.status, QpStatus::IterationLimit);
  EXPECT_TRUE(out.rotor_speed_cmd.allFinite());
  for (int i = 0; i < 4; ++i) {
    EXPECT_GE(out.rotor_speed_cmd(i), Params{}.vehicle.rotor_speed_min);
    EXPECT_LE(out.rotor_speed_cmd(i), Params{}.vehicle.rotor_speed_max);
  }
}

TEST(Track, DefaultPresetMeetsTheTargetsOnTheFreeTimeOptimum) {
  const PlanResult& plan = free_time_plan();
  const TrackResult r = track_plan(Params{}, Params{}, default_preset(), plan.trajectory, plan.info.energy);
  const TrackMetrics& m = r.metrics;
  ASSERT_FALSE(m.diverged);
  ASSERT_GE(m.completion_time, 0.0);
  EXPECT_LE(m.completion_time, plan.info.tf + 0.3);
  EXPECT_LE(m.rms_pos_err, 0.02);
  EXPECT_LE(m.max_pos_err, 0.05);
  EXPECT_LE(m.energy, 1.02 * plan.info.energy);
  EXPECT_GE(m.energy, 0.98 * plan.info.energy);
  EXPECT_EQ(m.saturation_fraction, 0.0);
  EXPECT_EQ(m.qp_failures, 0);
  expect_rotor_speeds_within_limits(r.series);
  // Arrival (first within 5 cm of the goal) comes before completion (settled for 1 s): on the nominal
  // plant they are close, and the path's energy is nearly all of the energy at completion.
  ASSERT_GT(m.arrival_time, 0.0);
  EXPECT_LE(m.arrival_time, m.completion_time);
  EXPECT_GT(m.arrival_time, m.completion_time - 0.5);
  EXPECT_LE(m.energy_at_arrival, m.energy_at_completion);
  EXPECT_GT(m.energy_at_arrival, 0.95 * m.energy_at_completion);
}

TEST(Track, DefaultPresetFliesADragPlanInWindOnThePlantWithTheSameDrag) {
  // presets/drag_model.yaml (linear and quadratic drag) and a 4 m/s steady crosswind the plan knows: the
  // position loop's drag feed-forward and the plan's wind make the flight match the plan.
  const Params p = load_params(std::string(QUADJOULE_SOURCE_DIR) + "/presets/drag_model.yaml");
  Mission m;
  m.wind = Vec3(-4.0, 0.0, 0.0);
  PlannerSettings ps;
  ps.mesh_tolerance = 1e-5;
  const PlanResult plan = plan_mission(p, m, ps);
  ASSERT_TRUE(succeeded(plan.info.status)) << plan.info.message;
  const TrackResult r = track_plan(p, p, default_preset(), plan.trajectory, plan.info.energy);
  const TrackMetrics& mt = r.metrics;
  ASSERT_FALSE(mt.diverged);
  ASSERT_GE(mt.completion_time, 0.0);
  EXPECT_LE(mt.completion_time, plan.info.tf + 0.3) << "s: no late settling";
  EXPECT_LE(mt.rms_pos_err, 0.02);
  EXPECT_NEAR(mt.energy, plan.info.energy, 0.01 * plan.info.energy) << "J: within 1 % of the plan";
  EXPECT_EQ(mt.saturation_fraction, 0.0);
}

TEST(Track, TheHeadwindLegIsFlownWhereItsUnregularizedFreeYawPlanIsLost) {
  // bench/missions/headwind_200m.yaml on the drag model: 200 m into a 6 m/s headwind at about 60 degrees
  // of tilt. Without the planner's yaw-rate weight (PlannerSettings::yaw_rate_weight 0, the problem of docs/ocp.md)
  // its least-energy plan swings the yaw through 150 degrees on the way, and the default preset loses that
  // flight at 3.2 s without its recovery mode. The default weight's plan and the plan with
  // bounds.yaw_deviation_deg are flown at millimetres, for energies within 0.002 % of it.
  const Params p = load_params(std::string(QUADJOULE_SOURCE_DIR) + "/presets/drag_model.yaml");
  Mission m = load_mission(std::string(QUADJOULE_SOURCE_DIR) + "/bench/missions/headwind_200m.yaml");
  PlannerSettings ps;
  ps.mesh_tolerance = 1e-4;
  PlannerSettings unregularized = ps;
  unregularized.yaw_rate_weight = 0.0;
  const PlanResult free_yaw = plan_mission(p, m, unregularized);
  const PlanResult weighted = plan_mission(p, m, ps);
  m.bounds.yaw_deviation_deg = 1.0;
  const PlanResult held = plan_mission(p, m, ps);
  ASSERT_TRUE(succeeded(free_yaw.info.status) && succeeded(weighted.info.status) && succeeded(held.info.status));
  double swing = 0.0;
  for (double t = 0.0; t <= free_yaw.info.tf; t += 0.05) swing = std::max(swing, std::abs(free_yaw.trajectory.state(t)(os::psi)));
  EXPECT_GT(swing, 1.0) << "rad: the free-yaw plan swings its yaw";
  // The bound holds at the collocation points; between them the polynomial may pass it slightly.
  for (double t = 0.0; t <= held.info.tf; t += 0.05) EXPECT_LE(std::abs(held.trajectory.state(t)(os::psi)), 1.1 * 3.14159265 / 180.0) << t;
  EXPECT_LT(held.info.energy, 1.001 * free_yaw.info.energy);
  EXPECT_NEAR(weighted.info.energy, free_yaw.info.energy, 1e-4 * free_yaw.info.energy);
  TrackOptions opt;
  opt.record = false;
  // Without the slew bound on the attitude offset and without the recovery mode the free-yaw flight is
  // lost; with the mode the controller levels the vehicle mid-leg and keeps it in the air, but after three
  // entries it holds the hover and never completes (with a plan that ends in a level hover instead of the
  // goal hover in the wind it resumed the plan and completed late).
  ControllerSettings unslewed = default_preset();
  unslewed.offset_rate_max = 0.0;
  ControllerSettings no_recovery = unslewed;
  no_recovery.recovery.enabled = false;
  EXPECT_TRUE(track_plan(p, p, no_recovery, free_yaw.trajectory, free_yaw.info.energy, opt).metrics.diverged)
      << "the unregularized free-yaw plan is flown now: update docs/mission.md and this test";
  const TrackMetrics recovered = track_plan(p, p, unslewed, free_yaw.trajectory, free_yaw.info.energy, opt).metrics;
  EXPECT_FALSE(recovered.diverged);
  EXPECT_EQ(recovered.recovery_entries, unslewed.recovery.max_entries);
  EXPECT_LT(recovered.completion_time, 0.0) << "s: held in the hover";
  // With the slew bound (the default preset's) it is flown, even without the recovery mode.
  for (const bool with_recovery : {true, false}) {
    ControllerSettings slewed = default_preset();
    slewed.recovery.enabled = with_recovery;
    const TrackMetrics mt = track_plan(p, p, slewed, free_yaw.trajectory, free_yaw.info.energy, opt).metrics;
    EXPECT_FALSE(mt.diverged) << with_recovery;
    EXPECT_GE(mt.completion_time, 0.0) << with_recovery;
    // Measured: completion 19.14 s for tf 19.23 s, RMS 0.94 cm, no recovery entry either way.
    EXPECT_LT(mt.completion_time, free_yaw.info.tf + 1.0) << with_recovery;
    EXPECT_EQ(mt.recovery_entries, 0) << with_recovery;
    EXPECT_LE(mt.rms_pos_err, 0.02) << with_recovery;
  }
  for (const PlanResult* plan : {&weighted, &held}) {
    const TrackMetrics mt = track_plan(p, p, default_preset(), plan->trajectory, plan->info.energy, opt).metrics;
    ASSERT_FALSE(mt.diverged);
    ASSERT_GE(mt.completion_time, 0.0);
    EXPECT_EQ(mt.recovery_entries, 0);
    EXPECT_LE(mt.rms_pos_err, 0.01);
    EXPECT_NEAR(mt.energy, plan->info.energy, 0.01 * plan->info.energy);
  }
}

TEST(FlightLoop, AnyFlightControllerFliesInTheSameLoop) {
  // A controller that is not the cascade: it holds every rotor at hover speed and tracks a hover point.
  // The loop's other parts (vehicle, navigation, measures, recorder) are the ones track_plan uses.
  struct HoldHover final : FlightController {
    ReferencePoint hover;
    Vec4 speed;
    long calls = 0;
    ControlOutput step(const Measurement&) noexcept override {
      ++calls;
      ControlOutput o;
      o.rotor_speed_cmd = speed;
      return o;
    }
    [[nodiscard]] const ReferencePoint& reference() const override { return hover; }
  };
  const Params p;
  HoldHover c;
  c.hover.position = Vec3(1.0, 2.0, 3.0);
  c.speed = Vec4::Constant(p.hover_speed());
  const double Ts = 0.01, tf = 0.5;
  TrackOptions opt;
  FlightVehicle vehicle(p, Vec3::Zero(), std::nullopt, opt.plant_dt, Ts, tf);
  vehicle.start_at_hover(c.hover.position, 0.0);
  Navigation nav(std::nullopt, p, p, Ts, opt.plant_dt, vehicle.state());
  FlightMeasures measures(opt, tf, 0.0, c.hover.position, p.vehicle, 1000);
  FlightRecorder recorder;
  const long steps = fly(vehicle, nav, c, measures, &recorder, Ts, 10, 1000);
  // Settled from the first step: completion at 0, the flight ends after the 1 s settle time.
  EXPECT_EQ(steps, 101);
  EXPECT_EQ(c.calls, 101);
  const TrackMetrics m = measures.finish(steps, Ts, vehicle, nav.finish(steps));
  EXPECT_EQ(m.completion_time, 0.0);
  EXPECT_EQ(m.arrival_time, 0.0);
  EXPECT_FALSE(m.diverged);
  EXPECT_LT(m.max_pos_err_all, 1e-6);
  EXPECT_NEAR(m.energy, p.hover_power() * tf, 1e-6 * p.hover_power() * tf) << "J: hover power over the plan's 0.5 s";
  EXPECT_EQ(recorder.take().rows(), 101u);
}

TEST(Track, DivergenceIsATiltPast89DegreesNotAnEulerAngle) {
  // The rule is on the body z axis's tilt, cos(tilt) = cos(phi) cos(theta): roll and pitch of 83 deg each
  // are a tilt of 89.1 deg (diverged) although neither Euler angle passes 89 deg; 80 deg each (88.3 deg)
  // is not. Near 90 deg of pitch the Euler roll swings, which the old per-angle rule counted on its own.
  const Params p;
  TrackOptions opt;
  const auto diverged = [&](double phi, double theta) {
    FlightMeasures m(opt, 1.0, 0.0, Vec3::Zero(), p.vehicle, 10);
    PlantState x = PlantState::Zero();
    x(ps::phi) = phi;
    x(ps::theta) = theta;
    return m.diverged(x, 0.0);
  };
  const double deg = std::numbers::pi / 180.0;
  EXPECT_FALSE(diverged(0.0, 0.0));
  EXPECT_FALSE(diverged(80 * deg, 80 * deg));
  EXPECT_TRUE(diverged(83 * deg, 83 * deg));
  EXPECT_FALSE(diverged(88 * deg, 0.0));
  EXPECT_TRUE(diverged(0.0, -89.5 * deg));
  EXPECT_TRUE(diverged(100 * deg, 0.0));
  EXPECT_TRUE(diverged(-2.0, 0.3));
}

TEST(Track, SimulationsAreDeterministic) {
  const PlanResult& plan = free_time_plan();
  const TrackResult a = track_plan(Params{}, Params{}, default_preset(), plan.trajectory, plan.info.energy);
  const TrackResult b = track_plan(Params{}, Params{}, default_preset(), plan.trajectory, plan.info.energy);
  EXPECT_EQ(a.metrics.rms_pos_err, b.metrics.rms_pos_err);
  EXPECT_EQ(a.metrics.energy, b.metrics.energy);
  EXPECT_EQ(a.metrics.completion_time, b.metrics.completion_time);
}

TEST(Track, SeedPresetReachesTheGentleGoalLateWithMetreErrors) {
  // docs/controller.md#seed-baseline: the original study's settings reach the goal of a gentle plan late, about a metre off.
  const PlanResult& plan = gentle_plan();
  ASSERT_TRUE(succeeded(plan.info.status));
  const TrackResult r = track_plan(ideal_plant(), Params{}, seed_preset(), plan.trajectory, plan.info.energy);
  const TrackMetrics& m = r.metrics;
  ASSERT_FALSE(m.diverged);
  ASSERT_GE(m.completion_time, 0.0);
  EXPECT_GT(m.completion_time, plan.info.tf + 2.0);
  EXPECT_GT(m.rms_pos_err, 0.5);
  EXPECT_LT(m.max_pos_err, 3.0);
  expect_rotor_speeds_within_limits(r.series);
}

TEST(Track, SeedPresetLosesTheFreeTimeOptimum) {
  const PlanResult& plan = free_time_plan();
  const TrackResult r = track_plan(ideal_plant(), Params{}, seed_preset(), plan.trajectory, plan.info.energy);
  EXPECT_TRUE(r.metrics.diverged || r.metrics.completion_time < 0.0 || r.metrics.max_pos_err > 1.0);
}

TEST(Track, DefaultPresetAlsoFliesTheGentlePlan) {
  const PlanResult& plan = gentle_plan();
  const TrackResult r = track_plan(Params{}, Params{}, default_preset(), plan.trajectory, plan.info.energy);
  ASSERT_FALSE(r.metrics.diverged);
  EXPECT_LE(r.metrics.completion_time, plan.info.tf + 0.3);
  EXPECT_LE(r.metrics.rms_pos_err, 0.02);
}

TEST(ControllerYaml, KeysOverrideThePresetBadValuesNameTheirLineAndPrintedFilesReadBack) {
  const ControllerSettings s = parse_controller("preset: seed\nhorizon: 7\nQ: [1, 2, 3]\n", "c.yaml", default_preset());
  EXPECT_EQ(s.horizon, 7);
  EXPECT_DOUBLE_EQ(s.Ts, 0.1);
  EXPECT_DOUBLE_EQ(s.Q(2), 3.0);
  const auto msg = [](const std::string& y) {
    try {
      parse_controller(y, "c.yaml", default_preset());
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string("(none)");
  };
  EXPECT_EQ(msg("horizon: 0\n"), "c.yaml:1: horizon: value 0 must be in [1, 60]");
  EXPECT_EQ(msg("pole1: [-1, 2, -1]\n"), "c.yaml:1: pole1: value 2 must be in [-1000, 0) 1/s (a stable pole)");
  // Weights beyond twelve decades overflow the QP's numbers (Q 1e300 flew a whole flight on failed QPs).
  EXPECT_EQ(msg("Q: [1e300, 1, 1]\n"), "c.yaml:1: Q: value 1e+300 must be in [1e-06, 1e+09]");
  EXPECT_EQ(msg("R: [1, 1, 1e-300]\n"), "c.yaml:1: R: value 1e-300 must be in [1e-06, 1e+09]");
  EXPECT_EQ(msg("pole2: [-1e6, -1, -1]\n"), "c.yaml:1: pole2: value -1000000 must be in [-1000, 0) 1/s (a stable pole)");
  EXPECT_EQ(msg("Ts: .nan\n"), "c.yaml:1: Ts: value .nan is not finite");
  EXPECT_EQ(msg("gain: 3\n"), "c.yaml:1: gain: unknown key");
  EXPECT_EQ(msg("offset_rate_max: -1\n"), "c.yaml:1: offset_rate_max: value -1 must be in [0, 1000]");
  EXPECT_EQ(msg("recovery:\n  hold_tilt_limit: 2\n"), "c.yaml:2: recovery.hold_tilt_limit: value 2 must be in [0.01, 1.2]");
  const ControllerSettings back = parse_controller(controller_to_yaml(s), "printed", default_preset());
  EXPECT_EQ(back.horizon, 7);
  EXPECT_EQ(back.name, "seed");
  EXPECT_DOUBLE_EQ(back.Q(1), 2.0);
  EXPECT_EQ(back.offset_rate_max, 0.0);
  ControllerSettings d = default_preset();
  d.offset_rate_max = 2.5;
  d.offset_rate_growth = 40.0;
  d.offset_rate_hover_max = 6.5;
  d.hover_tilt_limit = 0.7;
  d.hover_jerk_max = 25.0;
  d.plan_jerk_max = 15.0;
  d.recovery.level_time = 0.75;
  d.recovery.hold_tilt_limit = 0.85;
  const ControllerSettings d_back = parse_controller(controller_to_yaml(d), "printed", seed_preset());
  EXPECT_EQ(d_back.offset_rate_max, 2.5);
  EXPECT_EQ(d_back.offset_rate_growth, 40.0);
  EXPECT_EQ(d_back.offset_rate_hover_max, 6.5);
  EXPECT_EQ(d_back.hover_tilt_limit, 0.7);
  EXPECT_EQ(d_back.hover_jerk_max, 25.0);
  EXPECT_EQ(d_back.plan_jerk_max, 15.0);
  EXPECT_EQ(d_back.recovery.level_time, 0.75);
  EXPECT_EQ(d_back.recovery.hold_tilt_limit, 0.85);
}

// hover_jerk_max is 0 (linear) or at least 10 m/s^3: the square-root law's demand falls with the square
// root of the bound, and in the 5 m/s unknown-wind case 1 m/s^3 left 111 of 200 flights never completed.
// plan_jerk_max, the same law while the plan is flown, takes the same range.
TEST(ControllerYaml, TheHoverAndPlanJerkBoundsAreZeroOrWhereTheFlightHolds) {
  EXPECT_EQ(parse_controller("hover_jerk_max: 0\n", "c.yaml", default_preset()).hover_jerk_max, 0.0);
  EXPECT_EQ(parse_controller("hover_jerk_max: 10\n", "c.yaml", default_preset()).hover_jerk_max, 10.0);
  EXPECT_EQ(parse_controller("plan_jerk_max: 0\n", "c.yaml", default_preset()).plan_jerk_max, 0.0);
  EXPECT_EQ(default_preset().plan_jerk_max, 30.0);
  EXPECT_EQ(seed_preset().plan_jerk_max, 0.0);
  for (const char* key : {"hover_jerk_max", "plan_jerk_max"})
    for (const char* bad : {"0.01", "9.9", "-1", "10001"}) {
      const std::string yaml = std::string(key) + ": " + bad + "\n";
      try {
        parse_controller(yaml, "c.yaml", default_preset());
        ADD_FAILURE() << yaml << " was accepted";
      } catch (const InputError& e) {
        EXPECT_NE(std::string(e.what()).find("c.yaml:1: " + std::string(key) + ": value"), std::string::npos) << e.what();
        EXPECT_NE(std::string(e.what()).find("must be 0 (linear) or in [10, 10000]"), std::string::npos) << e.what();
      }
    }
}

// Ctrl-C (SIGINT) or SIGTERM stops a long flight at its next control step: exit 130 or 143, nothing
// written. The flight is held in the air by a mission event 590 s away and flown on a fine plant step
// with sensors (about a minute of wall time); track once ignored SIGINT until the flight ended, and
// SIGTERM ended it at once with an empty --out.
TEST(TrackCli, CtrlCOrSigtermStopsALongFlightAndWritesNothing) {
  qjtest::ScratchDir dir("track-sigint");
  const auto plan_dir = dir.path / "plan";
  ASSERT_EQ(qjtest::run_quadjoule("plan --tolerance 1e-4 --out " + plan_dir.string()).exit_code, 0);
  const std::string mission = dir.file("hold.yaml", "events:\n  - {t: 590, goal: [10, 25, 15]}\n");
  for (const auto& [signal, expected] : {std::pair<std::string, int>{"INT", 130}, {"TERM", 143}}) {
    const auto out = dir.path / ("t_" + signal);
    const auto log_file = dir.path / ("log_" + signal + ".txt"), rc_file = dir.path / ("rc_" + signal);
    const std::string cmd = "(" + std::string(QUADJOULE_EXE) + " track --plan " + plan_dir.string() + " --mission " + mission +
                            " --replan --max-extra-time 600 --plant-dt 1e-5 --sensors --out " + out.string() + " > " + log_file.string() +
                            " 2>&1 & pid=$!; sleep 3; kill -" + signal + " $pid; wait $pid; echo $? > " + rc_file.string() + ")";
    ASSERT_EQ(std::system(cmd.c_str()), 0);
    std::ifstream rc(rc_file), log(log_file);
    int code = -1;
    rc >> code;
    const std::string text((std::istreambuf_iterator<char>(log)), std::istreambuf_iterator<char>());
    EXPECT_EQ(code, expected) << signal << ": " << text;
    EXPECT_NE(text.find("quadjoule track: interrupted; nothing written"), std::string::npos) << signal << ": " << text;
    EXPECT_FALSE(std::filesystem::exists(out)) << signal;
  }
}

TEST(TrackCli, WritesOutputsAndRejectsBadControllerFiles) {
  qjtest::ScratchDir dir("track-cli");
  const auto plan_dir = dir.path / "plan";
  ASSERT_EQ(qjtest::run_quadjoule("plan --tolerance 1e-5 --out " + plan_dir.string()).exit_code, 0);
  const auto r = qjtest::run_quadjoule("track --json --plan " + plan_dir.string() + " --out " + (dir.path / "t").string());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const auto j = nlohmann::json::parse(r.output);
  for (const char* key : {"completion_time_s", "tf_plan_s", "rms_pos_err_m", "max_pos_err_m", "energy_J", "energy_plan_J", "saturation_fraction"})
    EXPECT_TRUE(j.contains(key)) << key;
  for (const char* key : {"solves", "failures", "median_us", "p99_us", "max_us"}) EXPECT_TRUE(j["qp"].contains(key)) << key;
  EXPECT_TRUE(std::filesystem::exists(dir.path / "t" / "track.csv"));
  // The maximum deviation from the plan, when, and whether it passed the limit: the nominal flight stays
  // within 2 cm (1.01 cm, at the final hover); a limit below what it reached gives one warning line on
  // stderr and exit 0.
  const nlohmann::json& dev = j["max_deviation"];
  EXPECT_LT(dev["distance_m"].get<double>(), 0.02);
  EXPECT_GE(dev["distance_m"].get<double>(), j["max_pos_err_m"].get<double>()) << "the deviation is over the whole flight";
  EXPECT_FALSE(dev["exceeded"].get<bool>());
  EXPECT_EQ(dev["limit_m"].get<double>(), 1.0);
  const auto strict = qjtest::run_quadjoule("track --deviation-limit 0.005 --plan " + plan_dir.string() + " --out " + (dir.path / "s").string());
  EXPECT_EQ(strict.exit_code, 0) << strict.output;
  EXPECT_NE(strict.output.find("quadjoule track: warning: the flight strayed "), std::string::npos) << strict.output;
  EXPECT_NE(strict.output.find("more than the deviation limit of 0.005 m"), std::string::npos) << strict.output;
  EXPECT_TRUE(qjtest::read_json(dir.path / "s" / "track.json")["max_deviation"]["exceeded"].get<bool>());
  const std::string bad = dir.file("c.yaml", "horizon: -3\n");
  const auto b = qjtest::run_quadjoule("track --plan " + plan_dir.string() + " --controller " + bad + " --out " + (dir.path / "b").string());
  EXPECT_EQ(b.exit_code, 2);
  EXPECT_NE(b.output.find(bad + ":1: horizon: value -3 must be in [1, 60]"), std::string::npos) << b.output;
  EXPECT_FALSE(std::filesystem::exists(dir.path / "b"));
}
