// One Newton step of the collocation NLP through the staged Riccati solve (src/plan/staged_newton.hpp)
// against a dense solve of the same KKT system assembled from CollocationNlp's own Hessian and Jacobian
// (the matrices IPOPT factors), at a point of the default mission's route guess with random multipliers.
#include <gtest/gtest.h>

#include <Eigen/LU>

#include <atomic>
#include <cstdio>
#include <random>

#include "initial_guess.hpp"
#include "problem_setup.hpp"
#include "quadjoule/io/params_yaml.hpp"
#include "staged_newton.hpp"

namespace quadjoule::detail {
namespace {

using Eigen::MatrixXd;
using Eigen::VectorXd;

struct Case {
  Params params = load_params(std::string(QUADJOULE_SOURCE_DIR) + "/presets/seed_model.yaml");  // no speed bound: no path rows
  Mission mission;
  OcpModel model{params, mission.wind};
  ProblemBounds bounds;
  RuleCache rules;
  Mesh mesh;
  std::unique_ptr<Layout> layout;
  NewtonPoint point;
  Case(const std::vector<int>& points_per_interval, unsigned seed, const Params* p = nullptr, const Mission* m = nullptr)
      : Case(std::vector<std::vector<int>>{points_per_interval}, seed, p, m) {}
  /// One phase per entry of `phase_points` (the mission's waypoints one fewer), each of evenly spaced
  /// intervals of the given points.
  Case(const std::vector<std::vector<int>>& phase_points, unsigned seed, const Params* p, const Mission* m) {
    if (p) params = *p;
    if (m) mission = *m;
    model = OcpModel(params, mission.wind);
    if (mission.tf_max == 0.0) mission.tf_max = 60.0;  // the planner's own default when the mission leaves it to the route
    const RouteGuess route = route_guess(mission, 10.0, 4.0);
    double tf = 3.6;
    std::vector<double> durations{tf};
    if (phase_points.size() > 1) durations = initial_durations(mission, route, nullptr, tf);
    bounds = make_bounds(params, mission, tf, effective_speed_max(params, mission));
    for (const std::vector<int>& points_per_interval : phase_points) {
      std::vector<MeshInterval> ivs;
      const int K = static_cast<int>(points_per_interval.size());
      for (int k = 0; k < K; ++k) ivs.push_back({double(k) / K, double(k + 1) / K, points_per_interval[k]});
      mesh.phases.push_back(ivs);
    }
    layout = std::make_unique<Layout>(mesh, rules);
    point.z = sample_guess(*layout, flat_route_guess(params, mission, route, durations), durations);
    const RowMap rows(*layout, bounds.path.size());
    std::mt19937 rng(seed);
    std::normal_distribution<double> n01(0.0, 1.0);
    std::uniform_real_distribution<double> u(0.1, 2.0);
    for (int r = 0; r < rows.count(); ++r) point.lambda.push_back(0.1 * n01(rng));
    for (int v = 0; v < layout->variables(); ++v) point.sigma.push_back(u(rng));
    CollocationNlp nlp(model, bounds, *layout, point.z, true);
    point.grad.resize(layout->variables());
    nlp.eval_grad_f(layout->variables(), point.z.data(), true, point.grad.data());
    for (double& g : point.grad) g += 0.1 * n01(rng);
    point.c.resize(rows.count());
    nlp.eval_g(layout->variables(), point.z.data(), true, rows.count(), point.c.data());
    if (rows.total_time) {  // the total-time row's residual against a value 0.3 s off the guess, or its slack's curvature
      point.c[rows.total_time_row()] = 0.3;
      point.total_time_held = bounds.total_lower == bounds.total_upper;
      if (!point.total_time_held) point.total_time_sigma = u(rng);
    }
  }

