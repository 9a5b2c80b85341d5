// Copyright aerloc authors.
//
// cpp/node/sample_buffer.hpp: which timed message (attitude_t, heading_t) a frame uses.
#include "sample_buffer.hpp"

#include <gtest/gtest.h>

namespace {

struct Sample {
  int64_t utime = 0;
  double value = 0.0;
};
using Buffer = aerloc_node::SampleBuffer<Sample>;

Sample sample(int64_t utime, double value) { return Sample{utime, value}; }

TEST(SampleBuffer, NewestAtMostMaxAgeBeforeTheFrame) {
  Buffer b(50.0);  // ms
  b.insert(sample(1'000'000, 0.1));
  b.insert(sample(1'020'000, 0.2));
  b.insert(sample(1'100'000, 0.3));
  EXPECT_FALSE(b.at(999'999));                           // none before
  EXPECT_EQ(b.at(1'000'000)->value, 0.1);    // same utime
  EXPECT_EQ(b.at(1'050'000)->value, 0.2);    // 30 ms old
  EXPECT_EQ(b.at(1'070'000)->value, 0.2);    // 50 ms old: still
  EXPECT_FALSE(b.at(1'070'001));                          // too old
  EXPECT_EQ(b.at(1'100'500)->value, 0.3);
}

TEST(SampleBuffer, ReorderedGoesToItsPlaceRepeatedReplaces) {
  Buffer b(1000.0);
  b.insert(sample(300, 0.3));
  b.insert(sample(100, 0.1));
  b.insert(sample(200, 0.2));
  b.insert(sample(200, 0.25));
  EXPECT_EQ(b.size(), 3u);
  EXPECT_EQ(b.at(250)->value, 0.25);
  EXPECT_EQ(b.at(150)->value, 0.1);
}

TEST(SampleBuffer, BoundedByForgettingTheOldest) {
  Buffer b(1e9);
  for (int i = 0; i < 1000; ++i) b.insert(sample(i, i));
  EXPECT_EQ(b.size(), Buffer::kCapacity);
  EXPECT_FALSE(b.at(1000 - static_cast<int>(Buffer::kCapacity) - 1));
  EXPECT_EQ(b.at(999)->value, 999);
}

}  // namespace
