// QGroundControl plans in (JSON and QGC WPL 110) and out (JSON); io/qgc_plan.hpp says what each item means.
#include "quadjoule/io/qgc_plan.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <fstream>
#include <limits>
#include <optional>
#include <map>
#include <set>
#include <sstream>
#include <tuple>

#include "quadjoule/io/error.hpp"
#include "quadjoule/io/output.hpp"

namespace quadjoule {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kSamePoint = 1e-3;  // m: a point this close to the last one adds no leg

enum Command : int {
  kWaypoint = 16,
  kReturnToLaunch = 20,
  kLand = 21,
  kTakeoff = 22,
  kChangeSpeed = 178,
};
enum Frame : int { kGlobal = 0, kMission = 2, kGlobalRelativeAlt = 3 };

const std::map<int, const char*>& command_names() {
  static const std::map<int, const char*> names = {
      {16, "NAV_WAYPOINT"}, {17, "NAV_LOITER_UNLIM"}, {18, "NAV_LOITER_TURNS"}, {19, "NAV_LOITER_TIME"},
      {20, "NAV_RETURN_TO_LAUNCH"}, {21, "NAV_LAND"}, {22, "NAV_TAKEOFF"}, {31, "NAV_LOITER_TO_ALT"},
      {82, "NAV_SPLINE_WAYPOINT"}, {84, "NAV_VTOL_TAKEOFF"}, {85, "NAV_VTOL_LAND"}, {93, "NAV_DELAY"},
      {112, "CONDITION_DELAY"}, {114, "CONDITION_DISTANCE"}, {115, "CONDITION_YAW"}, {177, "DO_JUMP"},
      {178, "DO_CHANGE_SPEED"}, {179, "DO_SET_HOME"}, {181, "DO_SET_RELAY"}, {182, "DO_REPEAT_RELAY"},
      {183, "DO_SET_SERVO"}, {184, "DO_REPEAT_SERVO"}, {189, "DO_LAND_START"}, {195, "DO_SET_ROI_LOCATION"},
      {197, "DO_SET_ROI_NONE"}, {200, "DO_CONTROL_VIDEO"}, {201, "DO_SET_ROI"}, {202, "DO_DIGICAM_CONFIGURE"},
      {203, "DO_DIGICAM_CONTROL"}, {204, "DO_MOUNT_CONFIGURE"}, {205, "DO_MOUNT_CONTROL"},
      {206, "DO_SET_CAM_TRIGG_DIST"}, {214, "DO_SET_CAM_TRIGG_INTERVAL"}, {530, "SET_CAMERA_MODE"},
      {531, "SET_CAMERA_ZOOM"}, {532, "SET_CAMERA_FOCUS"}, {1000, "DO_GIMBAL_MANAGER_PITCHYAW"},
      {1001, "DO_GIMBAL_MANAGER_CONFIGURE"}, {2000, "IMAGE_START_CAPTURE"}, {2001, "IMAGE_STOP_CAPTURE"},
      {2003, "DO_TRIGGER_CONTROL"}, {2500, "VIDEO_START_CAPTURE"}, {2501, "VIDEO_STOP_CAPTURE"}};
  return names;
}

std::string command_text(int command) {
  const auto it = command_names().find(command);
  return it == command_names().end() ? fmt::format("command {}", command) : fmt::format("command {} ({})", command, it->second);
}

/// Items with no meaning for a least-energy path: payload, camera, gimbal, ROI, servo and relay, heading.
bool skippable(int command) {
  static const std::array<int, 24> kinds = {115, 181, 182, 183, 184, 189, 195, 197, 200, 201, 202, 203,
                                            204, 205, 206, 214, 530, 531, 532, 1000, 1001, 2000, 2001, 2500};
  return command == 2003 || command == 2501 || std::find(kinds.begin(), kinds.end(), command) != kinds.end();
}

/// Why an item is refused, for the commands a user may expect to work.
std::string refusal(int command) {
  switch (command) {
    case 17: case 18: case 19: case 31: case 93: case 112:
      return "holds or waits; a least-energy plan passes its waypoints without stopping (split the mission there)";
    case 177: return "jumps within the mission; write the route out in full";
    case 179: return "moves home in flight; the plan's frame is fixed at plannedHomePosition";
    case 84: case 85: return "is a VTOL item; quadjoule plans multirotors";
    case 82: return "is a spline waypoint; use NAV_WAYPOINT (16)";
    default: return "is not supported (docs/qgc.md lists the items read)";
  }
}

/// One mission item as both formats give it.
struct Item {
  std::string where;  ///< "FILE: mission.items[3]" or "FILE:7"
  int command = 0;
  int frame = 0;
  std::array<double, 7> params{};
};

[[noreturn]] void fail(const Item& item, const std::string& what) {
  throw InputError(fmt::format("{}: {}: {}", item.where, command_text(item.command), what));
}

/// The route as the items build it, in the frame at home.
class RouteBuilder {
 public:
  RouteBuilder(const GeoPoint& home, std::string origin) : home_(home), frame_(home), origin_(std::move(origin)) {}

