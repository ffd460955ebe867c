// Goldfarb-Idnani dual active-set method for  min 1/2 x'Hx + f'x  s.t.  A x <= b,  H = H' > 0
// (D. Goldfarb, A. Idnani, "A numerically stable dual method for solving strictly convex quadratic
// programs", Mathematical Programming 27, 1983).
//
// Each row is written n_i'x >= c_i with n_i = -a_i, c_i = -b_i and slack s_i(x) = n_i'x - c_i = b_i - a_i x.
// The method keeps a dual feasible pair: an active set W of rows with linearly independent normals N_W and
// the x that minimizes the objective subject to N_W'x = c_W, whose multipliers u_W are >= 0
// (Hx + f = N_W u_W). It starts from W = {} and x = -H^-1 f. Each step picks the most violated row p
// (s_p < 0, the most negative s_p / |a_p|_1) and moves along
//     x(t) = x + t z,   u_W(t) = u_W - t r,   u_p(t) = t,
// which keeps Hx + f = N_W u_W + n_p u_p and N_W'x = c_W. With H = L L' the solver holds
//     J = L^-T Q  (so J J' = H^-1, Q orthogonal),   J' N_W = [R; 0],   R upper triangular (q x q),
// and with d = J' n_p = [d1 (q entries); d2 (n - q)] and J = [J1 J2]:
//     z = J2 d2   (step in the null space of N_W'),   r = R^-1 d1.
// The step length is t = min(t1, t2):
//     t1 = min over k with r_k > 0 of u_k / r_k  (a multiplier reaches zero: drop row k, recompute z, r),
//     t2 = -s_p(x) / z'n_p = -s_p(x) / |d2|^2    (row p becomes active: add it, pick the next row).
// If d2 = 0 (n_p depends on the active normals) there is no t2; with neither t1 nor t2 the rows p and W
// admit no common point and the problem is infeasible. Every step raises the dual objective (strictly, but
// for degenerate ties), so the active set does not cycle in practice; max_iterations guards the rest.
// Numerically "d2 = 0" means |d2| <= dependency_tol |d|. A dependent row violated by no more than rounding
// (dependent_row_tol) is set aside instead of pivoted on: the active rows fix its value, so only their
// rounding separates them, and taking that for infeasibility would be wrong at degenerate vertices. Rows
// set aside become candidates again as soon as x or W changes.
//
// Adding p reflects the last n - q columns of J (one Householder reflection, so d2 becomes -+|d2| e1) and
// appends [d1; -+|d2|] to R as a new column. Dropping row k deletes column k of R and restores the triangle with
// rotations of adjacent rows of R, applied alike to the columns of J. Each update costs O(n^2), the slacks
// O(m n); nothing is refactorized.
//
// Warm start: rebuild J, R from the previous active set, then solve the equality-constrained problem
//     w1 = R^-T c_W,   w2 = -(J'f)_2,   u_W = R^-1 (w1 + (J'f)_1),   x = J w,
// dropping the row with the most negative multiplier while any is negative; what is left is a dual
// feasible start for the same iteration. If nothing is left, the rotated J still has J J' = H^-1, which is
// all the cold start x = -J J' f needs.
// Refinement: with r1 = Hx + f - N_W u_W and r2 = N_W'x - c_W, the Newton correction of the KKT system
//     H dx - N_W du = -r1,   N_W' dx = -r2
// is w1 = -R^-T r2, w2 = -(J'r1)_2, du = R^-1 (w1 + (J'r1)_1), dx = J w, from the same factors.

#include "quadjoule/control/qp.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Jacobi>
#include <algorithm>
#include <cmath>
#include <limits>

namespace quadjoule {

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
/// Per-row state in is_active_.
constexpr char kInactive = 0, kActive = 1, kSetAside = 2;
/// Relative asymmetry of H beyond which it is rejected.
constexpr double kSymmetryTol = 1e-10;
/// H is rejected when a Cholesky pivot falls below kPivotTol n max_i H_ii: numerically singular, or a
/// condition number beyond about 1e12 / n, where the 1e-9 KKT accuracy could not be met anyway.
constexpr double kPivotTol = 1e-12;

/// Rotation with c a + s b = h, -s a + c b = 0.
struct Givens {
  double c, s, h;
};

Givens givens(double a, double b) {
  if (b == 0.0) return {1.0, 0.0, a};
  const double h = std::sqrt(a * a + b * b);
  return {a / h, b / h, h};
}

/// (M_i, M_j) <- (c M_i + s M_j, c M_j - s M_i) on the first `rows` entries of columns i and j.
void rotate_columns(Eigen::MatrixXd& M, int i, int j, int rows, const Givens& g) {
  M.topRows(rows).applyOnTheRight(i, j, Eigen::JacobiRotation<double>(g.c, -g.s));  // Eigen's sign convention
}

}  // namespace

