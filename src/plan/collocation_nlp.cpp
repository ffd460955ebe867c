#include "collocation_nlp.hpp"
#include "model_hessian.hpp"

#include <unsupported/Eigen/AutoDiff>

#include <algorithm>
#include <cmath>
#include <random>

namespace quadjoule::detail {

namespace {
using AD1 = Eigen::AutoDiffScalar<PointGradient>;
using AD2 = Eigen::AutoDiffScalar<Eigen::Matrix<AD1, kOcpVars, 1>>;
constexpr double kInf = 2e19;
}  // namespace

void nested_ad_second_order(const OcpModel& model, const double* z, double w_cost, const double* mu, PointGradient& grad,
                            PointHessian& hess) {
  std::array<AD2, kOcpVars> zz;
  for (int c = 0; c < kOcpVars; ++c) {
    zz[c].value() = AD1(z[c], kOcpVars, c);
    zz[c].derivatives() = Eigen::Matrix<AD1, kOcpVars, 1>::Constant(AD1(0.0));
    zz[c].derivatives()(c) = AD1(1.0);
  }
  std::array<AD2, kOcpStates> f;
  model.dynamics(zz.data(), zz.data() + kOcpStates, f.data());
  AD2 psi = w_cost * model.running_cost(zz.data(), zz.data() + kOcpStates);
  for (int r = 0; r < kOcpStates; ++r)
    if (mu[r] != 0.0) psi = psi - mu[r] * f[r];
  for (int a = 0; a < kOcpVars; ++a) {
    grad(a) = psi.derivatives()(a).value();
    hess.row(a) = psi.derivatives()(a).derivatives().transpose();
  }
}

// --- constraint blocks -------------------------------------------------------------------------------
// Each family of rows owns its bounds, scaling, values and Jacobian entries (and its part of the
// Lagrangian's Hessian); the rows it writes come from the RowMap. With values == nullptr a block's
// jacobian() emits the structure only (z and the caches unused).
namespace {
double duration(const Layout& L, const double* z, int phase) { return z[L.duration_col(phase)]; }

/// Defects: sum_j D_lj X_j - (h T / 2) f(X_l, U_l) = 0 at every collocation point l of every interval.
struct DefectBlock {
  const Layout& L;
  const RowMap& rows;
  const ProblemBounds& b;
  const ModelPattern& pattern;
  void bounds(double* lo, double* hi) const {
    for (int i = 0; i < L.collocation_points; ++i)
      for (int r = 0; r < kOcpStates; ++r) lo[rows.defect(i, r)] = hi[rows.defect(i, r)] = 0.0;
  }
  void scaling(double* g) const {
    for (int i = 0; i < L.collocation_points; ++i)
      for (int r = 0; r < kOcpStates; ++r) g[rows.defect(i, r)] = 1.0 / b.scale[r];
  }
  void values(const NodeCache& n, const double* z, double* g) const {
    for (const IntervalLayout& iv : L.intervals) {
      const double scale = 0.5 * iv.h * duration(L, z, iv.phase);
      for (int l = 0; l < iv.points; ++l) {
        const int i = iv.first + l;
        for (int r = 0; r < kOcpStates; ++r) {
          double d = 0.0;
          for (int j = 0; j <= iv.points; ++j) d += iv.rule->D(l, j) * z[L.state_col(iv.first + j) + r];
          g[rows.defect(i, r)] = d - scale * n.f[i](r);
        }
      }
    }
  }
  void jacobian(const NodeCache& n, const double* z, bool want, Triplets& emit) const {
    for (const IntervalLayout& iv : L.intervals) {
      const double scale = want ? 0.5 * iv.h * duration(L, z, iv.phase) : 0.0;
      for (int l = 0; l < iv.points; ++l) {
        const int i = iv.first + l;
        for (int r = 0; r < kOcpStates; ++r) {
          const int row = rows.defect(i, r);
          for (int j = 0; j <= iv.points; ++j) {
            double v = 0.0;
            if (want) {
              v = iv.rule->D(l, j);
              if (j == l) v -= scale * n.df[i](r, r);
            }
            emit(row, L.state_col(iv.first + j) + r, v);
          }
          for (int c = 0; c < kOcpVars; ++c) {
            if (!pattern.jac[r][c] || c == r) continue;
            emit(row, L.state_col(i) + c, want ? -scale * n.df[i](r, c) : 0.0);
          }
          emit(row, L.duration_col(iv.phase), want ? -0.5 * iv.h * n.f[i](r) : 0.0);
        }
      }
    }
  }
  /// Point i's defect multipliers as the model's Hessian takes them: mu_r = (h / 2) lambda_r (the T
  /// factor is applied by the caller).
  void multipliers(const IntervalLayout& iv, int i, const double* lambda, double* mu) const {
    for (int r = 0; r < kOcpStates; ++r) mu[r] = 0.5 * iv.h * lambda[rows.defect(i, r)];
  }
};

/// One path-constraint family: lower <= sum_t weight_t (X_i[col_t] - center_t)^2 <= upper, i = 1..N-1.
struct PathBlock {
  const Layout& L;
  const RowMap& rows;
  const PathConstraint& pc;
  int family;
  void bounds(double* lo, double* hi) const {
    for (int i = 1; i < L.collocation_points; ++i) {
      lo[rows.path(family, i)] = pc.lower;
      hi[rows.path(family, i)] = pc.upper;
    }
  }
  void scaling(double* g) const {
    for (int i = 1; i < L.collocation_points; ++i) g[rows.path(family, i)] = 1.0 / pc.scale;
  }
  void values(const double* z, double* g) const {
    for (int i = 1; i < L.collocation_points; ++i) g[rows.path(family, i)] = pc.value(z + L.state_col(i));
  }
  void jacobian(const double* z, bool want, Triplets& emit) const {
    for (int i = 1; i < L.collocation_points; ++i)
      for (int t = 0; t < pc.n_terms; ++t) {
        const PathConstraint::Term& w = pc.terms[static_cast<std::size_t>(t)];
        const int col = L.state_col(i) + w.col;
        emit(rows.path(family, i), col, want ? 2.0 * w.weight * (z[col] - w.center) : 0.0);
      }
  }
  /// Adds this family's Hessian at point i (the constant diagonal 2 lambda weight) to `diag`.
  void add_diagonal(int i, const double* lambda, std::array<double, kOcpVars>& diag) const {
    if (i == 0) return;
    for (int t = 0; t < pc.n_terms; ++t) {
      const PathConstraint::Term& w = pc.terms[static_cast<std::size_t>(t)];
      diag[w.col] += 2.0 * w.weight * lambda[rows.path(family, i)];
    }
  }
};

/// The total time of a multi-phase mission: total_lower <= sum_p T_p <= total_upper (linear).
struct TotalTimeBlock {
  const Layout& L;
  const RowMap& rows;
  const ProblemBounds& b;
  void bounds(double* lo, double* hi) const {
    if (!rows.total_time) return;
    lo[rows.total_time_row()] = b.total_lower;
    hi[rows.total_time_row()] = b.total_upper;
  }
  void scaling(double* g) const {
    if (rows.total_time) g[rows.total_time_row()] = 1.0 / b.duration_scale;
  }
  void values(const double* z, double* g) const {
    if (!rows.total_time) return;
    double total = 0.0;
    for (int p = 0; p < L.phases; ++p) total += duration(L, z, p);
    g[rows.total_time_row()] = total;
  }
  void jacobian(Triplets& emit) const {
    if (rows.total_time)
      for (int p = 0; p < L.phases; ++p) emit(rows.total_time_row(), L.duration_col(p), 1.0);
  }
};
}  // namespace

PathConstraint PathConstraint::of_vector(int col, const Vec3& center, const Vec3& mask, double lower, double upper, double scale) {
  PathConstraint pc;
  for (int c = 0; c < 3; ++c)
    if (mask(c) != 0.0) pc.add(col + c, center(c), mask(c));
  pc.lower = lower;
  pc.upper = upper;
  pc.scale = scale;
  return pc;
}

WindMargin wind_margin(const Mission& mission, const Params& params) {
  WindMargin w;
  if (!(mission.uncertainty.wind > 0.0)) return w;
  w.wind = mission.uncertainty.wind;
  const AeroParams& a = params.aero;
  w.drag_at_rest = *std::max_element(a.linear_drag.begin(), a.linear_drag.end()) * w.wind + a.quadratic_drag * w.wind * w.wind;
  w.tilt = std::atan(w.drag_at_rest / (params.vehicle.mass * params.vehicle.gravity));
  w.clearance = mission.uncertainty.clearance.value_or(kClearancePerWind * w.wind);
  return w;
}

std::vector<PathConstraint> path_constraints(const Mission& mission, const Params& params, double speed_max, double position_scale,
                                             double cruise) {
  std::vector<PathConstraint> out;
  const double big = 2e19;
  const WindMargin margin = wind_margin(mission, params);
  const auto keep_out = [&](double radius) { return (radius + margin.clearance) * (radius + margin.clearance); };
  for (const auto& s : mission.spheres)
    out.push_back(PathConstraint::of_vector(os::x, s.center, Vec3::Ones(), keep_out(s.radius), big, position_scale * position_scale));
  for (const auto& c : mission.cylinders)
    out.push_back(PathConstraint::of_vector(os::x, Vec3(c.x, c.y, 0.0), Vec3(1.0, 1.0, 0.0), keep_out(c.radius), big, position_scale * position_scale));
  // |v|^2 has no lower bound: a lower bound of 0, vacuous as it is, gave IPOPT a slack that is nearly zero
  // at every point near a hover, a degenerate complementarity pair (over 16 missions: 2093 -> 1866 IPOPT
  // iterations without it, docs/planner.md, "Why these defaults").
  if (speed_max > 0.0 && std::isfinite(speed_max))
    out.push_back(PathConstraint::of_vector(os::vx, Vec3::Zero(), Vec3::Ones(), -big, speed_max * speed_max, speed_max * speed_max));
  if (std::optional<PathConstraint> row = thrust_reserve_row(mission, params, margin, cruise)) out.push_back(*row);
  return out;
}

std::optional<PathConstraint> thrust_reserve_row(const Mission& mission, const Params& params, const WindMargin& margin, double cruise) {
  if (!margin.active() || params.aero.none()) return std::nullopt;
  // The thrust reserve (docs/ocp.md): an unknown wind W changes the drag at airspeed u by at most
  // D W + c (2 |u| W + W^2), and 2 |u| W <= eps |u|^2 + W^2 / eps (exact at |u| = W / eps, the cruise).
  // So cT sum O_i^2 + c eps |v - w|^2 <= 4 cT O_hi^2 - D W - c W^2 - c W^2 / eps leaves that much thrust.
  const double W = margin.wind, c = params.aero.quadratic_drag, cT = params.vehicle.cT;
  const double eps = W / std::max(cruise, W);
  const double hi = (1.0 - mission.bounds.rotor_margin) * params.vehicle.rotor_speed_max;
  const double full = 4.0 * cT * hi * hi;
  PathConstraint pc;
  for (int i = 0; i < 4; ++i) pc.add(os::O1 + i, 0.0, cT);
  if (c > 0.0)
    for (int i = 0; i < 3; ++i) pc.add(os::vx + i, mission.wind(i), c * eps);
  pc.lower = -2e19;
  pc.upper = full - *std::max_element(params.aero.linear_drag.begin(), params.aero.linear_drag.end()) * W - c * W * W - (c > 0.0 ? c * W * W / eps : 0.0);
  pc.scale = full;
  return pc;
}

ModelPattern::ModelPattern(const OcpModel& model) {
  std::mt19937 rng(12345);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int trial = 0; trial < 3; ++trial) {
    std::array<double, kOcpVars> z;
    for (int c = 0; c < kOcpVars; ++c) z[c] = u(rng);
    for (int i = 0; i < 4; ++i) z[os::O1 + i] = 500.0 + 100.0 * u(rng);
    std::array<double, kOcpStates> mu;
    for (double& m : mu) m = u(rng);
    PointGradient grad;
    PointHessian H;
    nested_ad_second_order(model, z.data(), 1.0 + u(rng), mu.data(), grad, H);
    for (int a = 0; a < kOcpVars; ++a)
      for (int b = 0; b <= a; ++b) hess[a][b] = hess[a][b] || H(a, b) != 0.0;
    std::array<AD1, kOcpVars> za;
    for (int c = 0; c < kOcpVars; ++c) za[c] = AD1(z[c], kOcpVars, c);
    std::array<AD1, kOcpStates> f;
    model.dynamics(za.data(), za.data() + kOcpStates, f.data());
    const AD1 L = model.running_cost(za.data(), za.data() + kOcpStates);
    for (int r = 0; r < kOcpStates; ++r)
      for (int c = 0; c < kOcpVars; ++c) jac[r][c] = jac[r][c] || f[r].derivatives()(c) != 0.0;
    for (int c = 0; c < kOcpVars; ++c) cost[c] = cost[c] || L.derivatives()(c) != 0.0;
  }
  for (int a = 0; a < kOcpVars; ++a) {
    bool any = false;
    for (int b = 0; b < kOcpVars; ++b) any = any || (b <= a ? hess[a][b] : hess[b][a]);
    if (any) nonlinear.push_back(a);
  }
}

