// Copyright aerloc authors.
//
// The autopilot's headings: the aerloc.heading_t messages received, and the one a frame is
// weighed with (the newest at most --heading-max-age-ms before it, docs/heading.md).
#pragma once

#include <cstdint>
#include <string>

#include "aerloc/heading_model.hpp"
#include "aerloc/heading_t.hpp"
#include "sample_buffer.hpp"

namespace aerloc_node {

/// One heading_t as the localiser takes it.
struct HeadingSample {
  int64_t utime = 0;
  aerloc::Heading heading;
};

/// Why a heading_t cannot be used (empty: it can): a yaw that is not a finite angle within
/// ±4π, or a sigma that is not a positive angle of at most π (beyond, it says nothing).
std::string heading_problem(const aerloc::heading_t& m);

using HeadingBuffer = SampleBuffer<HeadingSample>;

}  // namespace aerloc_node
