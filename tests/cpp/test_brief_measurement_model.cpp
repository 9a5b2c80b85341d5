// Copyright aerloc authors.
#include "aerloc/brief_measurement_model.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <memory>
#include <random>
#include <stdexcept>

#include "test_util.hpp"

namespace {

constexpr double kPi = 3.14159265358979323846;
const std::vector<std::string>& kNames = aerloc_test::patchwork_class_names();

// Ground point seen by normalised image coordinates (u, v) of a footprint of side f at a pose,
// written out from docs/conventions.md.
void ground(double x, double y, double yaw, double f, double u, double v, double& gx, double& gy) {
  const double xb = -v * f, yb = -u * f;
  gx = x + std::cos(yaw) * xb - std::sin(yaw) * yb;
  gy = y + std::sin(yaw) * xb + std::cos(yaw) * yb;
}

// What a perfect terrain classifier would output at a pose: the map's one-hot class at each
// cell centre (all zeros beyond the raster).
aerloc::ClassProbabilities camera_at(const aerloc::TerrainMap& m, double x, double y, double yaw, int cells,
                                     double cell_m) {
  aerloc::ClassProbabilities p;
  p.classes = m.classes();
  p.rows = p.cols = cells;
  p.cell_m = cell_m;
  p.names = m.class_names();
  p.data.assign(static_cast<size_t>(p.classes) * cells * cells, 0.f);
  for (int a = 0; a < cells; ++a)
    for (int b = 0; b < cells; ++b) {
      double gx, gy;
      ground(x, y, yaw, cells * cell_m, (b + 0.5) / cells - 0.5, (a + 0.5) / cells - 0.5, gx, gy);
      const int k = m.class_at(gx, gy);
      if (k >= 0) p.data[(static_cast<size_t>(k) * cells + a) * cells + b] = 1.f;
    }
  return p;
}

// Eqs. 1–2 computed directly from the definitions, pair by pair and channel by channel.
double brute_force(const aerloc::BriefMeasurementModel& model, const aerloc::ClassProbabilities& cam, double x,
                   double y, double yaw) {
  const aerloc::TerrainMap& m = model.map();
  int agree = 0;
  auto cell = [](double t, int n) { return std::min(n - 1, static_cast<int>((t + 0.5) * n)); };
  for (const aerloc::PointPair& q : model.pairs()) {
    double x1, y1, x2, y2;
    ground(x, y, yaw, cam.footprint_m(), q.u1, q.v1, x1, y1);
    ground(x, y, yaw, cam.footprint_m(), q.u2, q.v2, x2, y2);
    const int k1 = m.class_at(x1, y1), k2 = m.class_at(x2, y2);
    for (int c = 0; c < m.classes(); ++c) {
      const bool map_bit = (k1 == c ? 1.0 : 0.0) > (k2 == c ? 1.0 : 0.0);
      const bool cam_bit = cam.at(c, cell(q.v1, cam.rows), cell(q.u1, cam.cols)) >
                           cam.at(c, cell(q.v2, cam.rows), cell(q.u2, cam.cols));
      agree += map_bit == cam_bit;
    }
  }
  return static_cast<double>(agree) / (model.pairs().size() * m.classes());
}

}  // namespace

TEST(BriefMeasurementModel, PairsAreSeededAndCoverTheFootprint) {
  const auto map = aerloc_test::patchwork_terrain_map();
  aerloc::BriefMeasurementModelParams p;
  p.pairs = 500;
  const aerloc::BriefMeasurementModel a(map, p), b(map, p);
  p.seed = 2;
  const aerloc::BriefMeasurementModel c(map, p);
  ASSERT_EQ(a.pairs().size(), 500u);
  double lo = 1, hi = -1;
  int differ = 0;
  for (size_t n = 0; n < a.pairs().size(); ++n) {
    const aerloc::PointPair &q = a.pairs()[n], &r = b.pairs()[n];
    EXPECT_TRUE(q.u1 == r.u1 && q.v1 == r.v1 && q.u2 == r.u2 && q.v2 == r.v2);
    differ += q.u1 != c.pairs()[n].u1;
    for (double t : {q.u1, q.v1, q.u2, q.v2}) lo = std::min(lo, t), hi = std::max(hi, t);
  }
  EXPECT_EQ(differ, 500);
  EXPECT_GE(lo, -0.5);
  EXPECT_LT(hi, 0.5);
  EXPECT_LT(lo, -0.49);  // uniform over the whole footprint
  EXPECT_GT(hi, 0.49);
}