CollocationNlp::CollocationNlp(const OcpModel& model, const ProblemBounds& bounds, const Layout& layout,
                               std::vector<double> start_point, bool exact_hessian)
    : model_(model),
      bounds_(bounds),
      layout_(layout),
      rows_(layout, bounds.path.size()),
      pattern_(model),
      start_(std::move(start_point)),
      exact_hessian_(exact_hessian) {
  const int N = layout_.collocation_points;
  for (const PathConstraint& pc : bounds_.path)
    for (int t = 0; t < pc.n_terms; ++t) path_diag_[pc.terms[static_cast<std::size_t>(t)].col] = true;
  nodes_.f.resize(N);
  nodes_.df.resize(N);
  nodes_.cost.resize(N);
  nodes_.dcost.resize(N);
}

bool CollocationNlp::get_nlp_info(Ipopt::Index& n, Ipopt::Index& m, Ipopt::Index& nnz_jac_g,
                                  Ipopt::Index& nnz_h_lag, IndexStyleEnum& index_style) {
  n = layout_.variables();
  m = rows_.count();
  nnz_jac_ = 0;
  jacobian(nullptr, nullptr, nullptr);
  nnz_jac_g = nnz_jac_;
  nnz_hess_ = 0;
  if (exact_hessian_) hessian(nullptr, 0.0, nullptr, nullptr, nullptr, nullptr);
  nnz_h_lag = nnz_hess_;
  index_style = C_STYLE;
  return true;
}

