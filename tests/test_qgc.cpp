// QGroundControl plans in and out, the geodetic frame and the battery model (docs/qgc.md, docs/battery.md).
#include <fmt/format.h>
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <regex>

#include "quadjoule/io/error.hpp"
#include "quadjoule/io/geodetic.hpp"
#include "quadjoule/io/output.hpp"
#include "quadjoule/io/params_yaml.hpp"
#include "quadjoule/io/qgc_plan.hpp"
#include "quadjoule/model/battery.hpp"
#include "quadjoule/plan/plan_io.hpp"
#include "test_util.hpp"

using namespace quadjoule;

namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

/// WGS84 geodetic -> ECEF by the closed form (a, f of WGS84), written here apart from GeographicLib.
Vec3 ecef(const GeoPoint& p) {
  const double a = 6378137.0, f = 1.0 / 298.257223563, e2 = f * (2.0 - f);
  const double lat = p.lat_deg * kDeg, lon = p.lon_deg * kDeg;
  const double n = a / std::sqrt(1.0 - e2 * std::sin(lat) * std::sin(lat));
  return {(n + p.alt_m) * std::cos(lat) * std::cos(lon), (n + p.alt_m) * std::cos(lat) * std::sin(lon),
          (n * (1.0 - e2) + p.alt_m) * std::sin(lat)};
}

/// East, north, up of `p` at `origin`: the ECEF difference rotated into the tangent plane.
Vec3 hand_enu(const GeoPoint& origin, const GeoPoint& p) {
  const Vec3 d = ecef(p) - ecef(origin);
  const double lat = origin.lat_deg * kDeg, lon = origin.lon_deg * kDeg;
  const Vec3 east(-std::sin(lon), std::cos(lon), 0.0);
  const Vec3 north(-std::sin(lat) * std::cos(lon), -std::sin(lat) * std::sin(lon), std::cos(lat));
  const Vec3 up(std::cos(lat) * std::cos(lon), std::cos(lat) * std::sin(lon), std::sin(lat));
  return {east.dot(d), north.dot(d), up.dot(d)};
}

const GeoPoint kHome{47.397742, 8.545594, 488.0};

/// A SimpleItem as QGroundControl writes it.
nlohmann::json simple(int command, const std::vector<double>& params, int frame = 2) {
  nlohmann::json p = nlohmann::json::array();
  for (const double v : params) p.push_back(std::isnan(v) ? nlohmann::json(nullptr) : nlohmann::json(v));
  return {{"autoContinue", true}, {"command", command}, {"doJumpId", 1}, {"frame", frame}, {"params", p}, {"type", "SimpleItem"}};
}
/// One at the latitude and longitude of the local (x, y, 0) and the height x.z above home (frame 3, or the
/// AMSL height in frame 0): the local point is then (x, y, z) to within the curvature, 1e-4 m at 50 m.
nlohmann::json at(int command, const Vec3& x, int frame = 3) {
  const GeoPoint g = GeoFrame(kHome).to_geodetic(Vec3(x.x(), x.y(), 0.0));
  const double alt = frame == 3 ? x.z() : kHome.alt_m + x.z();
  return simple(command, {0, 0, 0, NAN, g.lat_deg, g.lon_deg, alt}, frame);
}
nlohmann::json plan_with(const nlohmann::json& given, const nlohmann::json& fence = nullptr) {
  const nlohmann::json items = given.is_array() ? given : nlohmann::json::array({given});  // {one item} is that item
  nlohmann::json j = {{"fileType", "Plan"}, {"version", 1}, {"groundStation", "QGroundControl"},
                      {"mission", {{"version", 2}, {"firmwareType", 12}, {"hoverSpeed", 5}, {"cruiseSpeed", 15},
                                   {"plannedHomePosition", {kHome.lat_deg, kHome.lon_deg, kHome.alt_m}}, {"items", items}}},
                      {"rallyPoints", {{"points", nlohmann::json::array()}, {"version", 2}}}};
  if (!fence.is_null()) j["geoFence"] = fence;
  return j;
}
Mission parse(const nlohmann::json& j) { return parse_qgc_mission(j.dump(), "t.plan"); }
std::string refusal(const nlohmann::json& j) {
  try {
    parse(j);
  } catch (const InputError& e) {
    return e.what();
  }
  return "accepted";
}
void expect_near(const Vec3& a, const Vec3& b, double tol = 1e-6) { EXPECT_LT((a - b).norm(), tol) << a.transpose() << " vs " << b.transpose(); }

}  // namespace

