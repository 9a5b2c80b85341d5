// Copyright aerloc authors.
//
// aerloc.image_t bytes → a validated cv::Mat: the node's whole untrusted-input path, shared by
// aerloc_node and the fuzz target fuzz/fuzz_image_message.cpp (one code path). Every function
// returns an empty string on success, else a one-line description of what is wrong.
#pragma once

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdint>
#include <cstring>
#include <string>

#include "aerloc/attitude_t.hpp"
#include "aerloc/image_t.hpp"
#include "aerloc/odometry_t.hpp"
#include "aerloc/pose_t.hpp"
#include "aerloc/status_t.hpp"

namespace aerloc_node {

/// Limits on what the node accepts (defaults: any real camera frame).
struct ImageLimits {
  long long max_pixels = 4096LL * 4096LL;  ///< width·height above this: dropped (too large)
};

/// What a message with another fingerprint is: one of aerloc's own types (a publisher on the
/// wrong channel) or something else.
inline std::string wrong_type(uint64_t fingerprint) {
  const auto is = [&](int64_t hash) { return fingerprint == static_cast<uint64_t>(hash); };
  const char* name = is(aerloc::pose_t::getHash())       ? "aerloc.pose_t"
                     : is(aerloc::odometry_t::getHash()) ? "aerloc.odometry_t"
                     : is(aerloc::status_t::getHash())   ? "aerloc.status_t"
                     : is(aerloc::attitude_t::getHash()) ? "aerloc.attitude_t"
                                                         : nullptr;
  if (name != nullptr)
    return std::string("an ") + name + " message, not an aerloc.image_t (another publisher on this channel?)";
  char hex[24];
  std::snprintf(hex, sizeof hex, "%016llx", static_cast<unsigned long long>(fingerprint));
  return std::string("not an aerloc.image_t (fingerprint 0x") + hex + ")";
}

/// Decodes one LCM message body. The fingerprint is checked first, so that another type is
/// named as such instead of being read as a malformed image. lcm-gen's decoder resizes `data`
/// to the `size` field before it checks that the buffer holds that many bytes, so a 40-byte
/// message claiming 2 GB would allocate 2 GB (or throw std::length_error for a negative size):
/// the field is checked against the buffer first (fuzz finding, docs/reliability.md).
inline std::string decode_image(const void* buf, size_t len, aerloc::image_t* out) {
  // fingerprint 8, utime 8, width/height/encoding 3×4, metres_per_pixel 8, size 4.
  constexpr size_t kFingerprint = 8, kHeader = kFingerprint + 8 + 12 + 8 + 4;
  if (len < kFingerprint) return "message too short (" + std::to_string(len) + " bytes)";
  if (len > static_cast<size_t>(INT32_MAX)) return "message too long";
  const auto* b = static_cast<const unsigned char*>(buf);
  uint64_t fingerprint = 0;
  for (size_t i = 0; i < kFingerprint; ++i) fingerprint = fingerprint << 8 | b[i];
  if (fingerprint != static_cast<uint64_t>(aerloc::image_t::getHash())) return wrong_type(fingerprint);
  if (len < kHeader) return "message too short (" + std::to_string(len) + " bytes)";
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

/// The band of stated scales the node believes (defaults: a generous band around any real
/// camera; the simulator's altitude factors 0.8–1.25 sit near the middle of it).
struct ScaleLimits {
  /// The frame's shorter side must span at least this fraction of the model's footprint on the
  /// ground: a frame that cannot hold the footprint cannot show what the model was trained on
  /// (training scales reach 0.707).
  double min_coverage = 0.5;
  /// The footprint must span at least this many pixels of the frame: fewer, and the crop the
  /// model sees is a few pixels blown up (and odometry pixels become hundreds of metres).
  double min_footprint_px = 16.0;
};

/// The scale the node passes to the localiser for a frame, and why a stated one was not used.
struct StatedScale {
  double metres_per_pixel = 0.0;  ///< > 0: the stated scale; 0: unknown (the localiser assumes one)
  std::string problem;            ///< non-empty when a stated, non-zero scale was not believed
};

/// metres_per_pixel as the localiser takes it: the stated value when it is positive, finite and
/// within the band of `limits` around `footprint_m` for a width×height frame, else 0 (unknown:
/// the localiser then takes the frame to span the footprint across its shorter side). 0 is the
/// message's own "unknown" and has no problem. An absurd scale would otherwise reach odometry
/// (1e300 m/px: steps of 1e302 m) and the embedder's crop.
inline StatedScale stated_scale(double mpp, int width, int height, double footprint_m,
                                const ScaleLimits& limits = {}) {
  StatedScale s;
  if (mpp == 0.0) return s;
  char text[256];
  if (!(mpp > 0.0) || !std::isfinite(mpp)) {
    std::snprintf(text, sizeof text, "metres_per_pixel %g: not a positive finite number", mpp);
    s.problem = text;
    return s;
  }
  const double side_m = std::min(width, height) * mpp;
  const double lowest = limits.min_coverage * footprint_m / std::min(width, height);
  const double highest = footprint_m / limits.min_footprint_px;
  if (!(mpp >= lowest && mpp <= highest)) {
    std::snprintf(text, sizeof text,
                  "metres_per_pixel %g: the frame's shorter side would span %g m; for the model's %g m "
                  "footprint it must be in [%g, %g]",
                  mpp, side_m, footprint_m, lowest, highest);
    s.problem = text;
    return s;
  }
  s.metres_per_pixel = mpp;
  return s;
}

}  // namespace aerloc_node
