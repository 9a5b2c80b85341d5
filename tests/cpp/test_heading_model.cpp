// Copyright aerloc authors.
#include "aerloc/heading_model.hpp"

#include <gtest/gtest.h>

#include <cmath>

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180.0;

}  // namespace

TEST(HeadingModel, FlatWithinTheCompasssUncertaintyAGaussianTailBeyond) {
  const aerloc::Heading h{170 * kDeg, 10 * kDeg};
  aerloc::HeadingModelParams p;
  p.flat_sigmas = 2.0;
  for (double yaw : {170.0, 155.0, 185.0, 150.0, -170.0})  // −170° is 20° from 170°, across ±π
    EXPECT_NEAR(aerloc::heading_log_likelihood(yaw * kDeg, h, p), 0.0, 1e-12) << yaw;
  // One sigma beyond the flat part, either way.
  EXPECT_NEAR(aerloc::heading_log_likelihood(140 * kDeg, h, p), -0.5, 1e-12);
  EXPECT_NEAR(aerloc::heading_log_likelihood(-160 * kDeg, h, p), -0.5, 1e-12);
  // The half turn, the embedding's look-alike: 16 sigma beyond.
  EXPECT_NEAR(aerloc::heading_log_likelihood(-10 * kDeg, h, p), -128.0, 1e-9);
  aerloc::HeadingModelParams gaussian;
  gaussian.flat_sigmas = 0.0;  // the plain Gaussian
  EXPECT_NEAR(aerloc::heading_log_likelihood(160 * kDeg, h, gaussian), -0.5, 1e-12);
  EXPECT_NEAR(aerloc::heading_log_likelihood(150 * kDeg, h, gaussian), -2.0, 1e-12);
  // The default, chosen on the train-tile flights (docs/heading.md): flat within 3σ.
  EXPECT_EQ(aerloc::HeadingModelParams{}.flat_sigmas, 3.0);
  EXPECT_NEAR(aerloc::heading_log_likelihood(140 * kDeg, h, {}), 0.0, 1e-12);
  EXPECT_NEAR(aerloc::heading_log_likelihood(130 * kDeg, h, {}), -0.5, 1e-12);
}