const char* to_string(QpStatus status) {
  switch (status) {
    case QpStatus::Optimal: return "optimal";
    case QpStatus::Infeasible: return "infeasible";
    case QpStatus::IterationLimit: return "iteration limit";
    case QpStatus::InvalidInput: return "invalid input";
  }
  return "unknown";
}

DenseQpSolver::DenseQpSolver(int n_max, int m_max, const QpSettings& settings)
    : n_max_(std::max(n_max, 0)), m_max_(std::max(m_max, 0)), settings_(settings),
      J_(n_max_, n_max_), R_(n_max_, n_max_), x_(n_max_), u_(n_max_), normal_(n_max_), d_(n_max_),
      z_(n_max_), r_(n_max_), work_(n_max_), slack_(m_max_), row_abs_(m_max_), lambda_(m_max_),
      active_(n_max_), warm_(n_max_), is_active_(m_max_) {
  J_.setZero();
  R_.setZero();
  x_.setZero();
  u_.setZero();
  lambda_.setZero();
  active_.setZero();
  is_active_.setZero();
}

bool DenseQpSolver::factorize(const Eigen::Ref<const Eigen::MatrixXd>& H) {
  const int n = static_cast<int>(H.rows());
  double max_diag = 0.0;
  for (int j = 0; j < n; ++j) max_diag = std::max(max_diag, H(j, j));
  if (!(max_diag > 0.0)) return false;

  // H = L L' in place in R_'s storage (R_ is rebuilt from empty afterwards), then J = L^-T.
  Eigen::Ref<Eigen::MatrixXd> L = R_.topLeftCorner(n, n);
  L.triangularView<Eigen::Lower>() = H.triangularView<Eigen::Lower>();
  const Eigen::LLT<Eigen::Ref<Eigen::MatrixXd>> llt(L);
  if (llt.info() != Eigen::Success) return false;
  const double min_pivot = L.diagonal().minCoeff();
  if (!(min_pivot * min_pivot > kPivotTol * n * max_diag)) return false;
  // J = L^-T by one blocked triangular solve L' J = I (measured 2-3x faster at n = 30..60 than n
  // column-wise solves, though it does n^3/3 multiply-adds instead of n^3/6).
  auto J = J_.topLeftCorner(n, n);
  J.setIdentity();
  L.triangularView<Eigen::Lower>().transpose().solveInPlace(J);
  return true;
}

void DenseQpSolver::load_normal(const Eigen::Ref<const Eigen::MatrixXd>& A, int row, int n) {
  normal_.head(n) = -A.row(row).transpose();
  d_.head(n).noalias() = J_.topLeftCorner(n, n).transpose() * normal_.head(n);
}

bool DenseQpSolver::normal_independent(int n) const {
  const double tol = settings_.dependency_tol;
  return d_.segment(q_, n - q_).squaredNorm() > tol * tol * d_.head(n).squaredNorm();
}

void DenseQpSolver::add_constraint(int n) {
  // Householder reflection P = I - beta v v' of the last n - q columns of J with P d2 = alpha e1.
  const int q = q_, k = n - q;
  auto d2 = d_.segment(q, k);
  const double alpha = d2(0) > 0.0 ? -d2.norm() : d2.norm();
  auto v = d2;  // d2 is overwritten by v, then by alpha e1
  v(0) -= alpha;
  const double vv = v.squaredNorm();
  if (vv > 0.0) {
    auto J2 = J_.block(0, q, n, k);
    auto w = work_.head(n);
    w.noalias() = J2 * v;
    w *= 2.0 / vv;
    J2.noalias() -= w * v.transpose();
  }
  d2.setZero();
  d2(0) = alpha;
  R_.col(q).head(q + 1) = d_.head(q + 1);
  ++q_;
}