  void add(const Item& item) {
    if (landed_ && item.command != kChangeSpeed && !skippable(item.command))
      fail(item, fmt::format("comes after the mission's end at {} ({}); nothing after a landing is flown", end_where_, end_command_));
    switch (item.command) {
      case kTakeoff: takeoff(item); break;
      case kWaypoint: go(position(item, false)); break;
      case kLand: land(item); break;
      case kReturnToLaunch: {
        go(Vec3(0.0, 0.0, points_.back().z()));
        go(Vec3::Zero());
        end(item);
        break;
      }
      case kChangeSpeed: change_speed(item); break;
      default:
        if (!skippable(item.command)) fail(item, refusal(item.command));
        skipped_[item.command] += 1;
        if (first_skipped_.empty()) first_skipped_ = item.where;
    }
  }

  Mission mission() const {
    Mission m;
    if (points_.size() < 2)
      throw InputError(fmt::format("{}: the mission has no item that moves the vehicle (NAV_TAKEOFF, NAV_WAYPOINT, NAV_LAND, NAV_RETURN_TO_LAUNCH)", origin_));
    if (points_.size() - 2 > kMaxWaypoints)
      throw InputError(fmt::format("{}: the route has {} waypoints; at most {} (each is a phase of the optimal-control problem)", origin_,
                                   points_.size() - 2, kMaxWaypoints));
    m.origin = home_;
    m.start = points_.front();
    m.goal = points_.back();
    m.waypoints.assign(points_.begin() + 1, points_.end() - 1);
    m.leg_speeds = leg_speeds_;
    m.z_min = 0.0;
    for (const Vec3& p : points_) m.z_min = std::min(m.z_min, p.z());  // the Earth's curvature lowers far points
    double smallest = kNaN;
    for (const double v : leg_speeds_)
      if (!std::isnan(v) && !(smallest <= v)) smallest = v;
    if (!std::isnan(smallest)) {
      m.bounds.speed_max = smallest;
      const bool varies = std::any_of(leg_speeds_.begin(), leg_speeds_.end(), [&](double v) { return !(v == smallest); });
      if (varies)
        m.notes.push_back(fmt::format("{}: DO_CHANGE_SPEED: the planner has one speed bound for the whole mission; the smallest asked for, "
                                      "{:g} m/s, holds on every leg", origin_, smallest));
    }
    if (!skipped_.empty()) {
      std::string list;
      int count = 0;
      for (const auto& [command, n] : skipped_) {
        list += fmt::format("{}{} x{}", list.empty() ? "" : ", ", command_text(command), n);
        count += n;
      }
      m.notes.push_back(fmt::format("{}: skipped {} item{} with no meaning for the plan (first at {}): {}", origin_, count,
                                    count > 1 ? "s" : "", first_skipped_, list));
    }
    return m;
  }

  [[nodiscard]] const GeoFrame& frame() const { return frame_; }

