// Copyright aerloc authors.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "aerloc/cluster_estimation.hpp"

namespace {
constexpr double kPi = 3.14159265358979323846;

// n particles around (x, y, yaw) with the given spreads, appended to p.
void add_blob(aerloc::Particles& p, int n, double x, double y, double yaw, double sigma_xy, double sigma_yaw,
              std::mt19937_64& rng) {
  std::normal_distribution<double> normal(0.0, 1.0);
  const int start = p.size();
  aerloc::Particles q = p;
  p.resize(start + n);
  p.x.head(start) = q.x;
  p.y.head(start) = q.y;
  p.yaw.head(start) = q.yaw;
  for (int i = start; i < start + n; ++i) {
    p.x[i] = x + sigma_xy * normal(rng);
    p.y[i] = y + sigma_xy * normal(rng);
    p.yaw[i] = aerloc::wrap_angle(yaw + sigma_yaw * normal(rng));
  }
}

Eigen::ArrayXd uniform_weights(int n) { return Eigen::ArrayXd::Constant(n, 1.0 / n); }
}  // namespace

TEST(ClusterEstimation, TwoHypothesesGiveTheHeavierOneNotTheMidpoint) {
  std::mt19937_64 rng(1);
  aerloc::Particles p;
  add_blob(p, 3000, 1000.0, 1000.0, 0.5, 8.0, 0.03, rng);  // 60 % of the particles
  add_blob(p, 2000, 1600.0, 1300.0, -2.0, 8.0, 0.03, rng);
  const std::vector<aerloc::Cluster> clusters = aerloc::cluster_particles(p, uniform_weights(p.size()));
  ASSERT_GE(clusters.size(), 2u);
  const aerloc::Cluster& best = clusters.front();
  EXPECT_NEAR(best.x, 1000.0, 1.0);
  EXPECT_NEAR(best.y, 1000.0, 1.0);
  EXPECT_NEAR(best.yaw, 0.5, 0.01);
  EXPECT_NEAR(best.weight, 0.6, 0.02);
  EXPECT_NEAR(std::sqrt(best.covariance(0, 0)), 8.0, 1.0);
  EXPECT_NEAR(clusters[1].x, 1600.0, 1.0);
  EXPECT_NEAR(clusters[1].weight, 0.4, 0.02);
  // Weight, not particle count, decides: the smaller blob carrying 70 % of the weight wins.
  Eigen::ArrayXd w(p.size());
  w.head(3000).setConstant(0.3 / 3000);
  w.tail(2000).setConstant(0.7 / 2000);
  const aerloc::Cluster heavy = aerloc::cluster_particles(p, w).front();
  EXPECT_NEAR(heavy.x, 1600.0, 1.0);
  EXPECT_NEAR(heavy.weight, 0.7, 0.02);
}

TEST(ClusterEstimation, OneTightCloudIsOneClusterWithAllTheWeight) {
  std::mt19937_64 rng(2);
  aerloc::Particles p;
  add_blob(p, 2000, 700.0, 300.0, 3.1, 6.0, 0.03, rng);  // straddles cells and ±π
  const std::vector<aerloc::Cluster> clusters = aerloc::cluster_particles(p, uniform_weights(p.size()));
  ASSERT_FALSE(clusters.empty());
  EXPECT_GT(clusters.front().weight, 0.97);
  EXPECT_NEAR(std::abs(aerloc::wrap_angle(clusters.front().yaw - 3.1)), 0.0, 0.01);
  EXPECT_LT(clusters.front().covariance(2, 2), 0.002);  // yaw residuals wrapped
}

