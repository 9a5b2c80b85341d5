// Copyright aerloc authors.
#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>

#include "aerloc/motion_model.hpp"

namespace {
constexpr double kPi = 3.14159265358979323846;

aerloc::Particles cloud(int n, double x, double y, double yaw) {
  aerloc::Particles p;
  p.resize(n);
  p.x.setConstant(x);
  p.y.setConstant(y);
  p.yaw.setConstant(yaw);
  p.log_weight.setConstant(-std::log(n));
  return p;
}

double stddev(const Eigen::ArrayXd& a) { return std::sqrt((a - a.mean()).square().mean()); }

aerloc::OdometryResult odo(double forward, double left, double dyaw, bool valid = true) {
  aerloc::OdometryResult r;
  r.valid = valid;
  r.forward_m = forward;
  r.left_m = left;
  r.dyaw_rad = dyaw;
  return r;
}
}  // namespace

TEST(MotionModel, DefaultsAreTheAblationsChoice) {
  const aerloc::OdometryMotionModelParams p;  // docs/results/motion_noise.md
  EXPECT_NEAR(p.sigma_yaw_rad, 2.0 * kPi / 180.0, 1e-12);
  EXPECT_DOUBLE_EQ(p.sigma_xy_m, 1.5);  // its rerun, docs/results/tracking_2026-12-24
  EXPECT_EQ(p.noise, aerloc::MotionNoise::kFixed);
  EXPECT_GT(p.failure_inflation, 1.0);
  EXPECT_EQ(p.failure_prior, aerloc::MotionPrior::kRecentMean);  // docs/odometry.md
  EXPECT_EQ(p.failure_window, 10);  // docs/odometry.md, "When odometry fails"
}

// The paper's noise (10 m, 5°), which the tests below check the spread of.
aerloc::OdometryMotionModelParams paper_noise() {
  aerloc::OdometryMotionModelParams p;
  p.sigma_xy_m = 10.0;
  p.sigma_yaw_rad = 5.0 * kPi / 180.0;
  return p;
}

TEST(MotionModel, NoiseFreeMotionIsRotatedByPreviousYaw) {
  aerloc::OdometryMotionModelParams params;
  params.sigma_xy_m = 0;
  params.sigma_yaw_rad = 0;
  aerloc::OdometryMotionModel model(params);
  std::mt19937_64 rng(3);
  // Flying north (yaw = π/2): forward is +y, left is −x.
  aerloc::Particles p = cloud(1, 100.0, 200.0, kPi / 2);
  model.apply(p, odo(10.0, 2.0, 0.1), rng);
  EXPECT_NEAR(p.x[0], 100.0 - 2.0, 1e-12);
  EXPECT_NEAR(p.y[0], 200.0 + 10.0, 1e-12);
  EXPECT_NEAR(p.yaw[0], kPi / 2 + 0.1, 1e-12);
  // General yaw: p += R(yaw_{t−1})·(forward, left), using the yaw BEFORE the rotation.
  p = cloud(1, 0.0, 0.0, 0.5);
  model.apply(p, odo(10.0, -3.0, 1.0), rng);
  EXPECT_NEAR(p.x[0], std::cos(0.5) * 10.0 + std::sin(0.5) * 3.0, 1e-12);
  EXPECT_NEAR(p.y[0], std::sin(0.5) * 10.0 - std::cos(0.5) * 3.0, 1e-12);
  EXPECT_NEAR(p.yaw[0], 1.5, 1e-12);
  // Yaw stays wrapped to (−π, π].
  p = cloud(1, 0.0, 0.0, 3.0);
  model.apply(p, odo(0.0, 0.0, 0.5), rng);
  EXPECT_NEAR(p.yaw[0], 3.5 - 2 * kPi, 1e-12);
}

TEST(MotionModel, NoiseHasTheConfiguredSpread) {
  aerloc::OdometryMotionModel model(paper_noise());  // σ_xy = 10 m, σ_yaw = 5°
  std::mt19937_64 rng(7);
  aerloc::Particles p = cloud(40000, 0.0, 0.0, 0.0);
  model.apply(p, odo(20.0, 0.0, 0.0), rng);
  EXPECT_NEAR(p.x.mean(), 20.0, 0.3);
  EXPECT_NEAR(p.y.mean(), 0.0, 0.3);
  EXPECT_NEAR(stddev(p.x), 10.0, 0.3);
  EXPECT_NEAR(stddev(p.y), 10.0, 0.3);
  EXPECT_NEAR(stddev(p.yaw), 5.0 * kPi / 180.0, 0.003);
}

