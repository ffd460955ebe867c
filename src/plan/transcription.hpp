#pragma once
// Private: the LGR transcription's mesh and variable layout (docs/planner.md states the equations).
//
// Phases p = 0..P-1 (one per leg between waypoints), each with duration T_p and a mesh of intervals
// [s_{k-1}, s_k] in fractions of the phase. Interval k with N_k LGR points maps tau in [-1, 1] to
// t = t0_p + T_p (s_{k-1} + (tau + 1)/2 h_k). State points are numbered globally: interval k owns its N_k
// collocation points, and its end point is the next interval's (or phase's) first point, so continuity
// inside and across phases holds by construction. Variables, node by node:
//   z = [X_0 U_0  X_1 U_1 ... X_{N-1} U_{N-1}  X_N  T_0 .. T_{P-1}]   (X: 16 states, U: 4 controls)
// Constraints: for every collocation point i in interval k (local index l)
//   sum_j D^(k)_{lj} X_{first_k + j} - (T_p h_k / 2) f(X_i, U_i) = 0,
// then obstacle clearances at interior state points, then (P > 1) the total time.
// Cost: sum_k (T_p h_k / 2) sum_l w_l L(X_i, U_i).

#include <map>
#include <vector>

#include "quadjoule/plan/lgr.hpp"
#include "quadjoule/plan/ocp_model.hpp"

namespace quadjoule::detail {

struct MeshInterval {
  double s0 = 0.0, s1 = 1.0;  ///< fractions of the phase duration
  int points = 5;             ///< N_k collocation points
};

/// The intervals of one phase of duration T [s] for a first mesh: first_start s wide at the phase's
/// start and first_end s at its end, each next one toward the middle `growth` times wider, at most
/// max_width s; the middle is split evenly into intervals of at most max_width, at most max_middle of
/// them. Throws InputError on non-positive widths or growth < 1.
std::vector<MeshInterval> graded_intervals(double T, double first_start, double first_end, double growth,
                                           double max_width, int max_middle, int points);

struct Mesh {
  std::vector<std::vector<MeshInterval>> phases;
  [[nodiscard]] int total_points() const {
    int n = 0;
    for (const auto& ph : phases)
      for (const auto& iv : ph) n += iv.points;
    return n;
  }
  [[nodiscard]] int total_intervals() const {
    int n = 0;
    for (const auto& ph : phases) n += static_cast<int>(ph.size());
    return n;
  }
};

/// The ph refinement (docs/planner.md): an interval whose error estimate e is above `tolerance` is raised by
/// P = ceil(log(e / (target tolerance)) / log N) points if N + P <= max_points, otherwise split into
/// max(2, ceil((N + P) / min_points)) equal subintervals of min_points; the others are kept. `errors`
/// holds one estimate per interval, phase by phase.
Mesh refine(const Mesh& mesh, const std::vector<double>& errors, double tolerance, double target, int min_points,
            int max_points);

/// Caches LGR rules by point count.
class RuleCache {
 public:
  const LgrRule& get(int n) {
    auto it = rules_.find(n);
    if (it == rules_.end()) it = rules_.emplace(n, lgr_rule(n)).first;
    return it->second;
  }

 private:
  std::map<int, LgrRule> rules_;
};

struct IntervalLayout {
  int phase = 0;
  double s0 = 0.0, h = 1.0;  ///< start and width as fractions of the phase
  int first = 0;             ///< global index of the first state point
  int points = 0;
  const LgrRule* rule = nullptr;
};

struct Layout {
  std::vector<IntervalLayout> intervals;
  std::vector<int> phase_first_point;  ///< per phase, plus the final point at the end
  int collocation_points = 0;          ///< N
  int phases = 1;

  Layout(const Mesh& mesh, RuleCache& rules);
  [[nodiscard]] int state_col(int point) const { return kOcpVars * point; }
  [[nodiscard]] int control_col(int point) const { return kOcpVars * point + kOcpStates; }
  [[nodiscard]] int duration_col(int phase) const { return kOcpVars * collocation_points + kOcpStates + phase; }
  [[nodiscard]] int variables() const { return kOcpVars * collocation_points + kOcpStates + phases; }
  [[nodiscard]] int final_point() const { return collocation_points; }
};

}  // namespace quadjoule::detail
