// Copyright aerloc authors.
#include "aerloc/class_count_measurement_model.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <memory>
#include <random>
#include <stdexcept>

#include "test_util.hpp"

namespace {

constexpr double kPi = 3.14159265358979323846;
const std::vector<std::string>& kNames = aerloc_test::patchwork_class_names();

// Eq. 4 at a pose computed directly: the map's class at each of the G×G lattice points of the
// footprint (docs/conventions.md), scaled from G² to cells² samples.
std::vector<double> lattice_counts(const aerloc::TerrainMap& m, double x, double y, double yaw, double f, int g,
                                   int cells) {
  std::vector<double> out(m.classes(), 0.0);
  for (int r = 0; r < g; ++r)
    for (int c = 0; c < g; ++c) {
      const double u = (c + 0.5) / g - 0.5, v = (r + 0.5) / g - 0.5, xb = -v * f, yb = -u * f;
      const int k = m.class_at(x + std::cos(yaw) * xb - std::sin(yaw) * yb, y + std::sin(yaw) * xb + std::cos(yaw) * yb);
      if (k >= 0) out[k] += static_cast<double>(cells) * cells / (g * g);
    }
  return out;
}

// The terrain counts a perfect classifier would give at a pose (its cells are the lattice).
aerloc::ClassCounts terrain_at(const aerloc::TerrainMap& m, double x, double y, double yaw) {
  aerloc::ClassCounts c;
  c.source = aerloc::CountSource::kTerrain;
  c.names = m.class_names();
  c.footprint_m = 64.0;
  c.cells_per_side = 16;
  c.counts = lattice_counts(m, x, y, yaw, 64.0, 16, 16);
  return c;
}

aerloc::ClassCounts objects_at(const aerloc::TerrainMap& m, double x, double y, double yaw) {
  aerloc::ClassCounts c;
  c.source = aerloc::CountSource::kObjects;
  c.names = {"car", "building"};
  c.footprint_m = 100.0;
  c.counts = {7.0, static_cast<double>(m.count_objects(x, y, yaw, 100.0))};
  return c;
}

aerloc::ClassCountMeasurementModelParams with_form(aerloc::CountWeightForm form, double gain = 1.0) {
  aerloc::ClassCountMeasurementModelParams p;
  p.form = form;
  p.gain = gain;
  return p;
}

}  // namespace

TEST(ClassCounts, ClassSumsAreEquation3) {
  aerloc::ClassProbabilities p;
  p.classes = 2;
  p.rows = 2;
  p.cols = 2;
  p.cell_m = 10.0;
  p.names = {"building", "road"};
  p.data = {0.25f, 0.5f, 1.0f, 0.0f, 0.75f, 0.5f, 0.0f, 1.0f};
  const aerloc::ClassCounts c = aerloc::class_sums(p);
  EXPECT_EQ(c.source, aerloc::CountSource::kTerrain);
  EXPECT_EQ(c.names, p.names);
  ASSERT_EQ(c.counts.size(), 2u);
  EXPECT_DOUBLE_EQ(c.counts[0], 1.75);
  EXPECT_DOUBLE_EQ(c.counts[1], 2.25);
  EXPECT_DOUBLE_EQ(c.footprint_m, 20.0);
  EXPECT_EQ(c.cells_per_side, 2);
}

TEST(ClassCountMeasurementModel, SseIsEquation5) {
  const double a[] = {2, 2, 0}, b[] = {1, 0, 1}, zero[] = {0, 0, 0};
  // (0.5, 0.5, 0) against (0.5, 0, 0.5).
  EXPECT_DOUBLE_EQ(aerloc::ClassCountMeasurementModel::sse(a, b, 3), 0.5);
  EXPECT_DOUBLE_EQ(aerloc::ClassCountMeasurementModel::sse(a, a, 3), 0.0);
  // A zero total normalises to zeros: SSE = |(0.5, 0.5, 0)|² = 0.5.
  EXPECT_DOUBLE_EQ(aerloc::ClassCountMeasurementModel::sse(a, zero, 3), 0.5);
}

