// DenseQpSolver against analytic solutions and against IPOPT as an independent reference, on seeded random
// and condensed-MPC-shaped QPs; warm start; no heap allocation inside solve; invalid input.
//
// Environment: QUADJOULE_TEST_SEED (default 20240607) and QUADJOULE_QP_CASES (random QPs compared with
// IPOPT, default 1000; the MPC-shaped count is a fifth of it, at least 200).
//
// Heap accounting (operator new and malloc) comes from alloc_counter.hpp.

#include <gtest/gtest.h>

#include <IpIpoptApplication.hpp>
#include <IpTNLP.hpp>

#include <Eigen/Cholesky>
#include <Eigen/Dense>
#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <limits>
#if defined(__GLIBC__)
#include <malloc.h>
#endif
#include <new>
#include <ostream>
#include <random>
#include <string>

#include "quadjoule/control/qp.hpp"

#include "alloc_counter.hpp"

namespace quadjoule {
// gtest prints statuses by name.
void PrintTo(QpStatus status, std::ostream* os) { *os << to_string(status); }
}  // namespace quadjoule

using Eigen::MatrixXd;
using Eigen::VectorXd;
using quadjoule::DenseQpSolver;
using quadjoule::QpInfo;
using quadjoule::QpSettings;
using quadjoule::QpStatus;

