// Copyright aerloc authors.
//
// The terrain map of the second reference paper's measurement models (issue 7): the area's map
// raster decoded into terrain classes, plus the objects the map shows (building centroids),
// read from the `.tmap` file of docs/terrain_map_format.md.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "aerloc/grid.hpp"

namespace aerloc {

/// One object of the map (a building footprint), at its centroid in map-frame metres.
struct MapObject {
  double x = 0.0;
  double y = 0.0;
};

/// A loaded terrain map (docs/terrain_map_format.md, version 1): W×H cells of one class each,
/// north-up, and N objects with a bucketed spatial index. Immutable once built, so any number
/// of threads may read it (measurement models share one through a shared_ptr).
class TerrainMap {
 public:
  /// Default side of the spatial index's square buckets, metres: a 115 m footprint at any yaw
  /// touches about 6×6 of them, each holding a handful of New York buildings.
  static constexpr double kDefaultBucketM = 25.0;

  /// Reads and validates `path`: magic, version, header size, 1 ≤ C ≤ 8, W, H > 0, north-up
  /// geotransform with finite values, exact file size, crc32, class values < C, finite object
  /// coordinates. A failure throws std::runtime_error with one line naming the file and the
  /// problem.
  static TerrainMap load(const std::string& path, double bucket_m = kDefaultBucketM);

  /// Builds a map from memory (tests, benchmarks). `cls` is row-major [row][col], size W·H,
  /// values < C; the geotransform must be north-up (gt1 = −gt5 > 0, gt2 = gt4 = 0). Throws
  /// std::invalid_argument otherwise.
  TerrainMap(int width, int height, int classes, const std::array<double, 6>& geotransform,
             std::vector<uint8_t> cls, std::vector<MapObject> objects,
             std::vector<std::string> class_names = {}, std::string object_class = "building",
             std::string crs = "", std::string decoding_sha256 = "",
             double bucket_m = kDefaultBucketM);

  int width() const { return width_; }      ///< W, cells per row (eastward, column index).
  int height() const { return height_; }    ///< H, rows (southward, row index).
  int classes() const { return classes_; }  ///< C.
  double cell_size() const { return gt_[1]; }  ///< metres
  const std::array<double, 6>& geotransform() const { return gt_; }
  /// Class names in index order (C of them; empty strings where the file left a slot blank).
  const std::vector<std::string>& class_names() const { return class_names_; }
  /// Index of the class called `name`, −1 if there is none.
  int class_index(const std::string& name) const;
  const std::string& object_class() const { return object_class_; }
  const std::string& crs() const { return crs_; }
  const std::string& decoding_sha256() const { return decoding_sha256_; }

  /// The raster's extent (its outer cell corners). Measurement models treat a particle whose
  /// position lies outside it as off the map.
  Bounds bounds() const;

  /// The class raster, row-major, W·H values < C.
  const uint8_t* class_data() const { return cls_.data(); }
  /// Class of the cell containing map point (x, y); −1 outside the raster.
  int class_at(double x, double y) const;

  /// The objects, grouped by bucket of the spatial index (not in file order).
  const std::vector<MapObject>& objects() const { return objects_; }

  /// Number of objects inside the square of side `side_m` centred on (x, y) whose axes are
  /// the body axes of a camera at `yaw` (docs/conventions.md): an object at offset d from the
  /// centre is inside when |d·forward| ≤ side/2 and |d·left| ≤ side/2. Visits only the
  /// buckets under the square's axis-aligned bounding box; no allocation.
  int count_objects(double x, double y, double yaw, double side_m) const;

 private:
  TerrainMap() = default;
  void build_index(double bucket_m);

  int width_ = 0, height_ = 0, classes_ = 0;
  std::array<double, 6> gt_{};
  std::vector<uint8_t> cls_;
  std::vector<std::string> class_names_;
  std::string object_class_, crs_, decoding_sha256_;
  // Spatial index: buckets of bucket_m_ over the objects' bounding box, row-major; the objects
  // of bucket b are objects_[bucket_start_[b] .. bucket_start_[b + 1]).
  std::vector<MapObject> objects_;
  std::vector<uint32_t> bucket_start_;
  double bucket_m_ = kDefaultBucketM;
  double index_x0_ = 0.0, index_y0_ = 0.0;  // lower-left corner of bucket (0, 0)
  int buckets_x_ = 0, buckets_y_ = 0;
};

}  // namespace aerloc