TEST(ClassCountMeasurementModel, WeightIsEquation6AsWritten) {
  const auto map = aerloc_test::patchwork_terrain_map();
  const aerloc::ClassCountMeasurementModel paper(map, with_form(aerloc::CountWeightForm::kPaper));
  // Totals 8 and 4, buildings 4 and 1, normalised (.5, .25, .25) vs (.25, .5, .25): SSE 0.125.
  const double s_i[] = {4, 2, 2}, s_p[] = {1, 2, 1};
  // w = 1 / (|ln 2| · |ln 4| · 0.125 + 1) = 1 / 1.120113
  EXPECT_NEAR(paper.weight(s_i, s_p, 3, 0), 0.892767, 1e-6);
  // Architecture class 1 instead: 2 vs 2, |ln 1| = 0, so w = 1 whatever the SSE.
  EXPECT_DOUBLE_EQ(paper.weight(s_i, s_p, 3, 1), 1.0);
  // A zero term: no building on the particle side, ratio (4 + 1)/(0 + 1).
  const double none[] = {0, 2, 2};
  const double sse = aerloc::ClassCountMeasurementModel::sse(s_i, none, 3);  // (.5,.25,.25) vs (0,.5,.5)
  EXPECT_DOUBLE_EQ(sse, 0.375);
  EXPECT_NEAR(paper.weight(s_i, none, 3, 0), 1.0 / (std::log(2.0) * std::log(5.0) * 0.375 + 1.0), 1e-12);
  // Equal totals (terrain sums): |ln 1| = 0, the degenerate case of the header.
  const double same_total[] = {2, 3, 3};
  EXPECT_DOUBLE_EQ(paper.weight(s_i, same_total, 3, 0), 1.0);
}

TEST(ClassCountMeasurementModel, SmoothedWeightIsTheDocumentedVariant) {
  const auto map = aerloc_test::patchwork_terrain_map();
  const aerloc::ClassCountMeasurementModel smoothed(map, with_form(aerloc::CountWeightForm::kSmoothed, 2.0));
  const double s_i[] = {4, 2, 2}, s_p[] = {1, 2, 1}, same_total[] = {2, 3, 3};
  // E = (1 + ln(9/5)) (1 + ln(5/2)) (1 + 0.125) − 1; w = 1 / (2 E + 1).
  const double e = (1 + std::log(9.0 / 5.0)) * (1 + std::log(5.0 / 2.0)) * 1.125 - 1;
  EXPECT_NEAR(smoothed.weight(s_i, s_p, 3, 0), 1.0 / (2 * e + 1), 1e-12);
  EXPECT_NEAR(smoothed.weight(s_i, s_p, 3, 0), 0.171058, 1e-6);
  // Equal totals no longer give 1: the architecture and SSE factors still count.
  const double e2 = (1 + std::log(5.0 / 3.0)) * (1 + aerloc::ClassCountMeasurementModel::sse(s_i, same_total, 3)) - 1;
  EXPECT_NEAR(smoothed.weight(s_i, same_total, 3, 0), 1.0 / (2 * e2 + 1), 1e-12);
  EXPECT_LT(smoothed.weight(s_i, same_total, 3, 0), 1.0);
  EXPECT_DOUBLE_EQ(smoothed.weight(s_i, s_i, 3, 0), 1.0);  // exact agreement
  // A single class (objects): SSE ≡ 0 but the count still matters.
  const double three[] = {3}, five[] = {5};
  EXPECT_NEAR(smoothed.weight(three, five, 1, 0), 1.0 / (2 * (std::pow(1 + std::log(6.0 / 4.0), 2) - 1) + 1), 1e-12);
}