void DenseQpSolver::drop_constraint(int k, int n) {
  is_active_(active_(k)) = kInactive;
  for (int j = k; j + 1 < q_; ++j) {
    active_(j) = active_(j + 1);
    u_(j) = u_(j + 1);
    R_.col(j).head(j + 2) = R_.col(j + 1).head(j + 2);
  }
  --q_;
  // Columns k..q-1 now have one entry below the diagonal; rotate rows (j, j+1) to remove it.
  for (int j = k; j < q_; ++j) {
    const Givens g = givens(R_(j, j), R_(j + 1, j));
    R_(j, j) = g.h;
    R_(j + 1, j) = 0.0;
    for (int c = j + 1; c < q_; ++c) {
      const double a = R_(j, c), b = R_(j + 1, c);
      R_(j, c) = g.c * a + g.s * b;
      R_(j + 1, c) = g.c * b - g.s * a;
    }
    rotate_columns(J_, j, j + 1, n, g);
    const double a = d_(j), b = d_(j + 1);  // keeps d = J'n_p for the row being added
    d_(j) = g.c * a + g.s * b;
    d_(j + 1) = g.c * b - g.s * a;
  }
}

bool DenseQpSolver::warm_start_point(const Eigen::Ref<const Eigen::VectorXd>& f,
                                     const Eigen::Ref<const Eigen::MatrixXd>& A,
                                     const Eigen::Ref<const Eigen::VectorXd>& b, int n, int m) {
  for (int i = 0; i < warm_q_ && q_ < n; ++i) {
    const int row = warm_(i);
    if (row < 0 || row >= m || is_active_(row)) continue;
    load_normal(A, row, n);
    if (!normal_independent(n)) continue;  // dependent on the rows already in: skip it
    add_constraint(n);
    active_(q_ - 1) = row;
    is_active_(row) = kActive;
  }
  auto J = J_.topLeftCorner(n, n);
  while (q_ > 0) {
    const int q = q_;
    auto Rq = R_.topLeftCorner(q, q).triangularView<Eigen::Upper>();
    work_.head(n).noalias() = J.transpose() * f;
    for (int j = 0; j < q; ++j) r_(j) = -b(active_(j));
    Rq.transpose().solveInPlace(r_.head(q));  // w1
    u_.head(q) = r_.head(q) + work_.head(q);
    Rq.solveInPlace(u_.head(q));
    int worst = -1;
    double most_negative = 0.0;
    for (int j = 0; j < q; ++j)
      if (u_(j) < most_negative) {
        most_negative = u_(j);
        worst = j;
      }
    if (worst < 0) {
      work_.head(q) = r_.head(q);
      work_.segment(q, n - q) = -work_.segment(q, n - q);
      x_.head(n).noalias() = J * work_.head(n);
      return true;
    }
    drop_constraint(worst, n);
  }
  return false;
}

void DenseQpSolver::refine(const Eigen::Ref<const Eigen::MatrixXd>& H, const Eigen::Ref<const Eigen::VectorXd>& f,
                           const Eigen::Ref<const Eigen::MatrixXd>& A, const Eigen::Ref<const Eigen::VectorXd>& b,
                           int n) {
  const int q = q_;
  auto J = J_.topLeftCorner(n, n);
  auto Rq = R_.topLeftCorner(q, q).triangularView<Eigen::Upper>();
  // r1 = Hx + f + A_W' u, its image g = J' r1 in d_.
  work_.head(n).noalias() = H * x_.head(n);
  work_.head(n) += f;
  for (int j = 0; j < q; ++j) work_.head(n) += u_(j) * A.row(active_(j)).transpose();
  d_.head(n).noalias() = J.transpose() * work_.head(n);
  if (q > 0) {
    // w1 = -R^-T r2 with r2_j = b_j - a_j x, then du = R^-1 (w1 + g1).
    for (int j = 0; j < q; ++j) r_(j) = A.row(active_(j)).dot(x_.head(n)) - b(active_(j));
    Rq.transpose().solveInPlace(r_.head(q));
    z_.head(q) = r_.head(q) + d_.head(q);
    Rq.solveInPlace(z_.head(q));
    u_.head(q) += z_.head(q);
  }
  work_.head(q) = r_.head(q);
  work_.segment(q, n - q) = -d_.segment(q, n - q);
  x_.head(n).noalias() += J * work_.head(n);
}