  /// The same step from the dense KKT matrix of CollocationNlp's triplets, fixed variables held by rows.
  VectorXd dense_step() const {
    CollocationNlp nlp(model, bounds, *layout, point.z, true);
    Ipopt::Index n, m, nj, nh;
    Ipopt::TNLP::IndexStyleEnum style;
    nlp.get_nlp_info(n, m, nj, nh, style);
    std::vector<Ipopt::Index> hr(nh), hc(nh), jr(nj), jc(nj);
    std::vector<double> hv(nh), jv(nj), lo(n), hi(n), glo(m), ghi(m);
    nlp.eval_h(n, point.z.data(), true, 1.0, m, point.lambda.data(), true, nh, hr.data(), hc.data(), nullptr);
    nlp.eval_h(n, point.z.data(), true, 1.0, m, point.lambda.data(), true, nh, nullptr, nullptr, hv.data());
    nlp.eval_jac_g(n, point.z.data(), true, m, nj, jr.data(), jc.data(), nullptr);
    nlp.eval_jac_g(n, point.z.data(), true, m, nj, nullptr, nullptr, jv.data());
    nlp.get_bounds_info(n, lo.data(), hi.data(), m, glo.data(), ghi.data());
    std::vector<int> fixed;
    for (int i = 0; i < n; ++i)
      if (lo[i] == hi[i]) fixed.push_back(i);
    const int F = static_cast<int>(fixed.size()), size = n + m + F;
    MatrixXd W = MatrixXd::Zero(size, size);
    VectorXd rhs = VectorXd::Zero(size);
    for (int k = 0; k < nh; ++k) {
      W(hr[k], hc[k]) += hv[k];
      if (hr[k] != hc[k]) W(hc[k], hr[k]) += hv[k];
    }
    for (int i = 0; i < n; ++i) {
      W(i, i) += point.sigma[i];
      rhs(i) = -point.grad[i];
    }
    for (int k = 0; k < nj; ++k) W(n + jr[k], jc[k]) = W(jc[k], n + jr[k]) = jv[k];
    for (int r = 0; r < m; ++r) rhs(n + r) = -point.c[r];
    const RowMap rows(*layout, bounds.path.size());
    if (rows.total_time && !point.total_time_held) {  // the row eliminated through its slack: sigma e e' instead
      const int t = n + rows.total_time_row();
      W.row(t).setZero();
      W.col(t).setZero();
      W(t, t) = 1.0;
      rhs(t) = 0.0;
      for (int a = 0; a < layout->phases; ++a)
        for (int b = 0; b < layout->phases; ++b) W(layout->duration_col(a), layout->duration_col(b)) += point.total_time_sigma;
    }
    for (int f = 0; f < F; ++f) W(n + m + f, fixed[f]) = W(fixed[f], n + m + f) = 1.0;
    return Eigen::PartialPivLU<MatrixXd>(W).solve(rhs).head(n + m);
  }
};

TEST(StagedNewton, TheCondensedRiccatiStepAndItsMultipliersAreThoseOfTheFullKktSystem) {
  for (const auto& [points, seed] : std::vector<std::pair<std::vector<int>, unsigned>>{
           {{4, 4, 4, 4, 4, 4}, 1u}, {{5, 4, 6, 3, 5}, 2u}, {{7, 5}, 3u}}) {
    const Case c(points, seed);
    StagedNewton staged(c.model, c.bounds, *c.layout);
    staged.condense(c.point);
    std::vector<double> dz, lambda;
    const ocp::RiccatiInfo info = staged.solve(dz, &lambda);
    ASSERT_EQ(info.status, ocp::RiccatiStatus::Ok) << "seed " << seed;
    const VectorXd full = c.dense_step();
    const VectorXd ref = full.head(static_cast<Eigen::Index>(dz.size()));
    const VectorXd ref_lambda = full.tail(static_cast<Eigen::Index>(lambda.size()));
    const Eigen::Map<const VectorXd> our_lambda(lambda.data(), static_cast<Eigen::Index>(lambda.size()));
    EXPECT_LT((our_lambda - ref_lambda).cwiseAbs().maxCoeff(), 1e-8 * (1.0 + ref_lambda.cwiseAbs().maxCoeff())) << "seed " << seed;
    const Eigen::Map<const VectorXd> ours(dz.data(), static_cast<Eigen::Index>(dz.size()));
    EXPECT_LT((ours - ref).cwiseAbs().maxCoeff(), 1e-8 * (1.0 + ref.cwiseAbs().maxCoeff())) << "seed " << seed;
    std::printf("staged Newton step, seed %u: %zu variables, largest |dz| %.3g, difference %.2e; largest |lambda+| %.3g, difference %.2e\n",
                seed, dz.size(), ref.cwiseAbs().maxCoeff(), (ours - ref).cwiseAbs().maxCoeff(), ref_lambda.cwiseAbs().maxCoeff(),
                (our_lambda - ref_lambda).cwiseAbs().maxCoeff());
  }
}

TEST(StagedNewton, OnThreeThreadsTheStepAndItsMultipliersAreBitIdenticalToOnesAndThoseOfTheFullKktSystem) {
  // Intervals of different sizes, so that the threads' shares differ in work; a second-order
  // correction's and an inertia correction's recondensing on the same threads too.
  Case c({5, 4, 6, 3, 5, 7, 4, 4, 6}, 5);
  StagedNewton one(c.model, c.bounds, *c.layout, 1), three(c.model, c.bounds, *c.layout, 3);
  const auto step = [&](StagedNewton& s, bool fresh) {
    if (fresh) s.condense(c.point);
    std::vector<double> dz, lambda;
    EXPECT_EQ(s.solve(dz, &lambda).status, ocp::RiccatiStatus::Ok);
    dz.insert(dz.end(), lambda.begin(), lambda.end());
    return dz;
  };
  const std::vector<double> a1 = step(one, true), a3 = step(three, true);
  EXPECT_EQ(a1, a3) << "the first step";
  const VectorXd full = c.dense_step();
  double diff = 0.0;
  for (Eigen::Index i = 0; i < full.size(); ++i) diff = std::max(diff, std::abs(a3[static_cast<std::size_t>(i)] - full(i)));
  EXPECT_LT(diff, 1e-8 * (1.0 + full.cwiseAbs().maxCoeff())) << "against the dense KKT solve";
  for (double& v : c.point.sigma) v += 0.3;
  one.recondense_sigma(c.point);
  three.recondense_sigma(c.point);
  EXPECT_EQ(step(one, false), step(three, false)) << "after an inertia correction";
  for (double& v : c.point.c) v *= -0.7;
  one.recondense_vectors(c.point);
  three.recondense_vectors(c.point);
  const std::vector<double> c1 = step(one, false), c3 = step(three, false);
  EXPECT_EQ(c1, c3) << "after a second-order correction";
  EXPECT_NE(c1, a1) << "the corrections changed the step (the comparison is not vacuous)";
}

TEST(StagedNewton, RecondensingASigmaOrTheVectorsAloneGivesTheStepOfAFullCondense) {
  Case c({5, 4, 6, 3, 5}, 4);
  StagedNewton staged(c.model, c.bounds, *c.layout);
  staged.condense(c.point);
  std::vector<double> dz0, lambda0;
  ASSERT_EQ(staged.solve(dz0, &lambda0).status, ocp::RiccatiStatus::Ok);
  // A second-order correction's kind of change: new defects and gradient on the same matrices.
  for (double& v : c.point.c) v *= -0.7;
  for (double& v : c.point.grad) v += 0.05;
  staged.recondense_vectors(c.point);
  std::vector<double> dz1, lambda1;
  ASSERT_EQ(staged.solve(dz1, &lambda1).status, ocp::RiccatiStatus::Ok);
  // An inertia correction's: sigma up by delta.
  for (double& v : c.point.sigma) v += 0.3;
  staged.recondense_sigma(c.point);
  std::vector<double> dz2, lambda2;
  ASSERT_EQ(staged.solve(dz2, &lambda2).status, ocp::RiccatiStatus::Ok);
  const auto same = [](const std::vector<double>& a, const std::vector<double>& b) {
    double d = 0.0, m = 0.0;
    for (std::size_t i = 0; i < a.size(); ++i) {
      d = std::max(d, std::abs(a[i] - b[i]));
      m = std::max(m, std::abs(b[i]));
    }
    return d <= 1e-10 * (1.0 + m);
  };
  StagedNewton fresh(c.model, c.bounds, *c.layout);
  fresh.condense(c.point);
  std::vector<double> dz_ref, lambda_ref;
  ASSERT_EQ(fresh.solve(dz_ref, &lambda_ref).status, ocp::RiccatiStatus::Ok);
  EXPECT_TRUE(same(dz2, dz_ref));
  EXPECT_TRUE(same(lambda2, lambda_ref));
  const VectorXd full = c.dense_step();
  std::vector<double> dense(full.data(), full.data() + dz2.size());
  EXPECT_TRUE(same(dz2, dense)) << "against the dense KKT solve";
  // The vectors' step differs from the first (the check is not vacuous) and matches its own fresh solve.
  EXPECT_FALSE(same(dz1, dz0));
  for (double& v : c.point.sigma) v -= 0.3;
  StagedNewton fresh1(c.model, c.bounds, *c.layout);
  fresh1.condense(c.point);
  ASSERT_EQ(fresh1.solve(dz_ref, &lambda_ref).status, ocp::RiccatiStatus::Ok);
  EXPECT_TRUE(same(dz1, dz_ref));
  EXPECT_TRUE(same(lambda1, lambda_ref));
}

/// The step of a mission through waypoints (one phase each leg) against the dense solve: the stage
/// state carries the time before the phase, the next duration enters as the last interval's input, the
/// waypoints' positions are held rows; the total-time row held (a fixed final time) or through its slack.
void expect_multi_phase_step(const Case& c, const char* what) {
  StagedNewton staged(c.model, c.bounds, *c.layout);
  staged.condense(c.point);
  std::vector<double> dz, lambda;
  const ocp::RiccatiInfo info = staged.solve(dz, &lambda);
  ASSERT_EQ(info.status, ocp::RiccatiStatus::Ok) << what;
  const VectorXd full = c.dense_step();
  const VectorXd ref = full.head(static_cast<Eigen::Index>(dz.size()));
  VectorXd ref_lambda = full.tail(static_cast<Eigen::Index>(lambda.size()));
  Eigen::Map<VectorXd> our_lambda(lambda.data(), static_cast<Eigen::Index>(lambda.size()));
  const RowMap rows(*c.layout, c.bounds.path.size());
  if (!c.point.total_time_held) ref_lambda(rows.total_time_row()) = our_lambda(rows.total_time_row()) = 0.0;  // the caller's, from the slack
  const Eigen::Map<const VectorXd> ours(dz.data(), static_cast<Eigen::Index>(dz.size()));
  EXPECT_LT((ours - ref).cwiseAbs().maxCoeff(), 1e-8 * (1.0 + ref.cwiseAbs().maxCoeff())) << what;
  EXPECT_LT((our_lambda - ref_lambda).cwiseAbs().maxCoeff(), 1e-8 * (1.0 + ref_lambda.cwiseAbs().maxCoeff())) << what;
  double total = 0.0;
  for (int p = 0; p < c.layout->phases; ++p) total += dz[c.layout->duration_col(p)];
  if (c.point.total_time_held) EXPECT_NEAR(total, -0.3, 1e-10) << what << ": the durations' steps meet the held total";
  for (int p = 1; p < c.layout->phases; ++p)
    for (int a = 0; a < 3; ++a) EXPECT_EQ(dz[c.layout->state_col(c.layout->phase_first_point[p]) + a], 0.0) << what << ": waypoint " << p;
  std::printf("%s: %zu variables, largest |dz| %.3g, difference %.2e; largest |lambda+| %.3g, difference %.2e\n", what, dz.size(),
              ref.cwiseAbs().maxCoeff(), (ours - ref).cwiseAbs().maxCoeff(), ref_lambda.cwiseAbs().maxCoeff(),
              (our_lambda - ref_lambda).cwiseAbs().maxCoeff());
}

TEST(StagedNewton, ThroughWaypointsTheStepIsThatOfTheFullKktSystem) {
  Mission m;
  m.waypoints = {Vec3(4.0, 10.0, 8.0), Vec3(8.0, 18.0, 12.0)};
  expect_multi_phase_step(Case({{4, 4, 5}, {5, 4}, {4, 6, 4}}, 7, nullptr, &m), "two waypoints, free final time");
  m.final_time = 6.0;
  expect_multi_phase_step(Case({{4, 5}, {5, 4, 4}, {4, 4}}, 8, nullptr, &m), "two waypoints, final time held");
}

}  // namespace
}  // namespace quadjoule::detail

