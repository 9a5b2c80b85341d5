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
  /// Whether map point (x, y) lies on the raster: in bounds(), on the cells' half-open extent
  /// (x ∈ [min_x, max_x), y ∈ (min_y, max_y]); false for NaN.
  bool contains(double x, double y) const {
    return x >= gt_[0] && x < gt_[0] + width_ * gt_[1] && y > gt_[3] - height_ * gt_[1] &&
           y <= gt_[3];
  }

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

/// The classes of a terrain map at fixed points of a camera footprint, for a camera at any pose:
/// the map side of the measurement models, run for every particle at every step.
///
/// A point is given in normalised image coordinates (u, v) ∈ [−0.5, 0.5]² (u to the image's
/// right, v down, as ClassProbabilities); docs/conventions.md puts it at body offset
/// (forward, left) = (−v·F, −u·F) for a footprint of side F. To cost one addition and one load
/// per point, the offsets are precomputed in whole map cells for `yaw_bins` yaws: a pose's yaw
/// is taken to the nearest bin k (yaw k·2π/yaw_bins), its position to the cell containing it,
/// and each rotated offset is rounded to the nearest cell (std::lround). The centre of the
/// sampled cell thus lies within one cell along each axis, plus r·π/yaw_bins (r the point's
/// distance from the footprint's centre), of the exact point: about the resolution of the map's
/// classes. The map must outlive the sampler.
class FootprintSampler {
 public:
  static constexpr int kDefaultYawBins = 360;

  /// `points`: (u, v) pairs. Throws std::invalid_argument for no points, a point outside
  /// [−0.5, 0.5]² or yaw_bins < 1.
  FootprintSampler(const TerrainMap& map, std::vector<std::array<double, 2>> points,
                   int yaw_bins = kDefaultYawBins);

  /// Precomputes the offsets for a footprint of side_m metres (nothing to do when it is the
  /// current one). std::invalid_argument for side_m not > 0 or a footprint wider than 32767
  /// cells.
  void set_footprint(double side_m);
  double footprint_m() const { return footprint_m_; }
  size_t size() const { return points_.size(); }
  int yaw_bins() const { return yaw_bins_; }

  /// The class at every point (size() values written to `out`) for a camera at (x, y, yaw),
  /// C = map.classes() for a point beyond the raster (and for every point of a non-finite
  /// pose). Needs set_footprint(); no allocation.
  void sample(double x, double y, double yaw, uint8_t* out) const;

 private:
  const TerrainMap* map_;
  std::vector<std::array<double, 2>> points_;
  int yaw_bins_;
  double footprint_m_ = 0.0;
  int reach_ = 0;                     // largest |offset| in cells over all points and bins
  std::vector<int32_t> offset_;       // [bin][point]: row offset · W + column offset
  std::vector<int16_t> offset_rc_;    // [bin][point][2]: (row, column) offsets, near the edge
};

}  // namespace aerloc
