// Copyright aerloc authors.
//
// libFuzzer target: aerloc::DescriptorGrid::load on arbitrary bytes (docs/reliability.md).
// load() memory-maps a file, so the input is written to a private temporary file and loaded
// through the one real code path. Each input is tried twice: as it is, and with the header's
// crc32 recomputed over the data, so that mutations reach the checks after the checksum
// (dimensions × size, dtype conversion, non-finite values, interpolation).
#include <zlib.h>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <stdexcept>
#include <string>
#include <vector>

#include "aerloc/grid.hpp"
#include "fuzz_util.hpp"

namespace {

void exercise(const std::string& path) {
  try {
    const aerloc::DescriptorGrid g = aerloc::DescriptorGrid::load(path);
    // A loaded grid must be usable: bounds finite, interpolation inside and outside safe.
    const aerloc::Bounds b = g.bounds();
    std::vector<float> out(static_cast<size_t>(g.dim()));
    const double xs[] = {b.min_x, b.max_x, 0.5 * (b.min_x + b.max_x), b.max_x + 1.0, NAN};
    const double ys[] = {b.min_y, b.max_y, 0.5 * (b.min_y + b.max_y), b.min_y - 1.0, INFINITY};
    const double yaws[] = {0.0, -3.14159, 3.14159, 1e300, NAN};
    for (double x : xs)
      for (double y : ys)
        for (double yaw : yaws)
          if (g.interpolate(x, y, yaw, out.data()))
            for (float v : out)
              if (!std::isfinite(v) && std::isfinite(b.max_x - b.min_x)) std::abort();
  } catch (const std::runtime_error&) {
    // rejected with a one-line error: the expected outcome for almost every input
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const std::string path = aerloc_fuzz::temp_path("grid", ".bin");
  aerloc_fuzz::write_file(path, data, size);
  exercise(path);
  if (size > 512) {
    std::vector<uint8_t> fixed(data, data + size);
    const uint32_t crc = static_cast<uint32_t>(
        crc32(crc32(0L, Z_NULL, 0), fixed.data() + 512, static_cast<uInt>(size - 512)));
    std::memcpy(fixed.data() + 36, &crc, 4);
    aerloc_fuzz::write_file(path, fixed.data(), fixed.size());
    exercise(path);
  }
  return 0;
}
