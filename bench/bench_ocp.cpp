// RiccatiSolver::solve (include/quadjoule/ocp/riccati.hpp) on staged QPs the size of a condensed
// collocation problem: K intervals, nx = 18 (16 states, the phase duration, the elapsed time), nu = 4 N
// rotor accelerations of an interval of N points, the start fixed in full and the goal in full (16 rows
// passed back from the end), dynamics near the identity. Arguments: K, N, refinement steps. This is the
// cost of one Newton step's linear algebra after an interval has been condensed (docs/solver.md), not of
// the condensing itself.
#include <benchmark/benchmark.h>

#include <random>

#include "quadjoule/ocp/riccati.hpp"

using Eigen::MatrixXd;
using Eigen::VectorXd;
using namespace quadjoule::ocp;

namespace {

StagedQp condensed_shape(int K, int N, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> n01(0.0, 1.0);
  const auto rnd = [&](int r, int c) {
    MatrixXd m(r, c);
    for (int i = 0; i < r; ++i)
      for (int j = 0; j < c; ++j) m(i, j) = n01(rng);
    return m;
  };
  const int nx = 18, nu = 4 * N;
  StagedQp qp;
  for (int k = 0; k < K; ++k) {
    Stage s;
    s.A = MatrixXd::Identity(nx, nx) + 0.05 * rnd(nx, nx);
    s.B = 0.05 * rnd(nx, nu);
    s.b = 0.01 * rnd(nx, 1);
    const MatrixXd M = rnd(nx + nu, nx + nu);
    const MatrixXd H = M * M.transpose() / (nx + nu) + MatrixXd::Identity(nx + nu, nx + nu);
    s.Q = H.topLeftCorner(nx, nx);
    s.R = H.bottomRightCorner(nu, nu);
    s.S = H.bottomLeftCorner(nu, nx);
    s.q = rnd(nx, 1);
    s.r = rnd(nu, 1);
    const int m = k == 0 ? 16 : 0;  // the start state fixed
    s.C = MatrixXd::Zero(m, nx);
    if (m > 0) s.C.leftCols(16).setIdentity();
    s.D = MatrixXd::Zero(m, nu);
    s.e = VectorXd::Zero(m);
    qp.stages.push_back(s);
  }
  qp.terminal.Q = MatrixXd::Identity(nx, nx);
  qp.terminal.q = VectorXd::Zero(nx);
  qp.terminal.C = MatrixXd::Zero(16, nx);
  qp.terminal.C.leftCols(16).setIdentity();
  qp.terminal.e = VectorXd::Ones(16);
  return qp;
}

void Riccati(benchmark::State& state) {
  const int K = static_cast<int>(state.range(0)), N = static_cast<int>(state.range(1)), refine = static_cast<int>(state.range(2));
  const StagedQp qp = condensed_shape(K, N, 7);
  RiccatiSolver solver;
  StagedSolution out;
  for (auto _ : state) {
    const RiccatiInfo info = solver.solve(qp, out, refine);
    benchmark::DoNotOptimize(info);
    if (info.status != RiccatiStatus::Ok) state.SkipWithError("not solved");
  }
  state.counters["stages"] = K;
  state.counters["nu"] = 4 * N;
}

}  // namespace

// 55 intervals: the default mission's final mesh; 4, 5 and 7 points an interval.
BENCHMARK(Riccati)->Args({55, 4, 0})->Args({55, 5, 0})->Args({55, 7, 0})->Args({55, 5, 1})->Unit(benchmark::kMillisecond)
    ->Repetitions(5)->ReportAggregatesOnly(true);