namespace {

// --- environment ---------------------------------------------------------------------------------------
long env_long(const char* name, long fallback) {
  const char* s = std::getenv(name);
  if (s == nullptr || *s == '\0') return fallback;
  char* end = nullptr;
  const long v = std::strtol(s, &end, 10);
  return (end != nullptr && *end == '\0') ? v : fallback;
}
std::uint64_t test_seed() { return static_cast<std::uint64_t>(env_long("QUADJOULE_TEST_SEED", 20240607)); }
int random_case_count() { return static_cast<int>(std::max(1L, env_long("QUADJOULE_QP_CASES", 1000))); }
int mpc_case_count() { return std::max(200, random_case_count() / 5); }

// --- problems ------------------------------------------------------------------------------------------
struct Qp {
  MatrixXd H;
  VectorXd f;
  MatrixXd A;
  VectorXd b;
  [[nodiscard]] int n() const { return static_cast<int>(H.rows()); }
  [[nodiscard]] int m() const { return static_cast<int>(A.rows()); }
  [[nodiscard]] double objective(const VectorXd& x) const { return 0.5 * x.dot(H * x) + f.dot(x); }
  /// Scale for the absolute KKT residual: the size of the terms that make it up.
  [[nodiscard]] double kkt_scale(const VectorXd& x, const VectorXd& lambda) const {
    double s = 1.0;
    s = std::max(s, H.cwiseAbs().maxCoeff() * x.cwiseAbs().maxCoeff());
    s = std::max(s, f.cwiseAbs().maxCoeff());
    if (m() > 0) {
      s = std::max(s, b.cwiseAbs().maxCoeff());
      s = std::max(s, A.cwiseAbs().maxCoeff() * x.cwiseAbs().maxCoeff());
      s = std::max(s, (A.transpose() * lambda.head(m())).cwiseAbs().maxCoeff());
    }
    return s;
  }
};

using Rng = std::mt19937_64;

double uniform(Rng& rng, double lo, double hi) { return std::uniform_real_distribution<double>(lo, hi)(rng); }
int uniform_int(Rng& rng, int lo, int hi) { return std::uniform_int_distribution<int>(lo, hi)(rng); }
MatrixXd gaussian(Rng& rng, int rows, int cols) {
  std::normal_distribution<double> g;
  MatrixXd M(rows, cols);
  for (int j = 0; j < cols; ++j)
    for (int i = 0; i < rows; ++i) M(i, j) = g(rng);
  return M;
}

/// Q diag(eig) Q' with log-uniform eigenvalues spanning `condition`, times `scale`.
MatrixXd random_spd(Rng& rng, int n, double condition, double scale) {
  const MatrixXd Q = Eigen::HouseholderQR<MatrixXd>(gaussian(rng, n, n)).householderQ();
  VectorXd eig(n);
  for (int i = 0; i < n; ++i) eig(i) = scale * std::pow(condition, uniform(rng, 0.0, 1.0));
  eig(0) = scale;
  if (n > 1) eig(n - 1) = scale * condition;
  MatrixXd H = Q * eig.asDiagonal() * Q.transpose();
  return 0.5 * (H + H.transpose());
}

/// Feasible random QP: b = A x0 + slack, with some slacks zero and some rows duplicated or combined from
/// others (degenerate and dependent rows), and f pulling the unconstrained minimizer away from x0.
Qp random_qp(Rng& rng, int n_max = 30) {
  Qp qp;
  const int n = uniform_int(rng, 1, n_max);
  const int m = uniform_int(rng, 0, 3 * n + 2);
  qp.H = random_spd(rng, n, std::pow(10.0, uniform(rng, 0.0, 4.0)), std::pow(10.0, uniform(rng, -1.0, 1.0)));
  qp.A = gaussian(rng, m, n);
  for (int i = 0; i < m; ++i) {
    qp.A.row(i) *= std::pow(10.0, uniform(rng, -1.0, 1.0));
    const int kind = uniform_int(rng, 0, 9);
    if (i >= 2 && kind == 0) qp.A.row(i) = qp.A.row(uniform_int(rng, 0, i - 1));  // duplicate
    if (i >= 2 && kind == 1) qp.A.row(i) = qp.A.row(i - 1) + qp.A.row(i - 2);      // dependent
  }
  const VectorXd x0 = gaussian(rng, n, 1);
  qp.b = qp.A * x0;
  for (int i = 0; i < m; ++i)
    if (uniform_int(rng, 0, 4) != 0) qp.b(i) += uniform(rng, 0.0, 2.0);
  const VectorXd x_unconstrained = x0 + uniform(rng, 0.5, 5.0) * gaussian(rng, n, 1);
  qp.f = -qp.H * x_unconstrained;
  return qp;
}

/// Condensed MPC over `horizon` steps of a 3-input system: increments du_k, absolute input
/// u_j = u_prev + sum_{k<=j} du_k, outputs y = G du with G(i, j) = Phi^(i-j) Gamma (lower block triangular),
/// cost |G du - e|_Q^2 + du' R du, and two-sided bounds on W u_j (four "rotor" rows per step) and optionally
/// box bounds on du. `tightness` scales the bounds relative to the unconstrained input (smaller: more active).
Qp mpc_qp(Rng& rng, int horizon, double tightness, bool box_bounds) {
  const int n = 3 * horizon;
  const MatrixXd Phi = MatrixXd::Identity(3, 3) + 0.1 * gaussian(rng, 3, 3);
  const MatrixXd Gamma = 0.1 * gaussian(rng, 3, 3) + 0.2 * MatrixXd::Identity(3, 3);
  MatrixXd G = MatrixXd::Zero(n, n);
  MatrixXd power = MatrixXd::Identity(3, 3);
  for (int lag = 0; lag < horizon; ++lag) {
    for (int j = 0; j + lag < horizon; ++j) G.block(3 * (j + lag), 3 * j, 3, 3) = power * Gamma;
    power = Phi * power;
  }
  MatrixXd Q = MatrixXd::Zero(n, n);
  for (int k = 0; k < horizon; ++k) Q.block(3 * k, 3 * k, 3, 3) = random_spd(rng, 3, 10.0, 1.0);
  const MatrixXd GQG = G.transpose() * Q * G;
  const double rho = std::pow(10.0, uniform(rng, -3.0, -1.0)) * GQG.diagonal().maxCoeff();
  Qp qp;
  qp.H = GQG + rho * MatrixXd::Identity(n, n);
  qp.H = 0.5 * (qp.H + qp.H.transpose()).eval();
  VectorXd e(n);
  const VectorXd e0 = gaussian(rng, 3, 1) * 3.0;
  for (int k = 0; k < horizon; ++k) e.segment(3 * k, 3) = e0 + 0.3 * gaussian(rng, 3, 1);
  qp.f = -G.transpose() * Q * e;

  // Rotor-speed-squared rows: each rotor's share of the three moments (an X quadrotor mixer).
  MatrixXd W(4, 3);
  W << 1, 1, 1, -1, 1, -1, -1, -1, 1, 1, -1, -1;
  W.array() *= (1.0 + 0.1 * gaussian(rng, 4, 3).array());
  const VectorXd u_prev = 0.1 * gaussian(rng, 3, 1);
  const VectorXd du_free = qp.H.llt().solve(-qp.f);
  const int box_rows = box_bounds ? 2 * n : 0;
  qp.A = MatrixXd::Zero(8 * horizon + box_rows, n);
  qp.b = VectorXd::Zero(8 * horizon + box_rows);
  VectorXd u_free = u_prev;
  double reach = 0.0;
  for (int j = 0; j < horizon; ++j) {
    u_free += du_free.segment(3 * j, 3);
    reach = std::max(reach, (W * u_free).cwiseAbs().maxCoeff());
  }
  for (int j = 0; j < horizon; ++j) {
    for (int r = 0; r < 4; ++r) {
      const double hi = tightness * reach * uniform(rng, 0.8, 1.2);
      const double lo = -tightness * reach * uniform(rng, 0.8, 1.2);
      const double w_u_prev = W.row(r).dot(u_prev);
      for (int k = 0; k <= j; ++k) {
        qp.A.block(8 * j + r, 3 * k, 1, 3) = W.row(r);
        qp.A.block(8 * j + 4 + r, 3 * k, 1, 3) = -W.row(r);
      }
      qp.b(8 * j + r) = std::max(hi - w_u_prev, 1e-3);
      qp.b(8 * j + 4 + r) = std::max(w_u_prev - lo, 1e-3);
    }
  }
  if (box_bounds) {
    const double du_max = tightness * du_free.cwiseAbs().maxCoeff() * 1.5;
    for (int i = 0; i < n; ++i) {
      qp.A(8 * horizon + 2 * i, i) = 1.0;
      qp.A(8 * horizon + 2 * i + 1, i) = -1.0;
      qp.b(8 * horizon + 2 * i) = du_max;
      qp.b(8 * horizon + 2 * i + 1) = du_max;
    }
  }
  return qp;
}

// --- IPOPT reference -------------------------------------------------------------------------------------
class DenseQpNlp : public Ipopt::TNLP {
 public:
  explicit DenseQpNlp(const Qp& qp) : qp_(qp) {}