TEST(ClusterEstimation, UniformCloudHasNoDominantCluster) {
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  aerloc::Particles p;
  p.resize(20000);
  for (int i = 0; i < p.size(); ++i) {
    p.x[i] = 5000.0 * u(rng);
    p.y[i] = 5000.0 * u(rng);
    p.yaw[i] = aerloc::wrap_angle(2 * kPi * u(rng));
  }
  const Eigen::ArrayXd w = uniform_weights(p.size());
  const std::vector<aerloc::Cluster> clusters = aerloc::cluster_particles(p, w);
  // Nearly every cell holds one particle; the few that hold two are the "heavy" ones: hundreds
  // of clusters of a few particles, none with any real share of the weight.
  ASSERT_GT(clusters.size(), 100u);
  EXPECT_LT(clusters.front().weight, 0.002);
  // When no cell outweighs another, the whole set is the one (wide) hypothesis.
  aerloc::Particles grid_cloud;
  grid_cloud.resize(400);
  for (int i = 0; i < 400; ++i) {
    grid_cloud.x[i] = 100.0 * (i % 20) + 5.0;
    grid_cloud.y[i] = 100.0 * (i / 20) + 5.0;
    grid_cloud.yaw[i] = 0.0;
  }
  const std::vector<aerloc::Cluster> whole = aerloc::cluster_particles(grid_cloud, uniform_weights(400));
  ASSERT_EQ(whole.size(), 1u);
  EXPECT_NEAR(whole.front().weight, 1.0, 1e-9);
  EXPECT_GT(std::sqrt(whole.front().covariance(0, 0)), 500.0);
  // After an update that favours nothing in particular, many small clusters, none heavy.
  Eigen::ArrayXd v(p.size());
  for (int i = 0; i < p.size(); ++i) v[i] = u(rng);
  v /= v.sum();
  const std::vector<aerloc::Cluster> noisy = aerloc::cluster_particles(p, v);
  EXPECT_GT(noisy.size(), 100u);
  EXPECT_LT(noisy.front().weight, 0.05);
}

TEST(ClusterEstimation, NonFiniteParticlesJoinNoCluster) {
  std::mt19937_64 rng(4);
  aerloc::Particles p;
  add_blob(p, 1000, 100.0, 100.0, 0.0, 5.0, 0.02, rng);
  Eigen::ArrayXd w = uniform_weights(p.size());
  p.x[0] = std::nan("");
  p.y[1] = INFINITY;
  w[2] = std::nan("");
  const std::vector<aerloc::Cluster> clusters = aerloc::cluster_particles(p, w);
  ASSERT_FALSE(clusters.empty());
  EXPECT_TRUE(std::isfinite(clusters.front().x));
  EXPECT_TRUE(clusters.front().covariance.allFinite());
  EXPECT_EQ(clusters.front().particles, 997);
  p.x.setConstant(std::nan(""));
  EXPECT_TRUE(aerloc::cluster_particles(p, w).empty());
}

TEST(ClusterEstimation, ClusterIsTheWeightedMeanAndCovarianceOfItsParticles) {
  aerloc::Particles p;
  p.resize(4);
  p.x << 0, 2, 0, 2;
  p.y << 0, 0, 4, 4;
  p.yaw << kPi - 0.1, -kPi + 0.1, kPi - 0.1, -kPi + 0.1;
  // Two cells (either side of ±π) of equal weight: no cell stands out, one cluster of all four.
  const std::vector<aerloc::Cluster> all = aerloc::cluster_particles(p, uniform_weights(4));
  ASSERT_EQ(all.size(), 1u);
  const aerloc::Cluster& c = all.front();
  EXPECT_NEAR(c.x, 1.0, 1e-12);
  EXPECT_NEAR(c.y, 2.0, 1e-12);
  EXPECT_NEAR(std::abs(c.yaw), kPi, 1e-9);
  EXPECT_NEAR(c.covariance(0, 0), 1.0, 1e-12);
  EXPECT_NEAR(c.covariance(1, 1), 4.0, 1e-12);
  EXPECT_NEAR(c.covariance(2, 2), 0.01, 1e-9);
  EXPECT_NEAR(c.weight, 1.0, 1e-12);
  EXPECT_EQ(c.particles, 4);
  // Weighted: three quarters of the weight on the first particle pulls the mean towards it.
  Eigen::ArrayXd w(4);
  w << 0.7, 0.1, 0.1, 0.1;
  p.x << 0, 2, 0, 2;
  p.y << 0, 0, 2, 2;
  p.yaw.setZero();
  const aerloc::Cluster weighted = aerloc::cluster_particles(p, w).front();  // one cell
  EXPECT_NEAR(weighted.x, 0.4, 1e-12);
  EXPECT_NEAR(weighted.y, 0.4, 1e-12);
  EXPECT_NEAR(weighted.covariance(0, 0), 0.7 * 0.16 + 0.1 * 2.56 + 0.1 * 0.16 + 0.1 * 2.56, 1e-12);
}
