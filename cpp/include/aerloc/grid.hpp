// Copyright aerloc authors.
//
// The descriptor grid D: W x H x Θ map descriptors precomputed at regular positions and
// orientations (paper 1, §V.A), read from the binary format of docs/grid_format.md.
#pragma once

#include <array>
#include <cstdint>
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

/// A loaded descriptor grid (docs/grid_format.md, version 1).
///
/// Node (i, j) sits at x = x0 + i·Δ, y = y0 − j·Δ (north-up); orientation bin k holds the
/// descriptor of the map crop seen at yaw k·2π/Θ (docs/conventions.md). Descriptors are kept
/// as float32, laid out [j][i][k][d] exactly as in the file, so each node's Θ·D floats and
/// each (node, bin)'s D floats are contiguous.
class DescriptorGrid {
 public:
  /// Loads and validates `path`. Every check of docs/grid_format.md is enforced (magic,
  /// version, header size, dims > 0, dtype, north-up geotransform, exact file size, crc32);
  /// a failure throws std::runtime_error with one line naming the file and the problem.
  /// float16 data is converted to float32 here, once.
  static DescriptorGrid load(const std::string& path);

  /// Builds a grid from memory (tests, tools). `data` is [j][i][k][d], size W·H·Θ·D.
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
  /// The node rectangle: interpolation is defined inside it (inclusive).
  Bounds bounds() const;

  /// Map-frame position of node (i, j).
  double node_x(int i) const { return gt_[0] + i * spacing_; }
  double node_y(int j) const { return gt_[3] - j * spacing_; }

  /// The stored descriptor at node (i, j), bin k (D contiguous floats).
  const float* at(int i, int j, int k) const {
    return data_.data() + ((static_cast<size_t>(j) * width_ + i) * orientations_ + k) * dim_;
  }

  /// Trilinear interpolation among the 8 neighbours of (x, y, yaw) — 2 columns × 2 rows ×
  /// 2 orientation bins (paper 1, §V.A). Yaw wraps: bin Θ−1 interpolates into bin 0.
  /// Writes dim() floats to `out`; returns false (out untouched) when (x, y) lies outside
  /// the node rectangle. No allocation: called for every particle at every step.
  bool interpolate(double x, double y, double yaw, float* out) const;

  const std::vector<float>& data() const { return data_; }

 private:
  DescriptorGrid() = default;
  void finish();

  int width_ = 0, height_ = 0, orientations_ = 0, dim_ = 0;
  std::array<double, 6> gt_{};
  double spacing_ = 0.0;
  double footprint_m_ = 0.0;
  double radius_ = 32.0;
  int input_px_ = 0;
  std::string crs_;
  std::string model_sha256_;
  std::vector<float> data_;
};

/// IEEE 754 binary16 <-> binary32 (round to nearest even), exposed for tests and tools.
float half_to_float(uint16_t h);
uint16_t float_to_half(float f);

/// Writes a version-1 grid file (docs/grid_format.md); dtype 1 = float32, 2 = float16.
/// Used by tests and tools; throws std::runtime_error on I/O failure.
void write_grid_file(const std::string& path, const DescriptorGrid& grid, uint32_t dtype = 1);

}  // namespace aerloc