  bool get_nlp_info(Ipopt::Index& n, Ipopt::Index& m, Ipopt::Index& nnz_jac_g, Ipopt::Index& nnz_h_lag,
                    IndexStyleEnum& index_style) override {
    n = qp_.n();
    m = qp_.m();
    nnz_jac_g = n * m;
    nnz_h_lag = n * (n + 1) / 2;
    index_style = C_STYLE;
    return true;
  }
  bool get_bounds_info(Ipopt::Index n, Ipopt::Number* x_l, Ipopt::Number* x_u, Ipopt::Index m, Ipopt::Number* g_l,
                       Ipopt::Number* g_u) override {
    for (int i = 0; i < n; ++i) {
      x_l[i] = -2e19;
      x_u[i] = 2e19;
    }
    for (int i = 0; i < m; ++i) {
      g_l[i] = -2e19;
      g_u[i] = qp_.b(i);
    }
    return true;
  }
  bool get_starting_point(Ipopt::Index n, bool, Ipopt::Number* x, bool, Ipopt::Number*, Ipopt::Number*,
                          Ipopt::Index, bool, Ipopt::Number*) override {
    for (int i = 0; i < n; ++i) x[i] = 0.0;
    return true;
  }
  bool eval_f(Ipopt::Index n, const Ipopt::Number* x, bool, Ipopt::Number& obj) override {
    obj = qp_.objective(Eigen::Map<const VectorXd>(x, n));
    return true;
  }
  bool eval_grad_f(Ipopt::Index n, const Ipopt::Number* x, bool, Ipopt::Number* grad) override {
    Eigen::Map<VectorXd>(grad, n) = qp_.H * Eigen::Map<const VectorXd>(x, n) + qp_.f;
    return true;
  }
  bool eval_g(Ipopt::Index n, const Ipopt::Number* x, bool, Ipopt::Index m, Ipopt::Number* g) override {
    if (m > 0) Eigen::Map<VectorXd>(g, m) = qp_.A * Eigen::Map<const VectorXd>(x, n);
    return true;
  }
  bool eval_jac_g(Ipopt::Index n, const Ipopt::Number*, bool, Ipopt::Index m, Ipopt::Index, Ipopt::Index* rows,
                  Ipopt::Index* cols, Ipopt::Number* values) override {
    int k = 0;
    for (int i = 0; i < m; ++i)
      for (int j = 0; j < n; ++j, ++k) {
        if (values == nullptr) {
          rows[k] = i;
          cols[k] = j;
        } else {
          values[k] = qp_.A(i, j);
        }
      }
    return true;
  }
  bool eval_h(Ipopt::Index n, const Ipopt::Number*, bool, Ipopt::Number obj_factor, Ipopt::Index,
              const Ipopt::Number*, bool, Ipopt::Index, Ipopt::Index* rows, Ipopt::Index* cols,
              Ipopt::Number* values) override {
    int k = 0;
    for (int i = 0; i < n; ++i)
      for (int j = 0; j <= i; ++j, ++k) {
        if (values == nullptr) {
          rows[k] = i;
          cols[k] = j;
        } else {
          values[k] = obj_factor * qp_.H(i, j);
        }
      }
    return true;
  }
  void finalize_solution(Ipopt::SolverReturn status, Ipopt::Index n, const Ipopt::Number* x, const Ipopt::Number*,
                         const Ipopt::Number*, Ipopt::Index, const Ipopt::Number*, const Ipopt::Number*,
                         Ipopt::Number obj_value, const Ipopt::IpoptData*, Ipopt::IpoptCalculatedQuantities*) override {
    status_ = status;
    x_ = Eigen::Map<const VectorXd>(x, n);
    objective_ = obj_value;
  }

  Ipopt::SolverReturn status_ = Ipopt::INTERNAL_ERROR;
  VectorXd x_;
  double objective_ = 0.0;

 private:
  const Qp& qp_;
};

struct Reference {
  bool solved = false;
  double objective = 0.0;
  VectorXd x;
};

class IpoptReference {
 public:
  IpoptReference() : app_(IpoptApplicationFactory()) {
    // IPOPT and MUMPS allocate and free their work space in every solve; keep glibc from handing it back to
    // the kernel each time (halves the wall time of these tests on a small VM).
#if defined(__GLIBC__)
    mallopt(M_TRIM_THRESHOLD, 512 << 20);
    mallopt(M_TOP_PAD, 64 << 20);
    mallopt(M_MMAP_THRESHOLD, 256 << 20);
#endif
    app_->Options()->SetIntegerValue("print_level", 0);
    app_->Options()->SetStringValue("sb", "yes");
    app_->Options()->SetNumericValue("tol", 1e-12);
    app_->Options()->SetNumericValue("acceptable_tol", 1e-10);
    app_->Options()->SetStringValue("mu_strategy", "adaptive");
    app_->Options()->SetStringValue("mehrotra_algorithm", "yes");  // predictor-corrector, meant for convex QPs
    app_->Options()->SetNumericValue("bound_relax_factor", 0.0);  // the default 1e-8 would shift the optimum
    app_->Options()->SetStringValue("nlp_scaling_method", "none");
    app_->Options()->SetStringValue("hessian_constant", "yes");
    app_->Options()->SetStringValue("jac_c_constant", "yes");
    app_->Options()->SetStringValue("jac_d_constant", "yes");
    app_->Options()->SetIntegerValue("max_iter", 3000);
    ok_ = app_->Initialize() == Ipopt::Solve_Succeeded;
  }
  [[nodiscard]] bool ok() const { return ok_; }