TEST(MotionModel, FailureUsesTheRecentMotionWithInflatedNoise) {
  aerloc::OdometryMotionModel model(paper_noise());
  std::mt19937_64 rng(11);
  aerloc::Particles p = cloud(40000, 0.0, 0.0, 0.0);
  model.apply(p, odo(30.0, 0.0, 0.0), rng);  // remembered
  p = cloud(40000, 0.0, 0.0, 0.0);
  model.apply(p, odo(0.0, 0.0, 0.0, /*valid=*/false), rng);
  EXPECT_NEAR(model.last_applied().forward_m, 30.0, 1e-12);
  EXPECT_NEAR(p.x.mean(), 30.0, 1.0);
  EXPECT_NEAR(stddev(p.x), 30.0, 1.0);  // 3 × 10 m
  EXPECT_NEAR(stddev(p.yaw), 3 * 5.0 * kPi / 180.0, 0.01);
}

TEST(MotionModel, FailurePriorIsTheMeanOfTheLastWindowValidSteps) {
  aerloc::OdometryMotionModelParams params;
  params.sigma_xy_m = 0;
  params.sigma_yaw_rad = 0;
  params.failure_window = 4;
  aerloc::OdometryMotionModel model(params);
  std::mt19937_64 rng(2);
  aerloc::Particles p = cloud(1, 0.0, 0.0, 0.0);
  // Six valid steps: only the last four count. Their turns alternate, so repeating the last one
  // (+0.2 rad) would turn the estimate in circles; their mean turns it by 0.
  const double turns[] = {0.9, 0.9, -0.2, 0.2, -0.2, 0.2};
  const double forwards[] = {100.0, 100.0, 8.0, 10.0, 12.0, 10.0};
  for (int i = 0; i < 6; ++i) model.apply(p, odo(forwards[i], 1.0, turns[i]), rng);
  p = cloud(1, 0.0, 0.0, 0.0);
  model.apply(p, odo(99.0, 99.0, 1.0, /*valid=*/false), rng);  // invalid values are ignored
  EXPECT_NEAR(model.last_applied().forward_m, 10.0, 1e-12);
  EXPECT_NEAR(model.last_applied().left_m, 1.0, 1e-12);
  EXPECT_NEAR(model.last_applied().dyaw_rad, 0.0, 1e-12);
  EXPECT_NEAR(p.x[0], 10.0, 1e-12);
  EXPECT_NEAR(p.y[0], 1.0, 1e-12);
  // A failure adds nothing to the window: the next failure applies the same motion.
  model.apply(p, odo(0.0, 0.0, 0.0, false), rng);
  EXPECT_NEAR(p.x[0], 20.0, 1e-12);
  EXPECT_NEAR(p.yaw[0], 0.0, 1e-12);
  // Window 1 repeats the last valid step (the rule before 2026-12-22); before any valid step
  // a failure holds still.
  params.failure_window = 1;
  aerloc::OdometryMotionModel last(params);
  last.apply(p, odo(0.0, 0.0, 0.0, false), rng);
  EXPECT_NEAR(last.last_applied().forward_m, 0.0, 1e-12);
  for (int i = 0; i < 6; ++i) last.apply(p, odo(forwards[i], 1.0, turns[i]), rng);
  last.apply(p, odo(0.0, 0.0, 0.0, false), rng);
  EXPECT_NEAR(last.last_applied().dyaw_rad, 0.2, 1e-12);
  EXPECT_NEAR(last.last_applied().forward_m, 10.0, 1e-12);
  // reset() forgets the window.
  last.reset();
  last.apply(p, odo(0.0, 0.0, 0.0, false), rng);
  EXPECT_NEAR(last.last_applied().forward_m, 0.0, 1e-12);
}

TEST(MotionModel, RefusesAnEmptyFailureWindow) {
  aerloc::OdometryMotionModelParams params;
  params.failure_window = 0;
  EXPECT_THROW(aerloc::OdometryMotionModel{params}, std::invalid_argument);
}

TEST(MotionModel, FailureWithZeroPriorHoldsStill) {
  aerloc::OdometryMotionModelParams params;
  params.failure_prior = aerloc::MotionPrior::kZero;
  aerloc::OdometryMotionModel model(params);
  std::mt19937_64 rng(5);
  aerloc::Particles p = cloud(20000, 0.0, 0.0, 0.0);
  model.apply(p, odo(30.0, 0.0, 0.0), rng);
  p = cloud(20000, 0.0, 0.0, 0.0);
  model.apply(p, odo(99.0, 99.0, 1.0, false), rng);  // values of invalid odometry are ignored
  EXPECT_NEAR(p.x.mean(), 0.0, 1.0);
  EXPECT_NEAR(p.yaw.mean(), 0.0, 0.01);
}

