// Copyright aerloc authors.
//
// libFuzzer target: aerloc::check_lcm_log, the walk over an LCM log's event headers that
// aerloc_node runs before liblcm may read the log (docs/reliability.md §5). The walker must not
// crash on any bytes, and what it accepts liblcm must read whole: as many events as the walker
// counted, ending exactly at the end of the file. When it refuses, the valid prefix it names
// (its `truncate -s` fix) must be such a log too. liblcm 1.3 itself dies on a lying data length,
// so a walker that let one through would crash here.
#include <fcntl.h>
#include <lcm/eventlog.h>
#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "aerloc/lcm_log_check.hpp"

namespace {

std::string temp_path() {
  const char* dir = std::getenv("TMPDIR");
  return std::string(dir != nullptr && *dir ? dir : "/tmp") + "/aerloc_fuzz_lcm_log." + std::to_string(getpid()) +
         ".lcmlog";
}

void write_file(const std::string& path, const uint8_t* data, size_t size) {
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

// liblcm reads the accepted log: the walker's count of events, then nothing, at the file's end.
void expect_liblcm_reads(const std::string& path, const aerloc::LcmLogCheck& check) {
  lcm_eventlog_t* log = lcm_eventlog_create(path.c_str(), "r");
  if (log == nullptr) std::abort();
  int64_t events = 0;
  while (lcm_eventlog_event_t* e = lcm_eventlog_read_next_event(log)) {
    lcm_eventlog_free_event(e);
    ++events;
  }
  const long end = std::ftell(log->f);
  lcm_eventlog_destroy(log);
  if (events != check.events || end != static_cast<long>(check.valid_bytes)) std::abort();
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const std::string path = temp_path();
  write_file(path, data, size);
  const aerloc::LcmLogCheck check = aerloc::check_lcm_log(path);
  if (check.valid_bytes > size || check.problem.empty() != (check.valid_bytes == size && size > 0)) std::abort();
  if (check.ok()) {
    expect_liblcm_reads(path, check);
  } else if (check.events > 0) {
    write_file(path, data, check.valid_bytes);  // the prefix the problem line says to keep
    const aerloc::LcmLogCheck prefix = aerloc::check_lcm_log(path);
    if (!prefix.ok() || prefix.events != check.events) std::abort();
    expect_liblcm_reads(path, prefix);
  }
  return 0;
}
