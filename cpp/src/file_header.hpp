// Copyright aerloc authors.
//
// Fields of the little-endian binary headers of aerloc's files (docs/grid_format.md,
// docs/terrain_map_format.md), for their readers and writers in this library. Private to cpp/src.
#pragma once

#include <zlib.h>

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <string>

namespace aerloc::file_header {

// memcpy: header fields are not aligned; the host is little-endian like the files (x86-64,
// aarch64).
template <class T>
T read(const unsigned char* p) {
  T v;
  std::memcpy(&v, p, sizeof v);
  return v;
}
template <class T>
void write(unsigned char* p, T v) {
  std::memcpy(p, &v, sizeof v);
}

/// A NUL-padded fixed-size text field.
inline std::string fixed_string(const unsigned char* p, size_t n) {
  size_t len = 0;
  while (len < n && p[len] != 0) ++len;
  return std::string(reinterpret_cast<const char*>(p), len);
}

/// zlib crc32 of n bytes (zlib takes uInt lengths: large buffers go in chunks).
inline uint32_t crc32_of(const unsigned char* p, size_t n) {
  uLong c = crc32(0L, Z_NULL, 0);
  for (size_t off = 0; off < n;) {
    const size_t chunk = std::min<size_t>(n - off, size_t{1} << 30);
    c = crc32(c, p + off, static_cast<uInt>(chunk));
    off += chunk;
  }
  return static_cast<uint32_t>(c);
}

}  // namespace aerloc::file_header
