// Copyright aerloc authors.
//
// A measurement model for the filter's tests: every pose gets the same likelihood.
#pragma once

#include <cmath>
#include <limits>
#include <optional>

#include "aerloc/measurement_update.hpp"

namespace aerloc_test {

/// A measurement model (measurement_update.hpp) whose observation is P(z|x) itself, the same at
/// every pose and never off the map, with no floor and no exponent: the filter's average
/// likelihood after an update is then exactly the observation, which drives the monitor.
struct ConstantLikelihood {
  using Observation = double;

  const aerloc::LikelihoodShaping& shaping() const { return shaping_; }
  auto operator()(double likelihood) const {
    return [log_p = std::log(likelihood)](double, double, double) { return std::optional<double>(log_p); };
  }

  aerloc::LikelihoodShaping shaping_{-std::numeric_limits<double>::infinity(), 0.0, 1.0};
};

}  // namespace aerloc_test
