// Copyright aerloc authors.
//
// What the fuzz targets whose code under test reads files share: a private temporary file per
// process, written with the input's bytes before each run.
#pragma once

#include <fcntl.h>
#include <unistd.h>

#include <cstdint>
#include <cstdlib>
#include <string>

namespace aerloc_fuzz {

/// $TMPDIR (or /tmp)/aerloc_fuzz_<name>.<pid><suffix>.
inline std::string temp_path(const std::string& name, const std::string& suffix) {
  const char* dir = std::getenv("TMPDIR");
  return std::string(dir != nullptr && *dir ? dir : "/tmp") + "/aerloc_fuzz_" + name + "." +
         std::to_string(getpid()) + suffix;
}

/// Replaces the file's content with `size` bytes; aborts (a harness failure, not a finding) when
/// it cannot.
inline void write_file(const std::string& path, const uint8_t* data, size_t size) {
  const int fd = open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0600);
  if (fd < 0) std::abort();
  size_t off = 0;
  while (off < size) {
    const ssize_t w = write(fd, data + off, size - off);
    if (w <= 0) std::abort();
    off += static_cast<size_t>(w);
  }
  close(fd);
}

}  // namespace aerloc_fuzz
