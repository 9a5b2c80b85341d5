// Copyright aerloc authors.
#include "aerloc/motion_model.hpp"

#include <cmath>

namespace aerloc {

void OdometryMotionModel::apply(Particles& particles, const OdometryResult& odometry,
                                std::mt19937_64& rng) {
  OdometryResult u = odometry;
  double inflation = 1.0;
  if (odometry.valid) {
    last_valid_ = odometry;
  } else {
    inflation = params_.failure_inflation;
    u = params_.failure_prior == MotionPrior::kLastValid ? last_valid_ : OdometryResult{};
  }
  applied_ = u;
  // Standard normals scaled by σ, so that σ = 0 (noise-free, tests) is allowed.
  std::normal_distribution<double> normal(0.0, 1.0);
  const double sigma_yaw = params_.sigma_yaw_rad * inflation;
  const double sigma_xy = params_.sigma_xy_m * inflation;
  const int n = particles.size();
  for (int i = 0; i < n; ++i) {
    const double yaw0 = particles.yaw[i];
    const double c = std::cos(yaw0), s = std::sin(yaw0);
    // Position first: the displacement is in the body frame at t−1, rotated by yaw_{t−1}.
    particles.x[i] += c * u.forward_m - s * u.left_m + sigma_xy * normal(rng);
    particles.y[i] += s * u.forward_m + c * u.left_m + sigma_xy * normal(rng);
    particles.yaw[i] = wrap_angle(yaw0 + u.dyaw_rad + sigma_yaw * normal(rng));
  }
}

}  // namespace aerloc
