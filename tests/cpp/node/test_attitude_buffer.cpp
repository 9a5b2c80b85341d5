// Copyright aerloc authors.
//
// cpp/node/attitude_buffer.hpp: which attitude a frame is rectified with, and which are refused.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "attitude_buffer.hpp"

namespace {

using aerloc_node::AttitudeBuffer;
using aerloc_node::AttitudeSample;

AttitudeSample sample(int64_t utime, double roll) { return AttitudeSample{utime, {roll, 0.0}, 100.0}; }

TEST(AttitudeBuffer, NewestAtMostMaxAgeBeforeTheFrame) {
  AttitudeBuffer b(50.0);  // ms
  b.insert(sample(1'000'000, 0.1));
  b.insert(sample(1'020'000, 0.2));
  b.insert(sample(1'100'000, 0.3));
  EXPECT_FALSE(b.at(999'999));                           // none before
  EXPECT_EQ(b.at(1'000'000)->attitude.roll_rad, 0.1);    // same utime
  EXPECT_EQ(b.at(1'050'000)->attitude.roll_rad, 0.2);    // 30 ms old
  EXPECT_EQ(b.at(1'070'000)->attitude.roll_rad, 0.2);    // 50 ms old: still
  EXPECT_FALSE(b.at(1'070'001));                          // too old
  EXPECT_EQ(b.at(1'100'500)->attitude.roll_rad, 0.3);
}

TEST(AttitudeBuffer, ReorderedGoesToItsPlaceRepeatedReplaces) {
  AttitudeBuffer b(1000.0);
  b.insert(sample(300, 0.3));
  b.insert(sample(100, 0.1));
  b.insert(sample(200, 0.2));
  b.insert(sample(200, 0.25));
  EXPECT_EQ(b.size(), 3u);
  EXPECT_EQ(b.at(250)->attitude.roll_rad, 0.25);
  EXPECT_EQ(b.at(150)->attitude.roll_rad, 0.1);
}

TEST(AttitudeBuffer, BoundedByForgettingTheOldest) {
  AttitudeBuffer b(1e9);
  for (int i = 0; i < 1000; ++i) b.insert(sample(i, i));
  EXPECT_EQ(b.size(), AttitudeBuffer::kCapacity);
  EXPECT_FALSE(b.at(1000 - static_cast<int>(AttitudeBuffer::kCapacity) - 1));
  EXPECT_EQ(b.at(999)->attitude.roll_rad, 999);
}

TEST(AttitudeProblem, BrokenAnglesAndHeightsAreRefusedNaNHeightIsUnknown) {
  aerloc::attitude_t m{};
  m.altitude_agl = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(aerloc_node::attitude_problem(m), "");
  m.altitude_agl = 120.0;
  EXPECT_EQ(aerloc_node::attitude_problem(m), "");
  m.altitude_agl = -1.0;
  EXPECT_NE(aerloc_node::attitude_problem(m).find("altitude_agl"), std::string::npos);
  m.altitude_agl = std::numeric_limits<double>::infinity();
  EXPECT_NE(aerloc_node::attitude_problem(m), "");
  m.altitude_agl = 120.0;
  m.pitch = 2.0;  // beyond pi/2
  EXPECT_NE(aerloc_node::attitude_problem(m).find("Euler"), std::string::npos);
  m.pitch = 0.0;
  m.roll = std::numeric_limits<double>::quiet_NaN();
  EXPECT_NE(aerloc_node::attitude_problem(m).find("Euler"), std::string::npos);
}

}  // namespace