TEST(BriefMeasurementModel, MatchesTheEquationsComputedDirectly) {
  // (The sampler's placement of each point to its map cell is checked exactly in
  // test_terrain_map.)
  const auto map = aerloc_test::patchwork_terrain_map();
  aerloc::BriefMeasurementModel model(map);
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> u01(0.f, 1.f);
  std::uniform_real_distribution<double> pos(-30.0, 430.0), yaw(-kPi, kPi);
  for (int trial = 0; trial < 20; ++trial) {
    // A random softmax-like camera prediction (ties impossible) and a random pose, partly off
    // the raster at times.
    aerloc::ClassProbabilities cam;
    cam.classes = 4;
    cam.rows = cam.cols = 8;
    cam.cell_m = 9.0;
    for (int n = 0; n < 4 * 64; ++n) cam.data.push_back(u01(rng));
    const double x = pos(rng), y = pos(rng), a = yaw(rng);
    // The model places points to the map cell (FootprintSampler); the brute force places them
    // exactly, so a few points near class boundaries differ.
    const double w = model.similarity(cam, x, y, a), exact = brute_force(model, cam, x, y, a);
    EXPECT_NEAR(w, exact, 0.02) << trial;
  }
  // Identical one-hot inputs on a uniform map agree everywhere.
  const auto uniform = std::make_shared<const aerloc::TerrainMap>(
      50, 50, 4, std::array<double, 6>{0.0, 2.0, 0.0, 100.0, 0.0, -2.0}, std::vector<uint8_t>(2500, 2),
      std::vector<aerloc::MapObject>{}, kNames);
  aerloc::BriefMeasurementModel on_uniform(uniform);
  EXPECT_DOUBLE_EQ(on_uniform.similarity(camera_at(*uniform, 50, 50, 0.3, 8, 4.0), 50, 50, 0.3), 1.0);
}

TEST(BriefMeasurementModel, TheTruePoseScoresHighest) {
  const auto map = aerloc_test::patchwork_terrain_map();
  aerloc::BriefMeasurementModel model(map);
  const double x = 210.0, y = 190.0, yaw = 0.7;
  const aerloc::ClassProbabilities cam = camera_at(*map, x, y, yaw, 16, 4.0);  // 64 m footprint
  const double w_true = model.similarity(cam, x, y, yaw);
  EXPECT_GT(w_true, 0.97);
  for (const auto& [dx, dy, dyaw] : std::vector<std::array<double, 3>>{
           {20, 0, 0}, {-20, 0, 0}, {0, 20, 0}, {0, -20, 0}, {0, 0, kPi / 2}, {0, 0, kPi}, {0, 0, -kPi / 2}}) {
    const double w = model.similarity(cam, x + dx, y + dy, yaw + dyaw);
    EXPECT_LT(w, w_true - 0.01) << dx << " " << dy << " " << dyaw;
  }
}

