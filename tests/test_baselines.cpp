// Baseline trajectories (plan/baselines.hpp): minimum snap against its closed form and its optimality
// conditions, the trapezoid's timing, the flatness map against the planner's model and the plant.
#include <gtest/gtest.h>

#include <cmath>

#include "quadjoule/model/aero.hpp"
#include "quadjoule/model/plant.hpp"
#include "quadjoule/plan/baselines.hpp"
#include "quadjoule/plan/ocp_model.hpp"

using namespace quadjoule;

namespace {

Params drag_params() {
  Params p;
  p.aero.linear_drag = {0.1, 0.1, 0.1};
  p.aero.quadratic_drag = 0.03;
  return p;
}

}  // namespace

TEST(MinimumSnap, OneRestToRestLegIsTheClosedFormSeptic) {
  const Vec3 a(1.0, -2.0, 0.5), b(11.0, 23.0, 15.5);
  const double T = 3.7;
  const PolynomialPath path = minimum_snap({a, b}, {T});
  ASSERT_EQ(path.legs(), 1);
  for (double t : {0.0, 0.3, 1.1, 1.85, 2.9, 3.7}) {
    const double s = t / T;
    const double shape = 35 * std::pow(s, 4) - 84 * std::pow(s, 5) + 70 * std::pow(s, 6) - 20 * std::pow(s, 7);
    const double rate = (140 * std::pow(s, 3) - 420 * std::pow(s, 4) + 420 * std::pow(s, 5) - 140 * std::pow(s, 6)) / T;
    EXPECT_LT((path.derivative(0, t, 0) - (a + shape * (b - a))).norm(), 1e-9) << t;
    EXPECT_LT((path.derivative(0, t, 1) - rate * (b - a)).norm(), 1e-9) << t;
  }
}

TEST(MinimumSnap, ContinuousAtTheWaypointsAndAtRestAtTheEnds) {
  const std::vector<Vec3> route = {{0, 0, 2}, {8, 3, 5}, {12, 15, 6}, {4, 20, 4}, {-3, 12, 2}};
  const std::vector<double> times = {2.0, 3.5, 1.6, 4.2};
  const PolynomialPath path = minimum_snap(route, times);
  ASSERT_EQ(path.legs(), 4);
  for (int order = 1; order <= 3; ++order) {
    EXPECT_LT(path.derivative(0, 0.0, order).norm(), 1e-9) << order;
    EXPECT_LT(path.derivative(3, path.duration(), order).norm(), 1e-9) << order;
  }
  for (int k = 0; k + 1 < path.legs(); ++k) {
    const double t = path.knots[k + 1];
    EXPECT_LT((path.derivative(k, t, 0) - route[k + 1]).norm(), 1e-9);
    // 0..4 are constraints; 5 and 6 are the QP's optimality conditions at a free interior point (the
    // minimum-snap spline of degree 7 is C6), so they check that the KKT system was solved.
    for (int order = 1; order <= 6; ++order) {
      const Vec3 left = path.derivative(k, t, order), right = path.derivative(k + 1, t, order);
      EXPECT_LT((left - right).norm(), 1e-6 * (1.0 + left.norm())) << "knot " << k + 1 << " order " << order;
    }
  }
  // Rescaling stretches time: the same points at the same fractions of the duration.
  const PolynomialPath slow = path.rescaled(2.0 * path.duration());
  EXPECT_LT((slow.derivative(2, 2.0 * 6.0, 0) - path.derivative(2, 6.0, 0)).norm(), 1e-12);
  EXPECT_LT((slow.derivative(2, 12.0, 1) - 0.5 * path.derivative(2, 6.0, 1)).norm(), 1e-12);
}

TEST(Trapezoid, CruisesAtItsSpeedAndStopsAtEachWaypoint) {
  const std::vector<Vec3> route = {{0, 0, 0}, {30, 40, 0}, {30, 41, 0}};  // 50 m, then 1 m
  const PolynomialPath path = trapezoid_path(route, 5.0, 2.0);
  // 50 m: 2.5 s up, 6.25 m each way, 37.5 m cruise in 7.5 s; 1 m: a triangle, sqrt(2) m/s peak.
  EXPECT_NEAR(path.duration(), 2.5 + 7.5 + 2.5 + 2.0 * std::sqrt(0.5), 1e-12);
  EXPECT_NEAR(path.derivative(1, 6.0, 1).norm(), 5.0, 1e-12);
  EXPECT_LT((path.derivative(2, 12.5, 0) - route[1]).norm(), 1e-12);
  EXPECT_LT(path.derivative(2, 12.5, 1).norm(), 1e-12);
  EXPECT_LT((path.derivative(path.legs() - 1, path.duration(), 0) - route[2]).norm(), 1e-12);
}

