// One Newton step of the collocation NLP through the staged Riccati solve (staged_newton.hpp).
#include "staged_newton.hpp"

#include <unsupported/Eigen/AutoDiff>
#include <Eigen/LU>

#include <algorithm>
#include <array>
#include <stdexcept>

#ifdef _OPENMP
#include <omp.h>
#endif

#include "model_hessian.hpp"

namespace quadjoule::detail {

namespace {

using Eigen::MatrixXd;
using Eigen::VectorXd;
constexpr int nX = kOcpStates, nU = kOcpControls, nZ = kOcpVars;
/// The step's refinement ends at this residual ratio (IPOPT's residual_ratio_max). Refining on to where
/// the residual stops halving (1e-13..1e-17, two more steps) changed no iteration count on the two
/// mission sets (742 -> 743, 885 -> 885 iterations) and cost 4-9 % of their wall time.
constexpr double kResidualRatio = 1e-10;
constexpr int nx = nX + 1;  // an interval's own state: the 16 states and its phase's duration (S follows in more phases)

/// f, df/dz and the node's Hessian blocks at point i.
struct NodeData {
  Eigen::Matrix<double, nX, 1> f;
  Eigen::Matrix<double, nX, nZ> df;
  Eigen::Matrix<double, nZ, nZ> H;      ///< d^2/dz^2 of the node's Lagrangian term (T applied)
  Eigen::Matrix<double, nZ, 1> HT;      ///< d^2/(dz dT)
};

NodeData node_data(const OcpModel& model, const IntervalLayout& iv, int l, const double* zi, double T, const double* lambda,
                   const RowMap& rows, double obj_factor) {
  using AD1 = Eigen::AutoDiffScalar<PointGradient>;
  NodeData d;
  std::array<AD1, nZ> za;
  for (int c = 0; c < nZ; ++c) za[c] = AD1(zi[c], nZ, c);
  std::array<AD1, nX> f;
  model.dynamics(za.data(), za.data() + nX, f.data());
  const AD1 L = model.running_cost(za.data(), za.data() + nX);
  for (int r = 0; r < nX; ++r) {
    d.f(r) = f[r].value();
    d.df.row(r) = f[r].derivatives().transpose();
  }
  // As CollocationNlp::hessian: mu = (h / 2) lambda, the cost weighted by (h / 2) w_l; the block is T times
  // the closed form, the cross term with T the gradient of the same expression.
  const int i = iv.first + l;
  std::array<double, nX> mu{};
  for (int r = 0; r < nX; ++r) mu[r] = 0.5 * iv.h * lambda[rows.defect(i, r)];
  const double w_cost = obj_factor * 0.5 * iv.h * iv.rule->weights(l);
  PointHessian hess;
  lagrangian_hessian(model, zi, w_cost, mu.data(), hess);
  d.H = T * hess;
  Eigen::Map<const Eigen::Matrix<double, nX, 1>> m(mu.data());
  d.HT = w_cost * L.derivatives() - d.df.transpose() * m;
  return d;
}

}  // namespace

namespace {

using NodeHessian = Eigen::Matrix<double, nZ + 1, nZ + 1>;
using PackedHessian = std::array<double, (nZ + 1) * (nZ + 2) / 2>;

/// The node's Hessian over (z, dT), [H HT; HT' 0], packed: its lower triangle column by column.
void pack(const NodeData& nd, PackedHessian& p) {
  std::size_t at = 0;
  for (int c = 0; c <= nZ; ++c)
    for (int r = c; r <= nZ; ++r) p[at++] = r < nZ ? nd.H(r, c) : c < nZ ? nd.HT(c) : 0.0;
}

/// The full symmetric block from its packed lower triangle.
void unpack(const PackedHessian& p, NodeHessian& H) {
  std::size_t at = 0;
  for (int c = 0; c <= nZ; ++c)
    for (int r = c; r <= nZ; ++r) H(r, c) = H(c, r) = p[at++];
}

/// out += FA Y, the end state's dependence on the interior states: sum_l tau T A_{N-1,l} Fx_l Y_l over the
/// interior nodes l = 1..N-1 (`Fx` theirs, index l - 1), Y a map's or a vector's 16 rows a node.
template <typename InY, typename Out>
void add_end_dependence(const std::vector<Eigen::Matrix<double, nX, nX>>& Fx, double tauT, const MatrixXd& A, const InY& Y, Out&& out) {
  const int n = static_cast<int>(Fx.size()) + 1;
  for (int l = 1; l < n; ++l)
    out.noalias() += (tauT * A(n - 1, l)) * (Fx[static_cast<std::size_t>(l - 1)] * Y.template middleRows<nX>(nX * (l - 1)));
}

/// What condensing interval k needs: its nodes' derivatives and the integral form's matrix.
struct IntervalData {
  IntervalData(const IntervalLayout& layout, const MatrixXd& a, std::vector<NodeData>& buffer) : iv(layout), A(a), nodes(buffer) {}
  const IntervalLayout& iv;
  int n = 0;             ///< points
  double tau = 0.0;      ///< h / 2
  double T = 0.0;        ///< phase duration [s]
  const MatrixXd& A;     ///< inv(D without its first column)
  std::vector<NodeData>& nodes;  ///< the first n are this interval's
  [[nodiscard]] int nxi() const { return nx + nU * n; }
};

void fill_interval(IntervalData& d, const OcpModel& model, const Layout& layout, const RowMap& rows, const NewtonPoint& pt) {
  const IntervalLayout& iv = d.iv;
  d.n = iv.points;
  d.tau = 0.5 * iv.h;
  d.T = pt.z[layout.duration_col(iv.phase)];
  if (d.nodes.size() < static_cast<std::size_t>(d.n)) d.nodes.resize(static_cast<std::size_t>(d.n));
  for (int l = 0; l < d.n; ++l) {
    NodeData& nd = d.nodes[static_cast<std::size_t>(l)];
    nd = node_data(model, iv, l, pt.z.data() + layout.state_col(iv.first + l), d.T, pt.lambda.data(), rows, pt.obj_factor);
    if (!pt.extra_begin.empty())
      for (int e = pt.extra_begin[static_cast<std::size_t>(iv.first + l)]; e < pt.extra_begin[static_cast<std::size_t>(iv.first + l + 1)]; ++e) {
        const auto& h = pt.extra_hessian[static_cast<std::size_t>(e)];
        nd.H(h.row, h.col) += h.value;
      }
  }
}

/// The matrix of row j (1..n) of the linearised integral form  dX_j - tau T sum_{l>=1} A Fx_l dX_l =
/// E xi - chat_j,  xi = (dX_0 [0, 16), dT [16], dU_l [17 + 4 l, ...)); chat_j, the defects in integral
/// form, is the vectors' part (StagedNewton::assemble_vectors). Written into E (16 x nxi).
void integral_row(const IntervalData& d, int j, Eigen::Ref<MatrixXd> E) {
  E.setZero();
  E.leftCols(nX).setIdentity();
  E.leftCols(nX) += d.tau * d.T * d.A(j - 1, 0) * d.nodes[0].df.leftCols(nX);
  for (int l = 0; l < d.n; ++l) {
    E.middleCols(nx + nU * l, nU) += d.tau * d.T * d.A(j - 1, l) * d.nodes[l].df.rightCols(nU);
    E.col(nX) += d.tau * d.A(j - 1, l) * d.nodes[l].f;
  }
}

/// Y's rows of each group of states, for an interval of n points: state r of group g at every interior
/// node, row nX (j - 1) + r.
std::vector<std::vector<int>> group_rows(const std::vector<std::vector<int>>& groups, int n) {
  std::vector<std::vector<int>> rows(groups.size());
  for (std::size_t g = 0; g < groups.size(); ++g)
    for (int j = 1; j < n; ++j)
      for (int r : groups[g]) rows[g].push_back(nX * (j - 1) + r);
  return rows;
}

/// M's block between groups g and h: delta_jl delta_rc - tau T A_{j-1,l} Fx_l(r, c), nodes j, l >= 1.
void interior_block(const IntervalData& d, const std::vector<int>& gr, const std::vector<int>& hc, bool diagonal, MatrixXd& B) {
  const auto ng = static_cast<Eigen::Index>(gr.size()), nh = static_cast<Eigen::Index>(hc.size());
  B.resize(ng * (d.n - 1), nh * (d.n - 1));
  for (int j = 1; j < d.n; ++j)
    for (int l = 1; l < d.n; ++l) {
      const double a = d.tau * d.T * d.A(j - 1, l);
      for (Eigen::Index ri = 0; ri < ng; ++ri)
        for (Eigen::Index ci = 0; ci < nh; ++ci) {
          double v = -a * d.nodes[l].df(gr[ri], hc[ci]);
          if (diagonal && j == l && ri == ci) v += 1.0;
          B((j - 1) * ng + ri, (l - 1) * nh + ci) = v;
        }
    }
}

/// The stage's Hessian over xi: each node's (z_l, dT) = K_l xi + k_l pulled back, K_l' Hn_l K_l, with
/// Hn_l = H0_l + diag(sn_l) (sigma only on the diagonal, added where it falls, never formed) and K_l the
/// identity on (dX_0, dU_0, dT) at the first node and (Y_l, dU_l, dT) at the others. The interior nodes'
/// states go through one product of the stacked Y: H += Y' blockdiag(Hxx_l) Y (its lower half, mirrored).
/// H receives it; P and W are scratch.
void stage_hessian(int n, const MatrixXd& Y_xi, const std::vector<NodeHessian>& H0,
                   const std::vector<Eigen::Matrix<double, nZ + 1, 1>>& sn, MatrixXd& H, MatrixXd& P,
                   Eigen::Matrix<double, Eigen::Dynamic, nU + 1>& W) {
  const int nxi = nx + nU * n, ni = nX * (n - 1);
  H.setZero(nxi, nxi);
  if (ni > 0) {  // the interior nodes' states first: Y' blockdiag(Hxx_l) Y, symmetric, its lower half computed
    P.resize(ni, nxi);  // blockdiag(Hxx_l) Y
    for (int l = 1; l < n; ++l) {
      const auto ul = static_cast<std::size_t>(l);
      Eigen::Matrix<double, nX, nX> Hxx = H0[ul].topLeftCorner<nX, nX>();
      Hxx.diagonal() += sn[ul].head<nX>();
      P.middleRows(nX * (l - 1), nX).noalias() = Hxx * Y_xi.middleRows(nX * (l - 1), nX);
    }
    H.triangularView<Eigen::Lower>() += Y_xi.transpose() * P;
    for (int c = 1; c < nxi; ++c)
      for (int r = 0; r < c; ++r) H(r, c) = H(c, r);
  }
  // The others of node l: its inputs and the duration, columns of xi.
  const auto others = [&](int l) {
    std::array<int, nU + 1> c{};
    for (int t = 0; t < nU; ++t) c[static_cast<std::size_t>(t)] = nx + nU * l + t;
    c[nU] = nX;
    return c;
  };
  // The others' own block of node l, sigma on its diagonal.
  const auto add_others = [&](int l, const std::array<int, nU + 1>& c) {
    const auto ul = static_cast<std::size_t>(l);
    for (int a = 0; a <= nU; ++a) {
      const int ca = c[static_cast<std::size_t>(a)];
      for (int b = 0; b <= nU; ++b) H(ca, c[static_cast<std::size_t>(b)]) += H0[ul](nX + a, nX + b);
      H(ca, ca) += sn[ul](nX + a);
    }
  };
  {  // the first node: the identity
    const auto c = others(0);
    H.topLeftCorner<nX, nX>() += H0[0].topLeftCorner<nX, nX>();
    H.diagonal().head<nX>() += sn[0].head<nX>();
    for (int a = 0; a <= nU; ++a) {
      const int ca = c[static_cast<std::size_t>(a)];
      H.col(ca).head<nX>() += H0[0].col(nX + a).head<nX>();
      H.row(ca).head<nX>() += H0[0].row(nX + a).head<nX>();
    }
    add_others(0, c);
  }
  for (int l = 1; l < n; ++l) {
    const auto c = others(l);
    W.noalias() = Y_xi.middleRows(nX * (l - 1), nX).transpose() * H0[static_cast<std::size_t>(l)].topRightCorner<nX, nU + 1>();
    for (int a = 0; a <= nU; ++a) {
      const int ca = c[static_cast<std::size_t>(a)];
      H.col(ca) += W.col(a);
      H.row(ca) += W.col(a).transpose();
    }
    add_others(l, c);
  }
}

/// Views of a given size on buffers that only grow, aligned as Eigen's own matrices: scratch that
/// allocates nothing once its sizes have settled.
class Scratch {
 public:
  template <typename Plain>
  Eigen::Map<Plain> view(Eigen::Index rows, Eigen::Index cols) {
    const auto size = static_cast<std::size_t>(rows * cols);
    if (buffer_.size() < size) buffer_.resize(size);
    return Eigen::Map<Plain>(buffer_.data(), rows, cols);
  }

