// Copyright aerloc authors.
//
// A positioned read that retries short reads (an implementation detail of the file readers in
// cpp/src: the grid and the LCM log walker).
#pragma once

#include <unistd.h>

#include <cerrno>
#include <cstddef>
#include <cstdint>

namespace aerloc::detail {

/// Reads exactly n bytes at `offset` into `out`, retrying short and interrupted reads; false on
/// a read error or the end of the file.
inline bool read_exactly(int fd, uint64_t offset, unsigned char* out, size_t n) {
  while (n > 0) {
    const ssize_t r = ::pread(fd, out, n, static_cast<off_t>(offset));
    if (r < 0 && errno == EINTR) continue;
    if (r <= 0) return false;
    out += r;
    n -= static_cast<size_t>(r);
    offset += static_cast<uint64_t>(r);
  }
  return true;
}

}  // namespace aerloc::detail
