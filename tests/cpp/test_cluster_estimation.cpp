// Copyright aerloc authors.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <map>
#include <random>
#include <string>
#include <vector>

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

namespace {
// cluster_particles() written out the slow, obvious way: cells in a map by key, adjacency by
// comparing every pair of cells' indices, components grown from the seeds in key order. The
// order of the sums (cells in key order, a cell's particles in index order) and the final
// std::sort are part of what the result is, down to the last bit and the order of ties, so they
// are the same here; how cells are found, sorted and connected is not.
std::vector<aerloc::Cluster> reference_clusters(const aerloc::Particles& p, const Eigen::ArrayXd& w,
                                                const aerloc::ClusterEstimationParams& params) {
  struct RefCell {
    aerloc::Cell cell;
    std::vector<int> members;  // ascending particle index
    double weight = 0;
    int label = -1;
  };
  std::map<uint64_t, RefCell> by_key;
  for (int i = 0; i < p.size(); ++i) {
    const aerloc::Cell c = aerloc::cell_of(p.x[i], p.y[i], p.yaw[i], params.cells);
    if (!c.valid || !std::isfinite(w[i])) continue;
    RefCell& rc = by_key[aerloc::pack_cell(c.i, c.j, c.k)];
    rc.cell = c;
    rc.members.push_back(i);
    rc.weight += w[i];
  }
  std::vector<RefCell> cells;
  for (auto& [key, rc] : by_key) cells.push_back(rc);
  if (cells.empty()) return {};
  std::vector<double> sorted;
  for (const RefCell& rc : cells) sorted.push_back(rc.weight);
  std::sort(sorted.begin(), sorted.end());
  const double threshold =
      sorted[static_cast<size_t>(params.cell_weight_quantile * static_cast<double>(cells.size() - 1))];
  const int yaw_count = aerloc::yaw_cells(params.cells);
  auto touch = [&](const RefCell& a, const RefCell& b) {
    const int dk = ((a.cell.k - b.cell.k) % yaw_count + yaw_count) % yaw_count;
    return std::abs(a.cell.i - b.cell.i) <= 1 && std::abs(a.cell.j - b.cell.j) <= 1 &&
           (dk == 0 || dk == 1 || dk == yaw_count - 1) && &a != &b;
  };
  std::vector<bool> heavy(cells.size());
  for (size_t c = 0; c < cells.size(); ++c) heavy[c] = cells[c].weight > threshold;
  int count = 0;
  if (std::find(heavy.begin(), heavy.end(), true) == heavy.end()) {
    for (RefCell& rc : cells) rc.label = 0;
    count = 1;
  } else {
    // Components of the heavy cells, numbered by their first cell in key order.
    for (size_t seed = 0; seed < cells.size(); ++seed) {
      if (!heavy[seed] || cells[seed].label >= 0) continue;
      const int id = count++;
      std::vector<size_t> frontier{seed};
      cells[seed].label = id;
      for (size_t f = 0; f < frontier.size(); ++f)
        for (size_t c = 0; c < cells.size(); ++c)
          if (heavy[c] && cells[c].label < 0 && touch(cells[frontier[f]], cells[c])) {
            cells[c].label = id;
            frontier.push_back(c);
          }
    }
    // A light cell joins the lowest-numbered component that it touches, if any.
    for (size_t c = 0; c < cells.size(); ++c) {
      if (heavy[c]) continue;
      for (size_t h = 0; h < cells.size(); ++h)
        if (heavy[h] && touch(cells[c], cells[h]) && (cells[c].label < 0 || cells[h].label < cells[c].label))
          cells[c].label = cells[h].label;
    }
  }
  std::vector<aerloc::Cluster> clusters(static_cast<size_t>(count));
  std::vector<double> sx(count), sy(count), ss(count), sc(count);
  for (const RefCell& rc : cells) {
    if (rc.label < 0) continue;
    aerloc::Cluster& cl = clusters[static_cast<size_t>(rc.label)];
    for (int i : rc.members) {
      cl.weight += w[i];
      sx[rc.label] += w[i] * p.x[i];
      sy[rc.label] += w[i] * p.y[i];
      ss[rc.label] += w[i] * std::sin(p.yaw[i]);
      sc[rc.label] += w[i] * std::cos(p.yaw[i]);
      ++cl.particles;
    }
  }
  for (int id = 0; id < count; ++id) {
    aerloc::Cluster& cl = clusters[static_cast<size_t>(id)];
    if (cl.weight > 0.0) {
      cl.x = sx[id] / cl.weight;
      cl.y = sy[id] / cl.weight;
      cl.yaw = aerloc::wrap_angle(std::atan2(ss[id], sc[id]));
    }
  }
  for (const RefCell& rc : cells) {
    if (rc.label < 0) continue;
    aerloc::Cluster& cl = clusters[static_cast<size_t>(rc.label)];
    for (int i : rc.members) {
      const Eigen::Vector3d d(p.x[i] - cl.x, p.y[i] - cl.y, aerloc::wrap_angle(p.yaw[i] - cl.yaw));
      cl.covariance.noalias() += w[i] * d * d.transpose();
    }
  }
  for (aerloc::Cluster& cl : clusters)
    if (cl.weight > 0.0) cl.covariance /= cl.weight;
  std::sort(clusters.begin(), clusters.end(),
            [](const aerloc::Cluster& a, const aerloc::Cluster& b) { return a.weight > b.weight; });
  return clusters;
}

// Bit for bit: every number, and the order of the clusters.
void expect_identical(const std::vector<aerloc::Cluster>& got, const std::vector<aerloc::Cluster>& want,
                      const std::string& what) {
  ASSERT_EQ(got.size(), want.size()) << what;
  for (size_t c = 0; c < got.size(); ++c) {
    const aerloc::Cluster &a = got[c], &b = want[c];
    const double av[] = {a.weight, a.x, a.y, a.yaw}, bv[] = {b.weight, b.x, b.y, b.yaw};
    EXPECT_EQ(std::memcmp(av, bv, sizeof av), 0) << what << ", cluster " << c << ": weight " << a.weight
                                                 << " vs " << b.weight << ", x " << a.x << " vs " << b.x;
    EXPECT_EQ(a.particles, b.particles) << what << ", cluster " << c;
    EXPECT_EQ(std::memcmp(a.covariance.data(), b.covariance.data(), 9 * sizeof(double)), 0)
        << what << ", cluster " << c;
  }
}
}  // namespace

