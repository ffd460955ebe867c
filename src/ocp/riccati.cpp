// The generalized Riccati recursion of riccati.hpp (the math is stated there and in docs/solver.md).
#include "quadjoule/ocp/riccati.hpp"

#include <Eigen/Cholesky>
#include <Eigen/QR>

#include <algorithm>
#include <cmath>
#include <limits>

namespace quadjoule::ocp {

const char* to_string(RiccatiStatus s) {
  switch (s) {
    case RiccatiStatus::Ok: return "ok";
    case RiccatiStatus::Singular: return "singular";
    case RiccatiStatus::InvalidInput: return "invalid_input";
  }
  return "unknown";
}

int StagedQp::primal_size() const {
  int n = static_cast<int>(terminal.Q.rows());
  for (const Stage& s : stages) n += static_cast<int>(s.Q.rows() + s.R.rows());
  return n;
}

int StagedQp::constraint_count() const {
  int m = static_cast<int>(terminal.C.rows());
  for (const Stage& s : stages) m += static_cast<int>(s.A.rows() + s.C.rows());
  return m;
}

namespace {

using Eigen::MatrixXd;
using Eigen::VectorXd;

bool sizes_fit(const StagedQp& qp) {
  const int K = qp.horizon();
  for (int k = 0; k < K; ++k) {
    const Stage& s = qp.stages[k];
    const auto nx = s.Q.rows(), nu = s.R.rows();
    const auto nx1 = k + 1 < K ? qp.stages[k + 1].Q.rows() : qp.terminal.Q.rows();
    const auto m = s.C.rows();
    if (s.Q.cols() != nx || s.R.cols() != nu || s.S.rows() != nu || s.S.cols() != nx || s.q.size() != nx || s.r.size() != nu)
      return false;
    if (s.A.rows() != nx1 || s.A.cols() != nx || s.B.rows() != nx1 || s.B.cols() != nu || s.b.size() != nx1) return false;
    if (s.C.cols() != nx || s.D.rows() != m || s.D.cols() != nu || s.e.size() != m) return false;
  }
  const Terminal& t = qp.terminal;
  return t.Q.cols() == t.Q.rows() && t.q.size() == t.Q.rows() && t.C.cols() == t.Q.rows() && t.e.size() == t.C.rows();
}

/// The rows Gu u + Gx x = gamma split by a column-pivoted QR of Gu' (Gu' Pi = Qu R): u = U0 + U1 x + Z w
/// meets the r rows it can, with Z = Qu2 an orthonormal basis of Gu's null space (so the reduced Hessian
/// Z' H Z is as well conditioned as H); the other rows, T (gamma - Gx x) = 0 with T Gu = 0, are passed back
/// as (T Gx) x = T gamma. Multipliers: pi = Pi [sigma1; 0] + T' nu with R11 sigma1 = -Qu1' rho. The split
/// keeps the matrices; U0 and T gamma, which depend on gamma alone, come from `particular`.
struct ConstraintSplit {
  MatrixXd Qu1, R11, T, Z, U1, G_back;
  Eigen::VectorXi perm;  ///< row permutation Pi (row index of each pivot)
  int rank = 0;
};

ConstraintSplit split(const MatrixXd& Gu, const MatrixXd& Gx, double tolerance) {
  ConstraintSplit out;
  const auto rows = Gu.rows(), nu = Gu.cols(), nx = Gx.cols();
  if (rows == 0 || nu == 0) {  // no rows, or nothing to meet them with (Eigen's QR takes no empty matrix)
    out.Qu1 = MatrixXd::Zero(nu, 0);
    out.R11 = MatrixXd::Zero(0, 0);
    out.T = MatrixXd::Identity(rows, rows);
    out.perm = Eigen::VectorXi::LinSpaced(rows, 0, static_cast<int>(rows) - 1);
    out.Z = MatrixXd::Identity(nu, nu);
    out.U1 = MatrixXd::Zero(nu, nx);
    out.G_back = Gx;
    return out;
  }
  Eigen::ColPivHouseholderQR<MatrixXd> qr(Gu.transpose());
  qr.setThreshold(tolerance);
  const int r = static_cast<int>(qr.rank());
  out.rank = r;
  const MatrixXd Qu = qr.householderQ();
  out.Qu1 = Qu.leftCols(r);
  out.Z = Qu.rightCols(nu - r);
  const MatrixXd R = qr.matrixR();
  out.R11 = R.topLeftCorner(r, r).triangularView<Eigen::Upper>();
  const MatrixXd R12 = R.topRightCorner(r, rows - r);
  out.perm = qr.colsPermutation().indices();
  // Rows in pivot order: rows_pi = Pi' (gamma - Gx x). The first r fix a = Qu1' u: R11' a = rows_pi[0:r].
  MatrixXd Gx_pi(rows, nx);
  for (Eigen::Index i = 0; i < rows; ++i) Gx_pi.row(i) = Gx.row(out.perm(i));
  // (Eigen's triangular solves take no empty matrix: rank 0 leaves u free and passes every row back.)
  const auto R11t = out.R11.transpose().triangularView<Eigen::Lower>();
  const MatrixXd A1 = r > 0 && nx > 0 ? MatrixXd(R11t.solve(Gx_pi.topRows(r))) : MatrixXd::Zero(r, nx);  // a = a0 - A1 x
  out.U1 = r > 0 && nx > 0 ? MatrixXd(-out.Qu1 * A1) : MatrixXd::Zero(nu, nx);
  // The rest: R12' a = rows_pi[r:], i.e. T = [-R12' R11^-T, I] Pi'.
  const MatrixXd W = r > 0 && rows > r ? MatrixXd(R12.transpose() * R11t.solve(MatrixXd::Identity(r, r))) : MatrixXd::Zero(rows - r, r);  // R12' R11^-T
  MatrixXd T_pi(rows - r, rows);
  T_pi << -W, MatrixXd::Identity(rows - r, rows - r);
  out.T = MatrixXd::Zero(rows - r, rows);
  for (Eigen::Index i = 0; i < rows; ++i) out.T.col(out.perm(i)) = T_pi.col(i);
  out.G_back = out.T * Gx;
  return out;
}

/// U0 of a split for the right-hand side gamma: Qu1 a0 with R11' a0 = (Pi' gamma)[0:r].
VectorXd particular(const MatrixXd& Qu1, const MatrixXd& R11, const Eigen::VectorXi& perm, const VectorXd& gamma) {
  const auto r = R11.rows();
  if (r == 0) return VectorXd::Zero(Qu1.rows());
  VectorXd head(r);
  for (Eigen::Index i = 0; i < r; ++i) head(i) = gamma(perm(i));
  return Qu1 * R11.transpose().triangularView<Eigen::Lower>().solve(head);
}

/// LDL' of a symmetric block, its inertia added to `inertia`; false when a pivot is (relatively) zero.
bool factor_block(const MatrixXd& H, Eigen::LDLT<MatrixXd>& ldlt, Inertia& inertia, double tolerance) {
  if (H.rows() == 0) return true;
  ldlt.compute(H);
  if (ldlt.info() != Eigen::Success) return false;
  const VectorXd d = ldlt.vectorD();
  const double scale = std::max(d.cwiseAbs().maxCoeff(), H.cwiseAbs().maxCoeff());
  bool ok = true;
  for (Eigen::Index i = 0; i < d.size(); ++i) {
    if (!(std::abs(d(i)) > tolerance * scale)) {
      ++inertia.zero;
      ok = false;
    } else if (d(i) > 0.0) {
      ++inertia.positive;
    } else {
      ++inertia.negative;
    }
  }
  return ok;
}

/// The multipliers pi of the stacked rows, from Gu' pi = -rho and the passed-back rows' multipliers nu.
VectorXd row_multipliers(const MatrixXd& Qu1, const MatrixXd& R11, const MatrixXd& T, const Eigen::VectorXi& perm, const VectorXd& rho,
                         const VectorXd& nu) {
  const auto rows = T.cols();
  VectorXd pi = VectorXd::Zero(rows);
  const int r = static_cast<int>(R11.rows());
  if (r > 0) {
    const VectorXd sigma1 = -R11.triangularView<Eigen::Upper>().solve(Qu1.transpose() * rho);
    for (int i = 0; i < r; ++i) pi(perm(i)) = sigma1(i);
  }
  if (T.rows() > 0) pi.noalias() += T.transpose() * nu;
  return pi;
}

}  // namespace

RiccatiInfo RiccatiSolver::factor(const StagedQp& qp) {
  RiccatiInfo info;
  if (!sizes_fit(qp)) return info;
  info.constraints = qp.constraint_count();
  info.status = RiccatiStatus::Ok;
  const int K = qp.horizon();
  factors_.resize(K);

  // Backward: the cost-to-go's Hessian and the constraint-to-go's matrix from x_K to x_0.
  MatrixXd P = qp.terminal.Q, G = qp.terminal.C;
  for (int k = K - 1; k >= 0; --k) {
    const Stage& s = qp.stages[k];
    detail::StageFactors& f = factors_[k];
    f.P = P;
    f.G = G;
    const MatrixXd PA = P * s.A, PB = P * s.B;
    f.Huu = s.R + s.B.transpose() * PB;
    f.Hux = s.S + s.B.transpose() * PA;
    const MatrixXd Hxx = s.Q + s.A.transpose() * PA;
    const auto m = s.C.rows(), rho = G.rows(), nx = s.Q.rows(), nu = s.R.rows();
    MatrixXd Gu(m + rho, nu), Gx(m + rho, nx);
    Gu << s.D, G * s.B;
    Gx << s.C, G * s.A;
    const ConstraintSplit c = split(Gu, Gx, rank_tolerance_);
    f.Qu1 = c.Qu1;
    f.R11 = c.R11;
    f.T = c.T;
    f.Z = c.Z;
    f.perm = c.perm;
    f.rank = c.rank;
    f.stage_rows = static_cast<int>(m);
    const MatrixXd Hww = c.Z.transpose() * (f.Huu * c.Z);
    if (!factor_block(0.5 * (Hww + Hww.transpose()), f.Hww, info.reduced_hessian, pivot_tolerance_)) info.status = RiccatiStatus::Singular;
    f.L = c.U1;
    if (Hww.rows() > 0) f.L.noalias() -= c.Z * f.Hww.solve(c.Z.transpose() * (f.Hux + f.Huu * c.U1));
    const MatrixXd HuxT = f.Hux.transpose();
    const MatrixXd Pn = Hxx + HuxT * f.L + f.L.transpose() * f.Hux + f.L.transpose() * f.Huu * f.L;
    P = 0.5 * (Pn + Pn.transpose());
    G = c.G_back;
  }

  // x_0: the cost-to-go on the constraint-to-go's null space.
  const ConstraintSplit c0 = split(G, MatrixXd::Zero(G.rows(), 0), rank_tolerance_);
  if (c0.G_back.rows() > 0) info.status = RiccatiStatus::Singular;  // rows nothing can meet: rank deficient
  P0_ = P;
  Qu1_0_ = c0.Qu1;
  R11_0_ = c0.R11;
  T_0_ = c0.T;
  Z_0_ = c0.Z;
  perm_0_ = c0.perm;
  const MatrixXd H0 = c0.Z.transpose() * P * c0.Z;
  if (!factor_block(0.5 * (H0 + H0.transpose()), H0_, info.reduced_hessian, pivot_tolerance_)) info.status = RiccatiStatus::Singular;
  return info;
}

void RiccatiSolver::solve_vectors(const StagedQp& qp, const Vectors& v, StagedSolution& out) {
  const int K = qp.horizon();
  // Backward: the cost-to-go's gradient and the constraint-to-go's right-hand side.
  VectorXd p = v.qK, g = v.eK;
  for (int k = K - 1; k >= 0; --k) {
    const Stage& s = qp.stages[k];
    detail::StageFactors& f = factors_[k];
    f.p = p;
    f.g = g;
    const VectorXd Pb_p = f.P * v.b[k] + p;
    f.hu = v.r[k] + s.B.transpose() * Pb_p;
    const VectorXd hx = v.q[k] + s.A.transpose() * Pb_p;
    VectorXd gamma(s.C.rows() + f.G.rows());
    gamma << v.e[k], g - f.G * v.b[k];
    f.l = particular(f.Qu1, f.R11, f.perm, gamma);
    if (f.Z.cols() > 0) f.l.noalias() -= f.Z * f.Hww.solve(f.Z.transpose() * (f.hu + f.Huu * f.l));
    p = hx + f.Hux.transpose() * f.l + f.L.transpose() * (f.hu + f.Huu * f.l);
    g = f.T * gamma;
  }
  out.x.assign(K + 1, VectorXd());
  out.u.assign(K, VectorXd());
  out.lambda.assign(K, VectorXd());
  out.mu.assign(K + 1, VectorXd());
  VectorXd x0 = particular(Qu1_0_, R11_0_, perm_0_, g);
  if (Z_0_.cols() > 0) x0.noalias() -= Z_0_ * H0_.solve(Z_0_.transpose() * (p + P0_ * x0));
  out.x[0] = x0;
  // nu_0, the multiplier of G_0 x_0 = g_0: G_0' nu_0 = -(P x_0 + p) on the rows met.
  VectorXd nu = row_multipliers(Qu1_0_, R11_0_, T_0_, perm_0_, P0_ * x0 + p, VectorXd::Zero(T_0_.rows()));

  // Forward: inputs, states and multipliers.
  for (int k = 0; k < K; ++k) {
    const Stage& s = qp.stages[k];
    const detail::StageFactors& f = factors_[k];
    const VectorXd& x = out.x[k];
    out.u[k] = f.L * x + f.l;
    out.x[k + 1] = s.A * x + s.B * out.u[k] + v.b[k];
    const auto rows = f.T.cols();
    const VectorXd pi = row_multipliers(f.Qu1, f.R11, f.T, f.perm, f.Huu * out.u[k] + f.Hux * x + f.hu, nu);
    out.mu[k] = pi.head(f.stage_rows);
    nu = pi.tail(rows - f.stage_rows);
    out.lambda[k] = f.P * out.x[k + 1] + f.p;
    if (f.G.rows() > 0) out.lambda[k] += f.G.transpose() * nu;
  }
  out.mu[K] = nu;
}

namespace {
double max_abs(const std::vector<VectorXd>& vs) {
  double m = 0.0;
  for (const VectorXd& v : vs)
    if (v.size() > 0) m = std::max(m, v.cwiseAbs().maxCoeff());
  return m;
}
double max_abs(const StagedSolution& s) { return std::max({max_abs(s.x), max_abs(s.u), max_abs(s.lambda), max_abs(s.mu)}); }
/// out += sign * delta, part by part.
void add(StagedSolution& out, const StagedSolution& delta, double sign) {
  for (std::size_t i = 0; i < out.x.size(); ++i) out.x[i] += sign * delta.x[i];
  for (std::size_t i = 0; i < out.u.size(); ++i) out.u[i] += sign * delta.u[i];
  for (std::size_t i = 0; i < out.lambda.size(); ++i) out.lambda[i] += sign * delta.lambda[i];
  for (std::size_t i = 0; i < out.mu.size(); ++i) out.mu[i] += sign * delta.mu[i];
}
}  // namespace

RiccatiInfo RiccatiSolver::solve(const StagedQp& qp, StagedSolution& out, int refinement_steps) {
  factored_ = factor(qp);
  if (factored_.status == RiccatiStatus::InvalidInput) return factored_;
  return solve_factored(qp, out, refinement_steps);
}

RiccatiInfo RiccatiSolver::resolve(const StagedQp& qp, StagedSolution& out, int refinement_steps) {
  if (factored_.status == RiccatiStatus::InvalidInput || static_cast<int>(factors_.size()) != qp.horizon()) return factored_;
  return solve_factored(qp, out, refinement_steps);
}

RiccatiInfo RiccatiSolver::solve_factored(const StagedQp& qp, StagedSolution& out, int refinement_steps) {
  RiccatiInfo info = factored_;
  const int K = qp.horizon();
  Vectors v;
  for (const Stage& s : qp.stages) {
    v.q.push_back(s.q);
    v.r.push_back(s.r);
    v.b.push_back(s.b);
    v.e.push_back(s.e);
  }
  v.qK = qp.terminal.q;
  v.eK = qp.terminal.e;
  solve_vectors(qp, v, out);
  if (info.status != RiccatiStatus::Ok || refinement_steps <= 0) return info;
  // Iterative refinement: the same factors with the residual as the vectors give the correction.
  double previous = std::numeric_limits<double>::infinity();
  StagedSolution delta;
  for (int step = 0; step < refinement_steps; ++step) {
    const StagedSolution res = kkt_residual(qp, out);
    info.residual = max_abs(res);
    if (step > 0 && info.residual > 0.5 * previous) {  // no longer converging: keep the better of the last two
      if (info.residual > previous) {
        add(out, delta, -1.0);
        info.residual = previous;
      }
      break;
    }
    previous = info.residual;
    for (int k = 0; k < K; ++k) {
      v.q[k] = res.x[k];
      v.r[k] = res.u[k];
      v.b[k] = res.lambda[k];
      v.e[k] = -res.mu[k];
    }
    v.qK = res.x[K];
    v.eK = -res.mu[K];
    solve_vectors(qp, v, delta);
    add(out, delta, 1.0);
    ++info.refinement_steps;
  }
  return info;
}

StagedSolution kkt_residual(const StagedQp& qp, const StagedSolution& v) {
  const int K = qp.horizon();
  StagedSolution r;  // x: stationarity in x_k, u: in u_k, lambda: dynamics rows, mu: equality rows
  r.x.resize(K + 1);
  r.u.resize(K);
  r.lambda.resize(K);
  r.mu.resize(K + 1);
  for (int k = 0; k < K; ++k) {
    const Stage& s = qp.stages[k];
    r.x[k] = s.Q * v.x[k] + s.S.transpose() * v.u[k] + s.q + s.A.transpose() * v.lambda[k] + s.C.transpose() * v.mu[k];
    if (k > 0) r.x[k] -= v.lambda[k - 1];
    r.u[k] = s.R * v.u[k] + s.S * v.x[k] + s.r + s.B.transpose() * v.lambda[k] + s.D.transpose() * v.mu[k];
    r.lambda[k] = s.A * v.x[k] + s.B * v.u[k] + s.b - v.x[k + 1];
    r.mu[k] = s.C * v.x[k] + s.D * v.u[k] - s.e;
  }
  const Terminal& t = qp.terminal;
  r.x[K] = t.Q * v.x[K] + t.q + t.C.transpose() * v.mu[K];
  if (K > 0) r.x[K] -= v.lambda[K - 1];
  r.mu[K] = t.C * v.x[K] - t.e;
  return r;
}

// --- the dense reference ------------------------------------------------------------------------------

namespace {
/// Offsets of x_k and u_k among the primal unknowns [x_0 u_0 x_1 u_1 ... x_K].
std::vector<int> primal_offsets(const StagedQp& qp) {
  std::vector<int> off;
  int o = 0;
  for (const Stage& s : qp.stages) {
    off.push_back(o);
    o += static_cast<int>(s.Q.rows());
    off.push_back(o);
    o += static_cast<int>(s.R.rows());
  }
  off.push_back(o);
  return off;
}
}  // namespace

MatrixXd dense_kkt(const StagedQp& qp, VectorXd& rhs) {
  const int n = qp.primal_size(), m = qp.constraint_count(), K = qp.horizon();
  const std::vector<int> off = primal_offsets(qp);
  MatrixXd W = MatrixXd::Zero(n + m, n + m);
  rhs = VectorXd::Zero(n + m);
  int row = n;
  // Hessian and gradient.
  for (int k = 0; k < K; ++k) {
    const Stage& s = qp.stages[k];
    const int ix = off[2 * k], iu = off[2 * k + 1];
    W.block(ix, ix, s.Q.rows(), s.Q.cols()) = s.Q;
    W.block(iu, iu, s.R.rows(), s.R.cols()) = s.R;
    W.block(iu, ix, s.S.rows(), s.S.cols()) = s.S;
    W.block(ix, iu, s.S.cols(), s.S.rows()) = s.S.transpose();
    rhs.segment(ix, s.q.size()) = -s.q;
    rhs.segment(iu, s.r.size()) = -s.r;
  }
  const int iK = off[2 * K];
  W.block(iK, iK, qp.terminal.Q.rows(), qp.terminal.Q.cols()) = qp.terminal.Q;
  rhs.segment(iK, qp.terminal.q.size()) = -qp.terminal.q;
  // Dynamics rows: A x_k + B u_k - x_{k+1} = -b_k.
  for (int k = 0; k < K; ++k) {
    const Stage& s = qp.stages[k];
    const int nx1 = static_cast<int>(s.A.rows());
    const int ix1 = off[2 * k + 2];
    W.block(row, off[2 * k], nx1, s.A.cols()) = s.A;
    W.block(row, off[2 * k + 1], nx1, s.B.cols()) = s.B;
    W.block(row, ix1, nx1, nx1) = -MatrixXd::Identity(nx1, nx1);
    rhs.segment(row, nx1) = -s.b;
    row += nx1;
  }
  // Stage and terminal rows.
  for (int k = 0; k < K; ++k) {
    const Stage& s = qp.stages[k];
    const int mk = static_cast<int>(s.C.rows());
    W.block(row, off[2 * k], mk, s.C.cols()) = s.C;
    W.block(row, off[2 * k + 1], mk, s.D.cols()) = s.D;
    rhs.segment(row, mk) = s.e;
    row += mk;
  }
  W.block(row, iK, qp.terminal.C.rows(), qp.terminal.C.cols()) = qp.terminal.C;
  rhs.segment(row, qp.terminal.e.size()) = qp.terminal.e;
  // Symmetric: the constraint rows' transposes in the primal columns.
  W.topRightCorner(n, m) = W.bottomLeftCorner(m, n).transpose();
  return W;
}

VectorXd pack(const StagedQp& qp, const StagedSolution& s) {
  const int K = qp.horizon(), n = qp.primal_size(), m = qp.constraint_count();
  const std::vector<int> off = primal_offsets(qp);
  VectorXd v(n + m);
  for (int k = 0; k < K; ++k) {
    v.segment(off[2 * k], s.x[k].size()) = s.x[k];
    v.segment(off[2 * k + 1], s.u[k].size()) = s.u[k];
  }
  v.segment(off[2 * K], s.x[K].size()) = s.x[K];
  int row = n;
  for (int k = 0; k < K; ++k) {
    v.segment(row, s.lambda[k].size()) = s.lambda[k];
    row += static_cast<int>(s.lambda[k].size());
  }
  for (int k = 0; k <= K; ++k) {
    v.segment(row, s.mu[k].size()) = s.mu[k];
    row += static_cast<int>(s.mu[k].size());
  }
  return v;
}

StagedSolution unpack(const StagedQp& qp, const VectorXd& v) {
  const int K = qp.horizon(), n = qp.primal_size();
  const std::vector<int> off = primal_offsets(qp);
  StagedSolution s;
  for (int k = 0; k < K; ++k) {
    s.x.push_back(v.segment(off[2 * k], qp.stages[k].Q.rows()));
    s.u.push_back(v.segment(off[2 * k + 1], qp.stages[k].R.rows()));
  }
  s.x.push_back(v.segment(off[2 * K], qp.terminal.Q.rows()));
  int row = n;
  for (int k = 0; k < K; ++k) {
    s.lambda.push_back(v.segment(row, qp.stages[k].A.rows()));
    row += static_cast<int>(qp.stages[k].A.rows());
  }
  for (int k = 0; k < K; ++k) {
    s.mu.push_back(v.segment(row, qp.stages[k].C.rows()));
    row += static_cast<int>(qp.stages[k].C.rows());
  }
  s.mu.push_back(v.segment(row, qp.terminal.C.rows()));
  return s;
}

}  // namespace quadjoule::ocp