#include "interior_point.hpp"
#include "ipopt_mesh_solver.hpp"

namespace quadjoule::detail {
namespace {

void expect_ipopts_optimum(const Case& c, const char* what, const InteriorPointSettings& ours_settings = {}) {
  const InteriorPointResult ours = solve_interior_point(c.model, c.bounds, *c.layout, c.point.z, ours_settings);
  ASSERT_TRUE(ours.converged) << what << ": " << ours.message;
  PlannerSettings settings;
  IpoptMeshSolver ipopt(settings);
  MeshSolveRequest request;
  request.tolerance = 1e-10;
  const MeshSolve ref = ipopt.solve(c.model, c.bounds, *c.layout, c.point.z, request);
  ASSERT_TRUE(ref.ok()) << ref.text();
  CollocationNlp nlp(c.model, c.bounds, *c.layout, ref.solution, true);
  double f_ref = 0.0;
  nlp.eval_f(static_cast<int>(ref.solution.size()), ref.solution.data(), true, f_ref);
  std::printf("%s: interior point %d iterations, f %.9g (%s); IPOPT %d iterations, f %.9g\n", what, ours.iterations, ours.objective, ours.message.c_str(), ref.iterations, f_ref);
  EXPECT_NEAR(ours.objective, f_ref, 1e-6 * f_ref) << what;
  EXPECT_NEAR(ours.z[c.layout->duration_col(0)], ref.solution[c.layout->duration_col(0)], 1e-5) << what;
}

TEST(InteriorPoint, OnAFixedMeshItFindsIpoptsOptimum) { expect_ipopts_optimum(Case(std::vector<int>(12, 5), 4), "seed model"); }

TEST(InteriorPoint, WithTheAdaptiveBarrierItFindsIpoptsOptimum) {
  InteriorPointSettings adaptive;
  adaptive.adaptive_mu = true;
  // To the reference's own tolerance: at 1e-8 the solve may stop at mu 1e-8 (the monotone barrier after
  // the free one), where the drag model's final time still sits 1.2e-5 s from IPOPT's.
  adaptive.tolerance = 1e-10;
  expect_ipopts_optimum(Case(std::vector<int>(12, 5), 4), "seed model, adaptive barrier", adaptive);
  const Params drag = load_params(std::string(QUADJOULE_SOURCE_DIR) + "/presets/drag_model.yaml");
  expect_ipopts_optimum(Case(std::vector<int>(12, 5), 5, &drag), "drag model, adaptive barrier", adaptive);
}

TEST(InteriorPoint, WithPathRowsTheSpeedBoundAndAnObstacleItFindsIpoptsOptimum) {
  const Params built_in;  // the 15 m/s speed bound: a path row at every point, not active
  expect_ipopts_optimum(Case(std::vector<int>(12, 5), 5, &built_in), "speed bound");
  // A sphere of 1.5 m whose centre is 3.78 m above the straight line, where the free optimum bows 2.78 m
  // out of it: the route guess (the straight line) clears it (no restoration phase yet, so the start must),
  // the optimum must go around it.
  Mission m;
  m.spheres.push_back({Vec3(5.31, 13.32, 12.31), 1.5});
  expect_ipopts_optimum(Case(std::vector<int>(12, 5), 6, &built_in, &m), "sphere and speed bound");
}

}  // namespace
}  // namespace quadjoule::detail