void variable_bounds(const ProblemBounds& bounds, const Layout& layout, double* x_l, double* x_u) {
  const int N = layout.collocation_points;
  for (int i = 0; i <= N; ++i) {
    const int nv = i < N ? kOcpVars : kOcpStates;
    for (int c = 0; c < nv; ++c) {
      x_l[kOcpVars * i + c] = bounds.lower[c];
      x_u[kOcpVars * i + c] = bounds.upper[c];
    }
  }
  for (int c = 0; c < kOcpStates; ++c) {
    x_l[layout.state_col(0) + c] = x_u[layout.state_col(0) + c] = bounds.start[c];
    x_l[layout.state_col(N) + c] = x_u[layout.state_col(N) + c] = bounds.goal[c];
  }
  for (int w = 0; w < static_cast<int>(bounds.waypoints.size()); ++w) {
    const int point = layout.phase_first_point[w + 1];
    for (int c = 0; c < 3; ++c) x_l[layout.state_col(point) + c] = x_u[layout.state_col(point) + c] = bounds.waypoints[w](c);
  }
  for (int p = 0; p < layout.phases; ++p) {
    x_l[layout.duration_col(p)] = bounds.duration_lower;
    x_u[layout.duration_col(p)] = bounds.duration_upper;
  }
  if (layout.phases == 1) {
    x_l[layout.duration_col(0)] = bounds.total_lower;
    x_u[layout.duration_col(0)] = bounds.total_upper;
  }
}