TEST(Geodetic, TheLocalFrameIsTheHandEcefCalculationTo1mmWithin10km) {
  const GeoPoint origins[] = {kHome, {-34.9285, 138.6007, 50.0}, {64.1466, -21.9426, 10.0}, {0.0, 179.99, 0.0}};
  int checked = 0;
  for (const GeoPoint& o : origins) {
    const GeoFrame frame(o);
    for (const double bearing : {0.0, 37.0, 135.0, 260.0})
      for (const double range : {10.0, 1000.0, 10000.0})
        for (const double dh : {0.0, 120.0}) {
          // Degrees for a point `range` m away (spherical estimate; the check compares the two conversions only).
          const double dn = range * std::cos(bearing * kDeg) / 111132.0, de = range * std::sin(bearing * kDeg) / (111320.0 * std::cos(o.lat_deg * kDeg));
          const GeoPoint p{o.lat_deg + dn, o.lon_deg + de, o.alt_m + dh};
          const Vec3 want = hand_enu(o, p), got = frame.to_local(p);
          EXPECT_LT((got - want).norm(), 1e-3) << o.lat_deg << " " << bearing << " " << range;
          const GeoPoint back = frame.to_geodetic(got);
          EXPECT_NEAR(back.lat_deg, p.lat_deg, 1e-10);
          EXPECT_NEAR(std::remainder(back.lon_deg - p.lon_deg, 360.0), 0.0, 1e-10);
          EXPECT_NEAR(back.alt_m, p.alt_m, 1e-6);
          ++checked;
        }
  }
  EXPECT_EQ(checked, 96);
  // 10 km east at the same height lies 7.8 m below the tangent plane (the Earth's curvature, r^2 / 2R).
  const GeoPoint east{kHome.lat_deg, kHome.lon_deg + 10000.0 / (111320.0 * std::cos(kHome.lat_deg * kDeg)), kHome.alt_m};
  EXPECT_NEAR(GeoFrame(kHome).to_local(east).z(), -7.85, 0.05);
}

TEST(Geodetic, TablesGetLatLonAltColumns) {
  Table t({"t_s", "x_m", "y_m", "z_m"});
  t.add_row({0.0, 0.0, 0.0, 0.0});
  t.add_row({1.0, 100.0, -50.0, 20.0});
  const Table g = with_geodetic_columns(t, kHome);
  ASSERT_EQ(g.columns().size(), 7u);
  EXPECT_EQ(g.columns()[4], "lat_deg");
  EXPECT_NEAR(g.at(0, 4), kHome.lat_deg, 1e-12);
  EXPECT_NEAR(g.at(0, 6), kHome.alt_m, 1e-9);
  const Vec3 back = hand_enu(kHome, {g.at(1, 4), g.at(1, 5), g.at(1, 6)});
  expect_near(back, Vec3(100.0, -50.0, 20.0), 1e-3);
}

TEST(Battery, AnIdealSourceAtConstantPowerDrawsPowerTimesTimeOverVoltage) {
  BatteryParams b;
  b.cells = 1;
  b.internal_resistance = 0.0;
  b.ocv_curve.fill(12.0);
  for (double& v : b.ocv_curve) v += 1e-9 * (&v - b.ocv_curve.data());  // increasing, as the reader asks; flat to 1e-8 V
  b.capacity = 1000.0;
  const double p = 60.0, t_end = 120.0;
  const BatteryResult r = discharge(b, {0.0, 30.0, 60.0, t_end}, {p, p, p, p}, 20.0);
  const double charge_As = p * t_end / 12.0;  // 600 A s = 166.67 mAh
  EXPECT_NEAR(r.charge_mAh, charge_As / 3.6, 1e-3);
  EXPECT_NEAR(r.used_pct, 100.0 * charge_As / 3600.0, 1e-6);
  EXPECT_NEAR(r.min_voltage, 12.0, 1e-6);
  EXPECT_NEAR(r.max_current, 5.0, 1e-6);
  EXPECT_TRUE(r.fits);
}

TEST(Battery, AResistorSagsByTheSmallerRootOfPowerEqualsVoltageTimesCurrent) {
  BatteryParams b;
  b.cells = 4;
  b.internal_resistance = 0.05;
  for (std::size_t i = 0; i < b.ocv_curve.size(); ++i) b.ocv_curve[i] = 4.0 + 1e-9 * static_cast<double>(i);
  const double e = 16.0, p = 500.0;
  // P = (E - R I) I: I = (E - sqrt(E^2 - 4 R P)) / (2 R) = 34.34 A, V = E - R I = 14.56 V.
  const double current = (e - std::sqrt(e * e - 4.0 * 0.05 * p)) / (2.0 * 0.05), voltage = e - 0.05 * current;
  const auto [i, v] = battery_load(b, 0.5, p);
  EXPECT_NEAR(i, current, 1e-6);
  EXPECT_NEAR(v, voltage, 1e-6);
  EXPECT_NEAR(i * v, p, 1e-6);
  const BatteryResult r = discharge(b, {0.0, 10.0}, {p, p}, 0.0);
  EXPECT_NEAR(r.min_voltage, voltage, 1e-3);
  EXPECT_NEAR(r.charge_mAh, current * 10.0 / 3.6, 1e-3);
  // Beyond E^2 / (4 R) = 1280 W the pack cannot give the power.
  EXPECT_TRUE(std::isnan(battery_load(b, 0.5, 1300.0).first));
  const BatteryResult collapse = discharge(b, {0.0, 1.0, 2.0}, {500.0, 1300.0, 1300.0}, 0.0);
  EXPECT_FALSE(collapse.deliverable);
  EXPECT_FALSE(collapse.fits);
  EXPECT_NE(collapse.reason.find("cannot give"), std::string::npos) << collapse.reason;
}

