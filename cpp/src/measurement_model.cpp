// Copyright aerloc authors.
#include "aerloc/measurement_model.hpp"

#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace aerloc {

DescriptorMeasurementModel::DescriptorMeasurementModel(
    std::shared_ptr<const DescriptorGrid> grid, const DescriptorMeasurementModelParams& params)
    : grid_(std::move(grid)),
      params_(params),
      shaping_(likelihood_shaping("DescriptorMeasurementModel", params.min_likelihood,
                                  params.off_grid_likelihood, params.sharpness)) {
  if (!grid_) throw std::invalid_argument("DescriptorMeasurementModel: null grid");
  if (params_.likelihood == LikelihoodKind::kCalibrated) {
    check_likelihood_table(params_.calibrated);
    const std::string& made_for = params_.calibrated.map_model_sha256;
    if (!made_for.empty() && !grid_->model_sha256().empty() && made_for != grid_->model_sha256())
      throw std::invalid_argument("the likelihood table was calibrated for another map model than the grid's "
                                  "(rerun python -m train.calibrate)");
    // The table is bounded below by its own floor (LikelihoodTable::log_ratio_at, a NaN
    // distance included), so the shaping adds none; a pose off the grid gets the table's floor.
    shaping_.log_floor = -std::numeric_limits<double>::infinity();
    shaping_.log_off_map = params_.calibrated.floor();
  }
  scratch_.resize(static_cast<size_t>(grid_->dim()));
}

double DescriptorMeasurementModel::unshaped_log_likelihood(double z) const {
  if (params_.likelihood == LikelihoodKind::kCalibrated) return params_.calibrated.log_ratio_at(z);
  const double two_r = 2.0 * grid_->radius();
  const double p = (two_r - z) / two_r;  // paper 1 §V.A: (64 − z)/64 for r = 32
  return std::log(p > 1.0 ? 1.0 : p);    // a NaN stays NaN: the shaping floors it
}

double DescriptorMeasurementModel::distance(double x, double y, double yaw, const Eigen::VectorXf& descriptor) {
  if (descriptor.size() != grid_->dim() || !grid_->interpolate(x, y, yaw, scratch_.data()))
    return std::numeric_limits<double>::quiet_NaN();
  return (descriptor - Eigen::Map<const Eigen::VectorXf>(scratch_.data(), grid_->dim())).norm();
}

void DescriptorMeasurementModel::check_size(const Eigen::VectorXf& descriptor) const {
  if (descriptor.size() != grid_->dim())
    throw std::invalid_argument("DescriptorMeasurementModel: descriptor has " +
                                std::to_string(descriptor.size()) + " components, grid has " +
                                std::to_string(grid_->dim()));
}

std::optional<double> DescriptorMeasurementModel::log_likelihood_at(const float* f, double x, double y, double yaw) {
  float* g = scratch_.data();
  if (!grid_->interpolate(x, y, yaw, g)) return std::nullopt;
  const int dim = grid_->dim();
  float sq = 0.f;
  for (int d = 0; d < dim; ++d) {
    const float e = f[d] - g[d];
    sq += e * e;
  }
  return unshaped_log_likelihood(std::sqrt(static_cast<double>(sq)));
}

}  // namespace aerloc