  Reference solve(const Qp& qp) {
    Ipopt::SmartPtr<DenseQpNlp> nlp = new DenseQpNlp(qp);
    const Ipopt::ApplicationReturnStatus status = app_->OptimizeTNLP(Ipopt::SmartPtr<Ipopt::TNLP>(GetRawPtr(nlp)));
    Reference ref;
    ref.solved = status == Ipopt::Solve_Succeeded || status == Ipopt::Solved_To_Acceptable_Level;
    ref.objective = nlp->objective_;
    ref.x = nlp->x_;
    return ref;
  }

 private:
  Ipopt::SmartPtr<Ipopt::IpoptApplication> app_;
  bool ok_ = false;
};

/// Result of one solve with our solver, copied out.
struct Ours {
  QpInfo info;
  VectorXd x;
  VectorXd lambda;
};

Ours solve_ours(DenseQpSolver& solver, const Qp& qp) {
  Ours out;
  out.x = VectorXd::Zero(qp.n());
  out.info = solver.solve(qp.H, qp.f, qp.A, qp.b, out.x);
  out.lambda = solver.multipliers().head(qp.m());
  return out;
}

/// Compares our solver with IPOPT on `count` problems from `make` and prints a summary line.
template <typename Make>
void compare_with_ipopt(const char* what, int count, Make make) {
  IpoptReference ipopt;
  ASSERT_TRUE(ipopt.ok());
  DenseQpSolver solver(60, 300);
  Rng rng(test_seed());
  int ipopt_failures = 0, with_active = 0;
  double worst_objective = 0.0, worst_kkt = 0.0;
  for (int c = 0; c < count; ++c) {
    const Qp qp = make(rng);
    const Ours ours = solve_ours(solver, qp);
    ASSERT_EQ(ours.info.status, QpStatus::Optimal) << what << " case " << c << " n=" << qp.n() << " m=" << qp.m();
    const double scale = qp.kkt_scale(ours.x, ours.lambda);
    EXPECT_LE(ours.info.kkt_residual, 1e-9 * scale) << what << " case " << c;
    EXPECT_NEAR(ours.info.objective, qp.objective(ours.x), 1e-12 * std::max(1.0, std::abs(ours.info.objective)));
    worst_kkt = std::max(worst_kkt, ours.info.kkt_residual / scale);
    if (ours.info.active_constraints > 0) ++with_active;

    const Reference ref = ipopt.solve(qp);
    if (!ref.solved) {
      ++ipopt_failures;
      std::printf("[ %s ] case %d: IPOPT gave no solution (n=%d, m=%d); checked by KKT residual only\n", what, c,
                  qp.n(), qp.m());
      continue;
    }
    const double rel = std::abs(ours.info.objective - ref.objective) / std::max(1.0, std::abs(ref.objective));
    worst_objective = std::max(worst_objective, rel);
    EXPECT_LE(rel, 1e-8) << what << " case " << c << " n=" << qp.n() << " m=" << qp.m() << " ours "
                         << ours.info.objective << " ipopt " << ref.objective;
  }
  // The reference must have judged nearly every case, and the cases must exercise the active set.
  EXPECT_LE(ipopt_failures, count / 100) << what;
  EXPECT_GE(with_active, count / 2) << what;
  std::printf("[ %s ] %d cases, seed %llu: worst relative objective gap %.2e, worst scaled KKT residual %.2e, "
              "%d with active rows, %d IPOPT failures\n",
              what, count, static_cast<unsigned long long>(test_seed()), worst_objective, worst_kkt, with_active,
              ipopt_failures);
}

}  // namespace

// --- (a) analytic solutions ------------------------------------------------------------------------------
TEST(QpAnalytic, WithoutBindingRowsTheUnconstrainedMinimumIsFoundInNoIteration) {
  DenseQpSolver solver(4, 4);
  MatrixXd H(2, 2);
  H << 2, 0, 0, 4;
  const VectorXd f = (VectorXd(2) << -2, -4).finished();
  VectorXd x(2);
  const QpInfo info = solver.solve(H, f, MatrixXd(0, 2), VectorXd(0), x);
  ASSERT_EQ(info.status, QpStatus::Optimal);
  EXPECT_NEAR(x(0), 1.0, 1e-14);
  EXPECT_NEAR(x(1), 1.0, 1e-14);
  EXPECT_NEAR(info.objective, -3.0, 1e-14);
  EXPECT_EQ(info.active_constraints, 0);
  EXPECT_EQ(info.iterations, 0);
  // The same with rows that do not bind.
  MatrixXd A(2, 2);
  A << 1, 0, 0, 1;
  const VectorXd b = (VectorXd(2) << 5, 5).finished();
  const QpInfo loose = solver.solve(H, f, A, b, x);
  ASSERT_EQ(loose.status, QpStatus::Optimal);
  EXPECT_NEAR(x(0), 1.0, 1e-14);
  EXPECT_EQ(loose.active_constraints, 0);
  EXPECT_EQ(solver.multipliers().head(2).cwiseAbs().maxCoeff(), 0.0);
}

