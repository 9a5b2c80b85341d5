// Copyright aerloc authors.
//
// Odometry motion model p(x_t | x_{t−1}, u_t), paper 1 eq. 3 in the frame of
// docs/conventions.md.
#pragma once

#include <random>

#include "aerloc/odometry.hpp"
#include "aerloc/particles.hpp"

namespace aerloc {

/// What the motion model assumes when visual odometry failed for a frame.
enum class MotionPrior {
  /// Hold still: safest when nothing is known about the platform.
  kZero,
  /// Repeat the last valid odometry: an aircraft keeps flying at roughly constant velocity
  /// between frames, so this is the better guess (default).
  kLastValid,
};

/// Parameters of OdometryMotionModel.
struct OdometryMotionModelParams {
  /// Standard deviation of the yaw noise N_θ per step (paper 1, §V.B: 5°).
  double sigma_yaw_rad = 5.0 * 3.14159265358979323846 / 180.0;
  /// Standard deviation of each position noise component N_X per step, metres
  /// (paper 1: Σ = diag(10, 10); read here as σ = 10 m per axis).
  double sigma_xy_m = 10.0;
  /// Noise multiplier on both σ when odometry failed: the prior is only a guess.
  double failure_inflation = 3.0;
  /// Motion assumed when odometry failed.
  MotionPrior failure_prior = MotionPrior::kLastValid;
};

/// Propagates particles with the odometry u_t = (forward, left, dyaw) (eq. 3):
///   yaw_t = yaw_{t−1} + dyaw + N(0, σ_yaw²)
///   p_t   = p_{t−1} + R(yaw_{t−1})·(forward, left) + N(0, σ_xy² I)
/// The paper rotates by R(−(θ + φ)) in its image-axis convention; here the displacement is
/// measured in the body frame at t−1, hence R(yaw_{t−1}) (docs/conventions.md).
class OdometryMotionModel {
 public:
  explicit OdometryMotionModel(const OdometryMotionModelParams& params = {}) : params_(params) {}

  /// Applies one step. `odometry.valid == false` uses the failure prior with inflated noise.
  void apply(Particles& particles, const OdometryResult& odometry, std::mt19937_64& rng);

  /// The motion actually applied by the last apply() call (after the failure prior).
  const OdometryResult& last_applied() const { return applied_; }
  const OdometryMotionModelParams& params() const { return params_; }
  void reset() {
    last_valid_ = OdometryResult{};
    applied_ = OdometryResult{};
  }

 private:
  OdometryMotionModelParams params_;
  OdometryResult last_valid_;  // zero motion until the first valid odometry
  OdometryResult applied_;
};

}  // namespace aerloc
