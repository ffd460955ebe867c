// DenseQpSolver::solve on condensed-MPC-shaped QPs: horizon N = 4, 10, 20 (n = 3N inputs), 8 rotor rows
// per step (two-sided bounds on four rotor shares of the absolute moment) plus box bounds on the increments
// (m = 14N), bounds set so that about half of the horizon steps have an active row. Each benchmark cycles
// through 64 problems whose f and b drift smoothly (as successive receding-horizon problems do), cold
// (every solve from scratch) and warm (from the previous solve's active set). Reported: median over 5
// repetitions, the worst single solve ("worst_us", with its max over repetitions), mean active-set changes
// per solve and mean active rows.
#include <benchmark/benchmark.h>

#include <Eigen/Cholesky>
#include <Eigen/Dense>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <numbers>
#include <random>
#include <vector>

#include "quadjoule/control/qp.hpp"

using Eigen::MatrixXd;
using Eigen::VectorXd;
using namespace quadjoule;

namespace {

struct Qp {
  MatrixXd H, A;
  VectorXd f, b;
};

MatrixXd gaussian(std::mt19937_64& rng, int rows, int cols) {
  std::normal_distribution<double> g;
  MatrixXd M(rows, cols);
  for (int j = 0; j < cols; ++j)
    for (int i = 0; i < rows; ++i) M(i, j) = g(rng);
  return M;
}

/// Condensed horizon: du (3 per step), u_j = u_prev + sum_{k<=j} du_k, outputs G du with G(i, j) =
/// Phi^(i-j) Gamma; cost |G du - e|_Q^2 + rho |du|^2; rows lo <= W u_j <= hi and |du| <= du_max, where the
/// bounds are `tightness` times the reach of the unconstrained solution.
Qp mpc_qp(int horizon, double tightness) {
  std::mt19937_64 rng(1234 + horizon);
  const int n = 3 * horizon;
  const MatrixXd Phi = 0.9 * MatrixXd::Identity(3, 3) + 0.05 * gaussian(rng, 3, 3);  // stable
  const MatrixXd Gamma = 0.1 * gaussian(rng, 3, 3) + 0.2 * MatrixXd::Identity(3, 3);
  MatrixXd G = MatrixXd::Zero(n, n);
  MatrixXd power = MatrixXd::Identity(3, 3);
  for (int lag = 0; lag < horizon; ++lag) {
    for (int j = 0; j + lag < horizon; ++j) G.block(3 * (j + lag), 3 * j, 3, 3) = power * Gamma;
    power = Phi * power;
  }
  const MatrixXd GQG = G.transpose() * G;  // Q = I
  Qp qp;
  qp.H = GQG + 1e-2 * GQG.diagonal().maxCoeff() * MatrixXd::Identity(n, n);
  qp.H = 0.5 * (qp.H + qp.H.transpose()).eval();
  VectorXd e(n);
  const Eigen::Vector3d step_ref(2.0, -1.5, 0.5);  // an attitude step: large moments early, small later
  for (int k = 0; k < horizon; ++k) e.segment(3 * k, 3) = step_ref;
  qp.f = -G.transpose() * e;

  MatrixXd W(4, 3);
  W << 1, 1, 1, -1, 1, -1, -1, -1, 1, 1, -1, -1;
  const VectorXd du_free = qp.H.llt().solve(-qp.f);
  // Rotor rows of the first half of the horizon bound W u_j at `tightness` times the unconstrained
  // solution's largest share there, those of the second half at twice the largest share over the horizon.
  std::vector<double> share(horizon);
  Eigen::Vector3d u_free = Eigen::Vector3d::Zero();  // u_prev = 0
  for (int j = 0; j < horizon; ++j) {
    u_free += du_free.segment(3 * j, 3);
    share[j] = (W * u_free).cwiseAbs().maxCoeff();
  }
  const double reach = *std::max_element(share.begin(), share.end());
  const int m = 14 * horizon;
  qp.A = MatrixXd::Zero(m, n);
  qp.b = VectorXd::Zero(m);
  for (int j = 0; j < horizon; ++j) {
    const double bound = 2 * j < horizon ? tightness * std::max(share[j], 0.1 * reach) : 2.0 * reach;
    for (int r = 0; r < 4; ++r) {
      for (int k = 0; k <= j; ++k) {
        qp.A.block(8 * j + r, 3 * k, 1, 3) = W.row(r);
        qp.A.block(8 * j + 4 + r, 3 * k, 1, 3) = -W.row(r);
      }
      qp.b(8 * j + r) = bound;
      qp.b(8 * j + 4 + r) = bound;
    }
  }
  const double du_max = 2.0 * du_free.cwiseAbs().maxCoeff();
  for (int i = 0; i < n; ++i) {
    qp.A(8 * horizon + 2 * i, i) = 1.0;
    qp.A(8 * horizon + 2 * i + 1, i) = -1.0;
    qp.b(8 * horizon + 2 * i) = du_max;
    qp.b(8 * horizon + 2 * i + 1) = du_max;
  }
  return qp;
}

/// Horizon steps with at least one active row (rotor rows of step j, or the box rows of its increments).
int active_steps(const DenseQpSolver& solver, int horizon) {
  std::vector<char> step_active(horizon, 0);
  for (int i = 0; i < solver.active_count(); ++i) {
    const int row = solver.active_set()(i);
    step_active[row < 8 * horizon ? row / 8 : (row - 8 * horizon) / 6] = 1;
  }
  return static_cast<int>(std::count(step_active.begin(), step_active.end(), 1));
}

/// 64 problems drifting smoothly around the base problem.
std::vector<Qp> problem_ring(int horizon) {
  const Qp base = mpc_qp(horizon, 0.3);
  std::mt19937_64 rng(99);
  // Each entry of f and b drifts by up to 2 % of itself around the ring (about 0.2 % per solve).
  const VectorXd df = 0.02 * base.f.cwiseProduct(gaussian(rng, 3 * horizon, 1));
  const VectorXd db = 0.02 * base.b.cwiseProduct(gaussian(rng, 14 * horizon, 1));
  std::vector<Qp> ring(64, base);
  for (int k = 0; k < 64; ++k) {
    const double phase = std::sin(2.0 * std::numbers::pi * k / 64.0);
    ring[k].f += phase * df;
    ring[k].b += phase * db;
  }
  return ring;
}

void run(benchmark::State& state, bool warm_start) {
  const int horizon = static_cast<int>(state.range(0));
  const std::vector<Qp> ring = problem_ring(horizon);
  QpSettings settings;
  settings.warm_start = warm_start;
  DenseQpSolver solver(60, 300, settings);
  VectorXd x(3 * horizon);
  long iterations = 0, active = 0, solves = 0, steps = 0, failures = 0;
  double worst = 0.0;
  std::size_t k = 0;
  for (auto _ : state) {
    const Qp& qp = ring[k];
    k = (k + 1) % ring.size();
    const auto start = std::chrono::steady_clock::now();
    const QpInfo info = solver.solve(qp.H, qp.f, qp.A, qp.b, x);
    worst = std::max(worst, std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - start).count());
    benchmark::DoNotOptimize(x.data());
    iterations += info.iterations;
    active += info.active_constraints;
    failures += info.status == QpStatus::Optimal ? 0 : 1;
    ++solves;
    if (solves <= static_cast<long>(ring.size())) steps += active_steps(solver, horizon);
  }
  const double n_solves = static_cast<double>(std::max(solves, 1L));
  state.counters["iters"] = static_cast<double>(iterations) / n_solves;
  state.counters["active_rows"] = static_cast<double>(active) / n_solves;
  state.counters["active_steps"] =
      static_cast<double>(steps) / static_cast<double>(std::min<long>(std::max(solves, 1L), ring.size()));
  state.counters["worst_us"] = worst;
  if (failures > 0) state.SkipWithError("a solve did not end Optimal");
  state.SetLabel("n=" + std::to_string(3 * horizon) + " m=" + std::to_string(14 * horizon) +
                 (warm_start ? " warm" : " cold"));
}

void BM_QpMpcCold(benchmark::State& state) { run(state, false); }
void BM_QpMpcWarm(benchmark::State& state) { run(state, true); }

double max_of(const std::vector<double>& v) { return *std::max_element(v.begin(), v.end()); }

}  // namespace

BENCHMARK(BM_QpMpcCold)->Arg(4)->Arg(10)->Arg(20)->Unit(benchmark::kMicrosecond)->Repetitions(5)
    ->ReportAggregatesOnly(true)->ComputeStatistics("max", max_of);
BENCHMARK(BM_QpMpcWarm)->Arg(4)->Arg(10)->Arg(20)->Unit(benchmark::kMicrosecond)->Repetitions(5)
    ->ReportAggregatesOnly(true)->ComputeStatistics("max", max_of);
