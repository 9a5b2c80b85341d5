// Copyright aerloc authors.
//
// Descriptor-distance measurement model P(z | x), paper 1 §V.A.
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <memory>
#include <optional>
#include <vector>

#include "aerloc/grid.hpp"
#include "aerloc/likelihood.hpp"
#include "aerloc/measurement_update.hpp"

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
/// the calibrated exp(LLR(z)). A measurement model as measurement_update.hpp describes: the
/// observation is F(image); the calibrated table has its own floor, which is also the off-grid
/// value.
class DescriptorMeasurementModel {
 public:
  using Observation = Eigen::VectorXf;  ///< F(image), size D

  /// Throws std::invalid_argument for a null grid, floors outside (0, 1], a sharpness that is
  /// not finite and > 0, or a calibrated table that is invalid or made for another map model.
  DescriptorMeasurementModel(std::shared_ptr<const DescriptorGrid> grid,
                             const DescriptorMeasurementModelParams& params = {});

  /// log P(z) for a descriptor distance z, shaped (floored, sharpened).
  double log_likelihood(double z) const { return shaping_.log_weight(unshaped_log_likelihood(z)); }
  /// P(z) = exp(log_likelihood(z)).
  double likelihood(double z) const { return std::exp(log_likelihood(z)); }
  /// z at one pose (NaN off the grid).
  double distance(double x, double y, double yaw, const Eigen::VectorXf& descriptor);

  /// The state function of F(image) (measurement_update.hpp): log P(z | x), unshaped, at a
  /// pose; std::nullopt off the grid. std::invalid_argument for a descriptor of another size
  /// than the grid's.
  auto operator()(const Observation& descriptor) {
    check_size(descriptor);
    return [this, f = descriptor.data()](double x, double y, double yaw) { return log_likelihood_at(f, x, y, yaw); };
  }

  const LikelihoodShaping& shaping() const { return shaping_; }
  const DescriptorGrid& grid() const { return *grid_; }
  const DescriptorMeasurementModelParams& params() const { return params_; }

 private:
  // log((2r − z)/(2r)), at most 0, or the calibrated LLR(z).
  double unshaped_log_likelihood(double z) const;
  void check_size(const Eigen::VectorXf& descriptor) const;
  // The unshaped log-likelihood of F(image) = f at a pose; std::nullopt off the grid.
  std::optional<double> log_likelihood_at(const float* f, double x, double y, double yaw);

  std::shared_ptr<const DescriptorGrid> grid_;
  DescriptorMeasurementModelParams params_;
  LikelihoodShaping shaping_;
  std::vector<float> scratch_;  // one interpolated descriptor; reused, never reallocated
};

}  // namespace aerloc
