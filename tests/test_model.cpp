// Physics: hover equilibrium and power, mixer, free fall, yaw moment, RK4 convergence order.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "quadjoule/model/dynamics.hpp"
#include "quadjoule/model/mixer.hpp"
#include "quadjoule/model/plant.hpp"

using namespace quadjoule;

TEST(Params, EnergyCoefficientsMatchSpec) {
  const EnergyCoefficients k = Params{}.energy_coefficients();
  EXPECT_NEAR(k.c[0], 2.970, 0.0005);
  EXPECT_NEAR(k.c[1], 6.970e-2, 0.0005e-2);
  EXPECT_NEAR(k.c[2], 3.106e-4, 0.0005e-4);
  EXPECT_NEAR(k.c[3], 4.265e-7, 0.0005e-7);
  EXPECT_NEAR(k.c[4], 1.112e-10, 0.0005e-10);
  EXPECT_NEAR(k.c[5], 2.890e-6, 0.0005e-6);
  EXPECT_NEAR(Params{}.hover_speed(), 496.4, 0.05);
}

TEST(Plant, HoverIsAnEquilibriumAndDraws692W) {
  for (ActuatorModel model : {ActuatorModel::Lag, ActuatorModel::Ideal}) {
    Params p;
    p.actuator.model = model;
    Plant plant(p);
    const PlantState x0 = plant.hover_state(Vec3(1.0, -2.0, 3.0), 0.3);
    PlantState x = x0;
    PlantInput in;
    in.rotor_speed_cmd.setConstant(p.hover_speed());
    double energy = 0.0;
    for (int k = 0; k < 10000; ++k) energy += plant.step(x, in, 1e-3);
    EXPECT_LT((x - x0).cwiseAbs().maxCoeff(), 1e-9);
    EXPECT_NEAR(p.hover_power(), 692.1, 0.1);
    EXPECT_NEAR(plant.rate(x0, in).power, 692.1, 0.1);
    EXPECT_NEAR(energy, 6921.0, 1.0);
  }
}

TEST(Mixer, UnmixInvertsMixAndTheMomentsHaveTheSignsOfDocsModel) {
  const VehicleParams v;
  const Vec4 sq(400.0 * 400.0, 450.0 * 450.0, 500.0 * 500.0, 550.0 * 550.0);
  const Vec4 U = mix(v, sq);
  EXPECT_LT((unmix(v, U) - sq).cwiseAbs().maxCoeff(), 1e-6);
  EXPECT_NEAR(U(0), v.cT * sq.sum(), 1e-12);
  EXPECT_GT(U(1), 0.0);  // rotor 4 (+y) faster than rotor 2 (-y): positive roll moment
  EXPECT_GT(U(2), 0.0);  // rotor 3 (-x) faster than rotor 1 (+x): positive pitch moment
  const auto w = rotor_wrench(v, 400.0, 450.0, 500.0, 550.0);
  EXPECT_NEAR(w.U1, U(0), 1e-12);
  EXPECT_NEAR(w.U2, U(1), 1e-12);
  EXPECT_NEAR(w.U3, U(2), 1e-12);
  EXPECT_NEAR(w.U4, U(3), 1e-14);
  EXPECT_DOUBLE_EQ(w.Or, 400.0 - 450.0 + 500.0 - 550.0);
  // The MPC's form of the inverse (thrust gain and moment matrix) is the same map as unmix.
  const MixerInverse inv = mixer_inverse(v);
  const Vec4 via_matrix = Vec4::Constant(inv.thrust_gain * U(0)) + inv.moments * U.tail<3>();
  EXPECT_LT((via_matrix - unmix(v, U)).cwiseAbs().maxCoeff(), 1e-9 * sq.maxCoeff());
}

TEST(Kinematics, EulerRateMatrixIsTheMapOfEulerRates) {
  for (const Vec3 angles : {Vec3(0.0, 0.0, 0.0), Vec3(0.4, -0.3, 1.0), Vec3(-1.0, 0.9, -2.0)}) {
    const Vec3 w(0.7, -1.1, 0.4);
    const Eigen::Matrix3d T = euler_rate_matrix(angles(0), angles(1));
    const Vec3 direct = euler_rates(std::sin(angles(0)), std::cos(angles(0)), std::sin(angles(1)), std::cos(angles(1)), w(0), w(1), w(2));
    EXPECT_LT((T * w - direct).norm(), 1e-13) << angles.transpose();
  }
}

TEST(Plant, FreeFallFollowsGravity) {
  Params p;
  p.vehicle.rotor_speed_min = 0.0;
  p.actuator.model = ActuatorModel::Ideal;
  Plant plant(p);
  PlantState x = plant.hover_state();
  PlantInput in;  // zero rotor speed command
  for (int k = 0; k < 2000; ++k) plant.step(x, in, 1e-3);
  const double t = 2.0;
  EXPECT_NEAR(x(ps::z), -0.5 * p.vehicle.gravity * t * t, 1e-9);
  EXPECT_NEAR(x(ps::w), -p.vehicle.gravity * t, 1e-9);
  EXPECT_NEAR(x(ps::x), 0.0, 1e-12);
  EXPECT_NEAR(x(ps::phi), 0.0, 1e-12);
}

