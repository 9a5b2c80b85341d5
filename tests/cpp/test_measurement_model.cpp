// Copyright aerloc authors.
#include <gtest/gtest.h>

#include <cmath>
#include <memory>

#include "aerloc/measurement_model.hpp"

namespace {
// A 3×3 grid, 8 orientations, D = 2; node (i, j) has descriptor (32, 0) everywhere except
// that the values are known, so distances are known.
std::shared_ptr<const aerloc::DescriptorGrid> flat_grid(float a, float b) {
  std::vector<float> data;
  for (int n = 0; n < 3 * 3 * 8; ++n) {
    data.push_back(a);
    data.push_back(b);
  }
  return std::make_shared<const aerloc::DescriptorGrid>(
      3, 3, 8, 2, std::array<double, 6>{0.0, 10.0, 0.0, 20.0, 0.0, -10.0}, data);
}

aerloc::Particles particles_at(std::initializer_list<std::pair<double, double>> xy) {
  aerloc::Particles p;
  p.resize(static_cast<int>(xy.size()));
  int i = 0;
  for (const auto& q : xy) {
    p.x[i] = q.first;
    p.y[i] = q.second;
    p.yaw[i] = 0.3;
    p.log_weight[i] = 0.0;
    ++i;
  }
  return p;
}
}  // namespace

TEST(MeasurementModel, PaperLikelihoodWithFloor) {
  aerloc::DescriptorMeasurementModel m(flat_grid(32, 0));
  EXPECT_DOUBLE_EQ(m.likelihood(0.0), 1.0);
  EXPECT_DOUBLE_EQ(m.likelihood(16.0), 48.0 / 64.0);  // (64 − z)/64
  EXPECT_DOUBLE_EQ(m.likelihood(32.0), 0.5);
  EXPECT_DOUBLE_EQ(m.likelihood(63.0), 1.0 / 64.0);
  EXPECT_DOUBLE_EQ(m.likelihood(64.0), m.params().min_likelihood);  // would be 0
  EXPECT_DOUBLE_EQ(m.likelihood(80.0), m.params().min_likelihood);
  EXPECT_DOUBLE_EQ(m.likelihood(std::nan("")), m.params().min_likelihood);
  EXPECT_GT(m.params().min_likelihood, 0.0);
}

TEST(MeasurementModel, SharpnessIsAnExponent) {
  aerloc::DescriptorMeasurementModelParams params;
  params.sharpness = 3.0;
  aerloc::DescriptorMeasurementModel m(flat_grid(32, 0), params);
  EXPECT_NEAR(m.likelihood(32.0), 0.125, 1e-12);
}

TEST(MeasurementModel, UpdatesLogWeightsWithDistance) {
  aerloc::DescriptorMeasurementModel m(flat_grid(32, 0));
  aerloc::Particles p = particles_at({{5.0, 5.0}, {20.0, 0.0}, {0.0, 20.0}});
  p.log_weight << 0.0, -1.0, -2.0;
  Eigen::VectorXf f(2);
  f << 32.0f, 0.0f;  // identical to the map: z = 0, P = 1
  EXPECT_EQ(aerloc::reweight(p, m, f), 0);
  EXPECT_NEAR(p.log_weight[0], 0.0, 1e-9);
  EXPECT_NEAR(p.log_weight[1], -1.0, 1e-9);
  f << 0.0f, 32.0f;  // z = 32·√2
  aerloc::reweight(p, m, f);
  EXPECT_NEAR(p.log_weight[0], std::log((64.0 - 32.0 * std::sqrt(2.0)) / 64.0), 1e-6);
  EXPECT_NEAR(p.log_weight[2], -2.0 + std::log((64.0 - 32.0 * std::sqrt(2.0)) / 64.0), 1e-6);
}

