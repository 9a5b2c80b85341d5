// Copyright aerloc authors.
#include "aerloc/measurement_update.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// A model whose map is x ≥ 0 and whose log P(z|x) at a pose is the observation times −x (so
// x = 0 matches perfectly and P falls off eastwards); it counts the frames it prepared.
struct EastwardModel {
  using Observation = double;
  aerloc::LikelihoodShaping shaping_;
  int frames = 0;

  const aerloc::LikelihoodShaping& shaping() const { return shaping_; }
  auto operator()(double rate) {
    ++frames;
    return [rate](double x, double, double) -> std::optional<double> {
      if (!(x >= 0.0)) return std::nullopt;
      return -rate * x;
    };
  }
};

aerloc::Particles particles_at_x(const std::vector<double>& xs, double log_weight) {
  aerloc::Particles p;
  p.resize(static_cast<int>(xs.size()));
  for (size_t i = 0; i < xs.size(); ++i) {
    p.x[i] = xs[i];
    p.y[i] = p.yaw[i] = 0.0;
    p.log_weight[i] = log_weight;
  }
  return p;
}

}  // namespace

TEST(LikelihoodShaping, FloorsSharpensAndGivesTheOffMapValue) {
  const aerloc::LikelihoodShaping s = aerloc::likelihood_shaping("test", 1e-3, 1e-4, 2.0);
  EXPECT_DOUBLE_EQ(s.log_floor, std::log(1e-3));
  EXPECT_DOUBLE_EQ(s.log_off_map, std::log(1e-4));
  EXPECT_DOUBLE_EQ(s.log_weight(std::log(0.5)), 2.0 * std::log(0.5));  // P^2
  EXPECT_DOUBLE_EQ(s.log_weight(std::log(1e-5)), 2.0 * std::log(1e-3));  // below the floor
  EXPECT_DOUBLE_EQ(s.log_weight(-std::numeric_limits<double>::infinity()), 2.0 * std::log(1e-3));  // P = 0
  EXPECT_DOUBLE_EQ(s.log_weight(kNaN), 2.0 * std::log(1e-3));
  EXPECT_DOUBLE_EQ(s.log_weight_off_map(), 2.0 * std::log(1e-4));
}

TEST(LikelihoodShaping, RefusesFloorsThatAreNoProbabilityAndABadExponent) {
  EXPECT_NO_THROW(aerloc::likelihood_shaping("test", 1.0, 1.0, 0.01));
  for (const double floor : {0.0, -1e-3, 1.5, kNaN}) {
    EXPECT_THROW(aerloc::likelihood_shaping("test", floor, 1e-3, 1.0), std::invalid_argument) << floor;
    EXPECT_THROW(aerloc::likelihood_shaping("test", 1e-3, floor, 1.0), std::invalid_argument) << floor;
  }
  for (const double sharpness : {0.0, -1.0, kNaN, std::numeric_limits<double>::infinity()})
    EXPECT_THROW(aerloc::likelihood_shaping("test", 1e-3, 1e-3, sharpness), std::invalid_argument) << sharpness;
  try {
    aerloc::likelihood_shaping("SomeModel", 0.0, 1e-3, 1.0);
    FAIL() << "no refusal";
  } catch (const std::invalid_argument& e) {
    EXPECT_EQ(std::string(e.what()), "SomeModel: likelihood floors must be in (0, 1]");
  }
}

TEST(Reweight, AddsTheShapedLogLikelihoodOfEachPoseAndCountsThoseOffTheMap) {
  EastwardModel model;
  model.shaping_ = aerloc::likelihood_shaping("test", std::exp(-3.0), std::exp(-5.0), 0.5);
  aerloc::Particles p = particles_at_x({0.0, 1.0, 2.0, 10.0, -1.0, kNaN}, -1.0);
  EXPECT_EQ(aerloc::reweight(p, model, 1.0), 2);  // x = −1 and NaN are off the map
  EXPECT_EQ(model.frames, 1);                     // the frame is prepared once, not per particle
  EXPECT_DOUBLE_EQ(p.log_weight[0], -1.0);               // log P = 0
  EXPECT_DOUBLE_EQ(p.log_weight[1], -1.0 + 0.5 * -1.0);  // sharpened
  EXPECT_DOUBLE_EQ(p.log_weight[2], -1.0 + 0.5 * -2.0);
  EXPECT_DOUBLE_EQ(p.log_weight[3], -1.0 + 0.5 * -3.0);  // −10 floored at −3
  EXPECT_DOUBLE_EQ(p.log_weight[4], -1.0 + 0.5 * -5.0);  // off the map
  EXPECT_DOUBLE_EQ(p.log_weight[5], -1.0 + 0.5 * -5.0);
  // The observation reaches the state function: a second frame with twice the rate.
  EXPECT_EQ(aerloc::reweight(p, model, 2.0), 2);
  EXPECT_EQ(model.frames, 2);
  EXPECT_DOUBLE_EQ(p.log_weight[1], -1.0 + 0.5 * -1.0 + 0.5 * -2.0);
}

TEST(Reweight, AnEmptySetIsNoWork) {
  EastwardModel model;
  model.shaping_ = aerloc::likelihood_shaping("test", 1e-3, 1e-3, 1.0);
  aerloc::Particles p;
  EXPECT_EQ(aerloc::reweight(p, model, 1.0), 0);
  EXPECT_EQ(p.size(), 0);
}

// `frames`: an observation standing for three frames (Localiser's thinning once converged) weighs
// as the same observation applied three times, off the map included.
TEST(Reweight, AnObservationForSeveralFramesWeighsAsThatManyUpdates) {
  EastwardModel model;
  model.shaping_ = aerloc::likelihood_shaping("test", 1e-3, 1e-4, 1.5);
  aerloc::Particles each = particles_at_x({0.0, 1.0, 2.0, -1.0, 20.0}, -1.0);
  aerloc::Particles once = each;
  for (int f = 0; f < 3; ++f) EXPECT_EQ(aerloc::reweight(each, model, 0.5), 1);
  EXPECT_EQ(aerloc::reweight(once, model, 0.5, 3.0), 1);
  for (int i = 0; i < once.size(); ++i) EXPECT_NEAR(once.log_weight[i], each.log_weight[i], 1e-12) << i;
  EXPECT_NEAR(once.log_weight[1] - once.log_weight[0], 3.0 * 1.5 * -0.5, 1e-12);
  EXPECT_NEAR(once.log_weight[3], -1.0 + 3.0 * 1.5 * std::log(1e-4), 1e-12);  // off the map
}
