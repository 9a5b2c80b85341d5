// Copyright aerloc authors.
#include "aerloc/motion_model.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace aerloc {

OdometryMotionModel::OdometryMotionModel(const OdometryMotionModelParams& params) : params_(params) {
  if (params_.failure_window < 1) throw std::invalid_argument("OdometryMotionModel: failure_window must be >= 1");
}

OdometryResult OdometryMotionModel::failure_motion() const {
  OdometryResult u;  // invalid, zero motion
  if (params_.failure_prior == MotionPrior::kZero || recent_.empty()) return u;
  for (const OdometryResult& step : recent_) {
    u.forward_m += step.forward_m;
    u.left_m += step.left_m;
    u.dyaw_rad += step.dyaw_rad;
  }
  const double n = static_cast<double>(recent_.size());
  u.forward_m /= n;
  u.left_m /= n;
  u.dyaw_rad /= n;
  if (params_.failure_prior == MotionPrior::kRecentMeanShrunkTurn) {
    // SE² = s²/n of the mean turn; one step has no spread to judge it by, so its turn is dropped.
    double squares = 0;
    for (const OdometryResult& step : recent_) squares += (step.dyaw_rad - u.dyaw_rad) * (step.dyaw_rad - u.dyaw_rad);
    const double se2 = n > 1 ? squares / (n - 1) / n : std::numeric_limits<double>::infinity();
    const double m2 = u.dyaw_rad * u.dyaw_rad;
    u.dyaw_rad = m2 > 0 ? u.dyaw_rad * std::max(0.0, 1.0 - se2 / m2) : 0.0;
  }
  return u;
}

std::pair<double, double> OdometryMotionModel::sigmas(const OdometryResult& u) const {
  if (params_.noise == MotionNoise::kFixed) return {params_.sigma_xy_m, params_.sigma_yaw_rad};
  const double quality =
      std::sqrt(std::max(1.0, static_cast<double>(params_.reference_inliers) / std::max(1, u.inliers)));
  return {(params_.sigma_xy_m + params_.sigma_xy_per_m * std::hypot(u.forward_m, u.left_m)) * quality,
          (params_.sigma_yaw_rad + params_.sigma_yaw_per_rad * std::abs(u.dyaw_rad)) * quality};
}

void OdometryMotionModel::apply(Particles& particles, const OdometryResult& odometry,
                                std::mt19937_64& rng) {
  OdometryResult u = odometry;
  double inflation = 1.0;
  if (odometry.valid) {
    recent_.push_back(odometry);
    if (static_cast<int>(recent_.size()) > params_.failure_window) recent_.pop_front();
  } else {
    inflation = params_.failure_inflation;
    u = failure_motion();
  }
  applied_ = u;
  // A failed step has no inliers to judge by: the last valid step's noise, inflated.
  const auto [base_xy, base_yaw] =
      sigmas(odometry.valid || recent_.empty() ? odometry : recent_.back());
  const double sigma_yaw = base_yaw * inflation;
  const double sigma_xy = base_xy * inflation;
  const int n = particles.size();
  if (n == 0) return;
  // Standard normals scaled by σ, so that σ = 0 (noise-free, tests) is allowed. One row per
  // component, drawn in bulk by OpenCV's ziggurat sampler (cv::RNG, seeded from `rng` so that the
  // same seed gives the same run): std::normal_distribution's polar method, with a logarithm and
  // a rejection loop per draw, made up most of the predict stage (bench/README.md).
  noise_.create(3, n, CV_64F);
  cv::RNG(rng()).fill(noise_, cv::RNG::NORMAL, 0.0, 1.0);
  const double* nx = noise_.ptr<double>(0);
  const double* ny = noise_.ptr<double>(1);
  const double* nyaw = noise_.ptr<double>(2);
  for (int i = 0; i < n; ++i) {
    const double yaw0 = particles.yaw[i];
    const double c = std::cos(yaw0), s = std::sin(yaw0);
    // Position first: the displacement is in the body frame at t−1, rotated by yaw_{t−1}.
    particles.x[i] += c * u.forward_m - s * u.left_m + sigma_xy * nx[i];
    particles.y[i] += s * u.forward_m + c * u.left_m + sigma_xy * ny[i];
    particles.yaw[i] = wrap_angle(yaw0 + u.dyaw_rad + sigma_yaw * nyaw[i]);
  }
}

}  // namespace aerloc