bool CollocationNlp::get_bounds_info(Ipopt::Index n, Ipopt::Number* x_l, Ipopt::Number* x_u, Ipopt::Index m,
                                     Ipopt::Number* g_l, Ipopt::Number* g_u) {
  variable_bounds(bounds_, layout_, x_l, x_u);
  (void)n;
  DefectBlock{layout_, rows_, bounds_, pattern_}.bounds(g_l, g_u);
  for (std::size_t k = 0; k < bounds_.path.size(); ++k) PathBlock{layout_, rows_, bounds_.path[k], static_cast<int>(k)}.bounds(g_l, g_u);
  TotalTimeBlock{layout_, rows_, bounds_}.bounds(g_l, g_u);
  return m == rows_.count();
}

bool CollocationNlp::get_starting_point(Ipopt::Index n, bool init_x, Ipopt::Number* x, bool init_z, Ipopt::Number* z_L,
                                        Ipopt::Number* z_U, Ipopt::Index m, bool init_lambda, Ipopt::Number* lambda) {
  if (!init_x || static_cast<int>(start_.size()) != n) return false;
  std::copy(start_.begin(), start_.end(), x);
  const Multipliers& w = start_multipliers_;
  if (init_z || init_lambda) {
    if (static_cast<int>(w.z_lower.size()) != n || static_cast<int>(w.z_upper.size()) != n ||
        static_cast<int>(w.lambda.size()) != m)
      return false;
    if (init_z) {
      std::copy(w.z_lower.begin(), w.z_lower.end(), z_L);
      std::copy(w.z_upper.begin(), w.z_upper.end(), z_U);
    }
    if (init_lambda) std::copy(w.lambda.begin(), w.lambda.end(), lambda);
  }
  return true;
}