TEST(Battery, ALinearVoltageCurveAtConstantPowerFollowsItsClosedForm) {
  // OCV = V0 + k soc, R = 0: dq/dt = P / V and dV/dt = -(k / C) P / V, so V(t)^2 = V(0)^2 - 2 k P t / C.
  BatteryParams b;
  b.cells = 1;
  b.internal_resistance = 0.0;
  for (std::size_t i = 0; i < b.ocv_curve.size(); ++i) b.ocv_curve[i] = 3.0 + 0.12 * static_cast<double>(i);  // 3.0 .. 4.2 V
  b.capacity = 2000.0;
  const double k = 1.2, c = 2000.0 * 3.6, p = 20.0, v0 = 4.2;
  std::vector<double> t, power;
  for (int n = 0; n <= 600; ++n) {
    t.push_back(n * 1.0);
    power.push_back(p);
  }
  const BatteryResult r = discharge(b, t, power, 10.0);
  const double v_end = std::sqrt(v0 * v0 - 2.0 * k * p * 600.0 / c);
  const double soc_end = (v_end - 3.0) / k;
  EXPECT_NEAR(r.soc_end_pct, 100.0 * soc_end, 1e-6);
  EXPECT_NEAR(r.min_voltage, v_end, 1e-8);
  // The reserve decides the fit.
  EXPECT_TRUE(r.fits);
  const BatteryResult tight = discharge(b, t, power, 100.0 * soc_end + 0.1);
  EXPECT_FALSE(tight.fits);
  EXPECT_NE(tight.reason.find("into the"), std::string::npos) << tight.reason;
  EXPECT_NE(battery_line(tight).find("does not fit"), std::string::npos);
  EXPECT_NE(battery_line(r).find("% left, reserve 10 %: fits"), std::string::npos) << battery_line(r);
}

