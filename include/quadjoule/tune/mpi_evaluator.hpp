#pragma once
// Spreading work over MPI ranks (built with QUADJOULE_WITH_MPI).
// The tuner: rank 0 runs CMA-ES; for every point it broadcasts the settings, each rank scores the
// scenarios i with i mod size == rank (on its own threads), and an all-reduce of per-scenario slots
// (zeros elsewhere) gathers them exactly, so the result equals the threaded run's bit for bit.
// The Monte Carlo: each rank flies the runs i with i mod size == rank, rank 0 gathers them in run order.

#include "quadjoule/sim/monte_carlo.hpp"
#include "quadjoule/tune/tuner.hpp"

namespace quadjoule {

class MpiSession {
 public:
  MpiSession();   ///< MPI_Init unless already initialised
  ~MpiSession();  ///< MPI_Finalize if this object initialised MPI
  MpiSession(const MpiSession&) = delete;
  MpiSession& operator=(const MpiSession&) = delete;

  [[nodiscard]] int rank() const { return rank_; }
  [[nodiscard]] int size() const { return size_; }
  [[nodiscard]] bool is_root() const { return rank_ == 0; }

  /// On rank 0: an evaluator that spreads the work over all ranks.
  ScenarioEvaluator evaluator(const Params& params, const std::vector<TuneScenario>& scenarios, int threads);
  /// On the other ranks: evaluate on request until rank 0 calls stop_workers().
  void serve(const Params& params, const std::vector<TuneScenario>& scenarios, int threads);
  void stop_workers();

  /// The Monte Carlo over all ranks (every rank calls it, with the same arguments): rank r flies the runs
  /// i with i mod size == r on its own threads, and rank 0 returns all runs in order, counted, the same
  /// table as one process gives; the other ranks return their own share. Not mixed with serve().
  McResult monte_carlo(const Params& params, const ControllerSettings& controller, const ReferenceTrajectory& plan,
                       double energy_plan, McSettings settings, const std::function<void(int done, int total)>& progress,
                       const std::atomic<bool>& stop);

 private:
  int rank_ = 0, size_ = 1;
  bool owns_ = false, stopped_ = false;
};

}  // namespace quadjoule