// The flatness map against the planner's model: the rate of the sampled state is f(X, U) of OcpModel.
TEST(FlatTrajectory, TheSampledStatesSatisfyTheModel) {
  for (const Params& params : {Params{}, drag_params()}) {
    const Vec3 wind(2.0, -1.0, 0.0);
    const OcpModel model(params, wind);
    const FlatTrajectory ref(params, minimum_snap({{0, 0, 0}, {6, 10, 4}, {10, 25, 15}}, {2.5, 3.0}, 0.3), wind);
    for (double t : {0.4, 1.3, 2.2, 3.1, 4.6}) {
      const TrajectorySample s = ref.sample(t);
      std::array<double, kOcpStates> f{};
      model.dynamics(s.state.data(), s.control.data(), f.data());
      const double h = 1e-4;
      const OcpState rate = (ref.state(t + h) - ref.state(t - h)) / (2.0 * h);
      for (int i = 0; i < kOcpStates; ++i)
        EXPECT_NEAR(f[i], rate(i), 2e-4 * (1.0 + std::abs(rate(i)))) << "state " << i << " at t = " << t;
      EXPECT_LT((s.acceleration - Eigen::Map<const Vec3>(f.data() + os::vx)).norm(), 1e-7);
    }
  }
}

// Feed the derived rotor accelerations to the plant open loop (the plant integrates its own rotor speeds,
// attitude and position) and recover the path.
TEST(FlatTrajectory, FlownOpenLoopByThePlantItFollowsThePath) {
  for (const Params& params : {Params{}, drag_params()}) {
    const Plant plant(params);
    const FlatTrajectory ref(params, minimum_snap({{0, 0, 0}, {10, 25, 15}}, {5.0}));
    const OcpState x0 = ref.state(0.0);
    PlantState x;
    x.segment<3>(ps::x) = x0.segment<3>(os::x);
    x.segment<3>(ps::phi) = x0.segment<3>(os::phi);
    x.segment<3>(ps::p) = x0.segment<3>(os::p);
    x.segment<4>(ps::O1) = x0.segment<4>(os::O1);
    const EulerTrig trig = EulerTrig::of(x);
    const Eigen::Matrix3d R = rotation_matrix(trig.s[0], trig.c[0], trig.s[1], trig.c[1], trig.s[2], trig.c[2]);
    x.segment<3>(ps::u) = R.transpose() * x0.segment<3>(os::vx);
    const double dt = 1e-3;
    double worst = 0.0;
    for (int k = 0; k < 5000; ++k) {
      const double t = k * dt;
      auto deriv = [&](const PlantState& y, double time) {
        const EulerTrig tr = EulerTrig::of(y);
        const Eigen::Matrix3d Ry = rotation_matrix(tr.s[0], tr.c[0], tr.s[1], tr.c[1], tr.s[2], tr.c[2]);
        const Vec3 force = params.aero.none() ? Vec3::Zero() : aero_force(params.aero, Vec3(Ry * y.segment<3>(ps::u)), Vec3::Zero());
        return plant.rate(y, tr, ref.sample(time).control, force, Vec3::Zero()).dx;
      };
      const PlantState k1 = deriv(x, t), k2 = deriv(x + 0.5 * dt * k1, t + 0.5 * dt);
      const PlantState k3 = deriv(x + 0.5 * dt * k2, t + 0.5 * dt), k4 = deriv(x + dt * k3, t + dt);
      x += dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
      worst = std::max(worst, (x.segment<3>(ps::x) - ref.state(std::min(t + dt, 5.0 - 1e-9)).segment<3>(os::x)).norm());
    }
    // Measured: 0.2 um without drag, 0.1 um with it, over 5 s of open-loop flight.
    EXPECT_LT(worst, 1e-4) << (params.aero.none() ? "no drag" : "drag");
    // At the last instant (the reference's own end state, before it holds the hover).
    EXPECT_LT((x.segment<4>(ps::O1) - ref.state(5.0 - 1e-9).segment<4>(os::O1)).norm(), 0.5);
  }
}

TEST(ReferenceStats, MeterTheEnergyAndFindTheObstacleAPathCuts) {
  const Params params;
  Mission mission;
  mission.cylinders.push_back({5.0, 12.5, 2.0});  // on the straight line from the start to (10, 25, 15)
  const FlatTrajectory ref(params, minimum_snap(mission.route(), {6.0}));
  const ReferenceStats st = reference_stats(ref, params, mission);
  EXPECT_NE(st.path_violation.find("enters cylinder 1 by 2.00 m"), std::string::npos) << st.path_violation;
  // Longer than hover power x time (it climbs 15 m and accelerates), and the trapezoid rule on a 2 ms grid
  // agrees with a 1 ms one.
  EXPECT_GT(st.energy, params.hover_power() * 6.0);
  EXPECT_NEAR(st.energy, reference_stats(ref, params, mission, 1e-3).energy, 1e-4 * st.energy);
  EXPECT_GT(st.peak_tilt_deg, 5.0);
  EXPECT_TRUE(st.within_rotor_limits()) << st.rotor_violation_time;
  // The same route in 1.5 s asks more than the rotors give.
  const FlatTrajectory fast(params, minimum_snap(mission.route(), {1.5}));
  EXPECT_GT(reference_stats(fast, params, mission).rotor_violation_time, 0.0);
}