void DenseQpSolver::finish(QpInfo& info, const Eigen::Ref<const Eigen::MatrixXd>& H,
                           const Eigen::Ref<const Eigen::VectorXd>& f, const Eigen::Ref<const Eigen::MatrixXd>& A,
                           const Eigen::Ref<const Eigen::VectorXd>& b, int n, int m, Eigen::Ref<Eigen::VectorXd> x) {
  lambda_.head(m).setZero();
  for (int j = 0; j < q_; ++j) lambda_(active_(j)) = u_(j);
  const auto xn = x_.head(n);
  work_.head(n).noalias() = H * xn;
  info.objective = 0.5 * xn.dot(work_.head(n)) + f.dot(xn);
  work_.head(n) += f;
  for (int j = 0; j < q_; ++j) work_.head(n) += u_(j) * A.row(active_(j)).transpose();
  double residual = work_.head(n).cwiseAbs().maxCoeff();
  if (m > 0) {
    slack_.head(m) = b;
    slack_.head(m).noalias() -= A * xn;
  }
  for (int i = 0; i < m; ++i) {
    residual = std::max(residual, -slack_(i));
    residual = std::max(residual, std::abs(lambda_(i) * slack_(i)));
    residual = std::max(residual, -lambda_(i));
  }
  info.kkt_residual = residual;
  info.active_constraints = q_;
  x = xn;
}

bool DenseQpSolver::accepts(const Eigen::Ref<const Eigen::MatrixXd>& H, const Eigen::Ref<const Eigen::VectorXd>& f,
                            const Eigen::Ref<const Eigen::MatrixXd>& A, const Eigen::Ref<const Eigen::VectorXd>& b,
                            const Eigen::Ref<const Eigen::VectorXd>& x) const {
  const int n = static_cast<int>(H.rows());
  const int m = static_cast<int>(A.rows());
  const bool sizes_ok = n >= 1 && n <= n_max_ && H.cols() == n && f.size() == n && x.size() == n && m <= m_max_ &&
                        (A.cols() == n || m == 0) && b.size() == m;
  if (!sizes_ok) return false;
  // 0 v is NaN exactly when v is not finite, so one vectorized sum per argument checks them all.
  const double poison = (H.array() * 0.0).sum() + (f.array() * 0.0).sum() + (A.array() * 0.0).sum() +
                        (b.array() * 0.0).sum();
  if (!std::isfinite(poison)) return false;
  const double h_scale = H.cwiseAbs().maxCoeff();
  for (int j = 0; j < n; ++j)
    for (int i = j + 1; i < n; ++i)
      if (std::abs(H(i, j) - H(j, i)) > kSymmetryTol * h_scale) return false;
  return true;
}

int DenseQpSolver::most_violated(const Eigen::Ref<const Eigen::MatrixXd>& A, const Eigen::Ref<const Eigen::VectorXd>& b, int n,
                                 int m) {
  slack_.head(m) = b;
  slack_.head(m).noalias() -= A * x_.head(n);
  const double x_max = x_.head(n).cwiseAbs().maxCoeff();
  int p = -1;
  double worst = 0.0;
  for (int i = 0; i < m; ++i) {
    if (is_active_(i)) continue;
    const double s = slack_(i);
    if (s >= -settings_.primal_tol * (1.0 + std::abs(b(i)) + row_abs_(i) * x_max)) continue;
    const double scaled = s / (row_abs_(i) > 0.0 ? row_abs_(i) : 1.0);
    if (scaled < worst) {
      worst = scaled;
      p = i;
    }
  }
  return p;
}