TEST(QpAnalytic, OneBindingBoundGivesTheClosedFormPointAndMultiplier) {
  // min (x1 - 1)^2 + (x2 - 2)^2 s.t. x1 <= 0.5, x2 <= 3: x = (0.5, 2), lambda_1 = 1.
  DenseQpSolver solver(4, 4);
  const MatrixXd H = 2.0 * MatrixXd::Identity(2, 2);
  const VectorXd f = (VectorXd(2) << -2, -4).finished();
  MatrixXd A(2, 2);
  A << 1, 0, 0, 1;
  const VectorXd b = (VectorXd(2) << 0.5, 3).finished();
  VectorXd x(2);
  const QpInfo info = solver.solve(H, f, A, b, x);
  ASSERT_EQ(info.status, QpStatus::Optimal);
  EXPECT_NEAR(x(0), 0.5, 1e-14);
  EXPECT_NEAR(x(1), 2.0, 1e-14);
  EXPECT_NEAR(info.objective, 0.25 - 5.0, 1e-14);  // (x1-1)^2 + (x2-2)^2 - 5
  ASSERT_EQ(info.active_constraints, 1);
  EXPECT_EQ(solver.active_set()(0), 0);
  EXPECT_NEAR(solver.multipliers()(0), 1.0, 1e-14);
  EXPECT_EQ(solver.multipliers()(1), 0.0);
  EXPECT_LE(info.kkt_residual, 1e-14);
}

TEST(QpAnalytic, AnEqualityAsTwoBoundsHoldsAndItsDuplicateStaysInactive) {
  // min x1^2 + x2^2 s.t. x1 + x2 = 1 (as <= and >=), plus the same upper row duplicated: x = (0.5, 0.5).
  DenseQpSolver solver(4, 4);
  const MatrixXd H = 2.0 * MatrixXd::Identity(2, 2);
  const VectorXd f = VectorXd::Zero(2);
  MatrixXd A(3, 2);
  A << -1, -1, 1, 1, -1, -1;
  const VectorXd b = (VectorXd(3) << -1, 1, -1).finished();
  VectorXd x(2);
  const QpInfo info = solver.solve(H, f, A, b, x);
  ASSERT_EQ(info.status, QpStatus::Optimal);
  EXPECT_NEAR(x(0), 0.5, 1e-14);
  EXPECT_NEAR(x(1), 0.5, 1e-14);
  EXPECT_EQ(info.active_constraints, 1);  // the duplicate is dependent and stays out
  EXPECT_NEAR(solver.multipliers().head(3).sum(), 1.0, 1e-14);
  EXPECT_LE(info.kkt_residual, 1e-14);
}

TEST(QpAnalytic, TwoContradictoryBoundsAreInfeasible) {
  DenseQpSolver solver(2, 2);
  const MatrixXd H = MatrixXd::Identity(1, 1);
  const VectorXd f = VectorXd::Zero(1);
  MatrixXd A(2, 1);
  A << 1, -1;
  const VectorXd b = (VectorXd(2) << -1, -1).finished();  // x <= -1 and x >= 1
  VectorXd x(1);
  const QpInfo info = solver.solve(H, f, A, b, x);
  EXPECT_EQ(info.status, QpStatus::Infeasible);
  EXPECT_STREQ(quadjoule::to_string(info.status), "infeasible");
}

TEST(QpAnalytic, RowsWithNoCommonPointAreInfeasible) {
  // a1 x <= b1, a2 x <= b2 and -(a1 + a2) x <= -(b1 + b2) - 1 have no common point.
  Rng rng(test_seed() + 7);
  DenseQpSolver solver(30, 100);
  for (int c = 0; c < 100; ++c) {
    Qp qp = random_qp(rng);
    const int n = qp.n();
    const int m = qp.m();
    qp.A.conservativeResize(m + 3, n);
    qp.b.conservativeResize(m + 3);
    qp.A.row(m) = gaussian(rng, 1, n);
    qp.A.row(m + 1) = gaussian(rng, 1, n);
    qp.A.row(m + 2) = -(qp.A.row(m) + qp.A.row(m + 1));
    qp.b(m) = uniform(rng, -1, 1);
    qp.b(m + 1) = uniform(rng, -1, 1);
    qp.b(m + 2) = -(qp.b(m) + qp.b(m + 1)) - 1.0;
    VectorXd x(n);
    EXPECT_EQ(solver.solve(qp.H, qp.f, qp.A, qp.b, x).status, QpStatus::Infeasible) << "case " << c;
  }
}

TEST(QpAnalytic, TheIterationLimitStopsTheSolveAndZeroLiftsIt) {
  // Two bounds bind at the optimum, so one active-set change cannot be enough.
  QpSettings settings;
  settings.max_iterations = 1;
  DenseQpSolver solver(2, 2, settings);
  const MatrixXd H = MatrixXd::Identity(2, 2);
  const VectorXd f = (VectorXd(2) << -1, -1).finished();
  const MatrixXd A = MatrixXd::Identity(2, 2);
  const VectorXd b = VectorXd::Zero(2);
  VectorXd x(2);
  const QpInfo info = solver.solve(H, f, A, b, x);
  EXPECT_EQ(info.status, QpStatus::IterationLimit);
  EXPECT_EQ(info.iterations, 1);
  settings.max_iterations = 0;
  solver.set_settings(settings);
  EXPECT_EQ(solver.solve(H, f, A, b, x).status, QpStatus::Optimal);
  EXPECT_NEAR(x.cwiseAbs().maxCoeff(), 0.0, 1e-15);
}

