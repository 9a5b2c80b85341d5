// Copyright aerloc authors.
#include "aerloc/measurement_model.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace aerloc {

DescriptorMeasurementModel::DescriptorMeasurementModel(
    std::shared_ptr<const DescriptorGrid> grid, const DescriptorMeasurementModelParams& params)
    : grid_(std::move(grid)), params_(params) {
  if (!grid_) throw std::invalid_argument("DescriptorMeasurementModel: null grid");
  if (!(params_.min_likelihood > 0.0) || !(params_.off_grid_likelihood > 0.0))
    throw std::invalid_argument("DescriptorMeasurementModel: likelihood floors must be > 0");
  if (params_.likelihood == LikelihoodKind::kCalibrated) {
    check_likelihood_table(params_.calibrated);
    const std::string& made_for = params_.calibrated.map_model_sha256;
    if (!made_for.empty() && !grid_->model_sha256().empty() && made_for != grid_->model_sha256())
      throw std::invalid_argument("the likelihood table was calibrated for another map model than the grid's "
                                  "(rerun python -m train.calibrate)");
  }
  scratch_.resize(static_cast<size_t>(grid_->dim()));
}

double DescriptorMeasurementModel::log_likelihood(double z) const {
  if (params_.likelihood == LikelihoodKind::kCalibrated)
    return params_.sharpness * params_.calibrated.log_ratio_at(z);
  const double two_r = 2.0 * grid_->radius();
  double p = (two_r - z) / two_r;  // paper 1 §V.A: (64 − z)/64 for r = 32
  if (!(p >= params_.min_likelihood)) p = params_.min_likelihood;  // also NaN
  if (p > 1.0) p = 1.0;
  return params_.sharpness * std::log(p);
}

double DescriptorMeasurementModel::distance(double x, double y, double yaw, const Eigen::VectorXf& descriptor) {
  if (descriptor.size() != grid_->dim() || !grid_->interpolate(x, y, yaw, scratch_.data()))
    return std::numeric_limits<double>::quiet_NaN();
  return (descriptor - Eigen::Map<const Eigen::VectorXf>(scratch_.data(), grid_->dim())).norm();
}

int DescriptorMeasurementModel::update(Particles& particles, const Eigen::VectorXf& descriptor) {
  const int dim = grid_->dim();
  if (descriptor.size() != dim)
    throw std::invalid_argument("DescriptorMeasurementModel: descriptor has " +
                                std::to_string(descriptor.size()) + " components, grid has " +
                                std::to_string(dim));
  const double log_off_grid = params_.likelihood == LikelihoodKind::kCalibrated
                                  ? params_.sharpness * params_.calibrated.floor()
                                  : params_.sharpness * std::log(params_.off_grid_likelihood);
  const float* f = descriptor.data();
  float* g = scratch_.data();
  int off_grid = 0;
  const int n = particles.size();
  for (int i = 0; i < n; ++i) {
    if (!grid_->interpolate(particles.x[i], particles.y[i], particles.yaw[i], g)) {
      particles.log_weight[i] += log_off_grid;
      ++off_grid;
      continue;
    }
    float sq = 0.f;
    for (int d = 0; d < dim; ++d) {
      const float e = f[d] - g[d];
      sq += e * e;
    }
    particles.log_weight[i] += log_likelihood(std::sqrt(static_cast<double>(sq)));
  }
  return off_grid;
}

}  // namespace aerloc
