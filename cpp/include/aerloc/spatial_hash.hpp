// Copyright aerloc authors.
//
// Spatial hashing of (x, y, yaw) states into cells, the binning that KLD sampling (Fox 2003,
// kld_sampling.hpp) counts and that cluster-based estimation (cluster_estimation.hpp, after
// Beluga's) groups into hypotheses.
#pragma once

#include <cmath>
#include <cstdint>

#include "aerloc/particles.hpp"

namespace aerloc {

/// Cell size of the (x, y, yaw) hash.
struct CellResolution {
  double xy_m = 20.0;                              ///< side of a cell in x and y, metres
  double yaw_rad = 10.0 * 3.14159265358979323846 / 180.0;  ///< width of a yaw cell
};

/// The integer cell of one state: i = ⌊x / xy_m⌋, j = ⌊y / xy_m⌋, k = ⌊(yaw + π) / yaw_rad⌋ of
/// the wrapped yaw, in [0, yaw_cells()). `valid` is false for a non-finite state or one whose
/// cell index does not fit (|x / xy_m| ≥ 2^23, e.g. an absurd pose): it belongs to no cell.
struct Cell {
  int32_t i = 0, j = 0, k = 0;
  bool valid = false;
};

/// Number of yaw cells around the circle (the last may be narrower than yaw_rad).
inline int32_t yaw_cells(const CellResolution& r) {
  return static_cast<int32_t>(std::ceil(2.0 * 3.14159265358979323846 / r.yaw_rad - 1e-9));
}

inline Cell cell_of(double x, double y, double yaw, const CellResolution& r) {
  constexpr double kPi = 3.14159265358979323846;
  constexpr double kLimit = 8388608.0;  // 2^23: 24 bits per position index in pack_cell()
  const double fi = std::floor(x / r.xy_m), fj = std::floor(y / r.xy_m);
  Cell c;
  if (!(std::abs(fi) < kLimit && std::abs(fj) < kLimit && std::isfinite(yaw))) return c;
  const int32_t cells = yaw_cells(r);
  c.k = static_cast<int32_t>(std::floor((wrap_angle(yaw) + kPi) / r.yaw_rad));
  if (c.k >= cells) c.k -= cells;  // yaw = π
  c.i = static_cast<int32_t>(fi);
  c.j = static_cast<int32_t>(fj);
  c.valid = true;
  return c;
}

/// One 64-bit key per cell: 24 bits for i, 24 for j, 16 for k (two's complement, masked), so
/// distinct valid cells have distinct keys.
inline uint64_t pack_cell(int32_t i, int32_t j, int32_t k) {
  return (static_cast<uint64_t>(static_cast<uint32_t>(i) & 0xFFFFFFu) << 40) |
         (static_cast<uint64_t>(static_cast<uint32_t>(j) & 0xFFFFFFu) << 16) |
         (static_cast<uint64_t>(static_cast<uint32_t>(k) & 0xFFFFu));
}

}  // namespace aerloc
