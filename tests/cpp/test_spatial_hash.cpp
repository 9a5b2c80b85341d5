// Copyright aerloc authors.
#include <gtest/gtest.h>

#include <cmath>
#include <set>

#include "aerloc/spatial_hash.hpp"

namespace {
constexpr double kPi = 3.14159265358979323846;
}

TEST(SpatialHash, CellsFloorThePositionAndWrapTheYaw) {
  const aerloc::CellResolution r{20.0, kPi / 6};  // 12 yaw cells
  EXPECT_EQ(aerloc::yaw_cells(r), 12);
  const aerloc::Cell a = aerloc::cell_of(39.9, -0.1, 0.0, r);
  ASSERT_TRUE(a.valid);
  EXPECT_EQ(a.i, 1);
  EXPECT_EQ(a.j, -1);
  EXPECT_EQ(a.k, 6);  // yaw 0 is half way round from −π
  EXPECT_EQ(aerloc::cell_of(0, 0, kPi, r).k, 0);  // π and −π are the same heading
  EXPECT_EQ(aerloc::cell_of(0, 0, -kPi, r).k, 0);
  EXPECT_EQ(aerloc::cell_of(0, 0, kPi - 1e-9, r).k, 11);
  EXPECT_EQ(aerloc::cell_of(0, 0, 3 * kPi - 0.1, r).k, 11);  // wrapped first
}

TEST(SpatialHash, NonFiniteOrAbsurdStatesHaveNoCell) {
  const aerloc::CellResolution r;
  EXPECT_FALSE(aerloc::cell_of(std::nan(""), 0, 0, r).valid);
  EXPECT_FALSE(aerloc::cell_of(0, INFINITY, 0, r).valid);
  EXPECT_FALSE(aerloc::cell_of(0, 0, std::nan(""), r).valid);
  EXPECT_FALSE(aerloc::cell_of(1e300, 0, 0, r).valid);
  EXPECT_TRUE(aerloc::cell_of(4.5e6, 5.9e5, 0, r).valid);  // UTM coordinates fit
}

TEST(SpatialHash, DistinctCellsHaveDistinctKeys) {
  std::set<uint64_t> keys;
  int count = 0;
  for (int i : {-8388607, -1, 0, 1, 8388607})
    for (int j : {-8388607, -1, 0, 1, 8388607})
      for (int k : {0, 1, 35}) {
        keys.insert(aerloc::pack_cell(i, j, k));
        ++count;
      }
  EXPECT_EQ(static_cast<int>(keys.size()), count);
}
