// Copyright aerloc authors.
//
// Timed messages from the autopilot (attitude_t, heading_t), kept in utime order, and the one a
// frame uses: the newest at most max_age before it (docs/camera.md, docs/heading.md).
#pragma once

#include <algorithm>
#include <cstdint>
#include <deque>
#include <iterator>
#include <optional>

namespace aerloc_node {

/// `Sample` has an int64_t `utime`.
template <class Sample>
class SampleBuffer {
 public:
  /// Bounded: a second of 50-Hz messages is more than any frame looks back.
  static constexpr size_t kCapacity = 256;

  explicit SampleBuffer(double max_age_ms) : max_age_us_(max_age_ms * 1000.0) {}

  /// Nearly always in order (appended); a reordered one goes to its place, a repeated utime
  /// replaces the earlier sample; the oldest beyond kCapacity are forgotten.
  void insert(const Sample& s) {
    auto at = std::upper_bound(samples_.begin(), samples_.end(), s.utime, before);
    if (at != samples_.begin() && std::prev(at)->utime == s.utime) *std::prev(at) = s;
    else samples_.insert(at, s);
    while (samples_.size() > kCapacity) samples_.pop_front();
  }
  /// The newest sample with utime at most `utime` and at most max_age older: what held when the
  /// frame was taken, from what has been received (live and offline alike, so that a log replays
  /// as it ran). None: nothing recent enough.
  std::optional<Sample> at(int64_t utime) const {
    auto after = std::upper_bound(samples_.begin(), samples_.end(), utime, before);
    if (after == samples_.begin()) return std::nullopt;
    const Sample& s = *std::prev(after);
    if (static_cast<double>(utime - s.utime) > max_age_us_) return std::nullopt;
    return s;
  }
  size_t size() const { return samples_.size(); }

 private:
  static bool before(int64_t utime, const Sample& s) { return utime < s.utime; }

  double max_age_us_;
  std::deque<Sample> samples_;  // by utime
};

}  // namespace aerloc_node
