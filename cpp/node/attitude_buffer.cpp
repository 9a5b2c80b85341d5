// Copyright aerloc authors.
#include "attitude_buffer.hpp"

#include <cmath>

namespace aerloc_node {

std::string attitude_problem(const aerloc::attitude_t& m) {
  constexpr double kPi = 3.14159265358979323846;
  if (!std::isfinite(m.roll) || !std::isfinite(m.pitch) || std::fabs(m.roll) > kPi || std::fabs(m.pitch) > kPi / 2)
    return "roll " + std::to_string(m.roll) + " / pitch " + std::to_string(m.pitch) +
           " rad: not finite Euler angles (|roll| <= pi, |pitch| <= pi/2)";
  if (!std::isnan(m.altitude_agl) && !(std::isfinite(m.altitude_agl) && m.altitude_agl > 0.0))
    return "altitude_agl " + std::to_string(m.altitude_agl) + " m: not positive (NaN for unknown)";
  return {};
}

}  // namespace aerloc_node
