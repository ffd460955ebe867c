#include "collocation_nlp.hpp"

#include <unsupported/Eigen/AutoDiff>

#include <algorithm>
#include <cmath>
#include <random>

namespace quadjoule::detail {

namespace {
using Grad = Eigen::Matrix<double, kOcpVars, 1>;
using AD1 = Eigen::AutoDiffScalar<Grad>;
using AD2 = Eigen::AutoDiffScalar<Eigen::Matrix<AD1, kOcpVars, 1>>;
constexpr double kInf = 2e19;

/// Writes sparse entries in one fixed order: the structure (rows, cols), the values, or just the count.
struct Triplets {
  Ipopt::Index* rows;
  Ipopt::Index* cols;
  Ipopt::Number* values;
  int count = 0;
  void operator()(int row, int col, double value) {
    if (rows) {
      rows[count] = row;
      cols[count] = col;
    }
    if (values) values[count] = value;
    ++count;
  }
};

/// psi(z) = w_cost L(z) - sum_r mu_r f_r(z) with its gradient and Hessian by nested forward AD.
void second_order(const OcpModel& model, const double* z, double w_cost, const double* mu, Grad& grad,
                  Eigen::Matrix<double, kOcpVars, kOcpVars>& hess) {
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
/// Hessian of psi restricted to the K variables `idx` that enter the model nonlinearly: nested AD with K
/// directions instead of 20 (the cost of nested AD grows as the square of the directions).
template <int K>
void hessian_subset(const OcpModel& model, const double* z, double w_cost, const double* mu, const std::vector<int>& idx,
                    Eigen::Matrix<double, K, K>& H) {
  using A1 = Eigen::AutoDiffScalar<Eigen::Matrix<double, K, 1>>;
  using A2 = Eigen::AutoDiffScalar<Eigen::Matrix<A1, K, 1>>;
  std::array<A2, kOcpVars> zz;
  for (int c = 0; c < kOcpVars; ++c) {
    zz[c].value() = A1(z[c]);
    zz[c].derivatives() = Eigen::Matrix<A1, K, 1>::Constant(A1(0.0));
  }
  for (int j = 0; j < K; ++j) {
    zz[idx[j]].value() = A1(z[idx[j]], K, j);
    zz[idx[j]].derivatives()(j) = A1(1.0);
  }
  std::array<A2, kOcpStates> f;
  model.dynamics(zz.data(), zz.data() + kOcpStates, f.data());
  A2 psi = w_cost * model.running_cost(zz.data(), zz.data() + kOcpStates);
  for (int r = 0; r < kOcpStates; ++r)
    if (mu[r] != 0.0) psi = psi - mu[r] * f[r];
  for (int a = 0; a < K; ++a) H.row(a) = psi.derivatives()(a).derivatives().transpose();
}
constexpr int kNonlinearVars = 14;  ///< angles, rates, rotor speeds and rotor accelerations of OcpModel

}  // namespace

ModelPattern::ModelPattern(const OcpModel& model) {
  std::mt19937 rng(12345);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int trial = 0; trial < 3; ++trial) {
    std::array<double, kOcpVars> z;
    for (int c = 0; c < kOcpVars; ++c) z[c] = u(rng);
    for (int i = 0; i < 4; ++i) z[os::O1 + i] = 500.0 + 100.0 * u(rng);
    std::array<double, kOcpStates> mu;
    for (double& m : mu) m = u(rng);
    Grad grad;
    Eigen::Matrix<double, kOcpVars, kOcpVars> H;
    second_order(model, z.data(), 1.0 + u(rng), mu.data(), grad, H);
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

CollocationNlp::CollocationNlp(const OcpModel& model, const Mission& mission, const ProblemBounds& bounds,
                               const Layout& layout, std::vector<double> start_point, bool exact_hessian)
    : model_(model),
      mission_(mission),
      bounds_(bounds),
      layout_(layout),
      pattern_(model),
      start_(std::move(start_point)),
      exact_hessian_(exact_hessian) {
  const int N = layout_.collocation_points;
  obstacle_rows_ = static_cast<int>(mission_.spheres.size() + mission_.cylinders.size()) * std::max(0, N - 1);
  constraints_ = kOcpStates * N + obstacle_rows_ + (layout_.phases > 1 ? 1 : 0);
  f_.resize(N);
  df_.resize(N);
  cost_.resize(N);
  dcost_.resize(N);
}

bool CollocationNlp::get_nlp_info(Ipopt::Index& n, Ipopt::Index& m, Ipopt::Index& nnz_jac_g,
                                  Ipopt::Index& nnz_h_lag, IndexStyleEnum& index_style) {
  n = layout_.variables();
  m = constraints_;
  nnz_jac_ = 0;
  jacobian(nullptr, nullptr, nullptr);
  nnz_jac_g = nnz_jac_;
  nnz_hess_ = 0;
  if (exact_hessian_) hessian(nullptr, 0.0, nullptr, nullptr, nullptr, nullptr);
  nnz_h_lag = nnz_hess_;
  index_style = C_STYLE;
  return true;
}

bool CollocationNlp::get_bounds_info(Ipopt::Index n, Ipopt::Number* x_l, Ipopt::Number* x_u, Ipopt::Index m,
                                     Ipopt::Number* g_l, Ipopt::Number* g_u) {
  const int N = layout_.collocation_points;
  for (int i = 0; i <= N; ++i) {
    const int nv = i < N ? kOcpVars : kOcpStates;
    for (int c = 0; c < nv; ++c) {
      x_l[kOcpVars * i + c] = bounds_.lower[c];
      x_u[kOcpVars * i + c] = bounds_.upper[c];
    }
  }
  for (int c = 0; c < kOcpStates; ++c) {
    x_l[layout_.state_col(0) + c] = x_u[layout_.state_col(0) + c] = bounds_.start[c];
    x_l[layout_.state_col(N) + c] = x_u[layout_.state_col(N) + c] = bounds_.goal[c];
  }
  for (int w = 0; w < static_cast<int>(bounds_.waypoints.size()); ++w) {
    const int point = layout_.phase_first_point[w + 1];
    for (int c = 0; c < 3; ++c) x_l[layout_.state_col(point) + c] = x_u[layout_.state_col(point) + c] = bounds_.waypoints[w](c);
  }
  for (int p = 0; p < layout_.phases; ++p) {
    x_l[layout_.duration_col(p)] = bounds_.duration_lower;
    x_u[layout_.duration_col(p)] = bounds_.duration_upper;
  }
  if (layout_.phases == 1) {
    x_l[layout_.duration_col(0)] = bounds_.total_lower;
    x_u[layout_.duration_col(0)] = bounds_.total_upper;
  }
  (void)n;
  int row = 0;
  for (; row < kOcpStates * N; ++row) g_l[row] = g_u[row] = 0.0;
  for (const auto& s : mission_.spheres)
    for (int i = 1; i < N; ++i, ++row) {
      g_l[row] = s.radius * s.radius;
      g_u[row] = kInf;
    }
  for (const auto& c : mission_.cylinders)
    for (int i = 1; i < N; ++i, ++row) {
      g_l[row] = c.radius * c.radius;
      g_u[row] = kInf;
    }
  if (layout_.phases > 1) {
    g_l[row] = bounds_.total_lower;
    g_u[row] = bounds_.total_upper;
    ++row;
  }
  return row == m;
}

bool CollocationNlp::get_starting_point(Ipopt::Index n, bool init_x, Ipopt::Number* x, bool init_z, Ipopt::Number*,
                                        Ipopt::Number*, Ipopt::Index, bool init_lambda, Ipopt::Number*) {
  if (!init_x || init_z || init_lambda || static_cast<int>(start_.size()) != n) return false;
  std::copy(start_.begin(), start_.end(), x);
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
  int row = 0;
  for (int i = 0; i < N; ++i)
    for (int r = 0; r < kOcpStates; ++r) g_scaling[row++] = 1.0 / bounds_.scale[r];
  for (; row < constraints_; ++row) g_scaling[row] = 1.0 / (bounds_.scale[0] * bounds_.scale[0]);
  if (layout_.phases > 1) g_scaling[constraints_ - 1] = 1.0 / bounds_.duration_scale;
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
      f_[i](r) = f[r].value();
      df_[i].row(r) = f[r].derivatives().transpose();
    }
    cost_[i] = L.value();
    dcost_[i] = L.derivatives();
  }
}

bool CollocationNlp::eval_f(Ipopt::Index, const Ipopt::Number* x, bool, Ipopt::Number& obj_value) {
  evaluate_nodes(x);
  double J = 0.0;
  for (const IntervalLayout& iv : layout_.intervals) {
    const double T = phase_duration(x, iv.phase);
    for (int l = 0; l < iv.points; ++l) J += T * quadrature_weight(iv, l) * cost_[iv.first + l];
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
      for (int c = 0; c < kOcpVars; ++c) grad_f[layout_.state_col(i) + c] += T * w * dcost_[i](c);
      grad_f[layout_.duration_col(iv.phase)] += w * cost_[i];
    }
  }
  return true;
}

