// libFuzzer target: QGroundControl plan files, JSON and `QGC WPL 110` (parse_qgc_mission, behind
// --mission NAME.plan / NAME.waypoints). An accepted plan is a mission with finite values everywhere and
// consistent bounds, and the plan quadjoule writes back for it (qgc_plan_text, `plan --export-qgc`) reads
// back as the same route.
#include <cmath>

#include "fuzz_util.hpp"
#include "quadjoule/io/qgc_plan.hpp"

using namespace quadjoule;

namespace {

bool finite_mission(const Mission& m) {
  bool finite = m.start.allFinite() && m.goal.allFinite() && std::isfinite(m.z_min);
  for (const Vec3& w : m.waypoints) finite = finite && w.allFinite();
  for (const CylinderObstacle& c : m.cylinders) finite = finite && std::isfinite(c.x) && std::isfinite(c.y) && c.radius > 0;
  for (const double v : m.leg_speeds) finite = finite && (std::isnan(v) || (std::isfinite(v) && v > 0));  // NaN: no DO_CHANGE_SPEED
  if (m.geofence) finite = finite && (m.geofence->min.array() < m.geofence->max.array()).all();
  return finite;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const unsigned char* data, std::size_t size) {
  const std::string text = qjfuzz::text_of(data, size);
  qjfuzz::reader_contract("mission.plan", [&] {
    const Mission m = parse_qgc_mission(text, "mission.plan");
    qjfuzz::require(finite_mission(m), "finite positions, positive speeds (or none), positive radii, geofence min < max");
    qjfuzz::require(m.phases() == static_cast<int>(m.waypoints.size()) + 1, "one phase per waypoint plus one");
    qjfuzz::require(m.origin.has_value(), "a QGC plan gives the frame's origin (its home)");
    // The export: one speed per leg; what it writes is a plan this reader takes, with the same route.
    const std::vector<double> speeds(static_cast<std::size_t>(m.phases()), 2.0);
    const Mission back = parse_qgc_mission(qgc_plan_text(m, speeds, {}), "mission.plan");
    qjfuzz::require(back.waypoints.size() == m.waypoints.size(), "the exported plan has the same waypoints");
    const double scale = 1.0 + m.goal.norm();
    qjfuzz::require((back.goal - m.goal).norm() <= 1e-6 * scale, "the exported plan has the same goal (1e-6 relative)");
  });
  return 0;
}
