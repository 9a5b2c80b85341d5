// Copyright aerloc authors.
//
// Map frame (the grid's projected CRS, e.g. EPSG:32618) -> WGS84 latitude / longitude.
#pragma once

#include <string>

struct pj_ctx;
struct PJconsts;

namespace aerloc {

/// WGS84 geographic coordinates in degrees.
struct LatLon {
  double latitude = 0.0;
  double longitude = 0.0;
};

/// Converts map-frame x/y (easting/northing in metres of `crs`) to WGS84 latitude/longitude
/// with PROJ. The transformation is normalised for visualisation so that PROJ's output axis
/// order is always (longitude, latitude), whatever EPSG:4326's authority order says.
/// Not thread-safe (one PROJ context per object): give each thread its own.
class Georeference {
 public:
  /// `crs`: anything PROJ accepts ("EPSG:32618", a PROJ string, WKT). Throws
  /// std::runtime_error naming the CRS when PROJ does not know it.
  explicit Georeference(const std::string& crs);
  ~Georeference();
  Georeference(const Georeference&) = delete;
  Georeference& operator=(const Georeference&) = delete;
  Georeference(Georeference&& other) noexcept;
  Georeference& operator=(Georeference&& other) noexcept;

  /// Map frame -> WGS84. Returns NaNs if PROJ cannot transform the point.
  LatLon to_latlon(double x, double y) const;
  /// WGS84 -> map frame (used by tests and tools).
  void from_latlon(const LatLon& ll, double* x, double* y) const;

  const std::string& crs() const { return crs_; }

  /// Empty when the CRS is projected with both horizontal axes in metres (what a descriptor
  /// grid's spacing and the particles assume), else why not, in words: a geographic CRS
  /// (degrees), a projected one in feet, ...
  std::string metric_problem() const;

 private:
  std::string crs_;
  pj_ctx* ctx_ = nullptr;
  PJconsts* pj_ = nullptr;
};

}  // namespace aerloc
