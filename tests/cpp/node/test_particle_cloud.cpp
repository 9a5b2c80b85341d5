// Copyright aerloc authors.
//
// cpp/node/particle_cloud.hpp: the published cloud is a reproducible low-variance draw of the
// weighted particles, at most max_particles of them, and every value in it is finite.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <map>

#include "particle_cloud.hpp"

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

// n particles at x = i, y = -i, yaw = 0.001·i, with the given (unnormalised) log-weights.
aerloc::Particles particles(const std::vector<double>& log_weights) {
  aerloc::Particles p;
  const int n = static_cast<int>(log_weights.size());
  p.resize(n);
  for (int i = 0; i < n; ++i) {
    p.x[i] = i;
    p.y[i] = -i;
    p.yaw[i] = 0.001 * i;
    p.log_weight[i] = log_weights[static_cast<size_t>(i)];
  }
  return p;
}

std::map<int, int> copies(const aerloc::particles_t& c) {
  std::map<int, int> n;
  for (int j = 0; j < c.count; ++j) ++n[static_cast<int>(c.x[static_cast<size_t>(j)])];
  return n;
}

void expect_finite(const aerloc::particles_t& c) {
  ASSERT_EQ(c.x.size(), static_cast<size_t>(c.count));
  ASSERT_EQ(c.y.size(), static_cast<size_t>(c.count));
  ASSERT_EQ(c.yaw.size(), static_cast<size_t>(c.count));
  for (int j = 0; j < c.count; ++j) {
    EXPECT_TRUE(std::isfinite(c.x[j]) && std::isfinite(c.y[j]) && std::isfinite(c.yaw[j])) << j;
    EXPECT_TRUE(c.yaw[j] > -M_PI && c.yaw[j] <= M_PI) << c.yaw[j];
  }
}

TEST(ParticleCloud, CopiesFollowTheWeightsWithinOne) {
  // Weights 0.5, 0.25, 0.125, 0.125 (log space, unnormalised, far below zero).
  const aerloc::Particles p = particles({std::log(4.0) - 800, std::log(2.0) - 800, -800, -800});
  const aerloc::particles_t c = aerloc_node::particle_cloud(p, 42, 4, 7);
  EXPECT_EQ(c.utime, 42);
  EXPECT_EQ(c.total, 4);
  EXPECT_EQ(c.count, 4);
  const std::map<int, int> n = copies(c);
  EXPECT_EQ(n.at(0), 2);
  EXPECT_EQ(n.at(1), 1);
  EXPECT_EQ(n.count(2) + n.count(3), 1u);  // 0.125·4 = 0.5 each: one of the two
  // Drawn particles keep their whole state.
  for (int j = 0; j < c.count; ++j) EXPECT_EQ(c.y[j], -c.x[j]);
  for (int j = 0; j < c.count; ++j) EXPECT_NEAR(c.yaw[j], 0.001 * c.x[j], 1e-12);
}

TEST(ParticleCloud, AtMostMaxAndEachCopyCountWithinOneOfMw) {
  std::vector<double> lw(2000);
  for (size_t i = 0; i < lw.size(); ++i) lw[i] = -0.002 * static_cast<double>(i);
  const aerloc::Particles p = particles(lw);
  const aerloc::particles_t c = aerloc_node::particle_cloud(p, 1, 500, 3);
  EXPECT_EQ(c.count, 500);
  EXPECT_EQ(c.total, 2000);
  const Eigen::ArrayXd w = p.log_weight.exp() / p.log_weight.exp().sum();
  const std::map<int, int> n = copies(c);
  for (int i = 0; i < 2000; ++i) {
    const auto it = n.find(i);
    EXPECT_LE(std::fabs((it == n.end() ? 0 : it->second) - 500 * w[i]), 1.0 + 1e-9) << i;
  }
  // Fewer particles than the maximum: as many as there are.
  EXPECT_EQ(aerloc_node::particle_cloud(particles({0, 0, 0}), 1, 500, 3).count, 3);
}

TEST(ParticleCloud, ReproducibleForTheSameSeedAndUtime) {
  std::vector<double> lw(1000);
  for (size_t i = 0; i < lw.size(); ++i) lw[i] = std::sin(0.1 * static_cast<double>(i));
  const aerloc::Particles p = particles(lw);
  const aerloc::particles_t a = aerloc_node::particle_cloud(p, 5, 37, 9), b = aerloc_node::particle_cloud(p, 5, 37, 9);
  EXPECT_EQ(a.x, b.x);
  EXPECT_EQ(a.yaw, b.yaw);
  // Another offset for another utime (37 pointers over 1000 particles: the same draw would be a coincidence).
  EXPECT_NE(aerloc_node::particle_cloud(p, 6, 37, 9).x, a.x);
}

TEST(ParticleCloud, NonFiniteParticlesAreLeftOut) {
  aerloc::Particles p = particles({0, 0, 0, 0, 0, 0});
  p.x[0] = kNaN;
  p.y[1] = kInf;
  p.yaw[2] = -kInf;
  p.log_weight[3] = kNaN;
  p.log_weight[4] = kInf;
  const aerloc::particles_t c = aerloc_node::particle_cloud(p, 1, 100, 1);
  EXPECT_EQ(c.total, 6);
  EXPECT_EQ(c.count, 1);
  expect_finite(c);
  EXPECT_EQ(c.x[0], 5);
}

TEST(ParticleCloud, ZeroWeightsAreNeverDrawnAndAllZeroCountsEqually) {
  const aerloc::particles_t c = aerloc_node::particle_cloud(particles({-kInf, 0, -kInf, 0}), 1, 10, 1);
  EXPECT_EQ(c.count, 2);
  for (int j = 0; j < c.count; ++j) EXPECT_TRUE(c.x[j] == 1 || c.x[j] == 3) << c.x[j];
  const aerloc::particles_t all_zero = aerloc_node::particle_cloud(particles({-kInf, -kInf, -kInf}), 1, 3, 1);
  EXPECT_EQ(all_zero.count, 3);
  EXPECT_EQ(copies(all_zero).size(), 3u);
}

TEST(ParticleCloud, YawIsWrappedAndAnEmptyCloudIsEmpty) {
  aerloc::Particles p = particles({0});
  p.yaw[0] = 3 * M_PI;
  const aerloc::particles_t c = aerloc_node::particle_cloud(p, 1, 1, 1);
  ASSERT_EQ(c.count, 1);
  EXPECT_NEAR(c.yaw[0], M_PI, 1e-9);
  const aerloc::particles_t empty = aerloc_node::particle_cloud(aerloc::Particles{}, 1, 10, 1);
  EXPECT_EQ(empty.count, 0);
  EXPECT_EQ(empty.total, 0);
  EXPECT_TRUE(empty.x.empty());
}

}  // namespace
