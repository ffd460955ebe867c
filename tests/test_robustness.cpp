// Off the nominal model: Dryden turbulence statistics, the gust shape, drag, and the Monte Carlo table.
#include <gtest/gtest.h>

#include <cmath>
#include <nlohmann/json.hpp>

#include "quadjoule/io/error.hpp"
#include "quadjoule/plan/planner.hpp"
#include "quadjoule/sim/monte_carlo.hpp"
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

TEST(Wind, OneMinusCosineGustAndDrag) {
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
  EXPECT_LT((w.drag_force(Vec3(1.0, 0.0, 0.0), Vec3(0.0, 3.0, 0.0)) - Vec3(-0.1, 0.3, 0.0)).norm(), 1e-12);
  EXPECT_THROW(parse_turbulence("strong"), InputError);
}

TEST(MonteCarlo, SteadyWindAndMassErrorAreRejectedAndRunsAreReproducible) {
  PlannerSettings ps;
  ps.mesh_tolerance = 1e-5;
  const PlanResult plan = plan_mission(Params{}, Mission{}, ps);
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
  // Without the integral action the vehicle settles off the goal and misses the completion window.
  ControllerSettings no_ki = default_preset();
  no_ki.position_integral_gain = 0.0;
  const McResult c = monte_carlo(Params{}, no_ki, plan.trajectory, plan.info.energy, s, {}, stop);
  EXPECT_GT(c.summary()["rms_pos_err_m"]["p50"].get<double>(), j["rms_pos_err_m"]["p50"].get<double>());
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