TEST(Battery, TheParamsSectionIsReadAndChecked) {
  const Params p = parse_params("battery: {cells: 3, capacity: 2200, internal_resistance: 0.03, cutoff_voltage: 3.3, reserve: 25}\n", "b.yaml");
  EXPECT_EQ(p.battery.cells, 3);
  EXPECT_EQ(p.battery.capacity, 2200.0);
  EXPECT_EQ(p.battery.reserve, 25.0);
  const Params round = parse_params(params_to_yaml(p), "b.yaml");
  EXPECT_EQ(round.battery.ocv_curve, p.battery.ocv_curve);
  EXPECT_EQ(round.battery.internal_resistance, 0.03);
  const auto message = [](const std::string& yaml) {
    try {
      parse_params(yaml, "b.yaml");
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string("accepted");
  };
  EXPECT_NE(message("battery: {ocv_curve: [4, 3, 3, 3, 3, 3, 3, 3, 3, 3, 4.2]}\n").find("battery.ocv_curve"), std::string::npos);
  EXPECT_NE(message("battery: {cutoff_voltage: 4.3}\n").find("battery.cutoff_voltage"), std::string::npos);
  EXPECT_NE(message("battery: {capacity: 0}\n").find("battery.capacity"), std::string::npos);
  EXPECT_NE(message("battery: {reserve: 101}\n").find("battery.reserve"), std::string::npos);
  EXPECT_NE(message("battery: {volts: 3}\n").find("unknown key"), std::string::npos);
}

TEST(Qgc, EachItemKindBuildsTheRoute) {
  const nlohmann::json items = {
      simple(22, {0, 0, 0, NAN, NAN, NAN, 10}, 3),           // takeoff: straight up to 10 m
      simple(178, {1, 4, -1, 0, 0, 0, 0}),                   // 4 m/s from here
      at(16, Vec3(20, 0, 10)),                               // waypoint, relative altitude
      at(16, Vec3(20, 30, 25), 0),                           // waypoint, global (AMSL) frame
      simple(178, {1, 6, -1, 0, 0, 0, 0}),
      at(21, Vec3(-10, 30, 0)),                              // land: over there at 25 m, then down
  };
  const Mission m = parse(plan_with(items));
  ASSERT_TRUE(m.origin);
  EXPECT_EQ(m.origin->lat_deg, kHome.lat_deg);
  expect_near(m.start, Vec3::Zero());
  ASSERT_EQ(m.waypoints.size(), 4u);
  expect_near(m.waypoints[0], Vec3(0, 0, 10));
  expect_near(m.waypoints[1], Vec3(20, 0, 10), 1e-3);
  expect_near(m.waypoints[2], Vec3(20, 30, 25), 1e-3);
  expect_near(m.waypoints[3], Vec3(-10, 30, 25), 1e-3);
  expect_near(m.goal, Vec3(-10, 30, 0), 1e-3);
  ASSERT_EQ(m.leg_speeds.size(), 5u);
  EXPECT_TRUE(std::isnan(m.leg_speeds[0]));
  EXPECT_EQ(m.leg_speeds[1], 4.0);
  EXPECT_EQ(m.leg_speeds[2], 4.0);
  EXPECT_EQ(m.leg_speeds[3], 6.0);
  EXPECT_EQ(m.leg_speeds[4], 6.0);
  EXPECT_EQ(m.bounds.speed_max, 4.0) << "the planner's one bound: the smallest asked for";
  ASSERT_FALSE(m.notes.empty());
  EXPECT_NE(m.notes[0].find("smallest asked for, 4 m/s"), std::string::npos) << m.notes[0];

  // RTL: back above home at the altitude reached, then down to home.
  const Mission rtl = parse(plan_with({simple(22, {0, 0, 0, NAN, 0, 0, 8}, 3), at(16, Vec3(15, 5, 12)), simple(20, {0, 0, 0, 0, 0, 0, 0})}));
  ASSERT_EQ(rtl.waypoints.size(), 3u);
  expect_near(rtl.waypoints[2], Vec3(0, 0, 12), 1e-3);
  expect_near(rtl.goal, Vec3::Zero());
  EXPECT_FALSE(rtl.bounds.speed_max);
  // Without a landing the last waypoint is the goal, where the vehicle hovers.
  const Mission open = parse(plan_with({at(16, Vec3(5, 5, 5)), at(16, Vec3(10, 0, 5))}));
  EXPECT_EQ(open.waypoints.size(), 1u);
  expect_near(open.goal, Vec3(10, 0, 5), 1e-3);
}

TEST(Qgc, SurveyAndCorridorItemsGiveTheWaypointsTheyCarryAndSkippedItemsOneNote) {
  nlohmann::json inner = nlohmann::json::array();
  for (int k = 0; k < 4; ++k) {
    inner.push_back(simple(206, {k % 2 ? 0.0 : 5.0, 0, 1, 0, 0, 0, 0}));
    inner.push_back(at(16, Vec3(10.0 * k, k % 2 ? 0.0 : 40.0, 20)));
  }
  const nlohmann::json survey = {{"type", "ComplexItem"}, {"complexItemType", "survey"}, {"version", 5},
                                 {"TransectStyleComplexItem", {{"Items", inner}, {"version", 1}}}, {"polygon", nlohmann::json::array()}};
  nlohmann::json corridor = survey;
  corridor["complexItemType"] = "CorridorScan";
  corridor["TransectStyleComplexItem"]["Items"] = nlohmann::json::array({at(16, Vec3(50, 50, 20)), simple(530, {0, 0, 0, 0, 0, 0, 0})});
  const Mission m = parse(plan_with({simple(22, {0, 0, 0, NAN, NAN, NAN, 20}, 3), simple(2000, {0, 0, 0, 0, 0, 0, 0}), survey, corridor,
                                     simple(20, {0, 0, 0, 0, 0, 0, 0})}));
  ASSERT_EQ(m.waypoints.size(), 1u + 4u + 1u + 1u);
  for (int k = 0; k < 4; ++k) expect_near(m.waypoints[1 + k], Vec3(10.0 * k, k % 2 ? 0.0 : 40.0, 20), 1e-3);
  expect_near(m.waypoints[5], Vec3(50, 50, 20), 1e-3);
  ASSERT_EQ(m.notes.size(), 1u);
  EXPECT_NE(m.notes[0].find("skipped 6 items"), std::string::npos) << m.notes[0];
  EXPECT_NE(m.notes[0].find("DO_SET_CAM_TRIGG_DIST) x4"), std::string::npos) << m.notes[0];
  EXPECT_NE(m.notes[0].find("SET_CAMERA_MODE) x1"), std::string::npos) << m.notes[0];
  EXPECT_NE(m.notes[0].find("IMAGE_START_CAPTURE) x1"), std::string::npos) << m.notes[0];
  EXPECT_NE(m.notes[0].find("mission.items[1]"), std::string::npos) << m.notes[0];
}

TEST(Qgc, GeofencePolygonsAndCirclesBecomeTheBoxAndCylinders) {
  const GeoFrame frame(kHome);
  const auto ll = [&](double e, double n) {
    const GeoPoint g = frame.to_geodetic(Vec3(e, n, 0));
    return nlohmann::json::array({g.lat_deg, g.lon_deg});
  };
  const nlohmann::json fence = {
      {"version", 2},
      {"polygons", {{{"inclusion", true}, {"polygon", {ll(-50, -40), ll(60, -40), ll(60, 70), ll(-50, 70)}}, {"version", 1}},
                    {{"inclusion", false}, {"polygon", {ll(10, 10), ll(20, 10), ll(20, 20), ll(10, 20)}}, {"version", 1}}}},
      {"circles", {{{"inclusion", false}, {"circle", {{"center", ll(30, -10)}, {"radius", 4}}}, {"version", 1}},
                   {{"inclusion", true}, {"circle", {{"center", ll(0, 0)}, {"radius", 55}}}, {"version", 1}}}}};
  const Mission m = parse(plan_with({at(16, Vec3(5, 5, 5))}, fence));
  ASSERT_TRUE(m.geofence);
  EXPECT_NEAR(m.geofence->min.x(), -50.0, 1e-3);
  EXPECT_NEAR(m.geofence->min.y(), -40.0, 1e-3);
  EXPECT_NEAR(m.geofence->max.x(), 55.0, 1e-3) << "the intersection with the inclusion circle's box";
  EXPECT_NEAR(m.geofence->max.y(), 55.0, 1e-3);
  ASSERT_EQ(m.cylinders.size(), 2u);
  EXPECT_NEAR(m.cylinders[0].x, 15.0, 1e-3);
  EXPECT_NEAR(m.cylinders[0].radius, 5.0 * std::sqrt(2.0), 1e-3) << "the exclusion polygon's circumscribed cylinder";
  EXPECT_NEAR(m.cylinders[1].x, 30.0, 1e-3);
  EXPECT_NEAR(m.cylinders[1].y, -10.0, 1e-3);
  EXPECT_EQ(m.cylinders[1].radius, 4.0);
  bool box_note = false, polygon_note = false;
  for (const std::string& n : m.notes) {
    box_note |= n.find("the planner's geofence is a box") != std::string::npos;
    polygon_note |= n.find("exclusion polygon") != std::string::npos;
  }
  EXPECT_TRUE(box_note && polygon_note);
}

TEST(Qgc, WhatCannotBeHonouredIsRefusedNamingTheItemAndItsCommand) {
  const nlohmann::json ok = plan_with({at(16, Vec3(5, 5, 5))});
  const auto refused = [](nlohmann::json j, const std::string& want) {
    const std::string what = refusal(j);
    EXPECT_NE(what.find(want), std::string::npos) << "want '" << want << "' in: " << what;
  };
  refused(plan_with({at(16, Vec3(5, 5, 5), 10)}), "t.plan: mission.items[0]: command 16 (NAV_WAYPOINT): frame 10 is terrain-relative");
  refused(plan_with({at(16, Vec3(5, 5, 5), 1)}), "frame 1 is not supported");
  refused(plan_with({at(16, Vec3(5, 5, 5)), at(19, Vec3(9, 9, 9))}), "mission.items[1]: command 19 (NAV_LOITER_TIME): holds or waits");
  refused(plan_with({simple(177, {1, 2, 0, 0, 0, 0, 0})}), "command 177 (DO_JUMP): jumps");
  refused(plan_with({simple(4242, {0, 0, 0, 0, 0, 0, 0})}), "command 4242: is not supported");
  refused(plan_with({at(21, Vec3(5, 5, 0)), at(16, Vec3(1, 1, 1))}), "mission.items[1]: command 16 (NAV_WAYPOINT): comes after the mission's end at t.plan: mission.items[0] (NAV_LAND)");
  refused(plan_with({simple(178, {1, 500, -1, 0, 0, 0, 0})}), "speed params[1] = 500 m/s");
  refused(plan_with({simple(16, {0, 0, 0, NAN, NAN, NAN, 10}, 3)}), "has no latitude and longitude");
  refused(plan_with({simple(20, {0, 0, 0, 0, 0, 0, 0})}), "no item that moves the vehicle");
  nlohmann::json j = ok;
  j["mission"].erase("plannedHomePosition");
  refused(j, "t.plan: mission.plannedHomePosition: the plan has no home position");
  j = ok;
  j["version"] = 2;
  refused(j, "t.plan: version: 2 is not supported (plan version 1)");
  j = ok;
  j["mission"]["version"] = 1;
  refused(j, "t.plan: mission.version: 1 is not supported (mission version 2)");
  j = ok;
  j["fileType"] = "Fence";
  refused(j, "fileType: \"Fence\" is not \"Plan\"");
  j = ok;
  j["geoFence"] = {{"version", 1}};
  refused(j, "t.plan: geoFence.version: 1 is not supported");
  j = plan_with({{{"type", "ComplexItem"}, {"complexItemType", "StructureScan"}}});
  refused(j, "t.plan: mission.items[0]: complex item \"StructureScan\" is not supported");
  EXPECT_NE(std::string(refusal(nlohmann::json::parse("{\"fileType\": \"Plan\"}"))).find("version: is required"), std::string::npos);
  try {
    parse_qgc_mission("{\"fileType\": \"Plan\", ", "t.plan");
    ADD_FAILURE();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("t.plan: not valid JSON"), std::string::npos) << e.what();
  }
}

