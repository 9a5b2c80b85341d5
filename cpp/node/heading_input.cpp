// Copyright aerloc authors.
#include "heading_input.hpp"

#include <cmath>

namespace aerloc_node {

std::string heading_problem(const aerloc::heading_t& m) {
  constexpr double kPi = 3.14159265358979323846;
  if (!std::isfinite(m.yaw) || std::fabs(m.yaw) > 4 * kPi)
    return "yaw " + std::to_string(m.yaw) + " rad: not a finite angle within +-4 pi";
  if (!std::isfinite(m.yaw_sigma) || !(m.yaw_sigma > 0.0) || m.yaw_sigma > kPi)
    return "yaw_sigma " + std::to_string(m.yaw_sigma) + " rad: not in (0, pi]";
  return {};
}

}  // namespace aerloc_node