TEST(MotionModel, OdometryNoiseGrowsWithTheMotionAndFewerInliers) {
  aerloc::OdometryMotionModelParams params;
  params.noise = aerloc::MotionNoise::kOdometry;
  params.sigma_xy_m = 2.0;
  params.sigma_yaw_rad = 1.0 * kPi / 180.0;
  params.sigma_xy_per_m = 0.1;
  params.sigma_yaw_per_rad = 0.1;
  params.reference_inliers = 100;
  aerloc::OdometryMotionModel model(params);
  aerloc::OdometryResult u = odo(30.0, 40.0, 0.5);  // 50 m, 0.5 rad
  u.inliers = 400;  // plenty: the floors plus the motion's share
  EXPECT_NEAR(model.sigmas(u).first, 2.0 + 5.0, 1e-12);
  EXPECT_NEAR(model.sigmas(u).second, kPi / 180.0 + 0.05, 1e-12);
  u.inliers = 25;  // a quarter of the reference: twice the noise
  EXPECT_NEAR(model.sigmas(u).first, 2.0 * 7.0, 1e-12);
  u.inliers = 0;
  EXPECT_TRUE(std::isfinite(model.sigmas(u).first));
  // The particles get it: a still step with many inliers spreads by the floor only.
  std::mt19937_64 rng(3);
  aerloc::Particles p = cloud(40000, 0.0, 0.0, 0.0);
  aerloc::OdometryResult still = odo(0.0, 0.0, 0.0);
  still.inliers = 400;
  model.apply(p, still, rng);
  EXPECT_NEAR(stddev(p.x), 2.0, 0.05);
  EXPECT_NEAR(stddev(p.yaw), kPi / 180.0, 0.001);
  // A failure repeats the last valid step's noise, inflated.
  p = cloud(40000, 0.0, 0.0, 0.0);
  model.apply(p, odo(0.0, 0.0, 0.0, false), rng);
  EXPECT_NEAR(stddev(p.x), 3 * 2.0, 0.15);
  // Fixed noise ignores the odometry's quality.
  EXPECT_NEAR(aerloc::OdometryMotionModel(paper_noise()).sigmas(u).first, 10.0, 1e-12);
}

TEST(MotionModel, ShrunkTurnKeepsASustainedTurnAndDropsANoisyOne) {
  aerloc::OdometryMotionModelParams params;
  params.sigma_xy_m = 0;
  params.sigma_yaw_rad = 0;
  params.failure_window = 4;
  params.failure_prior = aerloc::MotionPrior::kRecentMeanShrunkTurn;
  std::mt19937_64 rng(2);
  aerloc::Particles p = cloud(1, 0.0, 0.0, 0.0);
  // A loiter: turns 0.09, 0.11, 0.10, 0.10: m = 0.1, s² = 0.0002/3, SE² = s²/4 = 1/60000, so
  // m·(1 − SE²/m²) = 0.1 − (1/60000)/0.1 = 0.1 − 1/6000.
  aerloc::OdometryMotionModel loiter(params);
  for (double turn : {0.09, 0.11, 0.10, 0.10}) loiter.apply(p, odo(5.0, 0.0, turn), rng);
  loiter.apply(p, odo(0.0, 0.0, 0.0, false), rng);
  EXPECT_NEAR(loiter.last_applied().dyaw_rad, 0.1 - 1.0 / 6000.0, 1e-12);
  EXPECT_NEAR(loiter.last_applied().forward_m, 5.0, 1e-12);
  // Noisy turns with a small mean: 0.3, −0.2, 0.25, −0.15 (mean 0.05, SE ≈ 0.13 > m): dropped.
  aerloc::OdometryMotionModel noisy(params);
  for (double turn : {0.3, -0.2, 0.25, -0.15}) noisy.apply(p, odo(5.0, 0.0, turn), rng);
  noisy.apply(p, odo(0.0, 0.0, 0.0, false), rng);
  EXPECT_DOUBLE_EQ(noisy.last_applied().dyaw_rad, 0.0);
  // The plain mean keeps it.
  params.failure_prior = aerloc::MotionPrior::kRecentMean;
  aerloc::OdometryMotionModel mean(params);
  for (double turn : {0.3, -0.2, 0.25, -0.15}) mean.apply(p, odo(5.0, 0.0, turn), rng);
  mean.apply(p, odo(0.0, 0.0, 0.0, false), rng);
  EXPECT_NEAR(mean.last_applied().dyaw_rad, 0.05, 1e-12);
  // One valid step has no spread to judge its turn by: the turn is dropped, the motion kept.
  params.failure_prior = aerloc::MotionPrior::kRecentMeanShrunkTurn;
  aerloc::OdometryMotionModel single(params);
  single.apply(p, odo(7.0, 0.0, 0.2), rng);
  single.apply(p, odo(0.0, 0.0, 0.0, false), rng);
  EXPECT_DOUBLE_EQ(single.last_applied().dyaw_rad, 0.0);
  EXPECT_NEAR(single.last_applied().forward_m, 7.0, 1e-12);
}