TEST(ClusterEstimation, SameClustersBitForBitAsTheBruteForceReference) {
  std::mt19937_64 rng(14);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  aerloc::ClusterEstimationParams defaults;
  aerloc::ClusterEstimationParams coarse_yaw;  // 3 yaw cells
  coarse_yaw.cells.yaw_rad = 2.0 * kPi / 3.0;
  aerloc::ClusterEstimationParams two_yaw;  // 2 yaw cells: k − 1 and k + 1 are the same cell
  two_yaw.cells.yaw_rad = kPi;
  aerloc::ClusterEstimationParams one_yaw;  // yaw ignored
  one_yaw.cells.yaw_rad = 2.0 * kPi;
  aerloc::ClusterEstimationParams odd;  // 7° cells (a narrower last one), 10 m, median threshold
  odd.cells = {10.0, 7.0 * kPi / 180.0};
  odd.cell_weight_quantile = 0.5;
  const std::pair<const char*, aerloc::ClusterEstimationParams> params[] = {
      {"defaults", defaults}, {"3 yaw cells", coarse_yaw}, {"2 yaw cells", two_yaw}, {"1 yaw cell", one_yaw},
      {"10 m, 7°, median", odd}};
  for (int trial = 0; trial < 6; ++trial) {
    aerloc::Particles p;
    std::string cloud;
    if (trial % 3 == 0) {  // spread over 2 km × 2 km across the origin (negative cell indices)
      cloud = "spread";
      p.resize(3000);
      for (int i = 0; i < p.size(); ++i) {
        p.x[i] = -1000.0 + 2000.0 * u(rng);
        p.y[i] = -1000.0 + 2000.0 * u(rng);
        p.yaw[i] = aerloc::wrap_angle(2.0 * kPi * u(rng));
      }
    } else if (trial % 3 == 1) {  // tight, on the origin and across yaw ±π
      cloud = "tight";
      add_blob(p, 2000, 3.0, -2.0, kPi - 0.01, 8.0, 0.05, rng);
    } else {  // three hypotheses and a thin background
      cloud = "mixture";
      add_blob(p, 600, 500.0, 500.0, 0.5, 10.0, 0.1, rng);
      add_blob(p, 400, 540.0, 510.0, -kPi + 0.02, 6.0, 0.05, rng);
      add_blob(p, 300, -800.0, 200.0, 2.0, 15.0, 0.3, rng);
      aerloc::Particles background;
      background.resize(300);
      for (int i = 0; i < 300; ++i) {
        background.x[i] = -1500.0 + 3000.0 * u(rng);
        background.y[i] = -1500.0 + 3000.0 * u(rng);
        background.yaw[i] = aerloc::wrap_angle(2.0 * kPi * u(rng));
      }
      const int start = p.size();
      aerloc::Particles q = p;
      p.resize(start + 300);
      p.x << q.x, background.x;
      p.y << q.y, background.y;
      p.yaw << q.yaw, background.yaw;
    }
    // Uniform weights (many clusters of equal weight: the order of ties) and random ones, with
    // a few particles that join no cell.
    Eigen::ArrayXd random(p.size());
    for (int i = 0; i < p.size(); ++i) random[i] = u(rng);
    random /= random.sum();
    random[5] = std::nan("");
    p.y[7] = INFINITY;
    for (const Eigen::ArrayXd& w : {uniform_weights(p.size()), random})
      for (const auto& [name, prm] : params) {
        const std::string what = cloud + ", " + name + (w[5] == w[6] ? ", uniform" : ", random");
        expect_identical(aerloc::cluster_particles(p, w, prm), reference_clusters(p, w, prm), what);
      }
  }
}
