#include "transcription.hpp"

namespace quadjoule::detail {

Layout::Layout(const Mesh& mesh, RuleCache& rules) : phases(static_cast<int>(mesh.phases.size())) {
  int point = 0;
  for (int p = 0; p < phases; ++p) {
    phase_first_point.push_back(point);
    for (const MeshInterval& iv : mesh.phases[p]) {
      intervals.push_back({p, iv.s0, iv.s1 - iv.s0, point, iv.points, &rules.get(iv.points)});
      point += iv.points;
    }
  }
  phase_first_point.push_back(point);
  collocation_points = point;
}

}  // namespace quadjoule::detail