bool CollocationNlp::eval_g(Ipopt::Index, const Ipopt::Number* x, bool, Ipopt::Index m, Ipopt::Number* g) {
  evaluate_nodes(x);
  const int N = layout_.collocation_points;
  for (const IntervalLayout& iv : layout_.intervals) {
    const double scale = 0.5 * iv.h * phase_duration(x, iv.phase);
    for (int l = 0; l < iv.points; ++l) {
      const int i = iv.first + l;
      for (int r = 0; r < kOcpStates; ++r) {
        double d = 0.0;
        for (int j = 0; j <= iv.points; ++j) d += iv.rule->D(l, j) * x[layout_.state_col(iv.first + j) + r];
        g[kOcpStates * i + r] = d - scale * f_[i](r);
      }
    }
  }
  int row = kOcpStates * N;
  for (const auto& s : mission_.spheres)
    for (int i = 1; i < N; ++i) {
      const double* p = x + layout_.state_col(i);
      g[row++] = (Vec3(p[0], p[1], p[2]) - s.center).squaredNorm();
    }
  for (const auto& c : mission_.cylinders)
    for (int i = 1; i < N; ++i) {
      const double* p = x + layout_.state_col(i);
      g[row++] = (p[0] - c.x) * (p[0] - c.x) + (p[1] - c.y) * (p[1] - c.y);
    }
  if (layout_.phases > 1) {
    double total = 0.0;
    for (int p = 0; p < layout_.phases; ++p) total += phase_duration(x, p);
    g[row++] = total;
  }
  return row == m;
}