 private:
  std::vector<double, Eigen::aligned_allocator<double>> buffer_;
};

}  // namespace

/// Scratch of a step (StagedNewton's): everything a step builds and drops, kept between intervals and
/// calls.
struct StagedNewton::Workspace {
  std::vector<NodeData> nodes;                          ///< an interval's nodes' derivatives
  std::vector<NodeHessian> Hn;                          ///< an interval's node Hessians, unpacked
  NodeHessian Hl;                                       ///< one node's, unpacked
  std::vector<MatrixXd> blocks;                         ///< M's blocks between groups of states, [g * groups + h]
  MatrixXd E, En, H, P, chat;                           ///< the map's right-hand side, the end row, the stage Hessian, ...
  Eigen::Matrix<double, Eigen::Dynamic, nU + 1> W;      ///< a node's cross terms pulled back
  VectorXd rhs, h, xi, Y, zl, gY, pi, lambda_end, lam;  ///< vectors of the same
  MatrixXd rho;                                         ///< the integral rows' multipliers
  Scratch r, t;                                         ///< interior_solve's group rows
};

StagedNewton::~StagedNewton() = default;

StagedNewton::StagedNewton(const OcpModel& model, const ProblemBounds& bounds, const Layout& layout, int threads)
    : model_(model), layout_(layout), rows_(layout, bounds.path.size()), nxs_(layout.phases > 1 ? nx + 1 : nx) {
  std::vector<double> lo(layout.variables()), hi(layout.variables());
  variable_bounds(bounds, layout, lo.data(), hi.data());
  held_.resize(lo.size());
  for (std::size_t i = 0; i < lo.size(); ++i) held_[i] = lo[i] == hi[i];
  const auto K = layout.intervals.size();
  phase_start_.assign(K, false);
  phase_end_.assign(K, false);
  for (std::size_t k = 0; k < K; ++k) {
    phase_start_[k] = k == 0 || layout.intervals[k - 1].phase != layout.intervals[k].phase;
    phase_end_[k] = k + 1 < K && layout.intervals[k + 1].phase != layout.intervals[k].phase;
  }
  // reach[r][c]: state r depends on state c, directly or through others (df/dx's pattern, closed).
  const ModelPattern pattern(model);
  std::array<std::array<bool, nX>, nX> reach{};
  for (int r = 0; r < nX; ++r)
    for (int c = 0; c < nX; ++c) reach[r][c] = pattern.jac[r][c] || r == c;
  for (int m = 0; m < nX; ++m)
    for (int r = 0; r < nX; ++r)
      for (int c = 0; c < nX; ++c) reach[r][c] = reach[r][c] || (reach[r][m] && reach[m][c]);
  // Components: mutual reach; ordered by how many states they reach (a component reaches all that
  // those it depends on reach, and more).
  std::array<int, nX> group_of;
  group_of.fill(-1);
  std::vector<std::pair<int, std::vector<int>>> groups;  // (states reached, members)
  for (int r = 0; r < nX; ++r) {
    if (group_of[r] >= 0) continue;
    std::vector<int> members;
    for (int c = 0; c < nX; ++c)
      if (reach[r][c] && reach[c][r]) members.push_back(c);
    int reached = 0;
    for (int c = 0; c < nX; ++c) reached += reach[r][c];
    for (int c : members) group_of[c] = static_cast<int>(groups.size());
    groups.emplace_back(reached, members);
  }
  std::stable_sort(groups.begin(), groups.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
  for (auto& g : groups) state_groups_.push_back(g.second);
  const auto G = state_groups_.size();
  group_depends_.assign(G, std::vector<bool>(G, false));
  for (std::size_t g = 0; g < G; ++g)
    for (std::size_t h = 0; h < G; ++h)
      for (int r : state_groups_[g])
        for (int c : state_groups_[h]) group_depends_[g][h] = group_depends_[g][h] || pattern.jac[r][c];
  ws_.resize(static_cast<std::size_t>(std::max(1, threads)));
  for (auto& w : ws_) w = std::make_unique<Workspace>();
  // What no condensing changes: each interval's integral-form matrix, held rows and group rows.
  maps_.resize(K);
  qp_.stages.resize(K);
  held_rows_.resize(K);
  for (std::size_t k = 0; k < K; ++k) {
    const IntervalLayout& iv = layout.intervals[k];
    maps_[k].A = iv.rule->D.rightCols(iv.points).partialPivLu().inverse();
    held_rows_[k] = held_rows(static_cast<int>(k));
    const auto n = static_cast<std::size_t>(iv.points);
    if (group_rows_.size() <= n) group_rows_.resize(n + 1);
    if (group_rows_[n].empty()) group_rows_[n] = group_rows(state_groups_, iv.points);
  }
}

std::vector<int> StagedNewton::held_states(int point) const {
  std::vector<int> rows;
  for (int c = 0; c < nX; ++c)
    if (held_[layout_.state_col(point) + c]) rows.push_back(c);
  return rows;
}

std::vector<int> StagedNewton::held_rows(int k) const {
  const IntervalLayout& iv = layout_.intervals[k];
  std::vector<int> rows = held_states(iv.first);
  if (phase_start_[k] && held_[layout_.duration_col(iv.phase)]) rows.push_back(nX);
  if (k == 0 && nxs_ > nx) rows.push_back(nx);  // S_0 = 0: no time before the first phase
  return rows;
}

const std::vector<std::vector<int>>& StagedNewton::rows_of_groups(int n) const { return group_rows_[static_cast<std::size_t>(n)]; }

template <typename Body>
void StagedNewton::for_each_interval(const Body& body) {
  const int K = static_cast<int>(layout_.intervals.size());
#ifdef _OPENMP
  // Intervals are independent here: each writes its own map and stage, with its thread's scratch.
#pragma omp parallel for num_threads(static_cast<int>(ws_.size())) schedule(static) if (ws_.size() > 1)
  for (int k = 0; k < K; ++k) body(k, *ws_[static_cast<std::size_t>(omp_get_thread_num())]);
#else
  for (int k = 0; k < K; ++k) body(k, *ws_[0]);
#endif
}

void StagedNewton::interior_solve(const IntervalMap& map, int n, const MatrixXd& rhs, MatrixXd& Y, Workspace& w) const {
  const auto G = state_groups_.size();
  const std::vector<std::vector<int>>& rows = rows_of_groups(n);
  const Eigen::Index cols = rhs.cols();
  Y.resize(rhs.rows(), cols);
  for (std::size_t g = 0; g < G; ++g) {
    const auto ng = static_cast<Eigen::Index>(rows[g].size());
    Eigen::Map<MatrixXd> r = w.r.view<MatrixXd>(ng, cols);
    r = rhs(rows[g], Eigen::all);
    for (std::size_t h = 0; h < g; ++h)
      if (group_depends_[g][h]) {
        Eigen::Map<MatrixXd> yh = w.t.view<MatrixXd>(static_cast<Eigen::Index>(rows[h].size()), cols);
        yh = Y(rows[h], Eigen::all);
        r.noalias() -= w.blocks[g * G + h] * yh;
      }
    if (group_depends_[g][g]) {
      Eigen::Map<MatrixXd> solved = w.t.view<MatrixXd>(ng, cols);
      solved = map.lu[g].solve(r);
      Y(rows[g], Eigen::all) = solved;
    } else {
      Y(rows[g], Eigen::all) = r;
    }
  }
}

void StagedNewton::interior_solve(const IntervalMap& map, int n, const VectorXd& rhs, VectorXd& Y, Workspace& w) const {
  const auto G = state_groups_.size();
  const std::vector<std::vector<int>>& rows = rows_of_groups(n);
  Y.resize(rhs.size());
  for (std::size_t g = 0; g < G; ++g) {
    const std::vector<int>& gs = state_groups_[g];
    const auto ng = static_cast<Eigen::Index>(gs.size());
    Eigen::Map<VectorXd> r = w.r.view<VectorXd>(static_cast<Eigen::Index>(rows[g].size()), 1);
    r = rhs(rows[g]);
    // r_j += sum_l tau T A_{j-1,l} Fx_l(g, h) Y_l(h): M's block (g, h) is minus that.
    for (std::size_t h = 0; h < g; ++h) {
      if (!group_depends_[g][h]) continue;
      const std::vector<int>& hs = state_groups_[h];
      for (int l = 1; l < n; ++l) {
        const auto& F = map.Fx[static_cast<std::size_t>(l - 1)];
        for (Eigen::Index ri = 0; ri < ng; ++ri) {
          double fy = 0.0;
          for (int c : hs) fy += F(gs[static_cast<std::size_t>(ri)], c) * Y(nX * (l - 1) + c);
          for (int j = 1; j < n; ++j) r((j - 1) * ng + ri) += map.tauT * map.A(j - 1, l) * fy;
        }
      }
    }
    if (group_depends_[g][g]) {
      Eigen::Map<VectorXd> solved = w.t.view<VectorXd>(r.size(), 1);
      solved = map.lu[g].solve(r);
      Y(rows[g]) = solved;
    } else {
      Y(rows[g]) = r;
    }
  }
}

void StagedNewton::linearize_interval(int k, const NewtonPoint& pt, Workspace& w) {
  const IntervalLayout& iv = layout_.intervals[k];
  IntervalMap& map = maps_[k];
  IntervalData d(iv, map.A, w.nodes);
  fill_interval(d, model_, layout_, rows_, pt);
  const int n = d.n, ni = nX * (n - 1), nxi = d.nxi(), nu = nU * n;
  // The interior states as functions of xi: M Y_xi = E, group by group of states in dependency order
  // (M is block lower triangular that way); M's diagonal blocks' factors and the nodes' Fx are kept for
  // the vectors and the multipliers (the blocks themselves are scratch).
  const auto G = state_groups_.size();
  w.blocks.resize(G * G);
  map.lu.resize(G);
  map.tauT = d.tau * d.T;
  map.Fx.resize(static_cast<std::size_t>(n - 1));
  for (int l = 1; l < n; ++l) map.Fx[static_cast<std::size_t>(l - 1)] = d.nodes[l].df.leftCols(nX);
  if (ni > 0) {
    for (std::size_t g = 0; g < G; ++g) {
      for (std::size_t h = 0; h < g; ++h)
        if (group_depends_[g][h]) interior_block(d, state_groups_[g], state_groups_[h], false, w.blocks[g * G + h]);
      if (group_depends_[g][g]) {  // otherwise no state of the group depends on the group: its block is the identity
        interior_block(d, state_groups_[g], state_groups_[g], true, w.blocks[g * G + g]);
        map.lu[g].compute(w.blocks[g * G + g]);
      }
    }
    MatrixXd& E = w.E;
    E.resize(ni, nxi);
    for (int j = 1; j < n; ++j) integral_row(d, j, E.middleRows(nX * (j - 1), nX));
    interior_solve(map, n, E, map.interior, w);
  } else {
    map.interior.resize(0, nxi);
  }
  // The stage's dynamics: dX_n = E_n xi + e_n + sum_l tau T A_{n-1,l} Fx_l Y_l; dT carried on, or (the
  // last interval of a phase) the next phase's duration taken from the stage's last input and S + T
  // passed on; the stage state has nxs_ components (S the 18th, where there is one).
  MatrixXd& En = w.En;
  En.resize(nX, nxi);
  integral_row(d, n, En);
  add_end_dependence(map.Fx, map.tauT, map.A, map.interior, En);
  const bool next_phase = phase_end_[k];
  ocp::Stage& s = qp_.stages[k];
  s.A.setZero(nxs_, nxs_);
  s.A.topLeftCorner(nX, nx) = En.leftCols(nx);
  s.B.setZero(nxs_, nu + (next_phase ? 1 : 0));
  s.B.topLeftCorner(nX, nu) = En.rightCols(nu);
  if (next_phase) {
    s.B(nX, nu) = 1.0;  // T_{p+1}: the stage's last input
    s.A(nx, nX) = 1.0;  // S_{p+1} = S_p + T_p
  } else {
    s.A(nX, nX) = 1.0;
  }
  if (nxs_ > nx) s.A(nx, nx) = 1.0;
  map.H0.resize(static_cast<std::size_t>(n));
  for (int l = 0; l < n; ++l) pack(d.nodes[l], map.H0[static_cast<std::size_t>(l)]);
  const std::vector<int>& held = held_rows_[static_cast<std::size_t>(k)];
  const auto m = static_cast<Eigen::Index>(held.size());
  s.C.setZero(m, nxs_);
  for (Eigen::Index r = 0; r < m; ++r) s.C(r, held[r]) = 1.0;
  s.D.setZero(m, s.B.cols());
  s.e.setZero(m);
}

void StagedNewton::assemble_cost(const NewtonPoint& pt) {
  for_each_interval([&](int k, Workspace& w) { interval_cost(k, pt, w); });
  ocp::Terminal& t = qp_.terminal;
  t.Q.setZero(nxs_, nxs_);
  if (nxs_ > nx) t.Q.bottomRightCorner(2, 2).setConstant(pt.total_time_sigma);
}

void StagedNewton::interval_cost(int k, const NewtonPoint& pt, Workspace& w) {
  const IntervalLayout& iv = layout_.intervals[k];
  IntervalMap& map = maps_[k];
  const int n = iv.points, nu = nU * n;
  map.sn.resize(static_cast<std::size_t>(n));
  for (int l = 0; l < n; ++l) {
    const auto ul = static_cast<std::size_t>(l);
    const int base = layout_.state_col(iv.first + l);
    for (int c = 0; c < nZ; ++c) map.sn[ul](c) = pt.sigma[base + c];
    map.sn[ul](nZ) = 0.0;
  }
  w.Hn.resize(static_cast<std::size_t>(n));
  for (int l = 0; l < n; ++l) unpack(map.H0[static_cast<std::size_t>(l)], w.Hn[static_cast<std::size_t>(l)]);
  MatrixXd& H = w.H;
  stage_hessian(n, map.interior, w.Hn, map.sn, H, w.P, w.W);
  if (phase_start_[k]) H(nX, nX) += pt.sigma[layout_.duration_col(iv.phase)];  // the duration's own diagonal, once, where it is first a state
  ocp::Stage& s = qp_.stages[k];
  const auto nus = s.B.cols();
  s.Q.setZero(nxs_, nxs_);
  s.Q.topLeftCorner(nx, nx) = H.topLeftCorner(nx, nx);
  s.S.setZero(nus, nxs_);
  s.S.topLeftCorner(nu, nx) = H.bottomLeftCorner(nu, nx);
  s.R.setZero(nus, nus);
  s.R.topLeftCorner(nu, nu) = H.bottomRightCorner(nu, nu);
}

void StagedNewton::assemble_vectors(const NewtonPoint& pt) {
  for_each_interval([&](int k, Workspace& w) { interval_vectors(k, pt, w); });
  ocp::Terminal& t = qp_.terminal;
  t.q.setZero(nxs_);
  t.e.setZero(t.C.rows());
  if (total_time_held_) t.e(t.C.rows() - 1) = -pt.c[rows_.total_time_row()];
}

void StagedNewton::interval_vectors(int k, const NewtonPoint& pt, Workspace& w) {
  const IntervalLayout& iv = layout_.intervals[k];
  IntervalMap& map = maps_[k];
  const int n = iv.points, ni = nX * (n - 1), nxi = nx + nU * n, nu = nU * n;
  MatrixXd& chat = w.chat;  // the defects in integral form, column j-1 for X_j
  chat.setZero(nX, n);
  for (int l = 0; l < n; ++l) {
    const Eigen::Map<const VectorXd> cl(pt.c.data() + rows_.defect(iv.first + l, 0), nX);
    chat.noalias() += cl * map.A.col(l).transpose();
  }
  // Y0 from M Y0 = -chat (interior rows), on M's kept factors and Fx.
  if (ni > 0) {
    w.rhs = -Eigen::Map<const VectorXd>(chat.data(), ni);
    interior_solve(map, n, w.rhs, map.interior0, w);
  } else {
    map.interior0.resize(0);
  }
  ocp::Stage& s = qp_.stages[k];
  s.b.setZero(nxs_);
  s.b.head(nX) = -chat.col(n - 1);
  add_end_dependence(map.Fx, map.tauT, map.A, map.interior0, s.b.head(nX));
  // The gradient over xi: sum_l K_l' (Hn_l k_l + g_l), k_l = (Y0_l, 0, 0), Hn_l = H0_l + diag(sn_l).
  VectorXd& h = w.h;
  h.setZero(nxi);
  map.gn.resize(static_cast<std::size_t>(n));
  for (int l = 0; l < n; ++l) {
    const int base = layout_.state_col(iv.first + l);
    auto& gn = map.gn[static_cast<std::size_t>(l)];
    for (int c = 0; c < nZ; ++c) gn(c) = pt.grad[base + c];
    gn(nZ) = 0.0;
    Eigen::Matrix<double, nZ + 1, 1> v = gn;
    if (l > 0) {
      const auto ul = static_cast<std::size_t>(l);
      const auto y = map.interior0.segment<nX>(nX * (l - 1));
      unpack(map.H0[ul], w.Hl);
      v.noalias() += w.Hl.leftCols<nX>() * y;
      v.head<nX>() += map.sn[ul].head<nX>().cwiseProduct(y);
      h.noalias() += map.interior.middleRows(nX * (l - 1), nX).transpose() * v.head<nX>();
    } else {
      h.head<nX>() += v.head<nX>();
    }
    h.segment<nU>(nx + nU * l) += v.segment<nU>(nX);
    h(nX) += v(nZ);
  }
  if (phase_start_[k]) h(nX) += pt.grad[layout_.duration_col(iv.phase)];
  s.q.setZero(nxs_);
  s.q.head(nx) = h.head(nx);
  s.r.setZero(s.B.cols());
  s.r.head(nu) = h.tail(nu);
}

void StagedNewton::condense(const NewtonPoint& pt) {
  // stages and maps sized by the constructor
  for_each_interval([&](int k, Workspace& w) { linearize_interval(k, pt, w); });
  // The final point: its held states (the goal), the total time held or its slack's curvature; no node
  // of its own.
  ocp::Terminal& t = qp_.terminal;
  const std::vector<int> held = held_states(layout_.final_point());
  total_time_held_ = nxs_ > nx && pt.total_time_held;
  const auto m = static_cast<Eigen::Index>(held.size()) + (total_time_held_ ? 1 : 0);
  t.C = MatrixXd::Zero(m, nxs_);
  for (std::size_t r = 0; r < held.size(); ++r) t.C(static_cast<Eigen::Index>(r), held[r]) = 1.0;
  if (total_time_held_) t.C(m - 1, nX) = t.C(m - 1, nx) = 1.0;
  recondense_sigma(pt);
}

void StagedNewton::recondense_sigma(const NewtonPoint& pt) {
  assemble_cost(pt);
  assemble_vectors(pt);
  factored_ = false;
}

void StagedNewton::recondense_vectors(const NewtonPoint& pt) { assemble_vectors(pt); }

ocp::RiccatiInfo StagedNewton::factor() {
  const ocp::RiccatiInfo info = solver_.factorize(qp_);
  factored_ = info.status != ocp::RiccatiStatus::InvalidInput;
  return info;
}

ocp::RiccatiInfo StagedNewton::solve(std::vector<double>& dz, std::vector<double>* lambda_plus) {
  // Refined until the residual is within kResidualRatio of the vectors' and the answer's size, or stops
  // halving: each step gains about two digits on these QPs, and the first solve is often 1e-2 off.
  const ocp::RiccatiInfo info =
      factored_ ? solver_.resolve(qp_, solution_, 10, kResidualRatio) : solver_.solve(qp_, solution_, 10, kResidualRatio);
  factored_ = true;
  dz.assign(layout_.variables(), 0.0);
  if (lambda_plus) lambda_plus->assign(rows_.count(), 0.0);
  if (info.status != ocp::RiccatiStatus::Ok) return info;
  for_each_interval([&](int k, Workspace& w) { interval_step(k, dz, lambda_plus, w); });
  const int K = static_cast<int>(layout_.intervals.size());
  const Eigen::VectorXd& xK = solution_.x[K];
  for (int c = 0; c < nX; ++c) dz[layout_.state_col(layout_.final_point()) + c] = xK(c);
  dz[layout_.duration_col(layout_.phases - 1)] = xK(nX);
  if (lambda_plus && total_time_held_) (*lambda_plus)[rows_.total_time_row()] = solution_.mu[K](qp_.terminal.C.rows() - 1);
  for (std::size_t i = 0; i < dz.size(); ++i)
    if (held_[i]) dz[i] = 0.0;  // met by the rows to round-off (1e-32), held exactly
  return info;
}

void StagedNewton::interval_step(int k, std::vector<double>& dz, std::vector<double>* lambda_plus, Workspace& w) {
  const IntervalLayout& iv = layout_.intervals[k];
  const int n = iv.points;
  const Eigen::VectorXd& x = solution_.x[k];
  const Eigen::VectorXd& u = solution_.u[k];
  Eigen::VectorXd& xi = w.xi;
  xi.resize(nx + nU * n);
  xi << x.head(nx), u.head(nU * n);
  for (int c = 0; c < nX; ++c) dz[layout_.state_col(iv.first) + c] = x(c);
  if (phase_start_[k]) dz[layout_.duration_col(iv.phase)] = x(nX);
  for (int l = 0; l < n; ++l)
    for (int c = 0; c < nU; ++c) dz[layout_.control_col(iv.first + l) + c] = u(nU * l + c);
  Eigen::VectorXd& Y = w.Y;
  Y.noalias() = maps_[k].interior * xi;
  Y += maps_[k].interior0;
  for (int l = 1; l < n; ++l)
    for (int c = 0; c < nX; ++c) dz[layout_.state_col(iv.first + l) + c] = Y(nX * (l - 1) + c);
  if (lambda_plus) interval_multipliers(k, xi, Y, *lambda_plus, w);
}

void StagedNewton::interior_multipliers(const IntervalMap& map, int n, const Eigen::VectorXd& b, Eigen::VectorXd& pi, Workspace& w) const {
  // M' is block upper triangular in the groups' order: the last group first, each from its own block
  // (the identity where the group does not depend on itself). Solving it densely instead mixes the
  // round-off of the large rows (rotor speeds) into the small ones (position), whose multipliers then
  // miss the stationarity of the states they do not touch by 1e-6 of their size.
  const auto G = state_groups_.size();
  const std::vector<std::vector<int>>& rows = rows_of_groups(n);
  pi.resize(b.size());
  for (std::size_t g = G; g-- > 0;) {
    const auto ng = static_cast<Eigen::Index>(rows[g].size());
    Eigen::Map<Eigen::VectorXd> r = w.r.view<Eigen::VectorXd>(ng, 1);
    r = b(rows[g]);
    // r_l -= (M's block (h, g))' pi_h = + sum_j tau T A_{j-1,l} Fx_l(h, g)' pi_j(h).
    const std::vector<int>& gs = state_groups_[g];
    const auto ngs = static_cast<Eigen::Index>(gs.size());
    for (std::size_t h = g + 1; h < G; ++h) {
      if (!group_depends_[h][g]) continue;
      const std::vector<int>& hs = state_groups_[h];
      for (int l = 1; l < n; ++l) {
        const auto& F = map.Fx[static_cast<std::size_t>(l - 1)];
        for (Eigen::Index ci = 0; ci < ngs; ++ci)
          for (int j = 1; j < n; ++j) {
            double fp = 0.0;
            for (int rr : hs) fp += F(rr, gs[static_cast<std::size_t>(ci)]) * pi(nX * (j - 1) + rr);
            r((l - 1) * ngs + ci) += map.tauT * map.A(j - 1, l) * fp;
          }
      }
    }
    if (group_depends_[g][g]) {
      Eigen::Map<Eigen::VectorXd> solved = w.t.view<Eigen::VectorXd>(ng, 1);
      solved = map.lu[g].transpose().solve(r);
      pi(rows[g]) = solved;
    } else {
      pi(rows[g]) = r;
    }
  }
}

void StagedNewton::interval_multipliers(int k, const Eigen::VectorXd& xi, const Eigen::VectorXd& Y, std::vector<double>& lambda_plus, Workspace& w) {
  // Stationarity in Y: g_Y - M' pi + FA' lambda_end = 0 (FA_l = tau T A_{N-1,l} Fx_l, the end state's
  // dependence on node l), with g_Y the nodes' gradient at the step; the
  // QP's rows are the integral rows' negatives, which are A times the differential ones.
  const IntervalLayout& iv = layout_.intervals[k];
  const IntervalMap& map = maps_[k];
  const int n = iv.points, ni = nX * (n - 1);
  Eigen::VectorXd& lambda_end = w.lambda_end;
  lambda_end = solution_.lambda[k].head(nX);
  Eigen::MatrixXd& rho = w.rho;  // the integral rows' multipliers, column j-1 for row j
  rho.resize(nX, n);
  rho.col(n - 1) = -lambda_end;
  if (ni > 0) {
    Eigen::VectorXd& gY = w.gY;
    gY.resize(ni);
    for (int l = 1; l < n; ++l) {
      Eigen::VectorXd& zl = w.zl;
      zl.resize(nZ + 1);
      zl << Y.segment(nX * (l - 1), nX), xi.segment(nx + nU * l, nU), xi(nX);
      const auto ul = static_cast<std::size_t>(l);
      unpack(map.H0[ul], w.Hl);
      gY.segment(nX * (l - 1), nX) = w.Hl.topRows<nX>() * zl + map.sn[ul].head<nX>().cwiseProduct(zl.head<nX>()) + map.gn[ul].head<nX>();
      gY.segment(nX * (l - 1), nX).noalias() += (map.tauT * map.A(n - 1, l)) * (map.Fx[ul - 1].transpose() * lambda_end);
    }
    interior_multipliers(map, n, gY, w.pi, w);
    for (int j = 1; j < n; ++j) rho.col(j - 1) = -w.pi.segment(nX * (j - 1), nX);
  }
  Eigen::VectorXd& lam = w.lam;
  for (int l = 0; l < n; ++l) {
    lam.noalias() = rho * map.A.col(l);  // sum_j A(j-1, l) rho_j
    for (int r = 0; r < nX; ++r) lambda_plus[rows_.defect(iv.first + l, r)] = lam(r);
  }
}

}  // namespace quadjoule::detail