TEST(Qgc, AKeyGivenTwiceIsRefusedWithItsPath) {
  // A second "mission" appended to a plan was taken silently, the last one winning.
  const nlohmann::json ok = plan_with({at(16, Vec3(5, 5, 5)), at(16, Vec3(9, 9, 9))});
  const std::string text = ok.dump();
  ASSERT_EQ(refusal(ok), "accepted");  // the same key in different objects is no repeat
  const auto refused = [](const std::string& plan) {
    try {
      (void)parse_qgc_mission(plan, "t.plan");
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string("accepted");
  };
  const std::string second = nlohmann::json(plan_with({at(16, Vec3(1, 1, 1))})["mission"]).dump();
  EXPECT_EQ(refused(text.substr(0, text.size() - 1) + ",\"mission\":" + second + "}"), "t.plan: mission: given twice");
  // Inside the second item (after the first item's params list): the item's index is in the path.
  const std::string item = "{\"autoContinue\":true,";
  const std::size_t second_item = text.find(item, text.find(item) + 1);
  ASSERT_NE(second_item, std::string::npos);
  std::string nested = text;
  nested.insert(second_item + item.size(), "\"frame\":3,");
  EXPECT_EQ(refused(nested), "t.plan: mission.items[1].frame: given twice");
  // Keys alike in their first 60 bytes are two keys.
  const std::string long_key = std::string(70, 'k');
  EXPECT_EQ(refused(text.substr(0, text.size() - 1) + ",\"" + long_key + "a\":1,\"" + long_key + "b\":1}"), "accepted");
  // The command stops with exit 2 before planning, nothing written.
  const qjtest::ScratchDir dir("qgc-twice");
  const std::string file = dir.file("twice.plan", text.substr(0, text.size() - 1) + ",\"mission\":" + second + "}");
  const auto r = qjtest::run_quadjoule("plan --mission " + file + " --out " + (dir.path / "p").string());
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("quadjoule: error: " + file + ": mission: given twice\n"), std::string::npos) << r.output;
  EXPECT_FALSE(std::filesystem::exists(dir.path / "p"));
}

