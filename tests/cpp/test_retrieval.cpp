// Copyright aerloc authors.
#include "aerloc/retrieval.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <random>
#include <set>
#include <stdexcept>
#include <string>
#include <vector>

namespace {

constexpr double kPi = 3.141592653589793238462643383279502884;

// 12 × 9 nodes at 80 m, 8 bins, 16-D random unit-scale descriptors.
aerloc::DescriptorGrid random_grid(std::vector<float>* data_out = nullptr) {
  const int w = 12, h = 9, o = 8, d = 16;
  std::mt19937 rng(7);
  std::normal_distribution<float> normal(0.f, 8.f);
  std::vector<float> data(static_cast<size_t>(w) * h * o * d);
  for (float& v : data) v = normal(rng);
  if (data_out != nullptr) *data_out = data;
  return aerloc::DescriptorGrid(w, h, o, d, {500000.0, 80.0, 0.0, 4500000.0, 0.0, -80.0}, data);
}

Eigen::VectorXf stored(const aerloc::DescriptorGrid& grid, int i, int j, int k) {
  Eigen::VectorXf v(grid.dim());
  grid.descriptor(i, j, k, v.data());
  return v;
}

}  // namespace

TEST(NearestGridEntries, FindsTheEntryAQueryWasTakenFromFirst) {
  const aerloc::DescriptorGrid grid = random_grid();
  std::mt19937 rng(3);
  std::normal_distribution<float> noise(0.f, 0.5f);
  for (const auto& [i, j, k] : std::vector<std::array<int, 3>>{{0, 0, 0}, {11, 8, 7}, {5, 4, 3}}) {
    Eigen::VectorXf query = stored(grid, i, j, k);
    for (int d = 0; d < query.size(); ++d) query[d] += noise(rng);
    const auto matches = aerloc::nearest_grid_entries(grid, query, 10);
    ASSERT_EQ(matches.size(), 10u);
    EXPECT_DOUBLE_EQ(matches[0].x, grid.node_x(i));
    EXPECT_DOUBLE_EQ(matches[0].y, grid.node_y(j));
    EXPECT_NEAR(matches[0].yaw, aerloc::wrap_angle(2 * kPi * k / 8), 1e-12);
    EXPECT_NEAR(matches[0].distance, (query - stored(grid, i, j, k)).norm(), 1e-4);
    for (size_t m = 1; m < matches.size(); ++m) EXPECT_LE(matches[m - 1].distance, matches[m].distance);
  }
}

// Every entry's distance to `query`, from the decoded descriptors, in increasing order.
std::vector<float> sorted_distances(const aerloc::DescriptorGrid& grid, const Eigen::VectorXf& query) {
  std::vector<float> all;
  for (int j = 0; j < grid.height(); ++j)
    for (int i = 0; i < grid.width(); ++i)
      for (int k = 0; k < grid.orientations(); ++k) all.push_back((stored(grid, i, j, k) - query).norm());
  std::sort(all.begin(), all.end());
  return all;
}

TEST(NearestGridEntries, AgreesWithSortingEveryDistance) {
  const aerloc::DescriptorGrid grid = random_grid();
  Eigen::VectorXf query = Eigen::VectorXf::Constant(16, 1.5f);
  const std::vector<float> all = sorted_distances(grid, query);
  const auto matches = aerloc::nearest_grid_entries(grid, query, 40);
  ASSERT_EQ(matches.size(), 40u);
  for (size_t m = 0; m < matches.size(); ++m) EXPECT_NEAR(matches[m].distance, all[m], 1e-4) << m;
  // More than the grid holds: every entry, once.
  const auto every = aerloc::nearest_grid_entries(grid, query, 100000);
  ASSERT_EQ(every.size(), all.size());
  std::set<std::array<double, 3>> distinct;
  for (const auto& m : every) distinct.insert({m.x, m.y, m.yaw});
  EXPECT_EQ(distinct.size(), all.size());
}

TEST(NearestGridEntries, QuantisedGridsAgreeWithSortingTheirDecodedDistances) {
  // The scan fuses each dtype's decoding into the distance (DescriptorGrid::squared_distances):
  // the same nearest entries as the decoded descriptors give, read from int8 and int4 files.
  for (const aerloc::GridDtype dtype : {aerloc::GridDtype::kInt8, aerloc::GridDtype::kInt4}) {
    const std::string path = ::testing::TempDir() + "retrieval_" + aerloc::grid_dtype_name(dtype) + ".bin";
    aerloc::write_grid_file(path, random_grid(), dtype);
    const aerloc::DescriptorGrid grid = aerloc::DescriptorGrid::load(path);
    const Eigen::VectorXf query = stored(grid, 3, 2, 5) + Eigen::VectorXf::Constant(16, 0.75f);
    const std::vector<float> all = sorted_distances(grid, query);
    const auto matches = aerloc::nearest_grid_entries(grid, query, 30);
    ASSERT_EQ(matches.size(), 30u);
    EXPECT_DOUBLE_EQ(matches[0].x, grid.node_x(3));
    EXPECT_DOUBLE_EQ(matches[0].y, grid.node_y(2));
    for (size_t m = 0; m < matches.size(); ++m) EXPECT_NEAR(matches[m].distance, all[m], 1e-3) << m;
    std::remove(path.c_str());
  }
}

