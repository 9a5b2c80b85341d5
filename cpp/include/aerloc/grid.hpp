// Copyright aerloc authors.
//
// The descriptor grid D: W x H x Θ map descriptors precomputed at regular positions and
// orientations (paper 1, §V.A), read from the binary format of docs/grid_format.md.
#pragma once

#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace aerloc {

/// Axis-aligned rectangle in map-frame metres.
struct Bounds {
  double min_x = 0.0;
  double min_y = 0.0;
  double max_x = 0.0;
  double max_y = 0.0;
};

/// A disc of the map frame: centre and radius in metres (a prior's reachable region).
struct Disc {
  double x = 0.0;
  double y = 0.0;
  double radius_m = 0.0;
  bool contains(double px, double py) const { return std::hypot(px - x, py - y) <= radius_m; }
};

/// How descriptor components are stored (the `dtype` header field of docs/grid_format.md).
enum class GridDtype : uint32_t {
  kFloat32 = 1,
  kFloat16 = 2,  ///< IEEE binary16
  kInt8 = 3,     ///< q in [−127, 127], value = q · quant_scale
  kInt4 = 4,     ///< two components a byte (low nibble first), q in [−7, 7], value = q · quant_scale
};

/// "float32", "float16", "int8" or "int4" (the names python -m train.grid --dtype takes).
const char* grid_dtype_name(GridDtype dtype);

/// The quant_scale a writer uses for `dtype` (docs/grid_format.md), 0 for the float dtypes.
/// int8: radius / 127, so that ±127 steps span the sphere. int4: 0.3 · radius / √D, 0.3 of a
/// component's spread on the sphere (radius / √D), the step that gave the smallest error on
/// real descriptors (docs/grid_accuracy.md): ±7 steps reach 2.1 spreads, and the few components
/// beyond are clamped.
double nominal_quant_scale(GridDtype dtype, double radius, int dim);

/// A loaded descriptor grid (docs/grid_format.md, version 1).
///
/// Node (i, j) sits at x = x0 + i·Δ, y = y0 − j·Δ (north-up); orientation bin k holds the
/// descriptor of the map crop seen at yaw k·2π/Θ (docs/conventions.md). Descriptors are laid
/// out [j][i][k][d] exactly as in the file, so each (node, bin)'s D components are contiguous.
///
/// A loaded grid reads its descriptors in place from a read-only private memory mapping of the
/// file, in every dtype (int8 and float16 are decoded in the interpolation): nothing of size
/// W·H is allocated at load, and the integrity check streams the data through a fixed 1 MiB
/// buffer, so only the pages the particles touch are ever brought into the process's memory
/// (docs/results/scale.md). Copies share the mapping; the grid is immutable, so any number of
/// threads may read it.
class DescriptorGrid {
 public:
  /// Memory-maps and validates `path`. The header and the file size are checked before
  /// anything is mapped; every check of docs/grid_format.md is enforced (magic, version,
  /// header size, dims > 0, dtype, north-up geotransform, quant_scale within a factor 2 of
  /// nominal_quant_scale for int8 and int4, an even D for int4, exact file size, crc32, finite float values); a failure throws std::runtime_error
  /// with one line naming the file and the problem.
  ///
  /// The crc32 and the non-finite check read the data once with pread() at zlib's crc32 speed
  /// (the one part of load() whose time grows with the area: docs/results/scale.md), not
  /// through the mapping, so they leave nothing resident. No file descriptor stays open: the
  /// mapping alone keeps the file's data alive.
  ///
  /// The file must not be truncated or rewritten in place while the grid is alive (a mapped
  /// page that disappears raises SIGBUS); write_grid_file and python -m train.grid replace
  /// a file by renaming a new one over it, which leaves a loaded grid reading the old data
  /// until it is destroyed (the old file's blocks are freed then), and the next load() sees
  /// the new file.
  static DescriptorGrid load(const std::string& path);

  /// Builds a float32 grid from memory (tests, tools). `data` is [j][i][k][d], size W·H·Θ·D.
  DescriptorGrid(int width, int height, int orientations, int dim,
                 const std::array<double, 6>& geotransform, std::vector<float> data,
                 double footprint_m = 0.0, double radius = 32.0, int input_px = 0,
                 std::string crs = "", std::string model_sha256 = "");

  int width() const { return width_; }               ///< W, nodes per row (eastward, i).
  int height() const { return height_; }             ///< H, rows (southward, j).
  int orientations() const { return orientations_; } ///< Θ.
  int dim() const { return dim_; }                   ///< D.
  double spacing() const { return spacing_; }        ///< Δ in metres.
  double footprint_m() const { return footprint_m_; }
  double radius() const { return radius_; }
  int input_px() const { return input_px_; }
  const std::string& crs() const { return crs_; }
  const std::string& model_sha256() const { return model_sha256_; }
  const std::array<double, 6>& geotransform() const { return gt_; }
  /// The dtype of the file the grid was loaded from (float32 for a grid built in memory).
  GridDtype file_dtype() const { return file_dtype_; }
  /// int8 and int4 grids: the value of one step; 0 otherwise.
  double quant_scale() const { return quant_scale_; }
  /// Bytes of descriptor data the grid holds (mapped or in memory): W·H·Θ·D times 4, 2, 1 or ½.
  size_t data_bytes() const;
  /// The node rectangle: interpolation is defined inside it (inclusive).
  Bounds bounds() const;

