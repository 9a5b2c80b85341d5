// Copyright aerloc authors.
//
// cpp/node/heading_input.hpp: which heading_t messages are refused.
#include "heading_input.hpp"

#include <gtest/gtest.h>

#include <limits>

TEST(HeadingProblem, NonFiniteYawsAndSigmasOutsideZeroToPiAreRefused) {
  aerloc::heading_t m{};
  m.yaw = -2.5;
  m.yaw_sigma = 0.2;
  EXPECT_EQ(aerloc_node::heading_problem(m), "");
  m.yaw = 20.0;  // beyond ±4π: a unit error (degrees?)
  EXPECT_NE(aerloc_node::heading_problem(m).find("yaw 20"), std::string::npos);
  m.yaw = std::numeric_limits<double>::quiet_NaN();
  EXPECT_NE(aerloc_node::heading_problem(m).find("not a finite angle"), std::string::npos);
  m.yaw = 1.0;
  for (double sigma : {0.0, -0.1, 4.0, std::numeric_limits<double>::infinity(), std::numeric_limits<double>::quiet_NaN()}) {
    m.yaw_sigma = sigma;
    EXPECT_NE(aerloc_node::heading_problem(m).find("yaw_sigma"), std::string::npos) << sigma;
  }
}