#include "quadjoule/plan/planner.hpp"

namespace quadjoule {
namespace {

/// A mission by both backends on `params`: the same answer, every mesh by quadjoule's own solver, each
/// to its tolerance (not IPOPT's acceptable level, where a step's round-off stalls it).
void expect_riccati_plans_like_ipopt(const Params& params, const Mission& mission, const char* label) {
  PlannerSettings ipopt;
  PlannerSettings riccati;
  riccati.solver = PlanSolver::Riccati;
  const PlanResult a = plan_mission(params, mission, ipopt);
  const PlanResult b = plan_mission(params, mission, riccati);
  ASSERT_EQ(a.info.status, PlanStatus::Solved) << a.info.message;
  ASSERT_EQ(b.info.status, PlanStatus::Solved) << b.info.message;
  EXPECT_NEAR(b.info.energy, a.info.energy, 1e-6 * a.info.energy);
  EXPECT_NEAR(b.info.tf, a.info.tf, 1e-5);
  int by_riccati = 0;
  for (const MeshIterationInfo& h : b.info.history) by_riccati += h.solver.rfind("riccati", 0) == 0;  // a retry counts
  for (const MeshIterationInfo& h : a.info.history) EXPECT_EQ(h.solver, "ipopt");
  EXPECT_EQ(by_riccati, static_cast<int>(b.info.history.size())) << "every mesh solved by quadjoule's own solver";
  int iterations = 0;
  for (const MeshIterationInfo& h : b.info.history) {
    EXPECT_EQ(h.nlp_status, "optimal") << label << ": a mesh of " << h.intervals << " intervals";
    iterations += h.nlp_iterations;
  }
  std::printf("%s: IPOPT %.6f J, %.7f s, %d meshes, %d iterations; riccati %.6f J, %.7f s, %d meshes, %d by riccati, %d iterations\n",
              label, a.info.energy, a.info.tf, static_cast<int>(a.info.history.size()), a.info.nlp_iterations, b.info.energy, b.info.tf,
              static_cast<int>(b.info.history.size()), by_riccati, iterations);
}

TEST(PlannerSolver, TheRiccatiBackendPlansTheDefaultMissionToIpoptsAnswer) {
  expect_riccati_plans_like_ipopt(Params{}, Mission{}, "default mission, built-in model");  // one phase, the speed bound's path rows
}

TEST(PlannerSolver, TheRiccatiBackendPlansTheDefaultMissionOnTheDragModelToIpoptsAnswer) {
  expect_riccati_plans_like_ipopt(load_params(std::string(QUADJOULE_SOURCE_DIR) + "/presets/drag_model.yaml"), Mission{}, "default mission, drag model");
}

TEST(PlannerSolver, TheRiccatiBackendPlansThroughWaypointsToIpoptsAnswer) {
  Mission m;  // three phases: the total time through its slack, each phase's duration a stage input
  m.waypoints = {Vec3(4.0, 10.0, 8.0), Vec3(8.0, 18.0, 12.0)};
  expect_riccati_plans_like_ipopt(Params{}, m, "two waypoints, free final time");
  m.final_time = 7.0;  // the total-time row held
  expect_riccati_plans_like_ipopt(Params{}, m, "two waypoints, final time 7 s");
}

}  // namespace
}  // namespace quadjoule