TEST(QpAnalytic, StatusesHaveTheirNamesAndInvalidInputIsMinus3) {
  EXPECT_STREQ(quadjoule::to_string(QpStatus::Optimal), "optimal");
  EXPECT_STREQ(quadjoule::to_string(QpStatus::IterationLimit), "iteration limit");
  EXPECT_STREQ(quadjoule::to_string(QpStatus::InvalidInput), "invalid input");
  EXPECT_EQ(static_cast<int>(QpStatus::InvalidInput), -3);
}

TEST(QpAnalytic, DegenerateVerticesAreSolvedToTheKktConditions) {
  // Every row passes through x0 (m up to 8n, some rows repeated or integer-valued so that many are parallel)
  // and f pulls the minimizer away: heavily degenerate vertices, where dependent rows are violated only by
  // rounding. The KKT conditions certify the optimum of a convex QP, so they are the check here.
  Rng rng(test_seed() + 5);
  DenseQpSolver solver(30, 240);
  for (int c = 0; c < 300; ++c) {
    const int n = uniform_int(rng, 1, 30);
    const int m = uniform_int(rng, 1, 8 * n);
    Qp qp;
    qp.H = random_spd(rng, n, std::pow(10.0, uniform(rng, 0.0, 6.0)), 1.0);
    qp.A = gaussian(rng, m, n);
    if (c % 3 == 1) qp.A = qp.A.array().round().matrix();
    if (c % 3 == 2)
      for (int i = 1; i < m; ++i) qp.A.row(i) = qp.A.row(uniform_int(rng, 0, std::min(i - 1, 2)));
    const VectorXd x0 = gaussian(rng, n, 1);
    qp.b = qp.A * x0;
    qp.f = -qp.H * (x0 + 10.0 * gaussian(rng, n, 1));
    const Ours ours = solve_ours(solver, qp);
    ASSERT_EQ(ours.info.status, QpStatus::Optimal) << "case " << c << " n=" << n << " m=" << m;
    EXPECT_LE(ours.info.kkt_residual, 1e-9 * qp.kkt_scale(ours.x, ours.lambda)) << "case " << c;
  }
}

// --- (b) against IPOPT ------------------------------------------------------------------------------------
TEST(QpVersusIpopt, RandomQpsHaveIpoptsOptimum) {
  compare_with_ipopt("random", random_case_count(), [](Rng& rng) { return random_qp(rng); });
}

TEST(QpVersusIpopt, MpcShapedQpsHaveIpoptsOptimum) {
  compare_with_ipopt("mpc", mpc_case_count(), [](Rng& rng) {
    const int horizon = uniform_int(rng, 4, 20);
    return mpc_qp(rng, horizon, uniform(rng, 0.2, 1.0), uniform_int(rng, 0, 1) == 1);
  });
}

// --- (c) warm start ---------------------------------------------------------------------------------------
TEST(QpWarmStart, FindsTheColdSolutionInNoMoreIterations) {
  // Sequences of problems whose data drift a little from one to the next, as in a receding horizon: the warm
  // solver must find the cold solver's solution, and over each sequence need no more active-set changes.
  // (Per problem that is not a theorem: when the active set changes, the remembered one can cost a drop or
  // two that a cold start does not make.)
  Rng rng(test_seed() + 11);
  QpSettings warm_settings;
  warm_settings.warm_start = true;
  DenseQpSolver cold(60, 300), warm(60, 300, warm_settings);
  long cold_total = 0, warm_total = 0;
  int warm_used = 0, warm_possible = 0, steps = 0, zero_iteration = 0;
  for (int sequence = 0; sequence < 20; ++sequence) {
    const bool mpc = sequence % 2 == 0;
    const Qp base = mpc ? mpc_qp(rng, uniform_int(rng, 4, 20), 0.5, sequence % 4 == 0) : random_qp(rng);
    warm.reset_warm_start();
    // Each problem moves f and b by 0.5 % of their size along fixed directions.
    const VectorXd df = 0.005 * base.f.cwiseAbs().maxCoeff() * gaussian(rng, base.n(), 1);
    // Random QPs keep a feasible point by moving b as A dx plus a nonnegative part; MPC rows keep du = 0.
    VectorXd db = VectorXd::Zero(base.m());
    if (base.m() > 0) {
      const double size = 0.005 * base.b.cwiseAbs().maxCoeff();
      db = size * (mpc ? VectorXd(gaussian(rng, base.m(), 1))
                       : VectorXd(base.A * gaussian(rng, base.n(), 1) + gaussian(rng, base.m(), 1).cwiseAbs()));
    }
    long sequence_cold = 0, sequence_warm = 0;
    int prev_active = 0;  // a warm start needs a non-empty previous active set
    for (int step = 0; step < 15; ++step, ++steps) {
      Qp qp = base;
      qp.f += step * df;
      if (qp.m() > 0) qp.b += step * db;
      if (mpc) qp.b = qp.b.cwiseMax(1e-3);
      const Ours c = solve_ours(cold, qp);
      const Ours w = solve_ours(warm, qp);
      ASSERT_EQ(c.info.status, QpStatus::Optimal);
      ASSERT_EQ(w.info.status, QpStatus::Optimal);
      EXPECT_LE(std::abs(c.info.objective - w.info.objective), 1e-10 * std::max(1.0, std::abs(c.info.objective)))
          << "sequence " << sequence << " step " << step;
      EXPECT_LE((c.x - w.x).cwiseAbs().maxCoeff(), 1e-7 * std::max(1.0, c.x.cwiseAbs().maxCoeff()))
          << "sequence " << sequence << " step " << step;
      EXPECT_LE(w.info.kkt_residual, 1e-9 * qp.kkt_scale(w.x, w.lambda));
      if (prev_active > 0) ++warm_possible;
      prev_active = w.info.active_constraints;
      sequence_cold += c.info.iterations;
      sequence_warm += w.info.iterations;
      warm_used += w.info.warm_started ? 1 : 0;
      zero_iteration += (w.info.warm_started && w.info.iterations == 0) ? 1 : 0;
    }
    EXPECT_LE(sequence_warm, sequence_cold) << "sequence " << sequence;
    cold_total += sequence_cold;
    warm_total += sequence_warm;
  }
  EXPECT_LT(warm_total, cold_total);
  // The remembered set is kept nearly always; it is given up only when pruning negative multipliers empties it.
  EXPECT_GE(warm_used, warm_possible * 9 / 10);
  std::printf("[ warm ] %d solves: %ld cold iterations, %ld warm; %d warm-started, %d of them with no change\n",
              steps, cold_total, warm_total, warm_used, zero_iteration);
}

