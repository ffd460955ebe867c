#pragma once
// Spreading the tuner's scenario evaluations over MPI ranks (built with QUADJOULE_WITH_MPI). Rank 0 runs
// CMA-ES; for every point it broadcasts the settings, each rank scores the scenarios i with
// i mod size == rank (on its own threads), and an all-reduce of per-scenario slots (zeros elsewhere)
// gathers them exactly, so the result equals the threaded run's bit for bit.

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

 private:
  int rank_ = 0, size_ = 1;
  bool owns_ = false, stopped_ = false;
};

}  // namespace quadjoule
