// Copyright aerloc authors.
//
// cpp/node/attitude_buffer.hpp: which attitude_t messages are refused (the buffer that keeps them:
// test_sample_buffer.cpp).
#include <gtest/gtest.h>

#include <limits>

#include "attitude_buffer.hpp"

namespace {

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
