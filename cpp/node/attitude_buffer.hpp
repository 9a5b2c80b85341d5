// Copyright aerloc authors.
//
// --camera's attitudes: the aerloc.attitude_t messages received, and the one a frame is
// rectified with (the newest at most max_age before it, docs/camera.md).
#pragma once

#include <cstdint>
#include <limits>
#include <string>

#include "aerloc/attitude_t.hpp"
#include "aerloc/nadir_rectifier.hpp"
#include "sample_buffer.hpp"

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

/// Bounded: a second of 50-Hz attitudes is more than any frame looks back (--attitude-max-age-ms);
/// none: the frame is taken as nadir, or its attitude estimated from the frames.
using AttitudeBuffer = SampleBuffer<AttitudeSample>;

}  // namespace aerloc_node