 private:
  /// The item's position in the frame at home; `lat`/`lon` missing (NaN or both 0) take `fallback`'s.
  Vec3 position(const Item& item, bool may_lack_position, const Vec3* fallback = nullptr) const {
    double lat = item.params[4], lon = item.params[5];
    const double alt = item.params[6];
    if (!std::isfinite(alt)) fail(item, "has no altitude (params[6])");
    const bool missing = !std::isfinite(lat) || !std::isfinite(lon) || (lat == 0.0 && lon == 0.0);
    if (missing && !may_lack_position) fail(item, "has no latitude and longitude (params[4], params[5])");
    double height = alt;
    if (item.frame == kGlobalRelativeAlt) {
      height = home_.alt_m + alt;
    } else if (item.frame == 10 || item.frame == 11) {
      fail(item, fmt::format("frame {} is terrain-relative; quadjoule has no terrain model (use global 0 or relative altitude 3)", item.frame));
    } else if (item.frame != kGlobal) {
      fail(item, fmt::format("frame {} is not supported (global 0 or relative altitude 3)", item.frame));
    }
    if (missing) {
      const Vec3 xy = fallback ? *fallback : Vec3::Zero();
      const GeoPoint at = frame_.to_geodetic(Vec3(xy.x(), xy.y(), 0.0));
      lat = at.lat_deg;
      lon = at.lon_deg;
    }
    const GeoPoint p{lat, lon, height};
    check_geo_point(p, fmt::format("{}: {}", item.where, command_text(item.command)));
    return frame_.to_local(p);
  }

  void takeoff(const Item& item) {
    if (points_.size() > 1) fail(item, "comes after the vehicle has left home; a takeoff must be the first position item");
    const Vec3 above = position(item, true);
    go(Vec3(0.0, 0.0, above.z()));
  }

  void land(const Item& item) {
    const Vec3 here = points_.back();
    const Vec3 ground = position(item, true, &here);
    go(Vec3(ground.x(), ground.y(), here.z()));
    go(ground);
    end(item);
  }

  void end(const Item& item) {
    landed_ = true;
    end_where_ = item.where;
    end_command_ = command_names().at(item.command);
  }

  void change_speed(const Item& item) {
    const double type = item.params[0], speed = item.params[1];
    if (type == 2.0 || type == 3.0) {  // climb or descent speed: the planner bounds the speed, not its parts
      skipped_[item.command] += 1;
      if (first_skipped_.empty()) first_skipped_ = item.where;
      return;
    }
    if (!(type == 0.0 || type == 1.0 || std::isnan(type)))
      fail(item, fmt::format("speed type params[0] = {} is not 0 (airspeed), 1 (ground speed), 2 or 3", type));
    if (std::isnan(speed) || speed == -1.0) return;  // -1: no change
    if (speed == -2.0) {  // back to the default: no bound of the mission's own
      speed_ = kNaN;
      return;
    }
    if (!(speed >= 0.1 && speed <= 100.0)) fail(item, fmt::format("speed params[1] = {} m/s is not in [0.1, 100] (or -1, -2)", speed));
    speed_ = speed;
  }

  void go(const Vec3& p) {
    if ((p - points_.back()).norm() < kSamePoint) return;
    points_.push_back(p);
    leg_speeds_.push_back(speed_);
  }

