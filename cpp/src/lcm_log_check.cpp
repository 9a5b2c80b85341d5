// Copyright aerloc authors.
#include "aerloc/lcm_log_check.hpp"

#include "read_exactly.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

namespace aerloc {
namespace {

uint32_t be32(const unsigned char* b) {
  return static_cast<uint32_t>(b[0]) << 24 | static_cast<uint32_t>(b[1]) << 16 |
         static_cast<uint32_t>(b[2]) << 8 | b[3];
}

uint64_t be64(const unsigned char* b) { return static_cast<uint64_t>(be32(b)) << 32 | be32(b + 4); }

}  // namespace

LcmLogCheck check_lcm_log(const std::string& path, const LcmLogLimits& limits) {
  LcmLogCheck r;
  // O_NONBLOCK: opening a FIFO must not wait for a writer before it is refused below.
  const int fd = open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NONBLOCK);
  if (fd < 0) {
    r.problem = "cannot read LCM log '" + path + "': " + std::strerror(errno);
    return r;
  }
  struct stat st {};
  if (fstat(fd, &st) != 0) r.problem = "cannot read LCM log '" + path + "': " + std::strerror(errno);
  else if (S_ISDIR(st.st_mode)) r.problem = "cannot read LCM log '" + path + "': " + std::strerror(EISDIR);
  else if (!S_ISREG(st.st_mode))
    r.problem = "LCM log '" + path + "' is not a regular file (a FIFO, device or socket)";
  if (!r.ok()) {
    close(fd);
    return r;
  }
  const uint64_t size = static_cast<uint64_t>(st.st_size);
  if (size == 0) {
    close(fd);
    r.problem = "LCM log '" + path + "' is empty (no events)";
    return r;
  }
  // The first lie of the event at `offset`, in words: the problem line is built around it. A
  // file that does not even start with a sync word is not a log at all.
  auto stop = [&](uint64_t offset, const std::string& lie) {
    if (offset == 0 && lie.rfind("no event sync word", 0) == 0) {
      r.problem = "'" + path + "' is not an LCM log (" + lie + " at the start)";
      return;
    }
    const std::string n = std::to_string(r.events);
    r.problem = "LCM log '" + path + "': event " + n + " at byte " + std::to_string(offset) + ": " + lie;
    if (r.events > 0)
      r.problem += "; the " + n + " events before it are whole (truncate -s " + std::to_string(r.valid_bytes) +
                   " keeps them)";
  };
  unsigned char h[kLcmLogEventHeaderBytes];
  std::vector<unsigned char> channel;
  uint64_t offset = 0;
  while (offset < size) {
    const uint64_t left = size - offset;
    const size_t available = static_cast<size_t>(std::min<uint64_t>(left, kLcmLogEventHeaderBytes));
    if (!detail::read_exactly(fd, offset, h, available)) {
      stop(offset, std::string("read error (") + std::strerror(errno) + ")");
      break;
    }
    const uint32_t sync = available >= 4 ? be32(h) : kLcmLogSyncWord;
    if (sync != kLcmLogSyncWord) {
      char word[16];
      std::snprintf(word, sizeof word, "0x%08X", sync);
      stop(offset, std::string("no event sync word (") + word + ")");
      break;
    }
    if (available < static_cast<size_t>(kLcmLogEventHeaderBytes)) {
      stop(offset, "only " + std::to_string(left) + " bytes left, an event header takes " +
                       std::to_string(kLcmLogEventHeaderBytes));
      break;
    }
    const auto number = static_cast<int64_t>(be64(h + 4));
    const auto timestamp = static_cast<int64_t>(be64(h + 12));
    const auto channel_length = static_cast<int32_t>(be32(h + 20));
    const auto data_length = static_cast<int32_t>(be32(h + 24));
    if (number < 0) {
      stop(offset, "negative event number " + std::to_string(number));
      break;
    }
    if (timestamp < 0) {
      stop(offset, "negative timestamp " + std::to_string(timestamp));
      break;
    }
    if (channel_length < 1 || channel_length > limits.max_channel_length) {
      stop(offset, "channel length " + std::to_string(channel_length) + " outside [1, " +
                            std::to_string(limits.max_channel_length) + "]");
      break;
    }
    if (data_length < 0) {
      stop(offset, "negative data length " + std::to_string(data_length));
      break;
    }
    const uint64_t body = static_cast<uint64_t>(channel_length) + static_cast<uint64_t>(data_length);
    if (body > left - kLcmLogEventHeaderBytes) {
      stop(offset, "channel length " + std::to_string(channel_length) + " + data length " +
                            std::to_string(data_length) + " run past the end of the file (" +
                            std::to_string(left - kLcmLogEventHeaderBytes) + " bytes left)");
      break;
    }
    channel.resize(static_cast<size_t>(channel_length));
    if (!detail::read_exactly(fd, offset + kLcmLogEventHeaderBytes, channel.data(), channel.size())) {
      stop(offset, std::string("read error (") + std::strerror(errno) + ")");
      break;
    }
    // liblcm hands the channel on as a C string: a NUL inside would cut the name short.
    if (std::memchr(channel.data(), 0, channel.size()) != nullptr) {
      stop(offset, "NUL byte in the channel name");
      break;
    }
    offset += kLcmLogEventHeaderBytes + body;
    ++r.events;
    r.valid_bytes = offset;
  }
  close(fd);
  return r;
}

}  // namespace aerloc