bool CollocationNlp::get_scaling_parameters(Ipopt::Number& obj_scaling, bool& use_x_scaling, Ipopt::Index,
                                            Ipopt::Number* x_scaling, bool& use_g_scaling, Ipopt::Index,
                                            Ipopt::Number* g_scaling) {
  obj_scaling = bounds_.objective_scale;
  use_x_scaling = true;
  use_g_scaling = true;
  const int N = layout_.collocation_points;
  for (int i = 0; i <= N; ++i) {
    const int nv = i < N ? kOcpVars : kOcpStates;
    for (int c = 0; c < nv; ++c) x_scaling[kOcpVars * i + c] = 1.0 / bounds_.scale[c];
  }
  for (int p = 0; p < layout_.phases; ++p) x_scaling[layout_.duration_col(p)] = 1.0 / bounds_.duration_scale;
  DefectBlock{layout_, rows_, bounds_, pattern_}.scaling(g_scaling);
  for (std::size_t k = 0; k < bounds_.path.size(); ++k) PathBlock{layout_, rows_, bounds_.path[k], static_cast<int>(k)}.scaling(g_scaling);
  TotalTimeBlock{layout_, rows_, bounds_}.scaling(g_scaling);
  return true;
}

void CollocationNlp::evaluate_nodes(const double* z) {
  const int n = layout_.variables();
  if (static_cast<int>(z_.size()) == n && std::equal(z_.begin(), z_.end(), z)) return;
  z_.assign(z, z + n);
  std::array<AD1, kOcpVars> za;
  std::array<AD1, kOcpStates> f;
  for (int i = 0; i < layout_.collocation_points; ++i) {
    const double* zi = z + layout_.state_col(i);
    for (int c = 0; c < kOcpVars; ++c) za[c] = AD1(zi[c], kOcpVars, c);
    model_.dynamics(za.data(), za.data() + kOcpStates, f.data());
    const AD1 L = model_.running_cost(za.data(), za.data() + kOcpStates);
    for (int r = 0; r < kOcpStates; ++r) {
      nodes_.f[i](r) = f[r].value();
      nodes_.df[i].row(r) = f[r].derivatives().transpose();
    }
    nodes_.cost[i] = L.value();
    nodes_.dcost[i] = L.derivatives();
  }
}

