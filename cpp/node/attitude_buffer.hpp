// Copyright aerloc authors.
//
// --camera's attitudes: the aerloc.attitude_t messages received, kept in utime order, and the
// one a frame is rectified with (the newest at most max_age before it, docs/camera.md).
#pragma once

#include <cstdint>
#include <deque>
#include <limits>
#include <optional>
#include <string>

#include "aerloc/attitude_t.hpp"
#include "aerloc/nadir_rectifier.hpp"

namespace aerloc_node {

/// One attitude_t as the rectifier takes it.
struct AttitudeSample {
  int64_t utime = 0;
  aerloc::Attitude attitude;
  double altitude_m = std::numeric_limits<double>::quiet_NaN();
};

/// Why an attitude_t cannot be used (empty: it can). Angles beyond the Euler ranges and a height
/// that is not a positive finite number (NaN is the message's "unknown") are a broken publisher.
std::string attitude_problem(const aerloc::attitude_t& m);

class AttitudeBuffer {
 public:
  /// Bounded: a second of 50-Hz attitudes is more than any frame looks back (--attitude-max-age-ms).
  static constexpr size_t kCapacity = 256;

  explicit AttitudeBuffer(double max_age_ms) : max_age_us_(max_age_ms * 1000.0) {}

  /// Nearly always in order (appended); a reordered one goes to its place, a repeated utime
  /// replaces the earlier sample; the oldest beyond kCapacity are forgotten.
  void insert(const AttitudeSample& a);
  /// The newest sample with utime at most `utime` and at most max_age older: what the aircraft's
  /// attitude was when the frame was taken, from what has been received (live and offline alike,
  /// so that a log replays as it ran). None: the frame is taken as nadir.
  std::optional<AttitudeSample> at(int64_t utime) const;
  size_t size() const { return samples_.size(); }

 private:
  double max_age_us_;
  std::deque<AttitudeSample> samples_;  // by utime
};

}  // namespace aerloc_node
