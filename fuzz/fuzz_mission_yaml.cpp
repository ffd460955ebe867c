// libFuzzer target: mission files (parse_mission, behind load_mission and --mission).
// An accepted mission has finite values everywhere and consistent bounds.
#include <cmath>

#include "fuzz_util.hpp"
#include "quadjoule/plan/mission.hpp"

using namespace quadjoule;

extern "C" int LLVMFuzzerTestOneInput(const unsigned char* data, std::size_t size) {
  const std::string text = qjfuzz::text_of(data, size);
  qjfuzz::reader_contract("mission.yaml", [&] {
    const Mission m = parse_mission(text, "mission.yaml");
    bool finite = m.start.allFinite() && m.goal.allFinite() && std::isfinite(m.start_yaw) &&
                  std::isfinite(m.goal_yaw) && std::isfinite(m.z_min);
    for (const Vec3& w : m.waypoints) finite = finite && w.allFinite();
    for (const SphereObstacle& s : m.spheres) finite = finite && s.center.allFinite() && s.radius > 0;
    for (const CylinderObstacle& c : m.cylinders) finite = finite && std::isfinite(c.x) && std::isfinite(c.y) && c.radius > 0;
    if (m.geofence) finite = finite && (m.geofence->min.array() < m.geofence->max.array()).all();
    qjfuzz::require(finite, "finite positions, positive radii, geofence min < max");
    qjfuzz::require((m.tf_max == 0.0 || m.tf_min < m.tf_max) && (!m.final_time || *m.final_time > 0), "tf_min < tf_max, final_time > 0");
    qjfuzz::require(m.phases() == static_cast<int>(m.waypoints.size()) + 1, "one phase per waypoint plus one");
  });
  return 0;
}
