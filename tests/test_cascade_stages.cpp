// The cascade's stages one at a time (src/control/cascade_stages.hpp): the square-root hover law, the
// thrust cap, the tilt bound, the feedback-linearized attitude, the slew bound and the mixer with the
// rotor-lag inversion, each against its formula worked by hand or an independent construction.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "cascade_stages.hpp"
#include "quadjoule/model/mixer.hpp"
#include "quadjoule/model/params.hpp"

namespace quadjoule {
namespace {

using cascade::Vec3;
using cascade::Vec4;
constexpr double g = 9.81;

TEST(CascadeStages, TheSquareRootHoverLawIsLinearUpToItsKneeAndSquareRootBeyond) {
  const double J = 40.0, kh = 4.0;  // knee at J / kh = 10 m/s^2
  Vec3 small(6.0, 8.0, 1.0);        // |h| = 10: on the knee, unchanged
  cascade::square_root_hover_law(small, J, kh);
  EXPECT_DOUBLE_EQ(small.head<2>().norm(), 10.0);
  EXPECT_DOUBLE_EQ(small(2), 1.0);
  Vec3 big(30.0, 40.0, 2.0);  // |h| = 50: sqrt(2 J n / kh - J^2 / kh^2) = sqrt(1000 - 100) = 30
  cascade::square_root_hover_law(big, J, kh);
  EXPECT_NEAR(big.head<2>().norm(), 30.0, 1e-12);
  EXPECT_NEAR(big(0) / big(1), 0.75, 1e-15);  // direction kept
  EXPECT_DOUBLE_EQ(big(2), 2.0);              // vertical untouched
  // Continuous at the knee: just past it the law gives (almost) the linear value.
  Vec3 past(10.0 + 1e-9, 0.0, 0.0);
  cascade::square_root_hover_law(past, J, kh);
  EXPECT_NEAR(past(0), 10.0, 1e-8);
  Vec3 none(30.0, 40.0, 0.0);
  cascade::square_root_hover_law(none, J, 0.0);  // no horizontal gain: nothing to shape
  EXPECT_DOUBLE_EQ(none(0), 30.0);
}

TEST(CascadeStages, TheThrustCapKeepsTheVerticalDemandAndCutsTheHorizontal) {
  const double a_max = 15.0;  // m/s^2 of collective
  Vec3 v(10.0, 0.0, 2.0);     // |(10, 0, 11.81)| = 15.48 > 15
  EXPECT_TRUE(cascade::fit_thrust_cap(v, a_max, g));
  EXPECT_DOUBLE_EQ(v(2), 2.0);
  EXPECT_NEAR(std::hypot(v(0), v(2) + g), a_max, 1e-12);
  Vec3 inside(3.0, 4.0, 0.0);
  EXPECT_FALSE(cascade::fit_thrust_cap(inside, a_max, g));
  EXPECT_DOUBLE_EQ(inside(0), 3.0);
  Vec3 climb(5.0, 0.0, 10.0);  // the vertical alone is above the cap: it is cut to the cap, no horizontal left
  EXPECT_TRUE(cascade::fit_thrust_cap(climb, a_max, g));
  EXPECT_DOUBLE_EQ(climb(2), a_max - g);
  EXPECT_DOUBLE_EQ(climb(0), 0.0);
}

TEST(CascadeStages, TheTiltBoundScalesTheHorizontalDemandToTheBound) {
  const double limit = 0.5;  // rad
  Vec3 v(20.0, -5.0, 1.0);
  cascade::limit_tilt(v, limit, g);
  EXPECT_NEAR(std::atan2(v.head<2>().norm(), v(2) + g), limit, 1e-12);
  EXPECT_NEAR(v(0) / v(1), -4.0, 1e-12);
  Vec3 gentle(1.0, 0.0, 0.0);
  cascade::limit_tilt(gentle, limit, g);
  EXPECT_DOUBLE_EQ(gentle(0), 1.0);
}

TEST(CascadeStages, TheAttitudeReferencePointsTheBodyAxisAlongTheDemand) {
  // The body z axis of R = Rz(yaw) Ry(theta) Rx(phi) is (c s_theta c_phi + s s_phi, s s_theta c_phi - c s_phi,
  // c_theta c_phi): it must be parallel to (v_x, v_y, v_z + g) for any demand and heading.
  for (const double yaw : {0.0, 0.7, -2.5}) {
    const Vec3 v(3.0, -4.0, 1.5);
    const Vec3 e = cascade::attitude_for_demand(v, yaw, g);
    EXPECT_DOUBLE_EQ(e(2), yaw);
    const double sf = std::sin(e(0)), cf = std::cos(e(0)), st = std::sin(e(1)), ct = std::cos(e(1)), s = std::sin(yaw),
                 c = std::cos(yaw);
    const Vec3 b3(c * st * cf + s * sf, s * st * cf - c * sf, ct * cf);
    const Vec3 want = Vec3(v(0), v(1), v(2) + g).normalized();
    EXPECT_NEAR((b3 - want).norm(), 0.0, 1e-14) << "yaw " << yaw;
  }
  const Vec3 level = cascade::attitude_for_demand(Vec3::Zero(), 0.3, g);
  EXPECT_DOUBLE_EQ(level(0), 0.0);
  EXPECT_DOUBLE_EQ(level(1), 0.0);
}

TEST(CascadeStages, TheSlewBoundMovesEachComponentByAtMostItsStep) {
  const Vec3 from(0.1, -0.2, 0.0), to(0.5, -0.21, 0.0);
  const Vec3 r = cascade::slew_toward(from, to, 0.05);
  EXPECT_DOUBLE_EQ(r(0), 0.1 + 0.05);
  EXPECT_DOUBLE_EQ(r(1), -0.21);  // within the step: reached
  EXPECT_DOUBLE_EQ(r(2), 0.0);
}

TEST(CascadeStages, TheMixerCommandsTheRotorSpeedsOfTheWrenchAndFlagsSaturation) {
  const VehicleParams v = Params{}.vehicle;
  const Vec4 speed(480.0, 510.0, 495.0, 505.0);
  const Vec4 wrench = mix(v, speed.cwiseAbs2());
  const cascade::RotorCommand c = cascade::rotor_commands(v, wrench, false, 0.0, Vec4::Zero(), speed);
  EXPECT_FALSE(c.saturated);
  EXPECT_NEAR((c.speed - speed).cwiseAbs().maxCoeff(), 0.0, 1e-9);
  // Beyond the rotor range: bounded and flagged.
  const Vec4 too_much = mix(v, Vec4::Constant(1.1 * v.rotor_speed_max).cwiseAbs2());
  const cascade::RotorCommand s = cascade::rotor_commands(v, too_much, false, 0.0, Vec4::Zero(), speed);
  EXPECT_TRUE(s.saturated);
  EXPECT_NEAR(s.speed.maxCoeff(), v.rotor_speed_max, 1e-9);
}

TEST(CascadeStages, TheLagInversionLandsTheFirstOrderRotorOnItsTargetAfterOneStep) {
  // A first-order rotor O' = (cmd - O) / tau held at cmd for Ts ends at cmd + (O - cmd) e^{-Ts/tau}: integrate it
  // in fine steps and check it ends on the mixer's speed plus the lead.
  const VehicleParams v = Params{}.vehicle;
  const double Ts = 0.015, tau = 0.0125, decay = std::exp(-Ts / tau);
  const Vec4 target(500.0, 520.0, 480.0, 505.0), lead(2.0, -1.0, 0.5, 0.0), now(470.0, 530.0, 490.0, 500.0);
  const cascade::RotorCommand c = cascade::rotor_commands(v, mix(v, target.cwiseAbs2()), true, decay, lead, now);
  Vec4 O = now;
  const int steps = 150000;
  for (int k = 0; k < steps; ++k) O += (Ts / steps) * (c.speed - O) / tau;
  EXPECT_NEAR((O - (target + lead)).cwiseAbs().maxCoeff(), 0.0, 1e-3);
}

}  // namespace
}  // namespace quadjoule