  GeoPoint home_;
  GeoFrame frame_;
  std::string origin_;
  std::vector<Vec3> points_{Vec3::Zero()};
  std::vector<double> leg_speeds_;
  double speed_ = kNaN;
  bool landed_ = false;
  std::string end_where_, end_command_;
  std::map<int, int> skipped_;
  std::string first_skipped_;
};

// ---- JSON plans -----------------------------------------------------------------------------------

double json_number(const nlohmann::json& v, const std::string& where, bool allow_null) {
  if (v.is_null() && allow_null) return kNaN;
  if (!v.is_number()) throw InputError(fmt::format("{}: expected a number, got {}", where, input_excerpt(v.dump())));
  const double d = v.get<double>();
  if (!std::isfinite(d)) throw InputError(fmt::format("{}: value {} is not finite", where, d));
  return d;
}

const nlohmann::json& member(const nlohmann::json& obj, const char* key, const std::string& where) {
  if (!obj.is_object()) throw InputError(fmt::format("{}: expected an object", where));
  const auto it = obj.find(key);
  if (it == obj.end()) throw InputError(fmt::format("{}.{}: is required", where, key));
  return *it;
}

int json_int(const nlohmann::json& v, const std::string& where) {
  const double d = json_number(v, where, false);
  if (d != std::floor(d) || std::abs(d) > 1e6) throw InputError(fmt::format("{}: expected an integer, got {}", where, input_excerpt(v.dump())));
  return static_cast<int>(d);
}

GeoPoint json_latlon(const nlohmann::json& v, const std::string& where, double alt) {
  if (!v.is_array() || v.size() < 2) throw InputError(fmt::format("{}: expected [latitude, longitude]", where));
  GeoPoint p{json_number(v[0], where + "[0]", false), json_number(v[1], where + "[1]", false), alt};
  check_geo_point(p, where);
  return p;
}

Item json_item(const nlohmann::json& j, const std::string& where) {
  Item item;
  item.where = where;
  item.command = json_int(member(j, "command", where), where + ".command");
  const auto frame = j.find("frame");
  item.frame = frame == j.end() ? kMission : json_int(*frame, where + ".frame");
  const nlohmann::json& params = member(j, "params", where);
  if (!params.is_array() || params.size() != 7) throw InputError(fmt::format("{}.params: expected a list of 7 numbers or nulls", where));
  for (std::size_t i = 0; i < 7; ++i) item.params[i] = json_number(params[i], fmt::format("{}.params[{}]", where, i), true);
  return item;
}

void add_json_items(RouteBuilder& route, const nlohmann::json& items, const std::string& where) {
  if (!items.is_array()) throw InputError(fmt::format("{}: expected a list of mission items", where));
  for (std::size_t i = 0; i < items.size(); ++i) {
    const std::string at = fmt::format("{}[{}]", where, i);
    const nlohmann::json& it = items[i];
    const nlohmann::json& type = member(it, "type", at);
    if (type == "SimpleItem") {
      route.add(json_item(it, at));
    } else if (type == "ComplexItem") {
      const nlohmann::json& kind = member(it, "complexItemType", at);
      if (kind != "survey" && kind != "CorridorScan")
        throw InputError(fmt::format("{}: complex item {} is not supported (survey and CorridorScan are)", at, input_excerpt(kind.dump())));
      const nlohmann::json& transect = member(it, "TransectStyleComplexItem", at);
      add_json_items(route, member(transect, "Items", at + ".TransectStyleComplexItem"), at + ".TransectStyleComplexItem.Items");
    } else {
      throw InputError(fmt::format("{}.type: {} is neither SimpleItem nor ComplexItem", at, input_excerpt(type.dump())));
    }
  }
}

/// geoFence: inclusion polygons and circles as the box around them (their intersection when several), exclusion
/// circles as vertical cylinders, exclusion polygons as the cylinder through their farthest vertex.
void add_geofence(Mission& m, const nlohmann::json& fence, const GeoFrame& frame, const std::string& where) {
  const int version = json_int(member(fence, "version", where), where + ".version");
  if (version != 2) throw InputError(fmt::format("{}.version: {} is not supported (geoFence version 2)", where, version));
  Geofence box;
  box.min = Vec3(-1e300, -1e300, -1e4);
  box.max = Vec3(1e300, 1e300, 1e4);
  int inclusions = 0, polygon_exclusions = 0;
  const auto include = [&](const Vec3& lo, const Vec3& hi) {
    box.min.head<2>() = box.min.head<2>().cwiseMax(lo.head<2>());
    box.max.head<2>() = box.max.head<2>().cwiseMin(hi.head<2>());
    ++inclusions;
  };
  const auto list = [&](const char* key) -> const nlohmann::json& {
    static const nlohmann::json empty = nlohmann::json::array();
    const auto it = fence.find(key);
    if (it == fence.end()) return empty;
    if (!it->is_array()) throw InputError(fmt::format("{}.{}: expected a list", where, key));
    return *it;
  };
  const nlohmann::json& polygons = list("polygons");
  for (std::size_t i = 0; i < polygons.size(); ++i) {
    const std::string at = fmt::format("{}.polygons[{}]", where, i);
    const nlohmann::json& vertices = member(polygons[i], "polygon", at);
    if (!vertices.is_array() || vertices.size() < 3) throw InputError(fmt::format("{}.polygon: expected at least 3 [latitude, longitude]", at));
    Vec3 lo = Vec3::Constant(1e300), hi = Vec3::Constant(-1e300);
    std::vector<Vec3> xy;
    for (std::size_t k = 0; k < vertices.size(); ++k) {
      const Vec3 p = frame.to_local(json_latlon(vertices[k], fmt::format("{}.polygon[{}]", at, k), frame.origin().alt_m));
      xy.emplace_back(p.x(), p.y(), 0.0);
      lo = lo.cwiseMin(xy.back());
      hi = hi.cwiseMax(xy.back());
    }
    const nlohmann::json& inclusion = member(polygons[i], "inclusion", at);
    if (!inclusion.is_boolean()) throw InputError(fmt::format("{}.inclusion: expected true or false", at));
    if (inclusion.get<bool>()) {
      include(lo, hi);
    } else {
      const Vec3 c = 0.5 * (lo + hi);
      double r = 0.0;
      for (const Vec3& p : xy) r = std::max(r, (p - c).norm());
      m.cylinders.push_back({c.x(), c.y(), r});
      ++polygon_exclusions;
    }
  }
  const nlohmann::json& circles = list("circles");
  for (std::size_t i = 0; i < circles.size(); ++i) {
    const std::string at = fmt::format("{}.circles[{}]", where, i);
    const nlohmann::json& circle = member(circles[i], "circle", at);
    const Vec3 c = frame.to_local(json_latlon(member(circle, "center", at + ".circle"), at + ".circle.center", frame.origin().alt_m));
    const double r = json_number(member(circle, "radius", at + ".circle"), at + ".circle.radius", false);
    if (!(r > 0.0)) throw InputError(fmt::format("{}.circle.radius: {} m must be > 0", at, r));
    const nlohmann::json& inclusion = member(circles[i], "inclusion", at);
    if (!inclusion.is_boolean()) throw InputError(fmt::format("{}.inclusion: expected true or false", at));
    if (inclusion.get<bool>()) include(c - Vec3(r, r, 0.0), c + Vec3(r, r, 0.0));
    else m.cylinders.push_back({c.x(), c.y(), r});
  }
  if (m.cylinders.size() > kMaxObstacles)
    throw InputError(fmt::format("{}: {} exclusion zones; at most {}", where, m.cylinders.size(), kMaxObstacles));
  if (inclusions > 0) {
    if ((box.min.array() >= box.max.array()).any()) throw InputError(fmt::format("{}: the inclusion zones do not overlap", where));
    m.geofence = box;
    m.notes.push_back(fmt::format("{}: {} inclusion zone{} kept as the box around {} (x {:.1f} to {:.1f} m, y {:.1f} to {:.1f} m); the "
                                  "planner's geofence is a box", where, inclusions, inclusions > 1 ? "s" : "", inclusions > 1 ? "them" : "it",
                                  box.min.x(), box.max.x(), box.min.y(), box.max.y()));
  }
  if (polygon_exclusions > 0)
    m.notes.push_back(fmt::format("{}: {} exclusion polygon{} kept as the vertical cylinder around each (the planner's obstacles are "
                                  "spheres and cylinders)", where, polygon_exclusions, polygon_exclusions > 1 ? "s" : ""));
}

/// parse_json, refusing a key given twice in one object with the key's path (mission.items[2].command), as
/// the YAML readers refuse one: nlohmann keeps the last silently, so a second "mission" appended to a plan
/// replaced the first. One pass: the parser's callback keeps the keys of each open object.
nlohmann::json parse_plan_json(const std::string& text, const std::string& origin) {
  check_json_depth(text, origin);
  struct Open {
    bool array = false;
    long index = -1;              // an array's element being read
    std::string key;              // an object's key being read
    std::set<std::string> keys;   // an object's keys so far
  };
  std::vector<Open> open;
  const auto path = [&](const std::string& last) {
    std::string out;
    for (std::size_t i = 0; i + 1 < open.size(); ++i)
      out += open[i].array ? fmt::format("[{}]", open[i].index) : fmt::format("{}{}", out.empty() ? "" : ".", input_excerpt(open[i].key));
    return fmt::format("{}{}{}", out, out.empty() ? "" : ".", input_excerpt(last));
  };
  using Event = nlohmann::json::parse_event_t;
  const nlohmann::json::parser_callback_t check = [&](int, Event event, nlohmann::json& parsed) {
    if (event == Event::object_start || event == Event::array_start || event == Event::value) {
      if (!open.empty() && open.back().array) ++open.back().index;
      if (event != Event::value) open.push_back({event == Event::array_start, -1, {}, {}});
    } else if (event == Event::object_end || event == Event::array_end) {
      open.pop_back();
    } else if (event == Event::key) {
      Open& object = open.back();
      object.key = parsed.get<std::string>();
      if (!object.keys.insert(object.key).second) throw InputError(fmt::format("{}: {}: given twice", origin, path(object.key)));
    }
    return true;
  };
  try {
    return nlohmann::json::parse(text, check);
  } catch (const nlohmann::json::exception& e) {
    throw InputError(fmt::format("{}: not valid JSON: {}", origin, e.what()));
  }
}

Mission parse_json_plan(const std::string& text, const std::string& origin) {
  const nlohmann::json j = parse_plan_json(text, origin);
  if (!j.is_object()) throw InputError(fmt::format("{}: expected a JSON object (a QGroundControl plan)", origin));
  const auto top = [&](const char* key) -> const nlohmann::json& {
    const auto it = j.find(key);
    if (it == j.end()) throw InputError(fmt::format("{}: {}: is required (a QGroundControl plan)", origin, key));
    return *it;
  };
  const nlohmann::json& type = top("fileType");
  if (type != "Plan") throw InputError(fmt::format("{}: fileType: {} is not \"Plan\"", origin, input_excerpt(type.dump())));
  const int version = json_int(top("version"), origin + ": version");
  if (version != 1) throw InputError(fmt::format("{}: version: {} is not supported (plan version 1)", origin, version));
  const std::string where = origin + ": mission";
  const nlohmann::json& mission = top("mission");
  const int mission_version = json_int(member(mission, "version", where), where + ".version");
  if (mission_version != 2) throw InputError(fmt::format("{}.version: {} is not supported (mission version 2)", where, mission_version));
  const auto home_it = mission.find("plannedHomePosition");
  if (home_it == mission.end() || !home_it->is_array() || home_it->size() != 3)
    throw InputError(fmt::format("{}.plannedHomePosition: the plan has no home position [latitude, longitude, altitude]; it is the plan's origin", where));
  GeoPoint home;
  home.lat_deg = json_number((*home_it)[0], where + ".plannedHomePosition[0]", false);
  home.lon_deg = json_number((*home_it)[1], where + ".plannedHomePosition[1]", false);
  home.alt_m = json_number((*home_it)[2], where + ".plannedHomePosition[2]", false);
  check_geo_point(home, where + ".plannedHomePosition");
  RouteBuilder route(home, origin);
  add_json_items(route, member(mission, "items", where), where + ".items");
  Mission m = route.mission();
  if (const auto fence = j.find("geoFence"); fence != j.end()) add_geofence(m, *fence, route.frame(), origin + ": geoFence");
  if (const auto rally = j.find("rallyPoints"); rally != j.end() && rally->is_object()) {
    const auto points = rally->find("points");
    if (points != rally->end() && points->is_array() && !points->empty())
      m.notes.push_back(fmt::format("{}: rallyPoints: {} rally point{} skipped (a plan has one goal)", origin, points->size(),
                                    points->size() > 1 ? "s" : ""));
  }
  return m;
}

// ---- QGC WPL 110 ----------------------------------------------------------------------------------

Mission parse_wpl(const std::string& text, const std::string& origin) {
  std::istringstream in(text);
  std::string line;
  std::getline(in, line);
  if (!line.empty() && line.back() == '\r') line.pop_back();
  if (line != "QGC WPL 110")
    throw InputError(fmt::format("{}:1: '{}' is not a supported header (QGC WPL 110)", origin, input_excerpt(line)));
  std::optional<RouteBuilder> route;
  int expected = 0;
  for (int number = 2; std::getline(in, line); ++number) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.find_first_not_of(" \t") == std::string::npos) continue;
    std::istringstream fields(line);
    std::vector<double> v;
    std::string field;
    while (fields >> field) {
      double d = 0.0;
      std::size_t used = 0;
      try {
        d = std::stod(field, &used);
      } catch (const std::exception&) {
        used = 0;
      }
      if (used != field.size() || !std::isfinite(d))
        throw InputError(fmt::format("{}:{}: field {}: '{}' is not a finite number", origin, number, v.size() + 1, input_excerpt(field)));
      v.push_back(d);
    }
    if (v.size() != 12)
      throw InputError(fmt::format("{}:{}: {} fields; a QGC WPL 110 line has 12 (index, current, frame, command, param1..7, autocontinue)",
                                   origin, number, v.size()));
    if (v[0] != expected) throw InputError(fmt::format("{}:{}: index {} where {} was due", origin, number, v[0], expected));
    // MAVLink's frame is a uint8 and its command a uint16: a whole number in range, before the cast.
    for (const auto& [col, name, top] : {std::tuple{2, "frame", 255.0}, std::tuple{3, "command", 65535.0}})
      if (!(v[col] >= 0.0 && v[col] <= top && v[col] == std::floor(v[col])))
        throw InputError(fmt::format("{}:{}: field {} ({}): {} is not a whole number in [0, {}]", origin, number, col + 1, name, v[col], top));
    Item item;
    item.where = fmt::format("{}:{}: item {}", origin, number, expected);
    item.frame = static_cast<int>(v[2]);
    item.command = static_cast<int>(v[3]);
    std::copy(v.begin() + 4, v.begin() + 11, item.params.begin());
    if (expected++ == 0) {  // item 0 is home (Mission Planner, ArduPilot and QGroundControl write it so)
      const GeoPoint home{item.params[4], item.params[5], item.params[6]};
      check_geo_point(home, item.where + " (home)");
      route.emplace(home, origin);
      continue;
    }
    route->add(item);
  }
  if (!route) throw InputError(fmt::format("{}: no items; item 0 must be the home position", origin));
  return route->mission();
}

