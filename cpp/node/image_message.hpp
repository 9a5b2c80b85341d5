// Copyright aerloc authors.
//
// aerloc.image_t bytes → a validated cv::Mat: the node's whole untrusted-input path, shared by
// aerloc_node and the fuzz target fuzz/fuzz_image_message.cpp (one code path). Every function
// returns an empty string on success, else a one-line description of what is wrong.
#pragma once

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <string>

#include "aerloc/image_t.hpp"

namespace aerloc_node {

/// Limits on what the node accepts (defaults: any real camera frame).
struct ImageLimits {
  long long max_pixels = 4096LL * 4096LL;  ///< width·height above this: dropped (too large)
};

/// Decodes one LCM message body. lcm-gen's decoder resizes `data` to the `size` field before
/// it checks that the buffer holds that many bytes, so a 40-byte message claiming 2 GB would
/// allocate 2 GB (or throw std::length_error for a negative size): the field is checked
/// against the buffer first (fuzz finding, docs/reliability.md).
inline std::string decode_image(const void* buf, size_t len, aerloc::image_t* out) {
  // fingerprint 8, utime 8, width/height/encoding 3×4, metres_per_pixel 8, size 4.
  constexpr size_t kHeader = 8 + 8 + 12 + 8 + 4;
  if (len < kHeader) return "message too short (" + std::to_string(len) + " bytes)";
  if (len > static_cast<size_t>(INT32_MAX)) return "message too long";
  const auto* b = static_cast<const unsigned char*>(buf);
  const int32_t size = static_cast<int32_t>(static_cast<uint32_t>(b[kHeader - 4]) << 24 |
                                            static_cast<uint32_t>(b[kHeader - 3]) << 16 |
                                            static_cast<uint32_t>(b[kHeader - 2]) << 8 | b[kHeader - 1]);
  if (size < 0 || static_cast<size_t>(size) != len - kHeader)
    return "size field " + std::to_string(size) + " disagrees with the " + std::to_string(len - kHeader) +
           " data bytes in the message";
  if (out->decode(buf, 0, static_cast<int>(len)) < 0) return "undecodable message (wrong type?)";
  return {};
}

/// Channels of an encoding, 0 for an unknown one.
inline int encoding_channels(int32_t encoding) {
  switch (encoding) {
    case aerloc::image_t::ENCODING_GRAY8: return 1;
    case aerloc::image_t::ENCODING_RGB8:
    case aerloc::image_t::ENCODING_BGR8: return 3;
    default: return 0;
  }
}

/// Checks a decoded message and converts it to an 8-bit grey or BGR image in `out`.
inline std::string image_to_mat(const aerloc::image_t& m, cv::Mat* out, const ImageLimits& limits = {}) {
  if (m.width <= 0 || m.height <= 0)
    return "bad size " + std::to_string(m.width) + "x" + std::to_string(m.height);
  const int channels = encoding_channels(m.encoding);
  if (channels == 0) return "unknown encoding " + std::to_string(m.encoding);
  const long long pixels = static_cast<long long>(m.width) * m.height;
  if (pixels > limits.max_pixels)
    return "image too large: " + std::to_string(m.width) + "x" + std::to_string(m.height) + " > " +
           std::to_string(limits.max_pixels) + " pixels";
  const long long expected = pixels * channels;
  if (m.size != expected)
    return "size " + std::to_string(m.size) + " != width*height*channels " + std::to_string(expected);
  if (static_cast<long long>(m.data.size()) != expected)
    return "data length " + std::to_string(m.data.size()) + " != " + std::to_string(expected);
  const cv::Mat wrapped(m.height, m.width, channels == 1 ? CV_8UC1 : CV_8UC3,
                        const_cast<uint8_t*>(m.data.data()));
  if (m.encoding == aerloc::image_t::ENCODING_RGB8) cv::cvtColor(wrapped, *out, cv::COLOR_RGB2BGR);
  else wrapped.copyTo(*out);
  return {};
}

/// metres_per_pixel as the localiser takes it: > 0 and finite, else 0 (= unknown).
inline double usable_metres_per_pixel(double mpp) { return mpp > 0.0 && std::isfinite(mpp) ? mpp : 0.0; }

}  // namespace aerloc_node