TEST(ClassCountMeasurementModel, TerrainCountsSampleTheRotatedFootprint) {
  const auto map = aerloc_test::patchwork_terrain_map();
  aerloc::ClassCountMeasurementModelParams p;
  p.lattice = 10;  // 10×10 samples scaled to the camera's 16×16 cells
  aerloc::ClassCountMeasurementModel model(map, p);
  const aerloc::ClassCounts obs = terrain_at(*map, 200, 200, 0.0);
  std::mt19937 rng(4);
  std::uniform_real_distribution<double> pos(-20.0, 420.0), yaw(-kPi, kPi);
  for (int t = 0; t < 50; ++t) {
    const double x = pos(rng), y = pos(rng), a = yaw(rng);
    std::vector<double> got(4);
    model.particle_counts(obs, x, y, a, got.data());
    const std::vector<double> want = lattice_counts(*map, x, y, a, 64.0, 10, 16);
    // Points are placed to the map cell (FootprintSampler, checked exactly in test_terrain_map),
    // so a few of the 100 near class boundaries fall in the neighbouring class: up to 8 of
    // them, 20.48 of the 256 cells. The totals agree where the footprint lies on the map.
    double total_got = 0, total_want = 0;
    for (int k = 0; k < 4; ++k) {
      EXPECT_NEAR(got[k], want[k], 20.48 + 1e-9) << t << " class " << k;
      total_got += got[k];
      total_want += want[k];
    }
    if (std::min(x, y) > 46 && std::max(x, y) < 354) EXPECT_NEAR(total_got, total_want, 1e-9) << t;
  }
  // Half off the raster: the lattice points beyond the edge count for no class.
  std::vector<double> edge(4);
  model.particle_counts(obs, 0.5, 200, 0.0, edge.data());
  EXPECT_NEAR(edge[0] + edge[1] + edge[2] + edge[3], 128.0, 1e-9);
}

TEST(ClassCountMeasurementModel, SmoothedTerrainWeightPrefersTheTruePoseAndThePaperFormCannot) {
  const auto map = aerloc_test::patchwork_terrain_map();
  aerloc::ClassCountMeasurementModel smoothed(map, with_form(aerloc::CountWeightForm::kSmoothed, 5.0));
  aerloc::ClassCountMeasurementModel paper(map, with_form(aerloc::CountWeightForm::kPaper));
  const double x = 210, y = 190, yaw = 0.7;
  const aerloc::ClassCounts obs = terrain_at(*map, x, y, yaw);
  std::vector<std::array<double, 3>> poses{{x, y, yaw}, {x + 60, y, yaw}, {x, y - 60, yaw}, {x - 45, y + 45, yaw}};
  aerloc::Particles ps;
  ps.resize(static_cast<int>(poses.size()));
  for (size_t i = 0; i < poses.size(); ++i) {
    ps.x[i] = poses[i][0];
    ps.y[i] = poses[i][1];
    ps.yaw[i] = poses[i][2];
  }
  ps.log_weight.setZero();
  aerloc::Particles ps_paper = ps;
  EXPECT_EQ(aerloc::reweight(ps, smoothed, obs), 0);
  // Not w = 1 at the true pose: the model places lattice points to the map cell.
  for (int i = 1; i < ps.size(); ++i) EXPECT_LT(ps.log_weight[i], ps.log_weight[0] - 0.5) << i;
  // Eq. 6 as written: S_I = S_P = 256 inside the map, so |ln(S_I/S_P)| = 0 and w ≡ 1.
  EXPECT_EQ(aerloc::reweight(ps_paper, paper, obs), 0);
  for (int i = 0; i < ps_paper.size(); ++i) EXPECT_DOUBLE_EQ(ps_paper.log_weight[i], 0.0);
}

