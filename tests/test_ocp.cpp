// The structured OCP solver's linear algebra (include/quadjoule/ocp/riccati.hpp) against a dense solve of
// the same KKT matrix: random multi-stage QPs with stage, initial and terminal equality constraints,
// varying sizes, convex and not; the solution to 1e-10 and the inertia against Eigen's eigenvalues.
#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <Eigen/SVD>

#include <cstdio>
#include <cstdlib>
#include <random>

#include "quadjoule/ocp/riccati.hpp"

namespace quadjoule::ocp {
namespace {

using Eigen::MatrixXd;
using Eigen::VectorXd;

int cases_from_env(int fallback) {
  const char* v = std::getenv("QUADJOULE_OCP_CASES");
  return v ? std::max(1, std::atoi(v)) : fallback;
}

struct Generator {
  std::mt19937 rng;
  explicit Generator(unsigned seed) : rng(seed) {}
  int integer(int lo, int hi) { return std::uniform_int_distribution<int>(lo, hi)(rng); }
  MatrixXd matrix(int r, int c) {
    std::normal_distribution<double> n(0.0, 1.0);
    MatrixXd m(r, c);
    for (int i = 0; i < r; ++i)
      for (int j = 0; j < c; ++j) m(i, j) = n(rng);
    return m;
  }
  VectorXd vector(int n) { return matrix(n, 1); }
  /// Symmetric: positive definite, or with indefinite directions when `convex` is false.
  MatrixXd symmetric(int n, bool convex) {
    const MatrixXd M = matrix(n, n);
    MatrixXd S = M * M.transpose() / std::max(1, n) + 0.1 * MatrixXd::Identity(n, n);
    if (!convex) S -= 0.6 * MatrixXd::Identity(n, n);
    return S;
  }
  /// A QP of K stages; x_0 fixed in full when `fixed_start`.
  StagedQp qp(bool convex, bool fixed_start) {
    const int K = integer(1, 6);
    std::vector<int> nx(K + 1);
    for (int& n : nx) n = integer(1, 5);
    StagedQp q;
    for (int k = 0; k < K; ++k) {
      Stage s;
      const int nu = integer(0, 4), m = integer(0, nu + 1);
      // Dynamics like a discretised system's: near the identity (where the sizes allow), mild inputs.
      s.A = MatrixXd::Identity(nx[k + 1], nx[k]) + 0.3 * matrix(nx[k + 1], nx[k]) / std::sqrt(double(nx[k]));
      s.B = 0.5 * matrix(nx[k + 1], nu);
      s.b = vector(nx[k + 1]);
      // The stage Hessian [Q S'; S R] as one symmetric matrix: positive definite when `convex`.
      const MatrixXd H = symmetric(nx[k] + nu, convex);
      s.Q = H.topLeftCorner(nx[k], nx[k]);
      s.R = H.bottomRightCorner(nu, nu);
      s.S = H.bottomLeftCorner(nu, nx[k]);
      s.q = vector(nx[k]);
      s.r = vector(nu);
      s.C = matrix(m, nx[k]);
      s.D = matrix(m, nu);
      s.e = vector(m);
      if (k == 0 && fixed_start) {  // x_0 = e: nx_0 rows on x alone, before the stage's own
        MatrixXd C(m + nx[0], nx[0]), D(m + nx[0], nu);
        C << MatrixXd::Identity(nx[0], nx[0]), s.C;
        D << MatrixXd::Zero(nx[0], nu), s.D;
        VectorXd e(m + nx[0]);
        e << vector(nx[0]), s.e;
        s.C = C;
        s.D = D;
        s.e = e;
      }
      q.stages.push_back(s);
    }
    const int mK = integer(0, nx[K]);
    q.terminal.Q = symmetric(nx[K], convex);
    q.terminal.q = vector(nx[K]);
    q.terminal.C = matrix(mK, nx[K]);
    q.terminal.e = vector(mK);
    return q;
  }
};

double largest_difference(const StagedSolution& a, const StagedSolution& b) {
  double d = 0.0;
  const auto each = [&d](const std::vector<VectorXd>& x, const std::vector<VectorXd>& y) {
    EXPECT_EQ(x.size(), y.size());
    for (std::size_t i = 0; i < std::min(x.size(), y.size()); ++i)
      if (x[i].size() > 0) d = std::max(d, (x[i] - y[i]).cwiseAbs().maxCoeff());
  };
  each(a.x, b.x);
  each(a.u, b.u);
  each(a.lambda, b.lambda);
  each(a.mu, b.mu);
  return d;
}

/// Backward error of a solution of W v = rhs: |W v - rhs| / (|W| |v| + |rhs|), infinity norms.
double backward_error(const MatrixXd& W, const VectorXd& v, const VectorXd& rhs) {
  const double W_norm = W.cwiseAbs().rowwise().sum().maxCoeff();
  return (W * v - rhs).cwiseAbs().maxCoeff() / (W_norm * v.cwiseAbs().maxCoeff() + rhs.cwiseAbs().maxCoeff());
}

Inertia eigen_inertia(const MatrixXd& W) {
  const VectorXd ev = Eigen::SelfAdjointEigenSolver<MatrixXd>(W, Eigen::EigenvaluesOnly).eigenvalues();
  const double tol = 1e-9 * std::max(1.0, ev.cwiseAbs().maxCoeff());
  Inertia in;
  for (Eigen::Index i = 0; i < ev.size(); ++i) (ev(i) > tol ? in.positive : ev(i) < -tol ? in.negative : in.zero)++;
  return in;
}

void check_against_dense(bool convex, unsigned seed) {
  Generator gen(seed);
  const int cases = cases_from_env(400);
  int solved = 0, singular = 0, compared = 0;
  double raw_worst = 0.0;  // the recursion alone, without refinement
  RiccatiSolver solver;
  for (int c = 0; c < cases; ++c) {
    const StagedQp qp = gen.qp(convex, c % 2 == 0);
    VectorXd rhs;
    const MatrixXd W = dense_kkt(qp, rhs);
    const Eigen::FullPivLU<MatrixXd> lu(W);
    StagedSolution s;
    const RiccatiInfo info = solver.solve(qp, s);
    const VectorXd sv = Eigen::BDCSVD<MatrixXd>(W).singularValues();
    const double cond = sv(0) / sv(sv.size() - 1);
    if (!lu.isInvertible() || !(cond < 1e6)) {  // singular or nearly: no exact answer to compare with
      ++singular;
      continue;
    }
    ASSERT_EQ(info.status, RiccatiStatus::Ok) << "case " << c << ", seed " << seed;
    const VectorXd dense = lu.solve(rhs);
    // Backward stable (the residual at round-off), and the dense answer to within what the conditioning allows.
    // With one step of iterative refinement (the default) the answer is backward stable.
    EXPECT_LT(backward_error(W, pack(qp, s), rhs), convex ? 1e-14 : 1e-12) << "case " << c << ", seed " << seed;
    StagedSolution raw;
    solver.solve(qp, raw, 0);
    raw_worst = std::max(raw_worst, backward_error(W, pack(qp, raw), rhs));
    if (cond < 1e4) {
      EXPECT_LT(largest_difference(s, unpack(qp, dense)), 1e-10 * (1.0 + dense.cwiseAbs().maxCoeff())) << "case " << c << ", seed " << seed;
      ++compared;
    }
    EXPECT_EQ(info.kkt(), eigen_inertia(W)) << "case " << c << ", seed " << seed;
    if (convex) EXPECT_TRUE(info.convex()) << "case " << c;
    ++solved;
  }
  EXPECT_GT(solved, cases / 3) << singular << " singular cases of " << cases;
  EXPECT_GT(compared, cases / 4) << "well-conditioned cases compared to 1e-10";
  EXPECT_LT(raw_worst, 1e-6) << "the unrefined recursion's worst backward error";
  std::printf("Riccati against dense, seed %u: %d solved, %d singular, unrefined backward error at most %.1e\n", seed, solved, singular, raw_worst);
}

TEST(Riccati, ConvexStagedQpsHaveTheDenseSolutionAndInertia) { check_against_dense(true, 11); }

TEST(Riccati, NonconvexStagedQpsHaveTheDenseSolutionAndInertia) { check_against_dense(false, 12); }

TEST(Riccati, ConstraintsNoStageCanMeetAlonePassBackToEarlierStages) {
  // One input per stage, three stages, and the terminal state fixed in full (3 rows): the last stage
  // meets one row, the rest go back stage by stage to x_0, which is free.
  StagedQp qp;
  for (int k = 0; k < 3; ++k) {
    Stage s;
    s.A = MatrixXd::Identity(3, 3);
    s.A(0, 1) = s.A(1, 2) = 0.1;
    s.B = MatrixXd::Zero(3, 1);
    s.B(2, 0) = 0.1;
    s.b = VectorXd::Zero(3);
    s.Q = MatrixXd::Identity(3, 3);
    s.R = MatrixXd::Identity(1, 1);
    s.S = MatrixXd::Zero(1, 3);
    s.q = VectorXd::Ones(3);
    s.r = VectorXd::Zero(1);
    s.C = MatrixXd::Zero(0, 3);
    s.D = MatrixXd::Zero(0, 1);
    s.e = VectorXd::Zero(0);
    qp.stages.push_back(s);
  }
  qp.terminal.Q = MatrixXd::Identity(3, 3);
  qp.terminal.q = VectorXd::Zero(3);
  qp.terminal.C = MatrixXd::Identity(3, 3);
  qp.terminal.e = VectorXd::Constant(3, 2.0);
  StagedSolution s;
  const RiccatiInfo info = RiccatiSolver().solve(qp, s);
  ASSERT_EQ(info.status, RiccatiStatus::Ok);
  EXPECT_NEAR((s.x[3] - qp.terminal.e).norm(), 0.0, 1e-12);
  VectorXd rhs;
  const MatrixXd W = dense_kkt(qp, rhs);
  EXPECT_LT(backward_error(W, pack(qp, s), rhs), 1e-14);
  EXPECT_LT(largest_difference(s, unpack(qp, Eigen::FullPivLU<MatrixXd>(W).solve(rhs))), 1e-9);
  EXPECT_EQ(info.kkt(), eigen_inertia(W));
}

TEST(Riccati, ResolvingNewVectorsOnTheKeptFactorsGivesTheDenseSolution) {
  Generator gen(21);
  RiccatiSolver solver;
  StagedSolution s;
  EXPECT_EQ(solver.resolve(gen.qp(true, false), s).status, RiccatiStatus::InvalidInput) << "nothing factored yet";
  int compared = 0;
  for (int c = 0; c < 40; ++c) {
    StagedQp qp = gen.qp(true, c % 2 == 0);
    if (solver.solve(qp, s).status != RiccatiStatus::Ok) continue;  // the generator's singular cases
    for (Stage& st : qp.stages) {  // new vectors, the same matrices
      st.q = VectorXd::Random(st.q.size());
      st.r = VectorXd::Random(st.r.size());
      st.b = VectorXd::Random(st.b.size());
      st.e = VectorXd::Random(st.e.size());
    }
    qp.terminal.q = VectorXd::Random(qp.terminal.q.size());
    qp.terminal.e = VectorXd::Random(qp.terminal.e.size());
    const RiccatiInfo info = solver.resolve(qp, s);
    ASSERT_EQ(info.status, RiccatiStatus::Ok) << "case " << c;
    VectorXd rhs;
    const MatrixXd W = dense_kkt(qp, rhs);
    const Eigen::FullPivLU<MatrixXd> lu(W);
    const VectorXd sv = Eigen::BDCSVD<MatrixXd>(W).singularValues();
    if (!lu.isInvertible() || !(sv(0) / sv(sv.size() - 1) < 1e4)) continue;
    const VectorXd dense = lu.solve(rhs);
    EXPECT_LT(largest_difference(s, unpack(qp, dense)), 1e-10 * (1.0 + dense.cwiseAbs().maxCoeff())) << "case " << c;
    EXPECT_EQ(info.kkt(), eigen_inertia(W)) << "case " << c;
    ++compared;
  }
  EXPECT_GT(compared, 10);
}

double largest_entry(const StagedSolution& s) {
  double m = 0.0;
  for (const auto* part : {&s.x, &s.u, &s.lambda, &s.mu})
    for (const VectorXd& v : *part)
      if (v.size() > 0) m = std::max(m, v.cwiseAbs().maxCoeff());
  return m;
}

double largest_vector_entry(const StagedQp& qp) {
  double m = 0.0;
  const auto take = [&m](const VectorXd& v) { m = v.size() > 0 ? std::max(m, v.cwiseAbs().maxCoeff()) : m; };
  for (const Stage& st : qp.stages) {
    take(st.q);
    take(st.r);
    take(st.b);
    take(st.e);
  }
  take(qp.terminal.q);
  take(qp.terminal.e);
  return m;
}

TEST(Riccati, RefinementEndsAtTheResidualRatioAndNeverLaterThanWithoutIt) {
  Generator gen(31);
  RiccatiSolver solver;
  constexpr double ratio = 1e-10;
  int full_steps = 0, ratio_steps = 0, met = 0;
  for (int c = 0; c < 300; ++c) {
    const StagedQp qp = gen.qp(c % 3 != 0, c % 2 == 0);
    StagedSolution full, early;
    const RiccatiInfo a = solver.solve(qp, full, 10);
    const RiccatiInfo b = solver.solve(qp, early, 10, ratio);
    if (a.status != RiccatiStatus::Ok) continue;
    ASSERT_EQ(b.status, RiccatiStatus::Ok) << "case " << c;
    EXPECT_LE(b.refinement_steps, a.refinement_steps) << "case " << c;
    EXPECT_GE(b.refinement_steps, 1) << "case " << c << ": at least one step is taken";
    full_steps += a.refinement_steps;
    ratio_steps += b.refinement_steps;
    const double scale = largest_vector_entry(qp);
    // Where the full refinement gets within the ratio, the early stop's answer is within it too.
    if (largest_entry(kkt_residual(qp, full)) <= ratio * (scale + largest_entry(full))) {
      EXPECT_LE(largest_entry(kkt_residual(qp, early)), ratio * (scale + largest_entry(early))) << "case " << c;
      ++met;
    }
  }
  EXPECT_GT(met, 150);
  EXPECT_LT(ratio_steps, full_steps) << "the ratio test ends some refinements sooner";
  std::printf("refinement steps over the cases: %d without the ratio test, %d with it\n", full_steps, ratio_steps);
}

TEST(Riccati, FactorizingAloneGivesTheInertiaAndResolvingOnItTheSolveOfBoth) {
  Generator gen(41);
  RiccatiSolver a, b;
  int compared = 0;
  for (int c = 0; c < 60; ++c) {
    const StagedQp qp = gen.qp(c % 2 == 0, c % 3 == 0);
    StagedSolution both, after;
    const RiccatiInfo one = a.solve(qp, both, 10, 1e-10);
    const RiccatiInfo inertia = b.factorize(qp);
    EXPECT_EQ(inertia.status, one.status) << "case " << c;
    EXPECT_EQ(inertia.kkt(), one.kkt()) << "case " << c;
    EXPECT_EQ(inertia.refinement_steps, 0) << "case " << c << ": nothing solved";
    if (one.status != RiccatiStatus::Ok) continue;
    b.resolve(qp, after, 10, 1e-10);
    EXPECT_EQ(largest_difference(both, after), 0.0) << "case " << c << ": the same arithmetic";
    ++compared;
  }
  EXPECT_GT(compared, 20);
}

TEST(Riccati, RowsNothingCanMeetAreSingularAndMisSizedDataIsInvalid) {
  // x_0 (1 state, no input) asked to equal two different values: rank-deficient constraints.
  StagedQp qp;
  Stage s;
  s.A = MatrixXd::Identity(1, 1);
  s.B = MatrixXd::Zero(1, 0);
  s.b = VectorXd::Zero(1);
  s.Q = MatrixXd::Identity(1, 1);
  s.R = MatrixXd::Zero(0, 0);
  s.S = MatrixXd::Zero(0, 1);
  s.q = VectorXd::Zero(1);
  s.r = VectorXd::Zero(0);
  s.C = MatrixXd::Ones(2, 1);
  s.D = MatrixXd::Zero(2, 0);
  s.e = (VectorXd(2) << 1.0, 2.0).finished();
  qp.stages.push_back(s);
  qp.terminal.Q = MatrixXd::Identity(1, 1);
  qp.terminal.q = VectorXd::Zero(1);
  qp.terminal.C = MatrixXd::Zero(0, 1);
  qp.terminal.e = VectorXd::Zero(0);
  StagedSolution out;
  EXPECT_EQ(RiccatiSolver().solve(qp, out).status, RiccatiStatus::Singular);
  qp.stages[0].B = MatrixXd::Zero(2, 0);  // rows do not match x_1
  EXPECT_EQ(RiccatiSolver().solve(qp, out).status, RiccatiStatus::InvalidInput);
  EXPECT_STREQ(to_string(RiccatiStatus::Singular), "singular");
}

}  // namespace
}  // namespace quadjoule::ocp
