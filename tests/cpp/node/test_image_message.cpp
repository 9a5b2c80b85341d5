// Copyright aerloc authors.
//
// The node's input boundary (cpp/node/image_message.hpp): what a message on the image channel
// is, and which stated scales reach the localiser.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "image_message.hpp"

namespace {

template <class Message>
std::vector<unsigned char> encode(const Message& m) {
  std::vector<unsigned char> bytes(static_cast<size_t>(m.getEncodedSize()));
  m.encode(bytes.data(), 0, static_cast<int>(bytes.size()));
  return bytes;
}

std::string decode_problem(const std::vector<unsigned char>& bytes) {
  aerloc::image_t out;
  return aerloc_node::decode_image(bytes.data(), bytes.size(), &out);
}

TEST(DecodeImage, AnotherAerlocTypeIsNamed) {
  // The case: a pose_t on the image channel used to read as a lying size field.
  aerloc::pose_t pose{};
  pose.latitude = 40.7;
  pose.longitude = -74.0;
  EXPECT_EQ(decode_problem(encode(pose)), "an aerloc.pose_t message, not an aerloc.image_t (another publisher on this channel?)");
  EXPECT_NE(decode_problem(encode(aerloc::odometry_t{})).find("an aerloc.odometry_t message"), std::string::npos);
  EXPECT_NE(decode_problem(encode(aerloc::status_t{})).find("an aerloc.status_t message"), std::string::npos);
}

TEST(DecodeImage, UnknownFingerprintsAndShortMessages) {
  EXPECT_EQ(decode_problem(std::vector<unsigned char>(64, 0xff)), "not an aerloc.image_t (fingerprint 0xffffffffffffffff)");
  EXPECT_EQ(decode_problem({1, 2, 3}), "message too short (3 bytes)");
  // The right fingerprint but no room for the header.
  aerloc::image_t m{};
  std::vector<unsigned char> bytes = encode(m);
  bytes.resize(20);
  EXPECT_EQ(decode_problem(bytes), "message too short (20 bytes)");
}

TEST(DecodeImage, AValidImageDecodes) {
  aerloc::image_t m{};
  m.width = m.height = 2;
  m.data.assign(4, 7);
  m.size = 4;
  EXPECT_EQ(decode_problem(encode(m)), "");
}

constexpr double kFootprint = 115.2;

TEST(StatedScale, BelievesPlausibleScalesOnly) {
  // 128 px frames: the band is [0.5·115.2/128, 115.2/16] = [0.45, 7.2] m/px.
  EXPECT_EQ(aerloc_node::stated_scale(0.9, 128, 128, kFootprint).metres_per_pixel, 0.9);
  EXPECT_EQ(aerloc_node::stated_scale(0.45, 128, 200, kFootprint).metres_per_pixel, 0.45);
  EXPECT_EQ(aerloc_node::stated_scale(7.2, 128, 128, kFootprint).metres_per_pixel, 7.2);
  for (const double bad : {0.4499, 7.21, 1e300, 1e-300, -1.0, -0.0 - 1e-9,
                           std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::infinity(),
                           -std::numeric_limits<double>::infinity(), std::numeric_limits<double>::denorm_min()}) {
    const aerloc_node::StatedScale s = aerloc_node::stated_scale(bad, 128, 128, kFootprint);
    EXPECT_EQ(s.metres_per_pixel, 0.0) << bad;
    EXPECT_FALSE(s.problem.empty()) << bad;
  }
}

TEST(StatedScale, ZeroIsTheMessagesOwnUnknownAndNoProblem) {
  const aerloc_node::StatedScale s = aerloc_node::stated_scale(0.0, 128, 128, kFootprint);
  EXPECT_EQ(s.metres_per_pixel, 0.0);
  EXPECT_TRUE(s.problem.empty());
}

TEST(StatedScale, ProblemsSayWhy) {
  EXPECT_EQ(aerloc_node::stated_scale(std::nan(""), 64, 64, kFootprint).problem,
            "metres_per_pixel nan: not a positive finite number");
  const std::string huge = aerloc_node::stated_scale(1e300, 128, 128, kFootprint).problem;
  EXPECT_NE(huge.find("metres_per_pixel 1e+300"), std::string::npos) << huge;
  EXPECT_NE(huge.find("115.2 m footprint"), std::string::npos) << huge;
  EXPECT_NE(huge.find("[0.45, 7.2]"), std::string::npos) << huge;
}

// Property: any bit pattern as the stated scale, any frame size → 0 or a finite scale at which
// the frame holds half the footprint and the footprint spans 16 pixels.
TEST(StatedScale, AnyInputGivesUnknownOrAPlausibleScale) {
  std::mt19937_64 rng(3);
  for (int trial = 0; trial < 200000; ++trial) {
    const uint64_t bits = rng();
    double mpp;
    std::memcpy(&mpp, &bits, sizeof mpp);
    if (trial % 2 == 0) mpp = std::ldexp(static_cast<double>(rng() % 1000) / 100.0, static_cast<int>(rng() % 9) - 4);
    const int w = 1 + static_cast<int>(rng() % 4096), h = 1 + static_cast<int>(rng() % 4096);
    const double s = aerloc_node::stated_scale(mpp, w, h, kFootprint).metres_per_pixel;
    if (s == 0.0) continue;
    ASSERT_TRUE(std::isfinite(s));
    ASSERT_EQ(s, mpp);
    ASSERT_GE(std::min(w, h) * s, 0.5 * kFootprint * (1 - 1e-12));
    ASSERT_GE(kFootprint / s, 16.0 * (1 - 1e-12));
  }
}

}  // namespace