TEST(Plant, PureYawMomentGivesRdotEqualsU4OverIz) {
  Params p;
  Plant plant(p);
  PlantState x = plant.hover_state();
  const double h = p.hover_speed();
  // Rotors 2 and 4 faster, 1 and 3 slower by the same squared amount: U1 unchanged, U2 = U3 = 0.
  const double d = 40.0;
  const double a = std::sqrt(h * h + d * d * 10), b = std::sqrt(h * h - d * d * 10);
  x.segment<4>(ps::O1) = Vec4(b, a, b, a);
  const PlantRate rate = plant.rate(x, Vec4::Zero(), Vec3::Zero(), Vec3::Zero());
  const Vec4 U = plant_wrench(p.vehicle, x);
  EXPECT_NEAR(U(1), 0.0, 1e-12);
  EXPECT_NEAR(U(2), 0.0, 1e-12);
  EXPECT_NEAR(rate.dx(ps::r), U(3) / p.vehicle.Iz, 1e-12);
  EXPECT_NEAR(rate.dx(ps::p), 0.0, 1e-12);
  EXPECT_NEAR(rate.dx(ps::q), 0.0, 1e-12);
  EXPECT_GT(std::abs(U(3)), 1e-3);
}

TEST(Plant, ExternalForceAndTorqueEnterAsSpecified) {
  Params p;
  Plant plant(p);
  PlantState x = plant.hover_state();
  x(ps::psi) = 0.7;
  const Vec3 f(0.698 * 2.0, -0.698, 0.0);  // 2 m/s^2 along x, -1 along y
  const PlantRate r = plant.rate(x, Vec4::Zero(), f, Vec3(0.0034, 0.0, 0.0));
  // With zero velocity, the inertial acceleration is R * (body acceleration).
  EXPECT_NEAR(r.dx(ps::p), 1.0, 1e-12);
  const double c = std::cos(0.7), s = std::sin(0.7);
  EXPECT_NEAR(c * r.dx(ps::u) - s * r.dx(ps::v), 2.0, 1e-12);
  EXPECT_NEAR(s * r.dx(ps::u) + c * r.dx(ps::v), -1.0, 1e-12);
}

TEST(Plant, Rk4ErrorFallsAtFourthOrder) {
  Params p;  // lag actuator; the command stays within the rate limit so the flow is smooth
  Plant plant(p);
  PlantInput in;
  const double h = p.hover_speed();
  in.rotor_speed_cmd = Vec4(h + 20.0, h - 10.0, h + 15.0, h - 5.0);
  const auto fly = [&](double dt) {
    PlantState x = plant.hover_state();
    const int n = static_cast<int>(std::lround(1.0 / dt));
    for (int k = 0; k < n; ++k) plant.step(x, in, dt);
    return x;
  };
  const PlantState ref = fly(1.0 / 12800.0);
  const double e1 = (fly(1.0 / 200.0) - ref).norm();
  const double e2 = (fly(1.0 / 400.0) - ref).norm();
  const double e3 = (fly(1.0 / 800.0) - ref).norm();
  EXPECT_NEAR(std::log2(e1 / e2), 4.0, 0.3);
  EXPECT_NEAR(std::log2(e2 / e3), 4.0, 0.3);
  EXPECT_GT(fly(1.0 / 100.0).segment<3>(ps::phi).norm(), 0.1);  // the manoeuvre really rotates
}

TEST(Plant, RotorSpeedsStayInRangeAndRespectAccelLimit) {
  Params p;
  Plant plant(p);
  PlantState x = plant.hover_state();
  PlantInput in;
  in.rotor_speed_cmd = Vec4(5000.0, -100.0, 900.0, 0.0);
  const Vec4 a = plant.rotor_accel(x, in.rotor_speed_cmd);
  EXPECT_LE(a.cwiseAbs().maxCoeff(), p.actuator.accel_max + 1e-9);
  for (int k = 0; k < 2000; ++k) plant.step(x, in, 1e-3);
  for (int i = 0; i < 4; ++i) {
    EXPECT_GE(x(ps::O1 + i), p.vehicle.rotor_speed_min - 1e-9);
    EXPECT_LE(x(ps::O1 + i), p.vehicle.rotor_speed_max + 1e-9);
  }
}

TEST(Plant, NonFiniteRotorCommandIsRefusedAndTheRotorsHoldTheirSpeed) {
  for (const ActuatorModel model : {ActuatorModel::Lag, ActuatorModel::Ideal}) {
    Params p;
    p.actuator.model = model;
    Plant plant(p);
    PlantState x = plant.hover_state();
    x.segment<4>(ps::O1) = Vec4(400.0, 450.0, 500.0, 550.0);
    PlantInput in;
    in.rotor_speed_cmd = Vec4(600.0, std::numeric_limits<double>::quiet_NaN(), 600.0, 600.0);
    const double e = plant.step(x, in, 1e-3);
    EXPECT_TRUE(x.allFinite());
    EXPECT_TRUE(std::isfinite(e));
    EXPECT_LT((x.segment<4>(ps::O1) - Vec4(400.0, 450.0, 500.0, 550.0)).norm(), 1e-9);
  }
}