TEST(NearestGridEntries, RefusesAWrongSizeOrCount) {
  const aerloc::DescriptorGrid grid = random_grid();
  EXPECT_THROW(aerloc::nearest_grid_entries(grid, Eigen::VectorXf::Zero(8), 5), std::invalid_argument);
  EXPECT_THROW(aerloc::nearest_grid_entries(grid, Eigen::VectorXf::Zero(16), 0), std::invalid_argument);
}

TEST(RetrievalCandidates, AShareOfTheGridWithAFloor) {
  const aerloc::DescriptorGrid grid = random_grid();  // 864 entries
  aerloc::RetrievalSeedingParams p;
  EXPECT_EQ(aerloc::retrieval_candidates(grid, p), 50);  // 1% is 9: the floor
  p.share_of_entries = 0.1;
  EXPECT_EQ(aerloc::retrieval_candidates(grid, p), 87);
  p.min_candidates = 1;
  p.share_of_entries = 2.0;
  EXPECT_EQ(aerloc::retrieval_candidates(grid, p), 864);
}

// The nodes of `grid` inside `disc`, by brute force.
int nodes_inside(const aerloc::DescriptorGrid& grid, const aerloc::Disc& disc) {
  int n = 0;
  for (int j = 0; j < grid.height(); ++j)
    for (int i = 0; i < grid.width(); ++i) n += disc.contains(grid.node_x(i), grid.node_y(j));
  return n;
}

TEST(NearestGridEntries, WithinADiscScansOnlyTheNodesInsideIt) {
  const aerloc::DescriptorGrid grid = random_grid();
  const aerloc::Disc disc{grid.node_x(5), grid.node_y(4), 170.0};  // 2 spacings and a bit
  const int inside = nodes_inside(grid, disc);
  ASSERT_EQ(inside, 13);  // offsets (di, dj) with di² + dj² ≤ 4: (2, 1) is 179 m away
  const Eigen::VectorXf query = stored(grid, 0, 0, 0);  // a node far outside the disc
  const auto every = aerloc::nearest_grid_entries(grid, query, 100000, &disc);
  ASSERT_EQ(every.size(), static_cast<size_t>(inside * grid.orientations()));
  std::vector<float> want;
  for (int j = 0; j < grid.height(); ++j)
    for (int i = 0; i < grid.width(); ++i)
      if (disc.contains(grid.node_x(i), grid.node_y(j)))
        for (int k = 0; k < grid.orientations(); ++k) want.push_back((stored(grid, i, j, k) - query).norm());
  std::sort(want.begin(), want.end());
  for (size_t m = 0; m < every.size(); ++m) {
    EXPECT_TRUE(disc.contains(every[m].x, every[m].y)) << m;
    EXPECT_NEAR(every[m].distance, want[m], 1e-4) << m;
  }
  // A disc off the grid holds no node.
  const aerloc::Disc away{grid.node_x(0) - 1000.0, grid.node_y(0), 500.0};
  EXPECT_TRUE(aerloc::nearest_grid_entries(grid, query, 10, &away).empty());
}

TEST(RetrievalCandidates, WithinADiscAShareOfItsEntries) {
  const aerloc::DescriptorGrid grid = random_grid();
  const aerloc::Disc disc{grid.node_x(5), grid.node_y(4), 170.0};  // 13 nodes, 104 entries
  aerloc::RetrievalSeedingParams p;
  p.min_candidates = 1;
  p.share_of_entries = 0.1;
  EXPECT_EQ(aerloc::retrieval_candidates(grid, p, &disc), 11);  // ceil(10.4)
  EXPECT_EQ(aerloc::retrieval_candidates(grid, p), 87);         // of the whole grid's 864
}