TEST(ClassCountMeasurementModel, ObjectCountsComeFromTheMapObjects) {
  const auto map = aerloc_test::patchwork_terrain_map();
  ASSERT_GT(map->objects().size(), 20u);
  aerloc::ClassCountMeasurementModel smoothed(map);
  aerloc::ClassCountMeasurementModel paper(map, with_form(aerloc::CountWeightForm::kPaper));
  // Find a pose seeing several buildings and one seeing a different number.
  double x = 0, y = 0, best = -1;
  for (double px = 60; px <= 340; px += 20)
    for (double py = 60; py <= 340; py += 20) {
      const int n = map->count_objects(px, py, 0.3, 100.0);
      if (n > best) best = n, x = px, y = py;
    }
  ASSERT_GE(best, 3);
  const aerloc::ClassCounts obs = objects_at(*map, x, y, 0.3);
  double s_p = -1;
  smoothed.particle_counts(obs, x, y, 0.3, &s_p);
  EXPECT_EQ(s_p, best);  // the camera's "building" entry, not "car"
  aerloc::Particles ps;
  ps.resize(3);
  ps.x << x, 5.0, 1000.0;
  ps.y << y, 395.0, 200.0;
  ps.yaw << 0.3, 0.3, 0.3;
  ps.log_weight.setZero();
  aerloc::Particles ps_paper = ps;
  EXPECT_EQ(aerloc::reweight(ps, smoothed, obs), 1);  // x = 1000 is off the map
  EXPECT_DOUBLE_EQ(ps.log_weight[0], 0.0);
  const double n1 = map->count_objects(5.0, 395.0, 0.3, 100.0);
  ASSERT_LT(n1, best);
  const double l = 1 + std::abs(std::log((best + 1) / (n1 + 1)));
  EXPECT_NEAR(ps.log_weight[1], std::log(1.0 / (l * l - 1 + 1)), 1e-12);  // gain 1, SSE 0
  EXPECT_NEAR(ps.log_weight[2], std::log(1e-3), 1e-12);
  // With one object class the normalised SSE is 0: eq. 6 as written gives w ≡ 1.
  EXPECT_EQ(aerloc::reweight(ps_paper, paper, obs), 1);
  EXPECT_DOUBLE_EQ(ps_paper.log_weight[0], 0.0);
  EXPECT_DOUBLE_EQ(ps_paper.log_weight[1], 0.0);
}

TEST(ClassCountMeasurementModel, RejectsObservationsThatDoNotFitTheMap) {
  const auto map = aerloc_test::patchwork_terrain_map();
  aerloc::ClassCountMeasurementModel model(map);
  aerloc::Particles ps;
  ps.resize(1);
  ps.x[0] = ps.y[0] = 200;
  ps.yaw[0] = ps.log_weight[0] = 0;
  aerloc::ClassCounts t = terrain_at(*map, 200, 200, 0);
  t.names[2] = "trees";
  EXPECT_THROW(aerloc::reweight(ps, model, t), std::invalid_argument);
  t = terrain_at(*map, 200, 200, 0);
  t.cells_per_side = 0;
  EXPECT_THROW(aerloc::reweight(ps, model, t), std::invalid_argument);
  t.cells_per_side = 16;
  t.footprint_m = 0;
  EXPECT_THROW(aerloc::reweight(ps, model, t), std::invalid_argument);
  aerloc::ClassCounts o = objects_at(*map, 200, 200, 0);
  o.names = {"car", "tree"};
  EXPECT_THROW(aerloc::reweight(ps, model, o), std::invalid_argument);
  o.counts.pop_back();
  EXPECT_THROW(aerloc::reweight(ps, model, o), std::invalid_argument);
  // A terrain map without the architecture class.
  aerloc::ClassCountMeasurementModelParams p;
  p.architecture_class = "house";
  EXPECT_THROW(aerloc::ClassCountMeasurementModel(map, p), std::invalid_argument);
  p = {};
  p.gain = 0;
  EXPECT_THROW(aerloc::ClassCountMeasurementModel(map, p), std::invalid_argument);
}
