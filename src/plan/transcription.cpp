#include "transcription.hpp"

#include <algorithm>
#include <cmath>

#include <fmt/format.h>

#include "quadjoule/io/error.hpp"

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

Mesh refine(const Mesh& mesh, const std::vector<double>& errors, double tolerance, double target, int min_points,
            int max_points) {
  Mesh out;
  std::size_t k = 0;
  for (const auto& phase : mesh.phases) {
    std::vector<MeshInterval> next;
    for (const MeshInterval& iv : phase) {
      const double e = errors.at(k++);
      if (e <= tolerance) {
        next.push_back(iv);
        continue;
      }
      // The raise that would take e down to target x tolerance if the error fell as N^-P.
      const int P = std::max(1, static_cast<int>(std::ceil(std::log(e / (target * tolerance)) / std::log(static_cast<double>(iv.points)))));
      if (iv.points + P <= max_points) {
        next.push_back({iv.s0, iv.s1, iv.points + P});
      } else {
        const int B = std::max(2, static_cast<int>(std::ceil(static_cast<double>(iv.points + P) / min_points)));
        for (int b = 0; b < B; ++b)
          next.push_back({iv.s0 + (iv.s1 - iv.s0) * b / B, b + 1 == B ? iv.s1 : iv.s0 + (iv.s1 - iv.s0) * (b + 1) / B, min_points});
      }
    }
    out.phases.push_back(std::move(next));
  }
  return out;
}

std::vector<MeshInterval> graded_intervals(double T, double first_start, double first_end, double growth,
                                           double max_width, int max_middle, int points) {
  if (!(T > 0.0) || !(first_start > 0.0) || !(first_end > 0.0) || !(growth >= 1.0) || !(max_width > 0.0))
    throw InputError(fmt::format("graded mesh: need T, widths > 0 and growth >= 1 (got T {} s, widths {} / {} s, growth {}, max {} s)",
                                 T, first_start, first_end, growth, max_width));
  // Widths from both ends toward the middle, the narrower end first, until they meet or both reach
  // max_width; what is left between them is split evenly into intervals of at most max_width, and into
  // at most max_middle of them.
  std::vector<double> left, right;
  double wa = std::min(first_start, max_width), wb = std::min(first_end, max_width), used = 0.0;
  while (!(wa >= max_width && wb >= max_width)) {
    const bool from_start = wa <= wb;
    const double w = from_start ? wa : wb;
    if (used + w > T - 0.5 * std::min(wa, wb)) break;
    (from_start ? left : right).push_back(w);
    used += w;
    (from_start ? wa : wb) = std::min(max_width, w * growth);
  }
  const double rest = T - used;
  const int middle = std::min(std::max(1, max_middle), static_cast<int>(std::ceil(rest / max_width - 1e-9)));
  std::vector<double> widths = left;
  for (int k = 0; k < middle; ++k) widths.push_back(rest / middle);
  if (middle <= 0) {
    if (widths.empty() && right.empty()) widths.push_back(T);
    else (widths.empty() ? right.front() : widths.back()) += rest;
  }
  widths.insert(widths.end(), right.rbegin(), right.rend());
  std::vector<MeshInterval> out;
  double at = 0.0;
  for (double w : widths) {
    out.push_back({at / T, (at + w) / T, points});
    at += w;
  }
  out.front().s0 = 0.0;
  out.back().s1 = 1.0;
  return out;
}

}  // namespace quadjoule::detail