  /// Map-frame position of node (i, j).
  double node_x(int i) const { return gt_[0] + i * spacing_; }
  double node_y(int j) const { return gt_[3] - j * spacing_; }

  /// The stored descriptor at node (i, j), bin k, as dim() floats written to `out` (float16
  /// converted, int8 and int4 dequantised). Indices are not checked.
  void descriptor(int i, int j, int k, float* out) const;

  /// Squared Euclidean distances from `query` (dim() floats) to `count` consecutive stored
  /// descriptors, entry e = (j·W + i)·Θ + k onwards (the file's order), written to `out`: the
  /// retrieval's exhaustive scan, with the decoding of each dtype fused into the distance so that
  /// nothing is converted or copied per entry. Indices are not checked.
  void squared_distances(const float* query, size_t first, size_t count, float* out) const;

  /// Trilinear interpolation among the 8 neighbours of (x, y, yaw) — 2 columns × 2 rows ×
  /// 2 orientation bins (paper 1, §V.A). Yaw wraps: bin Θ−1 interpolates into bin 0.
  /// Writes dim() floats to `out`; returns false (out untouched) when (x, y) lies outside
  /// the node rectangle. No allocation: called for every particle at every step.
  bool interpolate(double x, double y, double yaw, float* out) const;

 private:
  DescriptorGrid() = default;
  size_t offset(int i, int j, int k) const {
    return ((static_cast<size_t>(j) * width_ + i) * orientations_ + k) * dim_;
  }

  int width_ = 0, height_ = 0, orientations_ = 0, dim_ = 0;
  std::array<double, 6> gt_{};
  double spacing_ = 0.0;
  double footprint_m_ = 0.0;
  double radius_ = 32.0;
  int input_px_ = 0;
  std::string crs_;
  std::string model_sha256_;
  GridDtype file_dtype_ = GridDtype::kFloat32;
  double quant_scale_ = 0.0;
  // Exactly one of these is set: float32 components, IEEE half ones, int8 ones or pairs of int4
  // ones (both times quant_scale_).
  const float* f32_ = nullptr;
  const uint16_t* f16_ = nullptr;
  const int8_t* i8_ = nullptr;
  const uint8_t* i4_ = nullptr;
  std::shared_ptr<const void> storage_;  // owns what f32_ / f16_ / i8_ / i4_ point into
};

/// IEEE 754 binary16 <-> binary32 (round to nearest even), exposed for tests and tools.
float half_to_float(uint16_t h);
uint16_t float_to_half(float f);

/// The header fields of a grid file that do not follow from its data (docs/grid_format.md).
struct GridFileInfo {
  int width = 0;         ///< W
  int height = 0;        ///< H
  int orientations = 0;  ///< Θ
  int dim = 0;           ///< D
  std::array<double, 6> geotransform{};  ///< north-up: gt1 = −gt5 > 0, gt2 = gt4 = 0
  double footprint_m = 0.0;
  double radius = 32.0;  ///< > 0 for int8 and int4 (nominal_quant_scale)
  int input_px = 0;
  std::string crs;
  std::string model_sha256;
};

/// The metadata of `grid` as a GridFileInfo (to write it, or a grid laid out like it).
GridFileInfo grid_file_info(const DescriptorGrid& grid);

/// Writes a version-1 grid file (docs/grid_format.md) one node row at a time, so that a grid of
/// any area is written in O(row) memory. int8 and int4 use nominal_quant_scale, q = round(v /
/// quant_scale) clamped to ±127 or ±7. Atomic: the rows go to a temporary file in the same directory,
/// renamed over `path` by commit() once all H rows are written, so a reader never sees a
/// partial file; a writer destroyed before commit() removes its temporary file.
class GridFileWriter {
 public:
  /// Throws std::invalid_argument for dimensions ≤ 0, a geotransform that is not north-up, an
  /// int8 or int4 file whose radius is not > 0 or an int4 file of odd D; std::runtime_error
  /// naming the file on I/O failure.
  GridFileWriter(std::string path, GridFileInfo info, GridDtype dtype);
  ~GridFileWriter();
  GridFileWriter(const GridFileWriter&) = delete;
  GridFileWriter& operator=(const GridFileWriter&) = delete;

  /// Appends the next row j (the rows written so far): W·Θ·D floats laid out [i][k][d].
  /// Throws std::invalid_argument for a non-finite value or a row past H.
  void write_row(const float* values);
  /// Fills in the crc32, flushes to disk and renames the file over `path`. Throws
  /// std::logic_error unless exactly H rows were written.
  void commit();

 private:
  std::string path_, tmp_;
  GridFileInfo info_;
  GridDtype dtype_;
  int fd_ = -1;
  int rows_ = 0;
  uint32_t crc_ = 0;
  std::vector<unsigned char> encoded_;  // one row in the file's dtype
};

/// Writes `grid` with a GridFileWriter (atomic, as above). Throws std::invalid_argument as the
/// writer does, or for non-finite values, std::runtime_error naming the file on
/// I/O failure.
void write_grid_file(const std::string& path, const DescriptorGrid& grid,
                     GridDtype dtype = GridDtype::kFloat32);

}  // namespace aerloc