TEST(MeasurementModel, OffGridParticlesGetTheFloor) {
  aerloc::DescriptorMeasurementModelParams params;
  params.off_grid_likelihood = 1e-4;
  aerloc::DescriptorMeasurementModel m(flat_grid(32, 0), params);
  aerloc::Particles p = particles_at({{10.0, 10.0}, {-1.0, 10.0}, {10.0, 25.0}, {std::nan(""), 0.0}});
  Eigen::VectorXf f(2);
  f << 32.0f, 0.0f;
  EXPECT_EQ(aerloc::reweight(p, m, f), 3);
  EXPECT_NEAR(p.log_weight[0], 0.0, 1e-9);
  for (int i = 1; i < 4; ++i) EXPECT_NEAR(p.log_weight[i], std::log(1e-4), 1e-9);
}

TEST(MeasurementModel, RejectsBadInput) {
  aerloc::DescriptorMeasurementModel m(flat_grid(32, 0));
  aerloc::Particles p = particles_at({{10.0, 10.0}});
  Eigen::VectorXf wrong(3);
  wrong.setZero();
  EXPECT_THROW(aerloc::reweight(p, m, wrong), std::invalid_argument);
  aerloc::DescriptorMeasurementModelParams bad;
  bad.min_likelihood = 0.0;
  EXPECT_THROW(aerloc::DescriptorMeasurementModel(flat_grid(1, 0), bad), std::invalid_argument);
}

TEST(MeasurementModel, CalibratedLikelihoodAddsTheTablesLogRatio) {
  aerloc::DescriptorMeasurementModelParams params;
  params.likelihood = aerloc::LikelihoodKind::kCalibrated;
  params.calibrated.z = {0.0, 10.0, 40.0};
  params.calibrated.log_ratio = {3.0, 1.0, -4.0};
  aerloc::DescriptorMeasurementModel m(flat_grid(32, 0), params);
  EXPECT_NEAR(m.log_likelihood(5.0), 2.0, 1e-12);
  EXPECT_NEAR(m.log_likelihood(60.0), -4.0, 1e-12);  // beyond the last knot: the floor
  EXPECT_NEAR(m.log_likelihood(std::nan("")), -4.0, 1e-12);
  aerloc::Particles p = particles_at({{10.0, 10.0}, {-1.0, 10.0}});
  Eigen::VectorXf f(2);
  f << 32.0f, 20.0f;  // z = 20 at every node
  EXPECT_EQ(aerloc::reweight(p, m, f), 1);
  EXPECT_NEAR(p.log_weight[0], 1.0 - 5.0 * 10.0 / 30.0, 1e-6);
  EXPECT_NEAR(p.log_weight[1], -4.0, 1e-12);  // off the grid: the floor
  EXPECT_NEAR(m.distance(10.0, 10.0, 0.3, f), 20.0, 1e-5);
  EXPECT_TRUE(std::isnan(m.distance(-5.0, 10.0, 0.3, f)));
  params.sharpness = 0.5;  // tempering applies to the calibrated ratio too
  EXPECT_NEAR(aerloc::DescriptorMeasurementModel(flat_grid(32, 0), params).log_likelihood(5.0), 1.0, 1e-12);
}

TEST(MeasurementModel, RefusesATableForAnotherMapModelOrAMalformedOne) {
  std::vector<float> data(3 * 3 * 8 * 2, 1.0f);
  auto grid = std::make_shared<const aerloc::DescriptorGrid>(
      3, 3, 8, 2, std::array<double, 6>{0.0, 10.0, 0.0, 20.0, 0.0, -10.0}, data, 0.0, 32.0, 0, "",
      std::string(64, 'a'));
  aerloc::DescriptorMeasurementModelParams params;
  params.likelihood = aerloc::LikelihoodKind::kCalibrated;
  params.calibrated.z = {0.0, 10.0};
  params.calibrated.log_ratio = {1.0, -1.0};
  params.calibrated.map_model_sha256 = std::string(64, 'b');
  EXPECT_THROW(aerloc::DescriptorMeasurementModel(grid, params), std::invalid_argument);
  params.calibrated.map_model_sha256 = std::string(64, 'a');
  EXPECT_NO_THROW(aerloc::DescriptorMeasurementModel(grid, params));
  params.calibrated.log_ratio = {-1.0, 1.0};  // rising with the distance
  EXPECT_THROW(aerloc::DescriptorMeasurementModel(grid, params), std::invalid_argument);
}