TEST(BriefMeasurementModel, FollowsTheCameraConvention) {
  // North half class 1, south half class 0. A camera flying north (yaw = π/2) sees class 1 in
  // the top half of its image (docs/conventions.md: up is forward).
  std::vector<uint8_t> cls(100 * 100, 0);
  std::fill(cls.begin(), cls.begin() + 50 * 100, 1);
  const auto map = std::make_shared<const aerloc::TerrainMap>(
      100, 100, 2, std::array<double, 6>{0.0, 1.0, 0.0, 100.0, 0.0, -1.0}, std::move(cls),
      std::vector<aerloc::MapObject>{}, std::vector<std::string>{"building", "road"});
  aerloc::ClassProbabilities cam;
  cam.classes = 2;
  cam.rows = cam.cols = 8;
  cam.cell_m = 5.0;
  cam.data.assign(2 * 64, 0.f);
  for (int a = 0; a < 8; ++a)
    for (int b = 0; b < 8; ++b) cam.data[((a < 4 ? 1 : 0) * 8 + a) * 8 + b] = 1.f;
  aerloc::BriefMeasurementModel model(map);
  // (Not exactly 1: points within a cell of the centre line may be placed across it.)
  EXPECT_GT(model.similarity(cam, 50, 50, kPi / 2), 0.97);
  EXPECT_LT(model.similarity(cam, 50, 50, -kPi / 2), 0.9);
  EXPECT_LT(model.similarity(cam, 50, 50, 0.0), model.similarity(cam, 50, 50, kPi / 2));
}

TEST(BriefMeasurementModel, UpdateAddsTheLogLikelihood) {
  const auto map = aerloc_test::patchwork_terrain_map();
  aerloc::BriefMeasurementModelParams p;
  p.sharpness = 3.0;
  p.off_map_likelihood = 0.01;
  aerloc::BriefMeasurementModel model(map, p);
  const aerloc::ClassProbabilities cam = camera_at(*map, 200, 200, 0.0, 16, 4.0);
  aerloc::Particles particles;
  particles.resize(6);
  const double xs[] = {200, 260, 120, -1, 400, std::nan("")};  // x = 400 is the raster's east edge
  for (int i = 0; i < 6; ++i) {
    particles.x[i] = xs[i];
    particles.y[i] = 200;
    particles.yaw[i] = 0.1 * i;
    particles.log_weight[i] = 0.5;
  }
  EXPECT_EQ(aerloc::reweight(particles, model, cam), 3);
  for (int i = 0; i < 3; ++i)
    EXPECT_NEAR(particles.log_weight[i],
                0.5 + 3.0 * std::log(model.similarity(cam, xs[i], 200, 0.1 * i)), 1e-12);
  for (int i = 3; i < 6; ++i) EXPECT_NEAR(particles.log_weight[i], 0.5 + 3.0 * std::log(0.01), 1e-12);
  EXPECT_NEAR(std::exp(model.log_likelihood(0.5)), 0.125, 1e-15);
  EXPECT_NEAR(std::exp(model.log_likelihood(0.0)), 1e-9, 1e-22);  // the floor, sharpened
  EXPECT_NEAR(std::exp(model.log_likelihood(std::nan(""))), 1e-9, 1e-22);
}

TEST(BriefMeasurementModel, RejectsAPredictionThatDoesNotFitTheMap) {
  const auto map = aerloc_test::patchwork_terrain_map();
  aerloc::BriefMeasurementModel model(map);
  aerloc::Particles particles;
  particles.resize(1);
  particles.x[0] = particles.y[0] = 100;
  particles.yaw[0] = particles.log_weight[0] = 0;
  aerloc::ClassProbabilities cam = camera_at(*map, 100, 100, 0.0, 8, 4.0);
  aerloc::ClassProbabilities bad = cam;
  bad.names[1] = "roads";
  EXPECT_THROW(aerloc::reweight(particles, model, bad), std::invalid_argument);
  bad = cam;
  bad.classes = 3;
  EXPECT_THROW(aerloc::reweight(particles, model, bad), std::invalid_argument);
  bad = cam;
  bad.data.pop_back();
  EXPECT_THROW(aerloc::reweight(particles, model, bad), std::invalid_argument);
  bad = cam;
  bad.cell_m = 0.0;
  EXPECT_THROW(aerloc::reweight(particles, model, bad), std::invalid_argument);
  EXPECT_THROW(aerloc::BriefMeasurementModel(nullptr), std::invalid_argument);
  aerloc::BriefMeasurementModelParams p;
  p.pairs = 0;
  EXPECT_THROW(aerloc::BriefMeasurementModel(map, p), std::invalid_argument);
}