void CollocationNlp::jacobian(Ipopt::Index* iRow, Ipopt::Index* jCol, Ipopt::Number* values) const {
  Triplets emit{iRow, jCol, values};
  const bool want = values != nullptr;
  const double* z = want ? z_.data() : nullptr;
  const int N = layout_.collocation_points;
  for (const IntervalLayout& iv : layout_.intervals) {
    const double T = want ? phase_duration(z, iv.phase) : 0.0;
    const double scale = 0.5 * iv.h * T;
    for (int l = 0; l < iv.points; ++l) {
      const int i = iv.first + l;
      for (int r = 0; r < kOcpStates; ++r) {
        const int row = kOcpStates * i + r;
        for (int j = 0; j <= iv.points; ++j) {
          double v = 0.0;
          if (want) {
            v = iv.rule->D(l, j);
            if (j == l) v -= scale * df_[i](r, r);
          }
          emit(row, layout_.state_col(iv.first + j) + r, v);
        }
        for (int c = 0; c < kOcpVars; ++c) {
          if (!pattern_.jac[r][c] || c == r) continue;
          emit(row, layout_.state_col(i) + c, want ? -scale * df_[i](r, c) : 0.0);
        }
        emit(row, layout_.duration_col(iv.phase), want ? -0.5 * iv.h * f_[i](r) : 0.0);
      }
    }
  }
  int row = kOcpStates * N;
  for (const auto& s : mission_.spheres)
    for (int i = 1; i < N; ++i, ++row)
      for (int c = 0; c < 3; ++c) emit(row, layout_.state_col(i) + c, want ? 2.0 * (z[layout_.state_col(i) + c] - s.center(c)) : 0.0);
  for (const auto& cy : mission_.cylinders)
    for (int i = 1; i < N; ++i, ++row) {
      emit(row, layout_.state_col(i) + 0, want ? 2.0 * (z[layout_.state_col(i) + 0] - cy.x) : 0.0);
      emit(row, layout_.state_col(i) + 1, want ? 2.0 * (z[layout_.state_col(i) + 1] - cy.y) : 0.0);
    }
  if (layout_.phases > 1)
    for (int p = 0; p < layout_.phases; ++p) emit(row, layout_.duration_col(p), 1.0);
  if (!iRow && !values) const_cast<CollocationNlp*>(this)->nnz_jac_ = emit.count;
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
  const bool obstacles = !mission_.spheres.empty() || !mission_.cylinders.empty();
  const int N = layout_.collocation_points;
  std::array<bool, kOcpVars> grad_pattern{};
  for (int c = 0; c < kOcpVars; ++c) {
    grad_pattern[c] = pattern_.cost[c];
    for (int r = 0; r < kOcpStates; ++r) grad_pattern[c] = grad_pattern[c] || pattern_.jac[r][c];
  }
  Grad grad = Grad::Zero();
  Eigen::Matrix<double, kOcpVars, kOcpVars> hess = Eigen::Matrix<double, kOcpVars, kOcpVars>::Zero();
  std::array<double, kOcpStates> mu{};
  for (const IntervalLayout& iv : layout_.intervals) {
    const double T = want ? phase_duration(z, iv.phase) : 0.0;
    for (int l = 0; l < iv.points; ++l) {
      const int i = iv.first + l;
      Vec3 obstacle_diag = Vec3::Zero();
      if (want) {
        for (int r = 0; r < kOcpStates; ++r) mu[r] = 0.5 * iv.h * lambda[kOcpStates * i + r];
        const double w_cost = obj_factor * quadrature_weight(iv, l);
        if (static_cast<int>(pattern_.nonlinear.size()) == kNonlinearVars) {
          // Gradient from the cached first derivatives, Hessian by nested AD over the nonlinear variables.
          Eigen::Map<const Eigen::Matrix<double, kOcpStates, 1>> m(mu.data());
          grad = w_cost * dcost_[i] - df_[i].transpose() * m;
          Eigen::Matrix<double, kNonlinearVars, kNonlinearVars> Hs;
          hessian_subset<kNonlinearVars>(model_, z + layout_.state_col(i), w_cost, mu.data(), pattern_.nonlinear, Hs);
          for (int a = 0; a < kNonlinearVars; ++a)
            for (int b = 0; b < kNonlinearVars; ++b) hess(pattern_.nonlinear[a], pattern_.nonlinear[b]) = Hs(a, b);
        } else {
          second_order(model_, z + layout_.state_col(i), w_cost, mu.data(), grad, hess);
        }
        if (obstacles && i > 0) {
          int row = kOcpStates * N + (i - 1);
          for (std::size_t s = 0; s < mission_.spheres.size(); ++s, row += N - 1) obstacle_diag += Vec3::Constant(2.0 * lambda[row]);
          for (std::size_t c = 0; c < mission_.cylinders.size(); ++c, row += N - 1)
            obstacle_diag += Vec3(2.0 * lambda[row], 2.0 * lambda[row], 0.0);
        }
      }
      const int base = layout_.state_col(i);
      for (int a = 0; a < kOcpVars; ++a)
        for (int b = 0; b <= a; ++b) {
          const bool obstacle_entry = obstacles && a == b && a < 3;
          if (!pattern_.hess[a][b] && !obstacle_entry) continue;
          emit(base + a, base + b, want ? T * hess(a, b) + (obstacle_entry ? obstacle_diag(a) : 0.0) : 0.0);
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

void CollocationNlp::finalize_solution(Ipopt::SolverReturn status, Ipopt::Index n, const Ipopt::Number* x,
                                       const Ipopt::Number*, const Ipopt::Number*, Ipopt::Index, const Ipopt::Number*,
                                       const Ipopt::Number*, Ipopt::Number obj_value, const Ipopt::IpoptData*,
                                       Ipopt::IpoptCalculatedQuantities*) {
  status_ = status;
  solution_.assign(x, x + n);
  objective_ = obj_value;
}

}  // namespace quadjoule::detail
