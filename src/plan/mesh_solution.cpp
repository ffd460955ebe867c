// What the planner reads off a solved mesh (mesh_solution.hpp).
#include "mesh_solution.hpp"

#include <Eigen/LU>

#include <algorithm>
#include <cmath>

namespace quadjoule::detail {

Trajectory make_trajectory(const Params& params, const Layout& layout, const std::vector<double>& z, double control_limit,
                           const Vec3& wind) {
  std::vector<TrajectoryInterval> out;
  std::vector<double> phase_t0(layout.phases, 0.0);
  for (int p = 1; p < layout.phases; ++p) phase_t0[p] = phase_t0[p - 1] + z[layout.duration_col(p - 1)];
  for (const IntervalLayout& iv : layout.intervals) {
    const double T = z[layout.duration_col(iv.phase)];
    TrajectoryInterval ti;
    ti.t0 = phase_t0[iv.phase] + T * iv.s0;
    ti.t1 = phase_t0[iv.phase] + T * (iv.s0 + iv.h);
    ti.state_tau = iv.rule->support;
    ti.state_bary = iv.rule->bary;
    ti.control_tau = iv.rule->points;
    ti.control_bary = barycentric_weights(iv.rule->points);
    ti.states.resize(iv.points + 1, kOcpStates);
    ti.controls.resize(iv.points, kOcpControls);
    for (int j = 0; j <= iv.points; ++j)
      for (int c = 0; c < kOcpStates; ++c) ti.states(j, c) = z[layout.state_col(iv.first + j) + c];
    for (int j = 0; j < iv.points; ++j)
      for (int c = 0; c < kOcpControls; ++c) ti.controls(j, c) = z[layout.control_col(iv.first + j) + c];
    out.push_back(std::move(ti));
  }
  return Trajectory(params, std::move(out), control_limit, wind);
}

double interval_error(const OcpModel& model, const IntervalLayout& iv, const Layout& layout,
                      const std::vector<double>& z, RuleCache& rules) {
  const int n = iv.points;
  const LgrRule& fine = rules.get(n + 1);
  const double T = z[layout.duration_col(iv.phase)];
  Eigen::MatrixXd X(n + 1, kOcpStates), U(n, kOcpControls);
  for (int j = 0; j <= n; ++j)
    for (int c = 0; c < kOcpStates; ++c) X(j, c) = z[layout.state_col(iv.first + j) + c];
  for (int j = 0; j < n; ++j)
    for (int c = 0; c < kOcpControls; ++c) U(j, c) = z[layout.control_col(iv.first + j) + c];
  const Eigen::VectorXd control_bary = barycentric_weights(iv.rule->points);
  Eigen::MatrixXd Xbar(n + 2, kOcpStates), F(n + 1, kOcpStates);
  for (int l = 0; l <= n + 1; ++l) Xbar.row(l) = lagrange_row(iv.rule->support, iv.rule->bary, fine.support(l)) * X;
  for (int l = 0; l <= n; ++l) {
    const Eigen::Matrix<double, 1, kOcpControls> u = lagrange_row(iv.rule->points, control_bary, fine.points(l)) * U;
    const Eigen::Matrix<double, 1, kOcpStates> x = Xbar.row(l);
    Eigen::Matrix<double, 1, kOcpStates> f;
    model.dynamics(x.data(), u.data(), f.data());
    F.row(l) = f;
  }
  const Eigen::MatrixXd integral = fine.D.rightCols(n + 1).partialPivLu().solve(F) * (0.5 * iv.h * T);
  double err = 0.0;
  for (int c = 0; c < kOcpStates; ++c) {
    const double denom = 1.0 + Xbar.col(c).cwiseAbs().maxCoeff();
    for (int l = 1; l <= n + 1; ++l)
      err = std::max(err, std::abs(Xbar(0, c) + integral(l - 1, c) - Xbar(l, c)) / denom);
  }
  return err;
}

double mesh_energy(const OcpModel& model, const Layout& layout, const std::vector<double>& z) {
  double J = 0.0;
  for (const IntervalLayout& iv : layout.intervals)
    for (int l = 0; l < iv.points; ++l) {
      const double* zi = z.data() + layout.state_col(iv.first + l);
      J += z[layout.duration_col(iv.phase)] * 0.5 * iv.h * iv.rule->weights(l) * model.running_cost(zi, zi + kOcpStates);
    }
  return J;
}

MultiplierDensity::MultiplierDensity(const Layout& layout, const std::vector<double>& z, const Multipliers& mult,
                                     int path_families)
    : families_(path_families) {
  const RowMap rows(layout, static_cast<std::size_t>(path_families));
  std::vector<double> phase_t0(layout.phases, 0.0);
  for (int p = 1; p < layout.phases; ++p) phase_t0[p] = phase_t0[p - 1] + z[layout.duration_col(p - 1)];
  for (const IntervalLayout& iv : layout.intervals) {
    const double T = z[layout.duration_col(iv.phase)];
    for (int l = 0; l < iv.points; ++l) {
      const int i = iv.first + l;
      const double w = 0.5 * iv.h * T * iv.rule->weights(l);
      Sample smp;
      smp.t = phase_t0[iv.phase] + T * (iv.s0 + 0.5 * (iv.rule->points(l) + 1.0) * iv.h);
      smp.phase = iv.phase;
      for (int c = 0; c < kOcpVars; ++c) {
        smp.zl[c] = mult.z_lower[layout.state_col(i) + c] / w;
        smp.zu[c] = mult.z_upper[layout.state_col(i) + c] / w;
      }
      for (int r = 0; r < kOcpStates; ++r) smp.costate[r] = mult.lambda[rows.defect(i, r)] / (w / (0.5 * T * iv.h));
      smp.path.resize(families_);
      for (int k = 0; k < families_; ++k) smp.path[k] = i > 0 ? mult.lambda[rows.path(k, i)] / w : 0.0;
      samples_.push_back(std::move(smp));
    }
  }
  // The samples are in time order by construction: intervals in order, LGR points ascending in each.
  for (int p = 0; p < layout.phases; ++p) {
    durations_zl_.push_back(mult.z_lower[layout.duration_col(p)]);
    durations_zu_.push_back(mult.z_upper[layout.duration_col(p)]);
  }
  if (rows.total_time) total_time_lambda_ = mult.lambda[rows.total_time_row()];
}

Multipliers MultiplierDensity::on(const Layout& layout, const std::vector<double>& durations) const {
  const RowMap rows(layout, static_cast<std::size_t>(families_));
  Multipliers out;
  out.z_lower.assign(layout.variables(), 0.0);
  out.z_upper.assign(layout.variables(), 0.0);
  out.lambda.assign(rows.count(), 0.0);
  std::vector<double> phase_t0(layout.phases, 0.0);
  for (int p = 1; p < layout.phases; ++p) phase_t0[p] = phase_t0[p - 1] + durations[p - 1];
  for (const IntervalLayout& iv : layout.intervals) {
    const double T = durations[iv.phase];
    for (int l = 0; l < iv.points; ++l) {
      const int i = iv.first + l;
      const double w = 0.5 * iv.h * T * iv.rule->weights(l);
      const double t = phase_t0[iv.phase] + T * (iv.s0 + 0.5 * (iv.rule->points(l) + 1.0) * iv.h);
      const Sample smp = at(t, iv.phase);
      for (int c = 0; c < kOcpVars; ++c) {
        out.z_lower[layout.state_col(i) + c] = smp.zl[c] * w;
        out.z_upper[layout.state_col(i) + c] = smp.zu[c] * w;
      }
      for (int r = 0; r < kOcpStates; ++r) out.lambda[rows.defect(i, r)] = smp.costate[r] * (w / (0.5 * T * iv.h));
      for (int k = 0; k < families_ && i > 0; ++k) out.lambda[rows.path(k, i)] = smp.path[k] * w;
    }
  }
  for (int p = 0; p < layout.phases; ++p) {
    out.z_lower[layout.duration_col(p)] = durations_zl_[p];
    out.z_upper[layout.duration_col(p)] = durations_zu_[p];
  }
  if (rows.total_time) out.lambda[rows.total_time_row()] = total_time_lambda_;
  return out;
}

MultiplierDensity::Sample MultiplierDensity::at(double t, int phase) const {
  const auto it = std::lower_bound(samples_.begin(), samples_.end(), t, [](const Sample& x, double v) { return x.t < v; });
  const Sample* hi = it == samples_.end() ? &samples_.back() : &*it;
  const Sample* lo = it == samples_.begin() ? &samples_.front() : &*(it - 1);
  if (lo->phase != phase) lo = hi;
  if (hi->phase != phase) hi = lo;
  const double f = hi->t > lo->t ? std::clamp((t - lo->t) / (hi->t - lo->t), 0.0, 1.0) : 0.0;
  Sample out = *lo;
  for (int c = 0; c < kOcpVars; ++c) {
    out.zl[c] += f * (hi->zl[c] - lo->zl[c]);
    out.zu[c] += f * (hi->zu[c] - lo->zu[c]);
  }
  for (int r = 0; r < kOcpStates; ++r) out.costate[r] += f * (hi->costate[r] - lo->costate[r]);
  for (int k = 0; k < families_; ++k) out.path[k] += f * (hi->path[k] - lo->path[k]);
  return out;
}

}  // namespace quadjoule::detail
