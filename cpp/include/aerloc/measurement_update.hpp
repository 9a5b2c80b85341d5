// Copyright aerloc authors.
//
// The measurement update every measurement model shares (paper 1 §V.A: ω^n ← ω^n · P(z | x^n),
// in log space). A model turns one frame's observation into a function pose → log P(z | x) (the
// shape of Beluga's sensor models, whose models turn a measurement into a state → weight
// function); the loop over the particles, and what it does off the model's map, below the floor
// and with the exponent, is written once here.
#pragma once

#include <optional>
#include <string>

#include "aerloc/particles.hpp"

namespace aerloc {

/// How a model's log P(z | x) at one pose becomes the particle's log-weight increment: the same
/// three rules for every model, fixed when the model is built.
struct LikelihoodShaping {
  /// Lower bound on log P(z | x), also taken for a NaN: one frame that matches a pose nowhere
  /// (P = 0, log P = −∞) must not annihilate the particle forever.
  double log_floor = 0.0;
  /// log P(z | x) of a pose outside the model's map. The aircraft is assumed to fly over the
  /// mapped area and the map says nothing there, so such a pose gets the worst match; its
  /// particles die out at resampling.
  double log_off_map = 0.0;
  /// Exponent on the likelihood, P^sharpness: 1 = the papers' models; > 1 sharpens a flat
  /// likelihood (tempering), < 1 flattens it.
  double sharpness = 1.0;

  /// sharpness · max(log_p, log_floor); a NaN log_p gets the floor.
  double log_weight(double log_p) const { return sharpness * (log_p >= log_floor ? log_p : log_floor); }
  /// sharpness · log_off_map.
  double log_weight_off_map() const { return sharpness * log_off_map; }
};

/// The shaping of a model whose parameters give the floor and the off-map value as
/// probabilities. Throws std::invalid_argument, naming `model`, unless both are in (0, 1] and
/// the sharpness is finite and > 0.
LikelihoodShaping likelihood_shaping(const std::string& model, double min_likelihood,
                                     double off_map_likelihood, double sharpness);

/// A measurement model M (DescriptorMeasurementModel, BriefMeasurementModel,
/// ClassCountMeasurementModel) provides
///   - `typename M::Observation`: what the camera-side network makes of one frame;
///   - `const LikelihoodShaping& M::shaping() const`;
///   - `M::operator()(const Observation& z)`: checks z against the model's map (throwing
///     std::invalid_argument when it does not fit), prepares what depends on the frame alone,
///     and returns the state function f of this frame, callable as
///     `std::optional<double> f(double x, double y, double yaw)`: log P(z | x) at that pose
///     before the shaping, std::nullopt where the pose is off the map. f may use the model's
///     buffers: it is valid until the model's next call.
///
/// log ω^n += frames · shaping(log P(z | x^n)) for every particle (off the map: the off-map
/// value). `frames` is how many frames the observation stands for: 1, or more where frames were
/// left unmeasured in between (Localiser's MeasurementThinningParams), whose log-likelihoods
/// would have added up. Returns the number of particles that were off the map.
template <class Model>
int reweight(Particles& particles, Model& model, const typename Model::Observation& observation,
             double frames = 1.0) {
  auto log_likelihood = model(observation);
  // Frames' log-likelihoods add up: the same as the model's exponent times `frames`.
  LikelihoodShaping shaping = model.shaping();
  shaping.sharpness *= frames;
  const double off_map = shaping.log_weight_off_map();
  int off_map_count = 0;
  const int n = particles.size();
  for (int i = 0; i < n; ++i) {
    const std::optional<double> log_p = log_likelihood(particles.x[i], particles.y[i], particles.yaw[i]);
    if (!log_p) {
      particles.log_weight[i] += off_map;
      ++off_map_count;
      continue;
    }
    particles.log_weight[i] += shaping.log_weight(*log_p);
  }
  return off_map_count;
}

}  // namespace aerloc
