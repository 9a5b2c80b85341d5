// Copyright aerloc authors.
#include "attitude_buffer.hpp"

#include <algorithm>
#include <cmath>
#include <iterator>

namespace aerloc_node {
namespace {

bool before(int64_t utime, const AttitudeSample& s) { return utime < s.utime; }

}  // namespace

std::string attitude_problem(const aerloc::attitude_t& m) {
  constexpr double kPi = 3.14159265358979323846;
  if (!std::isfinite(m.roll) || !std::isfinite(m.pitch) || std::fabs(m.roll) > kPi || std::fabs(m.pitch) > kPi / 2)
    return "roll " + std::to_string(m.roll) + " / pitch " + std::to_string(m.pitch) +
           " rad: not finite Euler angles (|roll| <= pi, |pitch| <= pi/2)";
  if (!std::isnan(m.altitude_agl) && !(std::isfinite(m.altitude_agl) && m.altitude_agl > 0.0))
    return "altitude_agl " + std::to_string(m.altitude_agl) + " m: not positive (NaN for unknown)";
  return {};
}

void AttitudeBuffer::insert(const AttitudeSample& a) {
  auto at = std::upper_bound(samples_.begin(), samples_.end(), a.utime, before);
  if (at != samples_.begin() && std::prev(at)->utime == a.utime) *std::prev(at) = a;
  else samples_.insert(at, a);
  while (samples_.size() > kCapacity) samples_.pop_front();
}

std::optional<AttitudeSample> AttitudeBuffer::at(int64_t utime) const {
  auto after = std::upper_bound(samples_.begin(), samples_.end(), utime, before);
  if (after == samples_.begin()) return std::nullopt;
  const AttitudeSample& a = *std::prev(after);
  if (static_cast<double>(utime - a.utime) > max_age_us_) return std::nullopt;
  return a;
}

}  // namespace aerloc_node