TEST(QpWarmStart, AStaleActiveSetFallsBackToTheOptimum) {
  // The previous active set does not fit the new problem (its multipliers would be negative): the result is
  // still the optimum.
  QpSettings settings;
  settings.warm_start = true;
  DenseQpSolver solver(2, 4, settings);
  const MatrixXd H = MatrixXd::Identity(2, 2);
  const MatrixXd A = MatrixXd::Identity(2, 2);
  const VectorXd b = VectorXd::Zero(2);
  VectorXd x(2);
  ASSERT_EQ(solver.solve(H, (VectorXd(2) << -1, -1).finished(), A, b, x).status, QpStatus::Optimal);
  EXPECT_EQ(solver.active_count(), 2);
  const QpInfo info = solver.solve(H, (VectorXd(2) << 1, 1).finished(), A, b, x);  // optimum (-1, -1) inside
  ASSERT_EQ(info.status, QpStatus::Optimal);
  EXPECT_FALSE(info.warm_started);
  EXPECT_NEAR(x(0), -1.0, 1e-15);
  EXPECT_NEAR(x(1), -1.0, 1e-15);
  EXPECT_EQ(info.active_constraints, 0);
  // Fewer rows than the remembered indices: those out of range are ignored.
  const QpInfo fewer = solver.solve(H, (VectorXd(2) << -1, -1).finished(), A.topRows(1), b.head(1), x);
  ASSERT_EQ(fewer.status, QpStatus::Optimal);
  EXPECT_NEAR(x(0), 0.0, 1e-15);
  EXPECT_NEAR(x(1), 1.0, 1e-15);
}

// --- (d) no heap allocation inside solve -------------------------------------------------------------------
TEST(QpAllocation, TheCounterSeesEigenAndNewAllocations) {
  // The harness itself: a dynamic Eigen vector inside the counting window must be seen.
  long malloc_calls = 0;
  {
    AllocationCounter counter;
    VectorXd v = VectorXd::Constant(100, 1.0);
    g_escape = v.data();  // keeps the compiler from eliding the allocation
    malloc_calls = counter.malloc_calls();
  }
  if (QJ_COUNT_MALLOC) EXPECT_GE(malloc_calls, 1);
  long new_calls = 0;
  {
    AllocationCounter counter;
    auto* p = new std::string(100, 'x');
    g_escape = p;
    new_calls = counter.new_calls();
    delete p;
  }
  EXPECT_GE(new_calls, 1);
}

TEST(QpAllocation, SolveAllocatesNothing) {
  Rng rng(test_seed() + 13);
  QpSettings settings;
  settings.warm_start = true;
  DenseQpSolver solver(60, 300, settings);
  int solves = 0;
  for (int c = 0; c < 60; ++c) {
    Qp qp = c % 2 == 0 ? mpc_qp(rng, uniform_int(rng, 4, 20), uniform(rng, 0.2, 1.0), c % 4 == 0) : random_qp(rng);
    if (c % 10 == 9 && qp.m() >= 2) {  // the infeasible exit too
      qp.A.row(1) = -qp.A.row(0);
      qp.b(1) = -qp.b(0) - 1.0;
    }
    VectorXd x = VectorXd::Zero(qp.n());
    const Eigen::Ref<const MatrixXd> H = qp.H, A = qp.A;
    const Eigen::Ref<const VectorXd> f = qp.f, b = qp.b;
    for (int repeat = 0; repeat < 2; ++repeat) {  // cold then warm
      QpInfo info;
      long new_calls = 0, malloc_calls = 0;
      {
        AllocationCounter counter;
        info = solver.solve(H, f, A, b, x);
        new_calls = counter.new_calls();
        malloc_calls = counter.malloc_calls();
      }
      EXPECT_EQ(new_calls, 0) << "case " << c << " status " << quadjoule::to_string(info.status);
      EXPECT_EQ(malloc_calls, 0) << "case " << c << " status " << quadjoule::to_string(info.status);
      ++solves;
    }
  }
  // Invalid input takes its own early exits.
  MatrixXd H = MatrixXd::Identity(3, 3);
  H(1, 1) = -1.0;
  const VectorXd f = VectorXd::Zero(3);
  const MatrixXd A = MatrixXd::Zero(0, 3);
  const VectorXd b = VectorXd::Zero(0);
  VectorXd x(3);
  {
    AllocationCounter counter;
    const QpInfo info = solver.solve(H, f, A, b, x);
    EXPECT_EQ(info.status, QpStatus::InvalidInput);
    EXPECT_EQ(counter.new_calls() + counter.malloc_calls(), 0);
  }
  EXPECT_EQ(solves, 120);
}

