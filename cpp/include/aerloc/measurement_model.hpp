// Copyright aerloc authors.
//
// Descriptor-distance measurement model P(z | x), paper 1 §V.A.
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <memory>
#include <vector>

#include "aerloc/grid.hpp"
#include "aerloc/likelihood.hpp"
#include "aerloc/particles.hpp"

namespace aerloc {

/// Which P(z|x) weighs a particle.
enum class LikelihoodKind {
  kPaper,       ///< paper 1 §V.A: (2r − z)/(2r), floored
  kCalibrated,  ///< exp(LLR(z)) of a measured table (likelihood.hpp, python -m train.calibrate)
};

/// Parameters of DescriptorMeasurementModel.
struct DescriptorMeasurementModelParams {
  LikelihoodKind likelihood = LikelihoodKind::kPaper;
  /// kCalibrated: the table (its floor is also the off-grid value).
  LikelihoodTable calibrated;
  /// kPaper: lower bound on P(z|x). The paper's (2r − z)/(2r) reaches 0 at z = 2r (antipodal
  /// descriptors); one such frame must not annihilate a particle forever (log 0 = −∞).
  double min_likelihood = 1e-3;
  /// kPaper: likelihood of a particle whose (x, y) lies outside the grid's node rectangle. The
  /// aircraft is assumed to fly over the mapped area and the map says nothing there, so such
  /// particles are given the worst possible match (the floor); they die out at resampling.
  double off_grid_likelihood = 1e-3;
  /// Exponent applied to the likelihood, P^sharpness. 1 = the paper's model; > 1 sharpens a
  /// very flat likelihood (tempering), < 1 flattens it.
  double sharpness = 1.0;
};

/// z^n = ‖F(image) − G(x^n)‖ with G trilinearly interpolated from the descriptor grid, and
/// P(z|x) = (2r − z)/(2r) (= (64 − z)/64 for the paper's radius r = 32), clamped to a floor, or
/// the calibrated exp(LLR(z)). Weights are updated in log space: log ω^n += log P(z^n | x^n).
class DescriptorMeasurementModel {
 public:
  DescriptorMeasurementModel(std::shared_ptr<const DescriptorGrid> grid,
                             const DescriptorMeasurementModelParams& params = {});

  /// log P(z) for a descriptor distance z (floored, sharpened).
  double log_likelihood(double z) const;
  /// P(z) = exp(log_likelihood(z)).
  double likelihood(double z) const { return std::exp(log_likelihood(z)); }
  /// z at one pose (NaN off the grid).
  double distance(double x, double y, double yaw, const Eigen::VectorXf& descriptor);

  /// log ω^n += log P(z^n | x^n) for every particle; `descriptor` is F(image), size D.
  /// Returns the number of particles that were off the grid.
  int update(Particles& particles, const Eigen::VectorXf& descriptor);

  const DescriptorGrid& grid() const { return *grid_; }
  const DescriptorMeasurementModelParams& params() const { return params_; }

 private:
  std::shared_ptr<const DescriptorGrid> grid_;
  DescriptorMeasurementModelParams params_;
  std::vector<float> scratch_;  // one interpolated descriptor; reused, never reallocated
};

}  // namespace aerloc