namespace quadjoule {
namespace {

TEST(PlannerSolver, TheRiccatiBackendStopsAtTheStopFlagWithoutFallingBackToIpopt) {
  std::atomic<bool> stop{true};
  PlannerSettings riccati;
  riccati.solver = PlanSolver::Riccati;
  riccati.stop = &stop;
  const PlanResult r = plan_mission(Params{}, Mission{}, riccati);
  EXPECT_EQ(r.info.status, PlanStatus::Interrupted) << r.info.message;
  ASSERT_FALSE(r.info.history.empty());
  EXPECT_EQ(r.info.history.front().solver, "riccati");
  EXPECT_EQ(r.info.history.front().nlp_iterations, 0);
}

TEST(PlannerSolver, AWarmMeshTheFirstTryDoesNotSolveIsRetriedFromIpoptsWarmBarrierNotHandedToIpopt) {
  // tests/data/README.md: the fifth mesh of this mission stalls from the final barrier (the steps stay
  // short), and went to IPOPT (2.8 s there) before the retry.
  const Params params = load_params(std::string(QUADJOULE_SOURCE_DIR) + "/presets/drag_model.yaml");
  const Mission mission = load_mission(std::string(QUADJOULE_SOURCE_DIR) + "/tests/data/warm_mesh_retry.yaml");
  PlannerSettings riccati;
  riccati.solver = PlanSolver::Riccati;
  const PlanResult r = plan_mission(params, mission, riccati);
  ASSERT_EQ(r.info.status, PlanStatus::Solved) << r.info.message;
  int retried = 0;
  for (const MeshIterationInfo& h : r.info.history) {
    EXPECT_NE(h.solver, "ipopt (fallback)") << "a mesh of " << h.intervals << " intervals";
    if (h.solver == "riccati (retry)") {
      ++retried;
      EXPECT_TRUE(h.nlp_status == "optimal" || h.nlp_status == "acceptable") << h.nlp_status;
    }
  }
  EXPECT_GE(retried, 1);
}

TEST(PlannerSolver, TheRiccatiBackendKeepsAFixedFinalTime) {
  const Params params;
  Mission m;
  m.final_time = 8.0;
  PlannerSettings ipopt, riccati;
  riccati.solver = PlanSolver::Riccati;
  const PlanResult a = plan_mission(params, m, ipopt);
  const PlanResult b = plan_mission(params, m, riccati);
  ASSERT_EQ(b.info.status, PlanStatus::Solved) << b.info.message;
  EXPECT_NEAR(b.info.tf, 8.0, 1e-12);
  EXPECT_NEAR(b.info.energy, a.info.energy, 1e-6 * a.info.energy);
}

}  // namespace
}  // namespace quadjoule
