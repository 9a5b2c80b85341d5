// Copyright aerloc authors.
//
// Odometry motion model p(x_t | x_{t−1}, u_t), paper 1 eq. 3 in the frame of
// docs/conventions.md.
#pragma once

#include <deque>
#include <opencv2/core.hpp>
#include <random>
#include <utility>

#include "aerloc/odometry.hpp"
#include "aerloc/particles.hpp"

namespace aerloc {

/// What the motion model assumes when visual odometry failed for a frame.
enum class MotionPrior {
  /// Hold still: safest when nothing is known about the platform.
  kZero,
  /// The mean of the last failure_window valid steps (forward, left and turn): an aircraft
  /// keeps roughly its velocity and turn rate, while one step's turn is mostly noise that,
  /// repeated over a run of failures, would fly the estimate in circles (default).
  kRecentMean,
  /// kRecentMean with the window's mean turn m shrunk towards zero by its own standard error
  /// SE = s/√n (positive-part James–Stein): m·max(0, 1 − SE²/m²). A sustained turn (a loiter,
  /// |m| ≫ SE) is kept nearly whole; the mean of turns that are noise (|m| ≈ SE) is not flown
  /// on for the whole outage. Better in the dead-reckoning study, not in the filter's flights
  /// (docs/odometry.md, "When odometry fails"): not the default.
  kRecentMeanShrunkTurn,
};

/// How the per-step noise is chosen.
enum class MotionNoise {
  /// σ_xy and σ_yaw at every step (paper 1, eq. 3).
  kFixed,
  /// From what the odometry says about itself: σ_xy and σ_yaw are floors, grown with the
  /// step's displacement and rotation (a scale or rotation error is a share of the motion) and
  /// with fewer RANSAC inliers than reference_inliers (a least-squares fit's error goes as
  /// 1/√n): σ = (floor + share · |motion|) · √max(1, reference_inliers / inliers).
  kOdometry,
};

/// Parameters of OdometryMotionModel.
struct OdometryMotionModelParams {
  MotionNoise noise = MotionNoise::kFixed;
  /// Standard deviation of the yaw noise N_θ per step; kOdometry: its floor. Paper 1, §V.B: 5°;
  /// 2° from the ablation of docs/results/motion_noise.md.
  double sigma_yaw_rad = 2.0 * 3.14159265358979323846 / 180.0;
  /// Standard deviation of each position noise component N_X per step, metres; kOdometry: its
  /// floor. Paper 1: Σ = diag(10, 10), σ = 10 m per axis as a standard deviation or 3.2 m as a
  /// variance; 2 m from the ablation of docs/results/motion_noise.md (the filter of commit
  /// 37b96ce), 1.5 m from its rerun with today's filter on the train-tile tuning area
  /// (docs/results/tracking_2026-12-24): a cloud that diffuses less drifts less along streets,
  /// where the embedding matches a stretch of positions about equally.
  double sigma_xy_m = 1.5;
  /// kOdometry: added σ_xy per metre of the step's displacement (about twice the odometry's
  /// per-step error on the evaluation flights, docs/results/motion_noise.md).
  double sigma_xy_per_m = 0.02;
  /// kOdometry: added σ_yaw per radian of the step's rotation.
  double sigma_yaw_per_rad = 0.05;
  /// kOdometry: fewer inliers than this inflate both σ by √(reference_inliers / inliers) (about
  /// the median count of HomographyOdometry's defaults on 128-px frames).
  int reference_inliers = 100;
  /// Noise multiplier on both σ when odometry failed: the prior is only a guess.
  double failure_inflation = 3.0;
  /// Motion assumed when odometry failed.
  MotionPrior failure_prior = MotionPrior::kRecentMean;
  /// kRecentMean: how many of the last valid steps it averages (1 = repeat the last step).
  /// 10 from the dead-reckoning study of docs/odometry.md ("When odometry fails"): over runs of
  /// 20 failed steps it ends a median 33 m off the truth, repeating the last step 63 m.
  int failure_window = 10;
};

/// Propagates particles with the odometry u_t = (forward, left, dyaw) (eq. 3):
///   yaw_t = yaw_{t−1} + dyaw + N(0, σ_yaw²)
///   p_t   = p_{t−1} + R(yaw_{t−1})·(forward, left) + N(0, σ_xy² I)
/// The paper rotates by R(−(θ + φ)) in its image-axis convention; here the displacement is
/// measured in the body frame at t−1, hence R(yaw_{t−1}) (docs/conventions.md).
class OdometryMotionModel {
 public:
  /// Throws std::invalid_argument when failure_window < 1.
  explicit OdometryMotionModel(const OdometryMotionModelParams& params = {});

  /// Applies one step. `odometry.valid == false` uses the failure prior with inflated noise.
  void apply(Particles& particles, const OdometryResult& odometry, std::mt19937_64& rng);

  /// The (σ_xy, σ_yaw) one step of `odometry` gets (before the failure inflation).
  std::pair<double, double> sigmas(const OdometryResult& odometry) const;

  /// The motion actually applied by the last apply() call (after the failure prior).
  const OdometryResult& last_applied() const { return applied_; }
  const OdometryMotionModelParams& params() const { return params_; }
  void reset() {
    recent_.clear();
    applied_ = OdometryResult{};
  }

 private:
  /// The failure prior's motion: zero, or the mean of the recent valid steps, its turn shrunk
  /// for kRecentMeanShrunkTurn (zero before any valid step).
  OdometryResult failure_motion() const;

  OdometryMotionModelParams params_;
  std::deque<OdometryResult> recent_;  // the last failure_window valid steps, newest last
  OdometryResult applied_;
  cv::Mat noise_;  // 3 × N standard normals of the last apply(): kept to reuse its buffer
};

}  // namespace aerloc
