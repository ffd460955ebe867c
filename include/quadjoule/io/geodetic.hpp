#pragma once
// Geodetic coordinates (WGS84 latitude, longitude, height) and the mission's local frame: east-north-up
// with its origin at the home position, the x axis east, y north, z up (docs/qgc.md#coordinates). The
// conversion is GeographicLib's LocalCartesian (geocentric WGS84, then rotated into the tangent plane at
// the origin); no formula is written here. Heights are taken as WGS84 ellipsoidal heights: a file's AMSL
// altitudes differ from them by the geoid separation, which is constant to a few millimetres over a
// mission's 10 km and so cancels against the home's.

#include <string>
#include <vector>

#include "quadjoule/io/output.hpp"
#include "quadjoule/model/plant.hpp"

namespace quadjoule {

/// A WGS84 position.
struct GeoPoint {
  double lat_deg = 0.0;  ///< latitude, north positive [deg], in [-90, 90]
  double lon_deg = 0.0;  ///< longitude, east positive [deg], in [-180, 180]
  double alt_m = 0.0;    ///< height [m]
};

/// The local east-north-up frame at `origin`.
class GeoFrame {
 public:
  explicit GeoFrame(const GeoPoint& origin);
  [[nodiscard]] const GeoPoint& origin() const { return origin_; }
  /// East, north, up of `p` from the origin [m].
  [[nodiscard]] Vec3 to_local(const GeoPoint& p) const;
  /// The WGS84 position of the local point `x` [m].
  [[nodiscard]] GeoPoint to_geodetic(const Vec3& x) const;

 private:
  GeoPoint origin_;
};

/// Throws InputError "`where`: ..." unless `p` is a finite latitude in [-90, 90], longitude in [-180, 180]
/// and height in [-1000, 100000] m.
void check_geo_point(const GeoPoint& p, const std::string& where);

/// `table` with the columns lat_deg, lon_deg and alt_m appended: the WGS84 position of each row's local
/// position, read from the columns `x`, `y` and `z` (x_m, y_m, z_m in plan.csv and track.csv).
Table with_geodetic_columns(const Table& table, const GeoPoint& origin, const std::string& x = "x_m",
                            const std::string& y = "y_m", const std::string& z = "z_m");

}  // namespace quadjoule
