// Copyright aerloc authors.
//
// Validation of an LCM log file (lcm-logger's event log format) before liblcm reads it.
//
// liblcm 1.3's lcm_eventlog_read_next_event trusts each event header: a data length larger than
// what is left in the file, or negative, makes it allocate from the lie and read into the
// result, and the reader (aerloc_node, lcm-logplayer, Python's lcm.EventLog) dies with SIGSEGV.
// This walker reads every event header itself and checks it against the file size, so the node
// hands liblcm only logs whose every event is whole (docs/reliability.md §5). It has no LCM
// dependency: the format is four header fields and two byte strings.
#pragma once

#include <cstdint>
#include <string>

namespace aerloc {

/// Big-endian sync word at the start of every event.
inline constexpr uint32_t kLcmLogSyncWord = 0xEDA1DA01u;
/// Bytes of an event header: sync word, event number, timestamp, channel length, data length.
inline constexpr int kLcmLogEventHeaderBytes = 4 + 8 + 8 + 4 + 4;

/// What an event may declare (defaults: what current liblcm's own sanity check allows).
struct LcmLogLimits {
  int32_t max_channel_length = 999;  ///< liblcm ≥ 1.4 refuses channel lengths ≥ 1000
};

/// The outcome of a walk over a log.
struct LcmLogCheck {
  int64_t events = 0;       ///< whole, valid events before the first problem (all, when none)
  uint64_t valid_bytes = 0;  ///< bytes those events take: the longest valid prefix of the file
  std::string problem;      ///< empty: every byte of the file belongs to a valid event
  bool ok() const { return problem.empty(); }
};

/// Walks every event of the LCM log at `path`. An event is valid when it starts with the sync
/// word, its event number and timestamp are ≥ 0, its channel length is in
/// [1, limits.max_channel_length] and its channel holds no NUL byte, and its data length is ≥ 0
/// and fits in what is left of the file. The walk stops at the first event that is not, or at
/// trailing bytes too short for a header; `problem` then names the file, the event's index and
/// byte offset and the lie, in one line, and says how to keep the valid prefix. An empty file,
/// a missing or unreadable path and a directory are problems too.
LcmLogCheck check_lcm_log(const std::string& path, const LcmLogLimits& limits = {});

}  // namespace aerloc