TEST(Qgc, TheLegacyWplFormatIsRead) {
  const GeoFrame frame(kHome);
  const GeoPoint a = frame.to_geodetic(Vec3(30, 40, 0));
  const std::string text = fmt::format(
      "QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t{:.9f}\t{:.9f}\t{}\t1\n1\t0\t3\t22\t0\t0\t0\t0\t0\t0\t15\t1\n"
      "2\t0\t2\t178\t1\t3\t-1\t0\t0\t0\t0\t1\n3\t0\t3\t16\t0\t0\t0\t0\t{:.9f}\t{:.9f}\t15\t1\n4\t0\t2\t20\t0\t0\t0\t0\t0\t0\t0\t1\n",
      kHome.lat_deg, kHome.lon_deg, kHome.alt_m, a.lat_deg, a.lon_deg);
  const Mission m = parse_qgc_mission(text, "t.waypoints");
  ASSERT_EQ(m.waypoints.size(), 3u);
  expect_near(m.waypoints[0], Vec3(0, 0, 15), 1e-4);
  expect_near(m.waypoints[1], Vec3(30, 40, 15), 1e-3);
  expect_near(m.goal, Vec3::Zero());
  EXPECT_EQ(m.bounds.speed_max, 3.0);
  const auto message = [](const std::string& t) {
    try {
      parse_qgc_mission(t, "t.waypoints");
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string("accepted");
  };
  EXPECT_NE(message("QGC WPL 120\n").find("t.waypoints:1: 'QGC WPL 120' is not a supported header"), std::string::npos);
  EXPECT_NE(message("QGC WPL 110\n0\t1\t0\t16\t0\n").find("t.waypoints:2: 5 fields"), std::string::npos);
  EXPECT_NE(message("QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t47\t8\t400\t1\n1\t0\t10\t16\t0\t0\t0\t0\t47\t8\t20\t1\n")
                .find("t.waypoints:3: item 1: command 16 (NAV_WAYPOINT): frame 10 is terrain-relative"),
            std::string::npos);
  // A frame or command that no int holds (found by fuzz_qgc_plan: the cast was undefined behaviour).
  EXPECT_NE(message("QGC WPL 110\n0\t1\t1e38\t16\t0\t0\t0\t0\t47\t8\t400\t1\n").find("t.waypoints:2: field 3 (frame): 1e+38 is not a whole number in [0, 255]"),
            std::string::npos);
  EXPECT_NE(message("QGC WPL 110\n0\t1\t0\t16.5\t0\t0\t0\t0\t47\t8\t400\t1\n").find("t.waypoints:2: field 4 (command): 16.5 is not a whole number"),
            std::string::npos);
}

TEST(Qgc, ASpeedAboveTheVehiclesBoundGetsANote) {
  const Mission m = parse(plan_with({simple(178, {1, 20, -1, 0, 0, 0, 0}), at(16, Vec3(50, 0, 10))}));
  const std::vector<std::string> notes = mission_notes(m, Params{});
  ASSERT_EQ(notes.size(), 1u);
  EXPECT_NE(notes[0].find("up to 20 m/s, above the vehicle's 15 m/s"), std::string::npos) << notes[0];
}

TEST(Qgc, AMissionFileSpeedBoundAboveTheVehiclesGetsANote) {
  const Mission m = parse_mission("goal: [10, 25, 15]\nbounds: {speed_max: 20}\n", "m.yaml");
  const std::vector<std::string> notes = mission_notes(m, Params{});
  ASSERT_EQ(notes.size(), 1u);
  EXPECT_EQ(notes[0], "bounds.speed_max: 20 m/s is above the vehicle's 15 m/s (vehicle.speed_max), which holds");
  Mission below = m;
  below.bounds.speed_max = 8.0;
  EXPECT_TRUE(mission_notes(below, Params{}).empty());
}

TEST(Qgc, AMissionFileMayGiveAnOriginAndABatteryReserve) {
  const Mission m = parse_mission("origin: [47.4, 8.5, 500]\nbounds: {battery_reserve: 30}\n", "m.yaml");
  ASSERT_TRUE(m.origin);
  EXPECT_EQ(m.origin->alt_m, 500.0);
  EXPECT_EQ(m.bounds.battery_reserve, 30.0);
  try {
    parse_mission("origin: [95, 8.5, 500]\n", "m.yaml");
    ADD_FAILURE();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("m.yaml:1: origin: latitude 95 deg"), std::string::npos) << e.what();
  }
}