TEST(SeedAroundMatches, WithinADiscTheSeededParticlesStayInsideIt) {
  const aerloc::DescriptorGrid grid = random_grid();
  const aerloc::Disc disc{grid.node_x(5), grid.node_y(4), 100.0};
  // A candidate on the rim: half of the draws around it (σ 40 m) fall outside, then onto the rim.
  const std::vector<aerloc::GridMatch> matches{{grid.node_x(5) + 100.0, grid.node_y(4), 0.0, 0.f}};
  aerloc::Particles particles;
  particles.resize(1000);
  particles.x.setConstant(disc.x);
  particles.y.setConstant(disc.y);
  particles.yaw.setZero();
  aerloc::RetrievalSeedingParams p;
  std::mt19937_64 rng(5);
  aerloc::seed_around_matches(particles, matches, grid, p, rng, &disc);
  int on_rim = 0;
  for (int n = 0; n < particles.size(); ++n) {
    const double r = std::hypot(particles.x[n] - disc.x, particles.y[n] - disc.y);
    ASSERT_LE(r, 100.0 + 1e-9);
    on_rim += r > 100.0 - 1e-9;
  }
  EXPECT_NEAR(on_rim, 400, 60);  // half of the 80% seeded
  EXPECT_EQ(aerloc::entries_within(grid, &disc), 5 * 8);  // the node and its 4 neighbours at 80 m
  EXPECT_EQ(aerloc::entries_within(grid), 12 * 9 * 8);
}

TEST(DrawUniform, StaysInsideTheDiscAndTheGridAndCoversTheirOverlap) {
  const aerloc::DescriptorGrid grid = random_grid();
  const aerloc::Bounds b = grid.bounds();
  const aerloc::Disc edge{b.min_x, 0.5 * (b.min_y + b.max_y), 200.0};  // half of it off the grid
  std::mt19937_64 rng(11);
  int upper = 0;
  const int draws = 4000;
  for (int n = 0; n < draws; ++n) {
    double x = 0, y = 0, yaw = 0;
    aerloc::draw_uniform(grid, rng, x, y, yaw, &edge);
    ASSERT_TRUE(edge.contains(x, y) && x >= b.min_x && x <= b.max_x) << x << ", " << y;
    ASSERT_TRUE(yaw >= -kPi && yaw <= kPi);
    upper += y > edge.y;
  }
  EXPECT_NEAR(static_cast<double>(upper) / draws, 0.5, 0.05);
  // No overlap: the disc's centre, clipped to the grid.
  const aerloc::Disc away{b.min_x - 1000.0, b.max_y + 50.0, 100.0};
  double x = 0, y = 0, yaw = 0;
  aerloc::draw_uniform(grid, rng, x, y, yaw, &away);
  EXPECT_DOUBLE_EQ(x, b.min_x);
  EXPECT_DOUBLE_EQ(y, b.max_y);
}

TEST(SeedAroundMatches, MostParticlesStartNearTheCandidatesTheRestAsTheyWere) {
  const aerloc::DescriptorGrid grid = random_grid();
  const std::vector<aerloc::GridMatch> matches = {{500160.0, 4499760.0, 0.5, 1.f}, {500720.0, 4499440.0, -2.0, 2.f}};
  aerloc::Particles particles;
  particles.resize(1000);
  particles.x.setConstant(1.0);
  particles.y.setConstant(2.0);
  particles.yaw.setConstant(0.0);
  particles.log_weight.setConstant(-100.0);
  aerloc::RetrievalSeedingParams p;  // 80% seeded, σ = 40 m, 22.5°
  std::mt19937_64 rng(1);
  aerloc::seed_around_matches(particles, matches, grid, p, rng);
  // Candidates take turns: particle n < 800 belongs to matches[n % 2]. A 2-D Gaussian puts
  // 98.9% within 3σ of its centre; yaw within 3σ holds 99.7%.
  const aerloc::Bounds b = grid.bounds();
  int within_3_sigma = 0;
  for (int n = 0; n < 800; ++n) {
    const aerloc::GridMatch& m = matches[n % 2];
    EXPECT_TRUE(particles.x[n] >= b.min_x && particles.x[n] <= b.max_x && particles.y[n] >= b.min_y &&
                particles.y[n] <= b.max_y);
    const double r = std::hypot(particles.x[n] - m.x, particles.y[n] - m.y);
    const double dyaw = std::abs(aerloc::wrap_angle(particles.yaw[n] - m.yaw));
    EXPECT_LT(r, 6 * 40.0);
    EXPECT_LT(dyaw, 6 * kPi / 8);
    within_3_sigma += r < 3 * 40.0 && dyaw < 3 * kPi / 8;
  }
  EXPECT_GE(within_3_sigma, 0.97 * 800);
  for (int n = 800; n < 1000; ++n) EXPECT_EQ(particles.x[n], 1.0);
  EXPECT_TRUE((particles.log_weight == -std::log(1000.0)).all());
  // No candidates: nothing changes.
  aerloc::Particles before = particles;
  aerloc::seed_around_matches(particles, {}, grid, p, rng);
  EXPECT_TRUE((particles.x == before.x).all());
}