// --- (e) invalid input -------------------------------------------------------------------------------------
TEST(QpInvalidInput, NonFiniteIndefiniteOrMissizedDataIsInvalidInputAndLeavesXUntouched) {
  Rng rng(test_seed() + 17);
  DenseQpSolver solver(10, 20);
  Qp good = random_qp(rng, 10);
  while (good.m() < 2 || good.m() > 20) good = random_qp(rng, 10);
  const int n = good.n();
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();

  const auto expect_invalid = [&](const Qp& qp, const char* what) {
    VectorXd x = VectorXd::Constant(qp.n(), 42.0);
    const QpInfo info = solver.solve(qp.H, qp.f, qp.A, qp.b, x);
    EXPECT_EQ(info.status, QpStatus::InvalidInput) << what;
    EXPECT_TRUE(std::isnan(info.objective)) << what;
    EXPECT_TRUE((x.array() == 42.0).all()) << what << ": x must be left untouched";
  };
  for (const double bad : {nan, inf, -inf}) {
    Qp qp = good;
    qp.H(n - 1, 0) = bad;
    expect_invalid(qp, "H");
    qp = good;
    qp.f(0) = bad;
    expect_invalid(qp, "f");
    qp = good;
    qp.A(1, n - 1) = bad;
    expect_invalid(qp, "A");
    qp = good;
    qp.b(1) = bad;
    expect_invalid(qp, "b");
  }
  {
    Qp qp = good;  // indefinite
    Eigen::SelfAdjointEigenSolver<MatrixXd> eig(qp.H);
    VectorXd values = eig.eigenvalues();
    values(0) = -1.0;
    qp.H = eig.eigenvectors() * values.asDiagonal() * eig.eigenvectors().transpose();
    qp.H = 0.5 * (qp.H + qp.H.transpose()).eval();
    expect_invalid(qp, "indefinite H");
    values(0) = 0.0;  // semidefinite
    qp.H = eig.eigenvectors() * values.asDiagonal() * eig.eigenvectors().transpose();
    qp.H = 0.5 * (qp.H + qp.H.transpose()).eval();
    expect_invalid(qp, "singular H");
    qp.H = MatrixXd::Identity(n, n);
    qp.H(n - 1, n - 1) = 0.0;  // exactly singular
    expect_invalid(qp, "zero pivot");
    qp.H = -MatrixXd::Identity(n, n);
    expect_invalid(qp, "negative definite H");
    qp.H = MatrixXd::Zero(n, n);
    expect_invalid(qp, "zero H");
  }
  if (n > 1) {
    Qp qp = good;
    qp.H(0, 1) += 1e-3 * qp.H.cwiseAbs().maxCoeff();
    expect_invalid(qp, "asymmetric H");
  }
  {
    Qp qp = random_qp(rng, 10);
    qp.H = MatrixXd::Identity(11, 11);  // n beyond capacity
    qp.f = VectorXd::Zero(11);
    qp.A = MatrixXd::Zero(1, 11);
    qp.b = VectorXd::Ones(1);
    expect_invalid(qp, "n > n_max");
    qp = good;
    qp.A = MatrixXd::Zero(21, n);  // m beyond capacity
    qp.b = VectorXd::Ones(21);
    expect_invalid(qp, "m > m_max");
    qp = good;
    qp.b = VectorXd::Ones(qp.m() + 1);
    expect_invalid(qp, "size of b");
    qp = good;
    qp.f = VectorXd::Ones(n + 1);
    expect_invalid(qp, "size of f");
    qp = good;
    qp.A = MatrixXd::Ones(qp.m(), n + 1);
    expect_invalid(qp, "columns of A");
    qp = good;
    qp.H = MatrixXd::Identity(n, n + 1);
    expect_invalid(qp, "non-square H");
  }
  {
    VectorXd x(0);
    EXPECT_EQ(solver.solve(MatrixXd(0, 0), VectorXd(0), MatrixXd(0, 0), VectorXd(0), x).status,
              QpStatus::InvalidInput);
    VectorXd x_wrong(n + 1);
    EXPECT_EQ(solver.solve(good.H, good.f, good.A, good.b, x_wrong).status, QpStatus::InvalidInput);
    DenseQpSolver empty(0, 0);
    VectorXd x1(1);
    EXPECT_EQ(empty.solve(MatrixXd::Identity(1, 1), VectorXd::Zero(1), MatrixXd(0, 1), VectorXd(0), x1).status,
              QpStatus::InvalidInput);
  }
  // After all that, a good problem still solves.
  VectorXd x(n);
  EXPECT_EQ(solver.solve(good.H, good.f, good.A, good.b, x).status, QpStatus::Optimal);
}
