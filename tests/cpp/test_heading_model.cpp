// Copyright aerloc authors.
#include "aerloc/heading_model.hpp"

#include <gtest/gtest.h>

#include <cmath>

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180.0;

}  // namespace

TEST(HeadingModel, TemperedGaussianOfTheWrappedYawDifference) {
  const aerloc::Heading h{170 * kDeg, 10 * kDeg};
  aerloc::HeadingModelParams p;
  EXPECT_DOUBLE_EQ(aerloc::heading_log_likelihood(170 * kDeg, h, p), 0.0);
  // One sigma either way, and across ±π (−170° is 20° from 170°: two sigma).
  EXPECT_NEAR(aerloc::heading_log_likelihood(160 * kDeg, h, p), -0.5 / p.correlation_frames, 1e-12);
  EXPECT_NEAR(aerloc::heading_log_likelihood(180 * kDeg, h, p), -0.5 / p.correlation_frames, 1e-12);
  EXPECT_NEAR(aerloc::heading_log_likelihood(-170 * kDeg, h, p), -2.0 / p.correlation_frames, 1e-12);
  // The half turn, the embedding's look-alike: 18 sigma, e^-16.2 at the default tempering.
  EXPECT_NEAR(aerloc::heading_log_likelihood(-10 * kDeg, h, p), -162.0 / p.correlation_frames, 1e-9);
  p.correlation_frames = 1.0;  // untempered: one independent measurement per frame
  EXPECT_NEAR(aerloc::heading_log_likelihood(160 * kDeg, h, p), -0.5, 1e-12);
}
