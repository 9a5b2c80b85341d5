// Copyright aerloc authors.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "aerloc/reachable_region.hpp"

namespace {
aerloc::OdometryResult moved(double forward, double left) {
  aerloc::OdometryResult u;
  u.forward_m = forward;
  u.left_m = left;
  u.valid = true;
  return u;
}
const aerloc::Bounds kLargeGrid{-1e5, -1e5, 1e5, 1e5};
}  // namespace

TEST(ReachableRegion, DiscContainsItsInsideAndRim) {
  const aerloc::Disc d{10.0, -5.0, 5.0};
  EXPECT_TRUE(d.contains(10.0, -5.0));
  EXPECT_TRUE(d.contains(13.0, -1.0));  // on the rim: 3-4-5
  EXPECT_FALSE(d.contains(13.0, -0.9));
  EXPECT_FALSE(d.contains(std::nan(""), 0.0));
}

TEST(ReachableRegion, GrowsByTheDistanceFlownWithItsMargins) {
  aerloc::ReachableRegion region;  // motion margin 0.2, 2 m per step
  EXPECT_FALSE(region.disc());
  region.start(100.0, 200.0, 500.0);
  ASSERT_TRUE(region.disc());
  region.grow(moved(3.0, 4.0), true, 3.0, kLargeGrid);  // 5 m: + 5·1.2 + 2
  EXPECT_DOUBLE_EQ(region.disc()->radius_m, 508.0);
  region.grow(moved(3.0, 4.0), false, 3.0, kLargeGrid);  // the failure prior's 5 m, inflated 3×
  EXPECT_DOUBLE_EQ(region.disc()->radius_m, 508.0 + 5.0 * 1.2 * 3.0 + 2.0);
  region.grow(aerloc::OdometryResult{}, false, 3.0, kLargeGrid);  // no motion known: the margin only
  EXPECT_DOUBLE_EQ(region.disc()->radius_m, 528.0 + 2.0);
  // The centre stays: without a heading the direction of the steps is unknown.
  EXPECT_DOUBLE_EQ(region.disc()->x, 100.0);
  EXPECT_DOUBLE_EQ(region.disc()->y, 200.0);
  region.clear();
  EXPECT_FALSE(region.disc());
}

TEST(ReachableRegion, EndsOnceTheDiscHoldsTheWholeGrid) {
  aerloc::ReachableRegion region;
  const aerloc::Bounds grid{0.0, 0.0, 300.0, 400.0};
  region.start(0.0, 0.0, 480.0);  // the far corner (300, 400) is 500 m away
  region.grow(moved(5.0, 0.0), true, 3.0, grid);  // 488 m
  ASSERT_TRUE(region.disc());
  region.grow(moved(10.0, 0.0), true, 3.0, grid);  // 502 m: every pose of the grid is reachable
  EXPECT_FALSE(region.disc());
}

TEST(ReachableRegion, DisabledOrABadPriorStartsNone) {
  aerloc::ReachableRegionParams off;
  off.enabled = false;
  aerloc::ReachableRegion disabled(off);
  disabled.start(0.0, 0.0, 100.0);
  EXPECT_FALSE(disabled.disc());
  aerloc::ReachableRegion region;
  region.start(0.0, 0.0, std::numeric_limits<double>::infinity());
  EXPECT_FALSE(region.disc());
  region.start(std::nan(""), 0.0, 100.0);
  EXPECT_FALSE(region.disc());
  region.start(0.0, 0.0, -1.0);
  EXPECT_FALSE(region.disc());
}