QpStatus DenseQpSolver::make_active(int p, const Eigen::Ref<const Eigen::VectorXd>& b, int n, int max_iterations, int& iterations) {
  auto J = J_.topLeftCorner(n, n);
  double u_p = 0.0;
  for (;;) {
    if (iterations >= max_iterations) return QpStatus::IterationLimit;
    ++iterations;
    const int q = q_;
    const bool independent = normal_independent(n);
    if (q > 0) {
      r_.head(q) = d_.head(q);
      R_.topLeftCorner(q, q).triangularView<Eigen::Upper>().solveInPlace(r_.head(q));
    }
    // The step that drops an active row (its multiplier reaches zero), and the full step onto row p.
    int drop = -1;
    double t1 = kInf;
    for (int j = 0; j < q; ++j)
      if (r_(j) > 0.0 && u_(j) / r_(j) < t1) {
        t1 = u_(j) / r_(j);
        drop = j;
      }
    double t2 = kInf;
    if (independent) {
      z_.head(n).noalias() = J.middleCols(q, n - q) * d_.segment(q, n - q);
      const double s_p = b(p) + normal_.head(n).dot(x_.head(n));
      t2 = std::max(-s_p / d_.segment(q, n - q).squaredNorm(), 0.0);
    }
    const double t = std::min(t1, t2);
    if (t == kInf) return QpStatus::Infeasible;
    if (independent) x_.head(n) += t * z_.head(n);
    u_.head(q) -= t * r_.head(q);
    u_p += t;
    if (t2 <= t1) {
      add_constraint(n);
      active_(q) = p;
      u_(q) = u_p;
      is_active_(p) = kActive;
      return QpStatus::Optimal;
    }
    drop_constraint(drop, n);
  }
}

QpInfo DenseQpSolver::solve(const Eigen::Ref<const Eigen::MatrixXd>& H, const Eigen::Ref<const Eigen::VectorXd>& f,
                            const Eigen::Ref<const Eigen::MatrixXd>& A, const Eigen::Ref<const Eigen::VectorXd>& b,
                            Eigen::Ref<Eigen::VectorXd> x) {
  QpInfo info;
  info.objective = kNaN;
  info.kkt_residual = kNaN;
  if (!accepts(H, f, A, b, x)) return info;
  const int n = static_cast<int>(H.rows());
  const int m = static_cast<int>(A.rows());
  if (!factorize(H)) return info;
  q_ = 0;

  is_active_.head(m).setZero();
  row_abs_.head(m).setZero();
  for (int j = 0; j < n; ++j) row_abs_.head(m) += A.col(j).cwiseAbs();
  auto J = J_.topLeftCorner(n, n);
  if (settings_.warm_start && warm_q_ > 0 && warm_n_ == n) info.warm_started = warm_start_point(f, A, b, n, m);
  if (!info.warm_started) {  // the unconstrained minimum, x = -H^-1 f = -J J' f
    q_ = 0;
    is_active_.head(m).setZero();
    work_.head(n).noalias() = J.transpose() * f;
    x_.head(n).noalias() = J * work_.head(n);
    x_.head(n) = -x_.head(n);
  }

  const int max_iterations = settings_.max_iterations > 0 ? settings_.max_iterations : 10 * (n + m);
  QpStatus status = QpStatus::Optimal;
  int iterations = 0;
  int set_aside = 0;  // rows marked kSetAside
  while (m > 0) {
    // Step 1: the most violated row, or optimality.
    const int p = most_violated(A, b, n, m);
    if (p < 0) break;
    load_normal(A, p, n);
    const double x_max = x_.head(n).cwiseAbs().maxCoeff();
    if (!normal_independent(n) &&
        slack_(p) >= -settings_.dependent_row_tol * (1.0 + std::abs(b(p)) + row_abs_(p) * x_max)) {
      // The normal depends on the active ones, so the active rows fix this row's value and no exchange can
      // satisfy it better than their rounding: set it aside until x or the active set changes.
      is_active_(p) = kSetAside;
      ++set_aside;
      continue;
    }
    if (set_aside > 0) {  // x and the active set are about to change: every row is a candidate again
      for (int i = 0; i < m; ++i)
        if (is_active_(i) == kSetAside) is_active_(i) = kInactive;
      set_aside = 0;
    }
    // Step 2: move towards row p, dropping rows whose multiplier reaches zero, until p is active.
    status = make_active(p, b, n, max_iterations, iterations);
    if (status != QpStatus::Optimal) break;
  }

  if (status == QpStatus::Optimal)
    for (int k = 0; k < settings_.refinement_steps; ++k) refine(H, f, A, b, n);
  info.status = status;
  info.iterations = iterations;
  finish(info, H, f, A, b, n, m, x);
  if (status == QpStatus::Optimal) {
    warm_.head(q_) = active_.head(q_);
    warm_q_ = q_;
    warm_n_ = n;
  }
  return info;
}

}  // namespace quadjoule
