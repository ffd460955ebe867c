// The local east-north-up frame of a mission, through GeographicLib's LocalCartesian (WGS84).
#include "quadjoule/io/geodetic.hpp"

#include <GeographicLib/LocalCartesian.hpp>
#include <fmt/format.h>

#include <algorithm>
#include <cmath>

#include "quadjoule/io/error.hpp"

namespace quadjoule {

GeoFrame::GeoFrame(const GeoPoint& origin) : origin_(origin) {}

// A LocalCartesian is a handful of trigonometric values; it is made per call so that this header needs no
// GeographicLib header (an installed consumer of quadjoule then needs none either).
Vec3 GeoFrame::to_local(const GeoPoint& p) const {
  const GeographicLib::LocalCartesian frame(origin_.lat_deg, origin_.lon_deg, origin_.alt_m);
  Vec3 x;
  frame.Forward(p.lat_deg, p.lon_deg, p.alt_m, x(0), x(1), x(2));
  return x;
}

GeoPoint GeoFrame::to_geodetic(const Vec3& x) const {
  const GeographicLib::LocalCartesian frame(origin_.lat_deg, origin_.lon_deg, origin_.alt_m);
  GeoPoint p;
  frame.Reverse(x(0), x(1), x(2), p.lat_deg, p.lon_deg, p.alt_m);
  return p;
}

void check_geo_point(const GeoPoint& p, const std::string& where) {
  if (!std::isfinite(p.lat_deg) || std::abs(p.lat_deg) > 90.0)
    throw InputError(fmt::format("{}: latitude {} deg is not in [-90, 90]", where, p.lat_deg));
  if (!std::isfinite(p.lon_deg) || std::abs(p.lon_deg) > 180.0)
    throw InputError(fmt::format("{}: longitude {} deg is not in [-180, 180]", where, p.lon_deg));
  if (!std::isfinite(p.alt_m) || p.alt_m < -1000.0 || p.alt_m > 100000.0)
    throw InputError(fmt::format("{}: altitude {} m is not in [-1000, 100000]", where, p.alt_m));
}

Table with_geodetic_columns(const Table& table, const GeoPoint& origin, const std::string& x, const std::string& y,
                            const std::string& z) {
  const std::vector<std::string>& columns = table.columns();
  const auto index = [&](const std::string& name) {
    const auto it = std::find(columns.begin(), columns.end(), name);
    if (it == columns.end()) throw std::logic_error("with_geodetic_columns: no column " + name);
    return static_cast<std::size_t>(it - columns.begin());
  };
  const std::size_t ix = index(x), iy = index(y), iz = index(z);
  std::vector<std::string> names = columns;
  names.insert(names.end(), {"lat_deg", "lon_deg", "alt_m"});
  Table out(names);
  const GeographicLib::LocalCartesian frame(origin.lat_deg, origin.lon_deg, origin.alt_m);
  std::vector<double> row(names.size());
  for (std::size_t r = 0; r < table.rows(); ++r) {
    for (std::size_t c = 0; c < columns.size(); ++c) row[c] = table.at(r, c);
    const std::size_t n = columns.size();
    frame.Reverse(table.at(r, ix), table.at(r, iy), table.at(r, iz), row[n], row[n + 1], row[n + 2]);
    out.add_row(row);
  }
  return out;
}

}  // namespace quadjoule