bool CollocationNlp::eval_f(Ipopt::Index, const Ipopt::Number* x, bool, Ipopt::Number& obj_value) {
  evaluate_nodes(x);
  double J = 0.0;
  for (const IntervalLayout& iv : layout_.intervals) {
    const double T = phase_duration(x, iv.phase);
    for (int l = 0; l < iv.points; ++l) J += T * quadrature_weight(iv, l) * nodes_.cost[iv.first + l];
  }
  obj_value = J;
  return std::isfinite(J);
}

bool CollocationNlp::eval_grad_f(Ipopt::Index n, const Ipopt::Number* x, bool, Ipopt::Number* grad_f) {
  evaluate_nodes(x);
  std::fill(grad_f, grad_f + n, 0.0);
  for (const IntervalLayout& iv : layout_.intervals) {
    const double T = phase_duration(x, iv.phase);
    for (int l = 0; l < iv.points; ++l) {
      const int i = iv.first + l;
      const double w = quadrature_weight(iv, l);
      for (int c = 0; c < kOcpVars; ++c) grad_f[layout_.state_col(i) + c] += T * w * nodes_.dcost[i](c);
      grad_f[layout_.duration_col(iv.phase)] += w * nodes_.cost[i];
    }
  }
  return true;
}

bool CollocationNlp::eval_g(Ipopt::Index, const Ipopt::Number* x, bool, Ipopt::Index m, Ipopt::Number* g) {
  evaluate_nodes(x);
  DefectBlock{layout_, rows_, bounds_, pattern_}.values(nodes_, x, g);
  for (std::size_t k = 0; k < bounds_.path.size(); ++k) PathBlock{layout_, rows_, bounds_.path[k], static_cast<int>(k)}.values(x, g);
  TotalTimeBlock{layout_, rows_, bounds_}.values(x, g);
  return m == rows_.count();
}

void CollocationNlp::jacobian(Ipopt::Index* iRow, Ipopt::Index* jCol, Ipopt::Number* values) const {
  Triplets emit{iRow, jCol, values};
  const bool want = values != nullptr;
  const double* z = want ? z_.data() : nullptr;
  DefectBlock{layout_, rows_, bounds_, pattern_}.jacobian(nodes_, z, want, emit);
  for (std::size_t k = 0; k < bounds_.path.size(); ++k) PathBlock{layout_, rows_, bounds_.path[k], static_cast<int>(k)}.jacobian(z, want, emit);
  TotalTimeBlock{layout_, rows_, bounds_}.jacobian(emit);
  if (!iRow && !values) const_cast<CollocationNlp*>(this)->nnz_jac_ = emit.count;
}

void CollocationNlp::jacobian_transpose_times(const double* values, const double* lambda, double* out) const {
  std::fill(out, out + layout_.variables(), 0.0);
  Triplets emit{nullptr, nullptr, nullptr};
  emit.stored = values;
  emit.lambda = lambda;
  emit.product = out;
  DefectBlock{layout_, rows_, bounds_, pattern_}.jacobian(nodes_, nullptr, false, emit);
  for (std::size_t k = 0; k < bounds_.path.size(); ++k) PathBlock{layout_, rows_, bounds_.path[k], static_cast<int>(k)}.jacobian(nullptr, false, emit);
  TotalTimeBlock{layout_, rows_, bounds_}.jacobian(emit);
}

bool CollocationNlp::eval_jac_g(Ipopt::Index, const Ipopt::Number* x, bool, Ipopt::Index, Ipopt::Index nele_jac,
                                Ipopt::Index* iRow, Ipopt::Index* jCol, Ipopt::Number* values) {
  if (values == nullptr) {
    jacobian(iRow, jCol, nullptr);
    return true;
  }
  evaluate_nodes(x);
  jacobian(nullptr, nullptr, values);
  return nele_jac == nnz_jac_;
}

