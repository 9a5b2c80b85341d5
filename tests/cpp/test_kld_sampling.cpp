// Copyright aerloc authors.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "aerloc/kld_sampling.hpp"

namespace {
constexpr double kPi = 3.14159265358979323846;

aerloc::Particles cloud(int n, double sigma_xy, double sigma_yaw, uint64_t seed) {
  aerloc::Particles p;
  p.resize(n);
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> normal(0.0, 1.0);
  for (int i = 0; i < n; ++i) {
    p.x[i] = 500.0 + sigma_xy * normal(rng);
    p.y[i] = 500.0 + sigma_xy * normal(rng);
    p.yaw[i] = aerloc::wrap_angle(sigma_yaw * normal(rng));
  }
  p.log_weight.setConstant(-std::log(static_cast<double>(n)));
  return p;
}
}  // namespace

TEST(KldSampling, BelugasPublishedSampleSizes) {
  // Beluga's kld_condition tests: ε = 0.01 and two quantiles, 3 and 100 occupied bins.
  EXPECT_EQ(aerloc::kld_sample_size(3, 0.01, 1.2816), 228);
  EXPECT_EQ(aerloc::kld_sample_size(100, 0.01, 1.2816), 5871);
  EXPECT_EQ(aerloc::kld_sample_size(3, 0.01, 2.3263), 462);
  EXPECT_EQ(aerloc::kld_sample_size(100, 0.01, 2.3263), 6733);
}

TEST(KldSampling, SampleSizeGrowsWithTheBinsAndShrinksWithEpsilon) {
  EXPECT_EQ(aerloc::kld_sample_size(0, 0.05, 2.3263), 1);
  EXPECT_EQ(aerloc::kld_sample_size(1, 0.05, 2.3263), 1);
  int previous = 1;
  for (int k = 2; k < 5000; k += 37) {
    const int n = aerloc::kld_sample_size(k, 0.05, 2.3263);
    EXPECT_GT(n, previous) << k;
    previous = n;
  }
  EXPECT_LT(aerloc::kld_sample_size(100, 0.1, 2.3263), aerloc::kld_sample_size(100, 0.05, 2.3263));
  EXPECT_THROW(aerloc::kld_sample_size(10, 0.0, 2.0), std::invalid_argument);
  EXPECT_THROW(aerloc::kld_sample_size(10, 0.05, std::nan("")), std::invalid_argument);
}

TEST(KldSampling, ParticleCountFollowsTheCloudWithinTheBounds) {
  aerloc::KldParams params;  // 2000–20000, 20 m × 10° bins
  // A tracked cloud (σ 5 m, 2°) occupies a handful of bins: the minimum.
  const aerloc::Particles tight = cloud(20000, 5.0, 2.0 * kPi / 180.0, 1);
  EXPECT_EQ(aerloc::kld_particle_count(tight, tight.log_weight.exp(), params), 2000);
  // A cloud over 4 km and all headings occupies thousands: the maximum.
  const aerloc::Particles wide = cloud(20000, 1000.0, 3.0, 2);
  EXPECT_EQ(aerloc::kld_particle_count(wide, wide.log_weight.exp(), params), 20000);
  // In between, the count is the formula for the bins a draw of max_particles occupies.
  const aerloc::Particles medium = cloud(20000, 40.0, 5.0 * kPi / 180.0, 3);
  const int n = aerloc::kld_particle_count(medium, medium.log_weight.exp(), params);
  EXPECT_GT(n, 2000);
  EXPECT_LT(n, 20000);
  // Only the weighted particles count: the same wide cloud with all weight on the first 10.
  Eigen::ArrayXd w = Eigen::ArrayXd::Zero(20000);
  w.head(10).setConstant(0.1);
  EXPECT_EQ(aerloc::kld_particle_count(wide, w, params), 2000);
  params.min_particles = 1;
  EXPECT_EQ(aerloc::kld_particle_count(wide, w, params), aerloc::kld_sample_size(10, params.epsilon, params.z));
  // A minimum above the maximum is the maximum (aerloc_node --particles 1000 with KLD's default floor).
  params.min_particles = 5000;
  params.max_particles = 1000;
  EXPECT_EQ(aerloc::kld_particle_count(wide, w, params), 1000);
}

TEST(KldSampling, NonFiniteParticlesOccupyNoBin) {
  aerloc::Particles p = cloud(1000, 1000.0, 3.0, 4);
  p.x.setConstant(std::nan(""));
  aerloc::KldParams params;
  params.min_particles = 1;
  EXPECT_EQ(aerloc::kld_particle_count(p, p.log_weight.exp(), params), 1);
}