TEST(Qgc, AnExportedPlanReadsBackAsTheSameWaypointsAndSpeeds) {
  const Mission m = parse(plan_with({simple(22, {0, 0, 0, NAN, NAN, NAN, 10}, 3), at(16, Vec3(20, 0, 10)), at(16, Vec3(20, 30, 14)),
                                     at(21, Vec3(-10, 30, 0))}));
  const std::vector<double> speeds = {2.5, 7.25, 6.0, 3.125, 1.5};
  ASSERT_EQ(m.phases(), 5);
  const Mission back = parse_qgc_mission(qgc_plan_text(m, speeds, {{"tf_s", 12.0}}), "out.plan");
  ASSERT_EQ(back.waypoints.size(), m.waypoints.size());
  for (std::size_t i = 0; i < m.waypoints.size(); ++i) expect_near(back.waypoints[i], m.waypoints[i], 1e-6);
  expect_near(back.goal, m.goal, 1e-6);
  EXPECT_EQ(back.leg_speeds, speeds);
  EXPECT_EQ(back.origin->lat_deg, kHome.lat_deg);
  // An RTL comes back as an RTL.
  const Mission rtl = parse(plan_with({simple(22, {0, 0, 0, NAN, NAN, NAN, 10}, 3), at(16, Vec3(20, 0, 10)), simple(20, {0, 0, 0, 0, 0, 0, 0})}));
  const std::string text = qgc_plan_text(rtl, {3, 4, 5, 6}, {});
  EXPECT_NE(text.find("\"command\": 20"), std::string::npos);
  const Mission rtl_back = parse_qgc_mission(text, "out.plan");
  EXPECT_EQ(rtl_back.waypoints.size(), rtl.waypoints.size());
  EXPECT_EQ(rtl_back.leg_speeds, (std::vector<double>{3, 4, 5, 6}));
}

namespace {
/// The position of the plan at every mesh-interval boundary, where its phases end.
std::vector<Vec3> boundaries(const std::filesystem::path& dir) {
  const PlanSet set = load_plan_set(dir, Params{});
  std::vector<Vec3> out;
  for (const TrajectoryInterval& iv : set.trajectory.intervals()) out.push_back(set.trajectory.state(iv.t0).segment<3>(os::x));
  return out;
}
double nearest(const std::vector<Vec3>& points, const Vec3& w) {
  double d = 1e300;
  for (const Vec3& p : points) d = std::min(d, (p - w).norm());
  return d;
}
}  // namespace

TEST(QgcCli, ASurveyIsPlannedThroughEveryWaypointFlownReportedAndExported) {
  const qjtest::ScratchDir dir("qgc-survey");
  const std::string plan_file = std::string(QUADJOULE_SOURCE_DIR) + "/examples/survey.plan";
  const std::string out = (dir.path / "plan").string(), exported = (dir.path / "out.plan").string();
  const auto planned = qjtest::run_quadjoule("plan --mission " + plan_file + " --tolerance 1e-4 --out " + out + " --export-qgc " + exported);
  ASSERT_EQ(planned.exit_code, 0) << planned.output;
  EXPECT_TRUE(std::regex_search(planned.output, std::regex(R"(battery: \d+ % used, \d+ % left, reserve 20 %: fits)"))) << planned.output;
  EXPECT_NE(planned.output.find("skipped 9 items with no meaning for the plan"), std::string::npos) << planned.output;
  const Mission m = load_mission(plan_file);
  EXPECT_EQ(m.waypoints.size(), 10u) << "takeoff, 8 survey points, above home";
  const std::vector<Vec3> knots = boundaries(out);
  for (const Vec3& w : m.waypoints) EXPECT_LT(nearest(knots, w), 1e-3) << w.transpose();
  const nlohmann::json summary = qjtest::read_json(dir.path / "plan" / "plan.json");
  EXPECT_TRUE(summary["battery"]["fits"].get<bool>());
  EXPECT_EQ(summary["origin"]["lat_deg"].get<double>(), m.origin->lat_deg);
  const Table rows = read_csv(out + "/plan.csv");
  EXPECT_EQ(rows.columns().back(), "alt_m");
  EXPECT_NEAR(rows.at(0, rows.columns().size() - 3), m.origin->lat_deg, 1e-8);
  const Table battery = read_csv(out + "/battery.csv");
  EXPECT_EQ(battery.columns()[4], "soc_pct");

  // The export: the same waypoints, and per leg the plan's mean speed.
  const Mission back = load_mission(exported);
  ASSERT_EQ(back.waypoints.size(), m.waypoints.size());
  for (std::size_t i = 0; i < m.waypoints.size(); ++i) expect_near(back.waypoints[i], m.waypoints[i], 1e-6);
  const nlohmann::json meta = qjtest::read_json(exported)["quadjoule"];
  const std::vector<double> times = meta["leg_times_s"].get<std::vector<double>>();
  ASSERT_EQ(times.size(), back.leg_speeds.size());
  const std::vector<Vec3> route = m.route();
  double total = 0.0;
  for (std::size_t k = 0; k < times.size(); ++k) {
    EXPECT_NEAR(back.leg_speeds[k], (route[k + 1] - route[k]).norm() / times[k], 1e-9);
    EXPECT_LE(back.leg_speeds[k], 6.0 + 1e-6) << "the file's 6 m/s bound";
    total += times[k];
  }
  EXPECT_NEAR(total, meta["tf_s"].get<double>(), 1e-9);
  EXPECT_NEAR(meta["energy_J"].get<double>(), summary["energy_J"].get<double>(), 1e-9);

  const std::string track = (dir.path / "track").string();
  const auto flown = qjtest::run_quadjoule("track --plan " + out + " --out " + track);
  ASSERT_EQ(flown.exit_code, 0) << flown.output;
  EXPECT_NE(flown.output.find("battery: "), std::string::npos);
  const Table tr = read_csv(track + "/track.csv");
  EXPECT_EQ(tr.columns().back(), "alt_m");
  EXPECT_TRUE(qjtest::read_json(track + "/track.json")["battery"]["fits"].get<bool>());
  const auto report = qjtest::run_quadjoule("report " + track);
  ASSERT_EQ(report.exit_code, 0) << report.output;
  EXPECT_TRUE(std::filesystem::exists(track + "/report/battery.png"));
}