std::string leading_text(const std::string& path) {
  std::ifstream file(path, std::ios::binary);
  std::string head(256, '\0');
  file.read(head.data(), static_cast<std::streamsize>(head.size()));
  head.resize(static_cast<std::size_t>(std::max<std::streamsize>(0, file.gcount())));
  return head;
}

}  // namespace

bool is_qgc_plan_file(const std::string& path) {
  return path.ends_with(".plan") || path.ends_with(".waypoints") || is_qgc_plan_text(leading_text(path));
}

bool is_qgc_plan_text(std::string_view head) {
  if (head.starts_with("QGC WPL")) return true;
  const std::size_t first = head.find_first_not_of(" \t\r\n");
  return first != std::string::npos && head[first] == '{' && head.find("\"fileType\"") != std::string::npos;
}

Mission parse_qgc_mission(const std::string& text, const std::string& origin) {
  if (text.starts_with("QGC WPL")) return parse_wpl(text, origin);
  return parse_json_plan(text, origin);
}

Mission load_qgc_mission(const std::string& path) { return parse_qgc_mission(read_text_file(path), path); }

std::vector<std::string> mission_notes(const Mission& mission, const Params& params) {
  std::vector<std::string> notes = mission.notes;
  double fastest = 0.0;
  for (const double v : mission.leg_speeds)
    if (!std::isnan(v)) fastest = std::max(fastest, v);
  const double vehicle = params.vehicle.speed_max;
  if (vehicle > 0.0 && fastest > vehicle)
    notes.push_back(fmt::format("DO_CHANGE_SPEED asks for up to {:g} m/s, above the vehicle's {:g} m/s (vehicle.speed_max), which holds", fastest,
                                vehicle));
  else if (vehicle > 0.0 && mission.bounds.speed_max && *mission.bounds.speed_max > vehicle)  // a mission file's bound
    notes.push_back(fmt::format("bounds.speed_max: {:g} m/s is above the vehicle's {:g} m/s (vehicle.speed_max), which holds",
                                *mission.bounds.speed_max, vehicle));
  return notes;
}