void CollocationNlp::hessian(const double* z, double obj_factor, const double* lambda, Ipopt::Index* iRow,
                             Ipopt::Index* jCol, Ipopt::Number* values) const {
  Triplets emit{iRow, jCol, values};
  const bool want = values != nullptr;
  const bool path = !bounds_.path.empty();
  std::array<bool, kOcpVars> grad_pattern{};
  for (int c = 0; c < kOcpVars; ++c) {
    grad_pattern[c] = pattern_.cost[c];
    for (int r = 0; r < kOcpStates; ++r) grad_pattern[c] = grad_pattern[c] || pattern_.jac[r][c];
  }
  PointGradient grad = PointGradient::Zero();
  PointHessian hess = PointHessian::Zero();
  std::array<double, kOcpStates> mu{};
  for (const IntervalLayout& iv : layout_.intervals) {
    const double T = want ? phase_duration(z, iv.phase) : 0.0;
    for (int l = 0; l < iv.points; ++l) {
      const int i = iv.first + l;
      std::array<double, kOcpVars> path_diag{};
      if (want) {
        DefectBlock{layout_, rows_, bounds_, pattern_}.multipliers(iv, i, lambda, mu.data());
        const double w_cost = obj_factor * quadrature_weight(iv, l);
        // Gradient from the cached first derivatives, Hessian in closed form (model_hessian.hpp).
        const double* zi = z + layout_.state_col(i);
        lagrangian_hessian(model_, zi, w_cost, mu.data(), hess);
        Eigen::Map<const Eigen::Matrix<double, kOcpStates, 1>> m(mu.data());
        grad = w_cost * nodes_.dcost[i] - nodes_.df[i].transpose() * m;
        for (std::size_t k = 0; k < bounds_.path.size(); ++k)
          PathBlock{layout_, rows_, bounds_.path[k], static_cast<int>(k)}.add_diagonal(i, lambda, path_diag);
      }
      const int base = layout_.state_col(i);
      for (int a = 0; a < kOcpVars; ++a)
        for (int b = 0; b <= a; ++b) {
          const bool path_entry = path && a == b && path_diag_[a];
          if (!pattern_.hess[a][b] && !path_entry) continue;
          emit(base + a, base + b, want ? T * hess(a, b) + (path_entry ? path_diag[a] : 0.0) : 0.0);
        }
      for (int a = 0; a < kOcpVars; ++a)
        if (grad_pattern[a]) emit(layout_.duration_col(iv.phase), base + a, want ? grad(a) : 0.0);
    }
  }
  if (!iRow && !values) const_cast<CollocationNlp*>(this)->nnz_hess_ = emit.count;
}

bool CollocationNlp::eval_h(Ipopt::Index, const Ipopt::Number* x, bool, Ipopt::Number obj_factor, Ipopt::Index,
                            const Ipopt::Number* lambda, bool, Ipopt::Index nele_hess, Ipopt::Index* iRow,
                            Ipopt::Index* jCol, Ipopt::Number* values) {
  if (!exact_hessian_) return false;
  if (values == nullptr) {
    hessian(nullptr, 0.0, nullptr, iRow, jCol, nullptr);
    return true;
  }
  evaluate_nodes(x);  // the gradient part uses the cached first derivatives at x
  hessian(x, obj_factor, lambda, nullptr, nullptr, values);
  return nele_hess == nnz_hess_;
}

void CollocationNlp::finalize_solution(Ipopt::SolverReturn, Ipopt::Index n, const Ipopt::Number* x,
                                       const Ipopt::Number* z_L, const Ipopt::Number* z_U, Ipopt::Index m,
                                       const Ipopt::Number*, const Ipopt::Number* lambda, Ipopt::Number,
                                       const Ipopt::IpoptData*, Ipopt::IpoptCalculatedQuantities*) {
  solution_.assign(x, x + n);
  multipliers_.z_lower.assign(z_L, z_L + n);
  multipliers_.z_upper.assign(z_U, z_U + n);
  multipliers_.lambda.assign(lambda, lambda + m);
}

}  // namespace quadjoule::detail
