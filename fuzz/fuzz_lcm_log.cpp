// Copyright aerloc authors.
//
// libFuzzer target: aerloc::check_lcm_log, the walk over an LCM log's event headers that
// aerloc_node runs before liblcm may read the log (docs/reliability.md §5). The walker must not
// crash on any bytes, and what it accepts liblcm must read whole: as many events as the walker
// counted, ending exactly at the end of the file. When it refuses, the valid prefix it names
// (its `truncate -s` fix) must be such a log too. liblcm 1.3 itself dies on a lying data length,
// so a walker that let one through would crash here.
#include <lcm/eventlog.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "aerloc/lcm_log_check.hpp"
#include "fuzz_util.hpp"

namespace {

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
  static const std::string path = aerloc_fuzz::temp_path("lcm_log", ".lcmlog");
  aerloc_fuzz::write_file(path, data, size);
  const aerloc::LcmLogCheck check = aerloc::check_lcm_log(path);
  if (check.valid_bytes > size || check.problem.empty() != (check.valid_bytes == size && size > 0)) std::abort();
  if (check.ok()) {
    expect_liblcm_reads(path, check);
  } else if (check.events > 0) {
    aerloc_fuzz::write_file(path, data, check.valid_bytes);  // the prefix the problem line says to keep
    const aerloc::LcmLogCheck prefix = aerloc::check_lcm_log(path);
    if (!prefix.ok() || prefix.events != check.events) std::abort();
    expect_liblcm_reads(path, prefix);
  }
  return 0;
}
