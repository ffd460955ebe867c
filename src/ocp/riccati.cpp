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
/// as G_back x = T gamma with G_back = T Gx. Multipliers: pi = Pi [sigma1; 0] + T' nu with R11 sigma1 =
/// -Qu1' rho. The split keeps the matrices (U1 in `U1`, unless `none`); U0 and T gamma, which depend on gamma alone,
/// come from `particular`. No rows at all (most stages): `none`, and nothing else is stored.
void split(const MatrixXd& Gu, const MatrixXd& Gx, double tolerance, detail::RowSplit& out, MatrixXd& U1, MatrixXd& G_back) {
  const auto rows = Gu.rows(), nu = Gu.cols(), nx = Gx.cols();
  out.none = rows == 0;
  out.rank = 0;
  if (rows == 0) {  // U1 = 0 is not written: the caller does not read it
    G_back.resize(0, nx);
    return;
  }
  if (nu == 0) {  // nothing to meet the rows with (Eigen's QR takes no empty matrix)
    out.Qu1 = MatrixXd::Zero(nu, 0);
    out.R11 = MatrixXd::Zero(0, 0);
    out.T = MatrixXd::Identity(rows, rows);
    out.perm = Eigen::VectorXi::LinSpaced(rows, 0, static_cast<int>(rows) - 1);
    out.Z = MatrixXd::Identity(nu, nu);
    U1.setZero(nu, nx);
    G_back = Gx;
    return;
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
  U1 = r > 0 && nx > 0 ? MatrixXd(-out.Qu1 * A1) : MatrixXd::Zero(nu, nx);
  // The rest: R12' a = rows_pi[r:], i.e. T = [-R12' R11^-T, I] Pi'.
  const MatrixXd W = r > 0 && rows > r ? MatrixXd(R12.transpose() * R11t.solve(MatrixXd::Identity(r, r))) : MatrixXd::Zero(rows - r, r);  // R12' R11^-T
  MatrixXd T_pi(rows - r, rows);
  T_pi << -W, MatrixXd::Identity(rows - r, rows - r);
  out.T = MatrixXd::Zero(rows - r, rows);
  for (Eigen::Index i = 0; i < rows; ++i) out.T.col(out.perm(i)) = T_pi.col(i);
  G_back = out.T * Gx;
}

/// U0 of a split for the right-hand side gamma into `u0` (size nu): Qu1 a0 with R11' a0 = (Pi' gamma)[0:r].
void particular(const detail::RowSplit& sp, Eigen::Index nu, const VectorXd& gamma, VectorXd& u0) {
  const auto r = sp.rank;
  if (r == 0) {
    u0.setZero(nu);
    return;
  }
  VectorXd head(r);
  for (Eigen::Index i = 0; i < r; ++i) head(i) = gamma(sp.perm(i));
  u0.noalias() = sp.Qu1 * sp.R11.transpose().triangularView<Eigen::Lower>().solve(head);
}

/// LDL' of a symmetric block, its inertia added to `inertia`; false when a pivot is (relatively) zero.
bool factor_block(const MatrixXd& H, Eigen::LDLT<MatrixXd>& ldlt, Inertia& inertia, double tolerance) {
  if (H.rows() == 0) return true;
  ldlt.compute(H);
  if (ldlt.info() != Eigen::Success) return false;
  const auto d = ldlt.vectorD();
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

/// The multipliers pi of the stacked rows into `pi`, from Gu' pi = -rho and the passed-back rows'
/// multipliers nu.
void row_multipliers(const detail::RowSplit& sp, const VectorXd& rho, const VectorXd& nu, VectorXd& pi) {
  if (sp.none) {
    pi.resize(0);
    return;
  }
  const auto rows = sp.T.cols();
  pi.setZero(rows);
  const int r = sp.rank;
  if (r > 0) {
    const VectorXd sigma1 = -sp.R11.triangularView<Eigen::Upper>().solve(sp.Qu1.transpose() * rho);
    for (int i = 0; i < r; ++i) pi(sp.perm(i)) = sigma1(i);
  }
  if (sp.T.rows() > 0) pi.noalias() += sp.T.transpose() * nu;
}

}  // namespace

RiccatiInfo RiccatiSolver::factor(const StagedQp& qp) {
  RiccatiInfo info;
  if (!sizes_fit(qp)) return info;
  info.constraints = qp.constraint_count();
  info.status = RiccatiStatus::Ok;
  const int K = qp.horizon();
  factors_.resize(K);
  Scratch& w = ws_;
  MatrixXd U1;

  // Backward: the cost-to-go's Hessian and the constraint-to-go's matrix from x_K to x_0.
  w.P = qp.terminal.Q;
  w.G = qp.terminal.C;
  for (int k = K - 1; k >= 0; --k) {
    const Stage& s = qp.stages[k];
    detail::StageFactors& f = factors_[k];
    f.P = w.P;
    f.G = w.G;
    w.PA.noalias() = w.P * s.A;
    w.PB.noalias() = w.P * s.B;
    f.Huu = s.R;
    f.Huu.noalias() += s.B.transpose() * w.PB;
    f.Hux = s.S;
    f.Hux.noalias() += s.B.transpose() * w.PA;
    w.Hxx = s.Q;
    w.Hxx.noalias() += s.A.transpose() * w.PA;
    const auto m = s.C.rows(), rho = w.G.rows(), nx = s.Q.rows(), nu = s.R.rows();
    w.Gu.resize(m + rho, nu);
    w.Gx.resize(m + rho, nx);
    if (m + rho > 0) {
      w.Gu << s.D, w.G * s.B;
      w.Gx << s.C, w.G * s.A;
    }
    split(w.Gu, w.Gx, rank_tolerance_, f.split, U1, w.G_back);
    f.stage_rows = static_cast<int>(m);
    const detail::RowSplit& c = f.split;
    if (c.none) {  // Z = I: the reduced Hessian is Huu itself, and L = -Huu^-1 Hux
      w.Hww = 0.5 * (f.Huu + f.Huu.transpose());
      if (!factor_block(w.Hww, f.Hww, info.reduced_hessian, pivot_tolerance_)) info.status = RiccatiStatus::Singular;
      if (nu > 0) {
        f.L = f.Hww.solve(f.Hux);
        f.L *= -1.0;
      } else {
        f.L.resize(0, nx);
      }
    } else {
      const MatrixXd Hww = c.Z.transpose() * (f.Huu * c.Z);
      w.Hww = 0.5 * (Hww + Hww.transpose());
      if (!factor_block(w.Hww, f.Hww, info.reduced_hessian, pivot_tolerance_)) info.status = RiccatiStatus::Singular;
      f.L = U1;
      if (Hww.rows() > 0) f.L.noalias() -= c.Z * f.Hww.solve(c.Z.transpose() * (f.Hux + f.Huu * U1));
    }
    // P_k = Hxx + Hux' L + L' Hux + L' Huu L. Without rows L = -Huu^-1 Hux makes the last two cancel
    // (L' (Hux + Huu L) = 0), so P_k = Hxx + Hux' L: three of the four products saved on most stages.
    w.Pn = w.Hxx;
    w.Pn.noalias() += f.Hux.transpose() * f.L;
    if (!c.none) {
      w.Pn.noalias() += f.L.transpose() * f.Hux;
      w.HL.noalias() = f.L.transpose() * f.Huu;
      w.Pn.noalias() += w.HL * f.L;
    }
    w.P = 0.5 * (w.Pn + w.Pn.transpose());
    w.G.swap(w.G_back);
  }

  // x_0: the cost-to-go on the constraint-to-go's null space.
  split(w.G, MatrixXd::Zero(w.G.rows(), 0), rank_tolerance_, split0_, U1, w.G_back);
  if (w.G_back.rows() > 0) info.status = RiccatiStatus::Singular;  // rows nothing can meet: rank deficient
  P0_ = w.P;
  if (split0_.none) {
    w.Hww = 0.5 * (w.P + w.P.transpose());
  } else {
    const MatrixXd H0 = split0_.Z.transpose() * w.P * split0_.Z;
    w.Hww = 0.5 * (H0 + H0.transpose());
  }
  if (!factor_block(w.Hww, H0_, info.reduced_hessian, pivot_tolerance_)) info.status = RiccatiStatus::Singular;
  return info;
}

namespace {
/// u's component in the null space of a split's rows: u -= Z Hww^-1 Z' (h + H u) (Z = I when no rows).
void reduce(const detail::RowSplit& sp, const Eigen::LDLT<MatrixXd>& Hww, const MatrixXd& H, const VectorXd& h, VectorXd& u, VectorXd& t) {
  if ((sp.none ? u.size() : sp.Z.cols()) == 0) return;  // (an unused LDLT may keep an old size)
  t = h;
  t.noalias() += H * u;
  if (sp.none) {
    u -= Hww.solve(t);
  } else {
    u.noalias() -= sp.Z * Hww.solve(sp.Z.transpose() * t);
  }
}
}  // namespace

void RiccatiSolver::solve_vectors(const StagedQp& qp, const Vectors& v, StagedSolution& out) {
  const int K = qp.horizon();
  Scratch& w = ws_;
  // Backward: the cost-to-go's gradient and the constraint-to-go's right-hand side.
  VectorXd p = v.qK, g = v.eK;
  for (int k = K - 1; k >= 0; --k) {
    const Stage& s = qp.stages[k];
    detail::StageFactors& f = factors_[k];
    f.p = p;
    f.g = g;
    w.Pb_p = p;
    w.Pb_p.noalias() += f.P * v.b[k];
    f.hu = v.r[k];
    f.hu.noalias() += s.B.transpose() * w.Pb_p;
    w.hx = v.q[k];
    w.hx.noalias() += s.A.transpose() * w.Pb_p;
    if (f.split.none) {
      f.l.setZero(s.R.rows());
      g.resize(0);
    } else {
      w.gamma.resize(s.C.rows() + f.G.rows());
      w.gamma << v.e[k], g - f.G * v.b[k];
      particular(f.split, s.R.rows(), w.gamma, f.l);
      g.noalias() = f.split.T * w.gamma;
    }
    reduce(f.split, f.Hww, f.Huu, f.hu, f.l, w.t);
    // p_k = hx + Hux' l + L' (hu + Huu l)
    w.t = f.hu;
    w.t.noalias() += f.Huu * f.l;
    p = w.hx;
    p.noalias() += f.Hux.transpose() * f.l;
    p.noalias() += f.L.transpose() * w.t;
  }
  out.x.resize(K + 1);
  out.u.resize(K);
  out.lambda.resize(K);
  out.mu.resize(K + 1);
  VectorXd& x0 = out.x[0];
  particular(split0_, P0_.rows(), g, x0);
  reduce(split0_, H0_, P0_, p, x0, w.t);
  // nu_0, the multiplier of G_0 x_0 = g_0: G_0' nu_0 = -(P x_0 + p) on the rows met.
  w.t = p;
  w.t.noalias() += P0_ * x0;
  w.nu.setZero(split0_.none ? 0 : split0_.T.rows());
  row_multipliers(split0_, w.t, w.nu, w.pi);
  w.nu = w.pi;

  // Forward: inputs, states and multipliers.
  for (int k = 0; k < K; ++k) {
    const Stage& s = qp.stages[k];
    const detail::StageFactors& f = factors_[k];
    const VectorXd& x = out.x[k];
    VectorXd& u = out.u[k];
    u = f.l;
    u.noalias() += f.L * x;
    VectorXd& x1 = out.x[k + 1];
    x1 = v.b[k];
    x1.noalias() += s.A * x;
    x1.noalias() += s.B * u;
    w.t = f.hu;
    w.t.noalias() += f.Huu * u;
    w.t.noalias() += f.Hux * x;
    row_multipliers(f.split, w.t, w.nu, w.pi);
    out.mu[k] = w.pi.head(f.stage_rows);
    w.nu = w.pi.tail(w.pi.size() - f.stage_rows);
    out.lambda[k] = f.p;
    out.lambda[k].noalias() += f.P * x1;
    if (f.G.rows() > 0) out.lambda[k].noalias() += f.G.transpose() * w.nu;
  }
  out.mu[K] = w.nu;
}

namespace {
double max_abs(const VectorXd& v) { return v.size() > 0 ? v.cwiseAbs().maxCoeff() : 0.0; }
double max_abs(const std::vector<VectorXd>& vs) {
  double m = 0.0;
  for (const VectorXd& v : vs) m = std::max(m, max_abs(v));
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

RiccatiInfo RiccatiSolver::solve(const StagedQp& qp, StagedSolution& out, int refinement_steps, double residual_ratio) {
  factored_ = factor(qp);
  if (factored_.status == RiccatiStatus::InvalidInput) return factored_;
  return solve_factored(qp, out, refinement_steps, residual_ratio);
}

RiccatiInfo RiccatiSolver::factorize(const StagedQp& qp) {
  factored_ = factor(qp);
  return factored_;
}

RiccatiInfo RiccatiSolver::resolve(const StagedQp& qp, StagedSolution& out, int refinement_steps, double residual_ratio) {
  if (factored_.status == RiccatiStatus::InvalidInput || static_cast<int>(factors_.size()) != qp.horizon()) return factored_;
  return solve_factored(qp, out, refinement_steps, residual_ratio);
}

RiccatiInfo RiccatiSolver::solve_factored(const StagedQp& qp, StagedSolution& out, int refinement_steps, double residual_ratio) {
  RiccatiInfo info = factored_;
  const int K = qp.horizon();
  Vectors& v = ws_.v;
  v.q.resize(K);
  v.r.resize(K);
  v.b.resize(K);
  v.e.resize(K);
  for (int k = 0; k < K; ++k) {
    const Stage& s = qp.stages[k];
    v.q[k] = s.q;
    v.r[k] = s.r;
    v.b[k] = s.b;
    v.e[k] = s.e;
  }
  v.qK = qp.terminal.q;
  v.eK = qp.terminal.e;
  solve_vectors(qp, v, out);
  if (info.status != RiccatiStatus::Ok || refinement_steps <= 0) return info;
  // Iterative refinement: the same factors with the residual as the vectors give the correction.
  double previous = std::numeric_limits<double>::infinity();
  StagedSolution& res = ws_.residual;
  StagedSolution& delta = ws_.delta;
  // The right-hand side's size for the ratio test (IPOPT's residual_ratio: |r| / (|x| + |rhs|)).
  const double rhs =
      residual_ratio > 0.0 ? std::max({max_abs(v.q), max_abs(v.r), max_abs(v.b), max_abs(v.e), max_abs(v.qK), max_abs(v.eK)}) : 0.0;
  for (int step = 0; step < refinement_steps; ++step) {
    kkt_residual(qp, out, res);
    info.residual = max_abs(res);
    if (step > 0 && info.residual <= residual_ratio * (rhs + max_abs(out))) break;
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
  StagedSolution r;
  kkt_residual(qp, v, r);
  return r;
}

void kkt_residual(const StagedQp& qp, const StagedSolution& v, StagedSolution& r) {
  const int K = qp.horizon();
  // x: stationarity in x_k, u: in u_k, lambda: dynamics rows, mu: equality rows
  r.x.resize(K + 1);
  r.u.resize(K);
  r.lambda.resize(K);
  r.mu.resize(K + 1);
  for (int k = 0; k < K; ++k) {
    const Stage& s = qp.stages[k];
    VectorXd& rx = r.x[k];
    rx = s.q;
    rx.noalias() += s.Q * v.x[k];
    rx.noalias() += s.S.transpose() * v.u[k];
    rx.noalias() += s.A.transpose() * v.lambda[k];
    if (s.C.rows() > 0) rx.noalias() += s.C.transpose() * v.mu[k];
    if (k > 0) rx -= v.lambda[k - 1];
    VectorXd& ru = r.u[k];
    ru = s.r;
    ru.noalias() += s.R * v.u[k];
    ru.noalias() += s.S * v.x[k];
    ru.noalias() += s.B.transpose() * v.lambda[k];
    if (s.D.rows() > 0) ru.noalias() += s.D.transpose() * v.mu[k];
    VectorXd& rl = r.lambda[k];
    rl = s.b;
    rl.noalias() += s.A * v.x[k];
    rl.noalias() += s.B * v.u[k];
    rl -= v.x[k + 1];
    VectorXd& rm = r.mu[k];
    rm = -s.e;
    if (s.C.rows() > 0) {
      rm.noalias() += s.C * v.x[k];
      rm.noalias() += s.D * v.u[k];
    }
  }
  const Terminal& t = qp.terminal;
  VectorXd& rx = r.x[K];
  rx = t.q;
  rx.noalias() += t.Q * v.x[K];
  if (t.C.rows() > 0) rx.noalias() += t.C.transpose() * v.mu[K];
  if (K > 0) rx -= v.lambda[K - 1];
  r.mu[K] = -t.e;
  if (t.C.rows() > 0) r.mu[K].noalias() += t.C * v.x[K];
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
