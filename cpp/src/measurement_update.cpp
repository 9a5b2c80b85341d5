// Copyright aerloc authors.
#include "aerloc/measurement_update.hpp"

#include <cmath>
#include <stdexcept>

namespace aerloc {

LikelihoodShaping likelihood_shaping(const std::string& model, double min_likelihood,
                                     double off_map_likelihood, double sharpness) {
  const auto probability = [](double p) { return p > 0.0 && p <= 1.0; };
  if (!probability(min_likelihood) || !probability(off_map_likelihood))
    throw std::invalid_argument(model + ": likelihood floors must be in (0, 1]");
  if (!(sharpness > 0.0) || !std::isfinite(sharpness))
    throw std::invalid_argument(model + ": sharpness must be finite and > 0");
  LikelihoodShaping s;
  s.log_floor = std::log(min_likelihood);
  s.log_off_map = std::log(off_map_likelihood);
  s.sharpness = sharpness;
  return s;
}

}  // namespace aerloc