TEST(QgcCli, AWaypointMissionWithAnRtlIsPlannedAndFlownHome) {
  const qjtest::ScratchDir dir("qgc-wpl");
  const std::string file = std::string(QUADJOULE_SOURCE_DIR) + "/examples/waypoints_rtl.waypoints";
  const std::string plan = (dir.path / "plan").string();
  const auto planned = qjtest::run_quadjoule("plan --mission " + file + " --tolerance 1e-4 --out " + plan);
  ASSERT_EQ(planned.exit_code, 0) << planned.output;
  const auto flown = qjtest::run_quadjoule("track --plan " + plan + " --out " + (dir.path / "track").string());
  ASSERT_EQ(flown.exit_code, 0) << flown.output;
  const nlohmann::json j = qjtest::read_json(dir.path / "track" / "track.json");
  EXPECT_TRUE(j["completed"].get<bool>());
  const Table tr = read_csv((dir.path / "track" / "track.csv").string());
  const std::size_t n = tr.rows() - 1, cols = tr.columns().size();
  EXPECT_NEAR(tr.at(n, cols - 1), 488.0, 0.05) << "landed at home's altitude";
  const auto report = qjtest::run_quadjoule("report " + (dir.path / "track").string());
  EXPECT_EQ(report.exit_code, 0) << report.output;
}

TEST(QgcCli, AMissionThatCutsIntoItsBatteryReserveIsInfeasible) {
  const qjtest::ScratchDir dir("qgc-reserve");
  const std::string mission = dir.file("m.yaml", "bounds: {battery_reserve: 50}\n");
  const std::string params = dir.file("p.yaml", "battery: {capacity: 100}\n");
  const auto r = qjtest::run_quadjoule("plan --mission " + mission + " --params " + params + " --tolerance 1e-4 --out " + (dir.path / "p").string());
  EXPECT_EQ(r.exit_code, 3) << r.output;
  EXPECT_NE(r.output.find("infeasible: battery (bounds.battery_reserve 50 %): it cuts"), std::string::npos) << r.output;
  EXPECT_EQ(qjtest::read_json(dir.path / "p" / "plan.json")["status"], "infeasible");
  EXPECT_FALSE(std::filesystem::exists(dir.path / "p" / "plan_trajectory.json")) << "no plan to fly";
}

TEST(QgcCli, ABadPlanExitsTwoWithNothingWritten) {
  const qjtest::ScratchDir dir("qgc-bad");
  const std::string file = dir.file("bad.plan", plan_with({at(16, Vec3(5, 5, 5), 10)}).dump());
  const auto r = qjtest::run_quadjoule("plan --mission " + file + " --out " + (dir.path / "p").string());
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("quadjoule: error: " + file + ": mission.items[0]: command 16 (NAV_WAYPOINT): frame 10"), std::string::npos) << r.output;
  EXPECT_FALSE(std::filesystem::exists(dir.path / "p"));
  const auto no_origin = qjtest::run_quadjoule("plan --export-qgc " + (dir.path / "x.plan").string() + " --out " + (dir.path / "q").string());
  EXPECT_EQ(no_origin.exit_code, 2) << no_origin.output;
  EXPECT_FALSE(std::filesystem::exists(dir.path / "q"));
}

// The seed corpus of fuzz_qgc_plan (fuzz/corpus/qgc_plan): the valid_* plans read, and what quadjoule
// exports for each reads back as the same route; the crash_* inputs (undefined behaviour before their fix)
// are refused as bad input.
TEST(FuzzRegressions, TheQgcSeedCorpusKeepsTheReadersContract) {
  int valid = 0, crash = 0;
  for (const auto& e : std::filesystem::directory_iterator(std::filesystem::path(QUADJOULE_SOURCE_DIR) / "fuzz" / "corpus" / "qgc_plan")) {
    const std::string name = e.path().filename().string();
    const std::string text = read_text_file(e.path().string());
    if (name.rfind("valid_", 0) == 0) {
      const Mission m = parse_qgc_mission(text, name);
      ASSERT_TRUE(m.origin.has_value()) << name;
      const Mission back = parse_qgc_mission(qgc_plan_text(m, std::vector<double>(static_cast<std::size_t>(m.phases()), 2.0), {}), name);
      EXPECT_EQ(back.waypoints.size(), m.waypoints.size()) << name;
      expect_near(back.goal, m.goal, 1e-6);
      ++valid;
    } else if (name.rfind("crash_", 0) == 0) {
      EXPECT_THROW(parse_qgc_mission(text, name), InputError) << name;
      ++crash;
    }
  }
  EXPECT_GE(valid, 5);
  EXPECT_GE(crash, 1);
}