std::vector<double> leg_times(const Mission& mission, const std::vector<std::pair<double, Vec3>>& knots, double duration) {
  std::vector<double> times;
  std::size_t from = 0;
  double last = 0.0;
  for (const Vec3& w : mission.waypoints) {
    // The first boundary at the waypoint (the phase ends there), or the nearest one when none is within 1 cm.
    std::size_t best = from;
    for (std::size_t k = from; k < knots.size(); ++k) {
      if ((knots[k].second - w).norm() < 0.01) {
        best = k;
        break;
      }
      if ((knots[k].second - w).norm() < (knots[best].second - w).norm()) best = k;
    }
    const double t = best < knots.size() ? knots[best].first : last;
    times.push_back(t - last);
    last = t;
    from = best + 1;
  }
  times.push_back(duration - last);
  return times;
}

std::string qgc_plan_text(const Mission& mission, const std::vector<double>& leg_speeds, const nlohmann::json& metadata) {
  if (!mission.origin) throw InputError("--export-qgc: the mission has no geodetic origin (a QGC plan's home, or the mission file's `origin`)");
  const GeoFrame frame(*mission.origin);
  const std::vector<Vec3> route = mission.route();
  nlohmann::json items = nlohmann::json::array();
  int seq = 1;
  const auto item = [&](int command, int frame_kind, const std::array<double, 7>& p) {
    nlohmann::json params = nlohmann::json::array();
    for (const double v : p) params.push_back(std::isnan(v) ? nlohmann::json(nullptr) : nlohmann::json(v));
    nlohmann::json j = {{"autoContinue", true}, {"command", command}, {"doJumpId", seq++}, {"frame", frame_kind},
                        {"params", params}, {"type", "SimpleItem"}};
    if (frame_kind == kGlobalRelativeAlt) {
      j["AMSLAltAboveTerrain"] = nullptr;
      j["Altitude"] = p[6];
      j["AltitudeMode"] = 1;
    }
    items.push_back(j);
  };
  const auto horizontal = [](const Vec3& a, const Vec3& b) { return (a - b).head<2>().norm(); };
  const Vec3 home = Vec3::Zero();
  for (std::size_t k = 1; k < route.size(); ++k) {
    const double speed = k - 1 < leg_speeds.size() ? leg_speeds[k - 1] : kNaN;
    if (std::isfinite(speed)) item(kChangeSpeed, kMission, {1.0, speed, -1.0, 0.0, 0.0, 0.0, 0.0});
    const Vec3& p = route[k];
    const GeoPoint g = frame.to_geodetic(p);
    const double rel = g.alt_m - mission.origin->alt_m;
    const bool last = k + 1 == route.size();
    const bool descends = last && horizontal(route[k - 1], p) < kSamePoint && route[k - 1].z() > p.z();
    if (k == 1 && (route[0] - home).norm() < kSamePoint && horizontal(p, home) < kSamePoint && p.z() > 0.0) {
      item(kTakeoff, kGlobalRelativeAlt, {0.0, 0.0, 0.0, kNaN, g.lat_deg, g.lon_deg, rel});
    } else if (descends && (p - home).norm() < kSamePoint) {
      item(kReturnToLaunch, kMission, {0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0});
    } else if (descends) {
      item(kLand, kGlobalRelativeAlt, {0.0, 0.0, 0.0, kNaN, g.lat_deg, g.lon_deg, rel});
    } else {
      item(kWaypoint, kGlobalRelativeAlt, {0.0, 0.0, 0.0, kNaN, g.lat_deg, g.lon_deg, rel});
    }
  }
  nlohmann::json polygons = nlohmann::json::array(), circles = nlohmann::json::array();
  if (mission.geofence) {
    const Vec3 lo = mission.geofence->min, hi = mission.geofence->max;
    nlohmann::json vertices = nlohmann::json::array();
    for (const Vec3& c : {Vec3(lo.x(), lo.y(), 0.0), Vec3(hi.x(), lo.y(), 0.0), Vec3(hi.x(), hi.y(), 0.0), Vec3(lo.x(), hi.y(), 0.0)}) {
      const GeoPoint g = frame.to_geodetic(c);
      vertices.push_back({g.lat_deg, g.lon_deg});
    }
    polygons.push_back({{"inclusion", true}, {"polygon", vertices}, {"version", 1}});
  }
  for (const CylinderObstacle& c : mission.cylinders) {
    const GeoPoint g = frame.to_geodetic(Vec3(c.x, c.y, 0.0));
    circles.push_back({{"circle", {{"center", {g.lat_deg, g.lon_deg}}, {"radius", c.radius}}}, {"inclusion", false}, {"version", 1}});
  }
  double first_speed = 5.0;
  for (const double v : leg_speeds)
    if (std::isfinite(v)) {
      first_speed = v;
      break;
    }
  const GeoPoint& o = *mission.origin;
  nlohmann::json plan = {
      {"fileType", "Plan"},
      {"version", 1},
      {"groundStation", "quadjoule"},
      {"geoFence", {{"circles", circles}, {"polygons", polygons}, {"version", 2}}},
      {"rallyPoints", {{"points", nlohmann::json::array()}, {"version", 2}}},
      {"mission", {{"version", 2}, {"firmwareType", 12}, {"vehicleType", 2}, {"globalPlanAltitudeMode", 1}, {"cruiseSpeed", 15},
                   {"hoverSpeed", first_speed}, {"plannedHomePosition", {o.lat_deg, o.lon_deg, o.alt_m}}, {"items", items}}},
      {"quadjoule", metadata},
  };
  return plan.dump(4) + "\n";
}

}  // namespace quadjoule
