// Copyright aerloc authors.
#include "aerloc/flow_odometry.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include "aerloc/odometry.hpp"
#include "test_util.hpp"

namespace {
constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180.0;
constexpr double kGsd = 0.9;  // pix2pix-maps: ~0.9 m per pixel
constexpr int kS = 128;       // the node's camera frame side

using aerloc_test::Motion;

void render_pair(const cv::Mat& aerial, double yaw1, const Motion& m, cv::Mat* f1, cv::Mat* f2,
                 double scale = 1.0) {
  aerloc_test::render_motion_pair(aerial, kGsd, kS, yaw1, m, f1, f2, scale);
}

// The motions of test_odometry.cpp: translations up to 15 m (17 px) and yaw changes up to 5°.
const Motion kMotions[] = {{12.0, 0.0, 0.0},     {5.0, -3.0, 3 * kDeg}, {-4.0, 8.0, -4 * kDeg},
                           {15.0, 4.0, 2 * kDeg}, {0.0, 0.0, 5 * kDeg}, {9.0, -9.0, -2 * kDeg}};

}  // namespace

TEST(FlowOdometry, RecoversKnownMotionOnRealAerialImage) {
  // Same cases and tolerances as HomographyOdometry's test: 1 m and 0.5°.
  for (const char* tile : {"1.jpg", "42.jpg"}) {
    const cv::Mat aerial = aerloc_test::load_aerial(tile);
    if (aerial.empty()) FAIL() << "dataset not found under " << aerloc_test::dataset_dir();
    int n = 0;
    for (const Motion& m : kMotions) {
      for (double yaw1 : {0.0, 0.7, -2.0}) {
        cv::Mat f1, f2;
        render_pair(aerial, yaw1, m, &f1, &f2);
        aerloc::FlowOdometry odo;
        const aerloc::OdometryResult r = odo.estimate(f1, f2, kGsd);
        ASSERT_TRUE(r.valid) << tile << " case " << n << " tracked " << r.matches << " inliers "
                             << r.inliers;
        EXPECT_NEAR(r.forward_m, m.forward, 1.0) << tile << " case " << n;
        EXPECT_NEAR(r.left_m, m.left, 1.0) << tile << " case " << n;
        EXPECT_NEAR(r.dyaw_rad, m.dyaw, 0.5 * kDeg) << tile << " case " << n;
        EXPECT_GE(r.inliers, odo.params().min_inliers);
        EXPECT_LE(r.inliers, r.matches);
        ++n;
      }
    }
  }
}

TEST(FlowOdometry, ToleratesAltitudeChangeBetweenFrames) {
  // ×1.1 and ×1/1.1 footprint changes: the similarity's scale absorbs them and the
  // translation is in frame t−1's pixels, scaled by frame t−1's ground sample distance.
  const cv::Mat aerial = aerloc_test::load_aerial("1.jpg");
  if (aerial.empty()) FAIL() << "dataset not found under " << aerloc_test::dataset_dir();
  const Motion motions[] = {{12.0, 0.0, 0.0}, {5.0, -3.0, 3 * kDeg}, {-4.0, 8.0, -4 * kDeg},
                            {0.0, 0.0, 0.0}};
  int n = 0;
  for (double scale : {1.1, 1.0 / 1.1}) {
    for (const Motion& m : motions) {
      for (double yaw1 : {0.0, 0.7, -2.0}) {
        cv::Mat f1, f2;
        render_pair(aerial, yaw1, m, &f1, &f2, scale);
        aerloc::FlowOdometry odo;
        const aerloc::OdometryResult r = odo.estimate(f1, f2, kGsd);
        ASSERT_TRUE(r.valid) << "case " << n << " tracked " << r.matches << " inliers " << r.inliers;
        EXPECT_NEAR(r.forward_m, m.forward, 1.0) << "case " << n << " scale " << scale;
        EXPECT_NEAR(r.left_m, m.left, 1.0) << "case " << n << " scale " << scale;
        EXPECT_NEAR(r.dyaw_rad, m.dyaw, 0.5 * kDeg) << "case " << n << " scale " << scale;
        // Stateful, as the localiser runs it: each frame comes with its own scale, and the
        // metres come from the previous frame's.
        aerloc::FlowOdometry stateful;
        stateful.update(f1, kGsd);
        const aerloc::OdometryResult s = stateful.update(f2, kGsd * scale);
        EXPECT_NEAR(s.forward_m, r.forward_m, 1e-9) << "case " << n;
        EXPECT_NEAR(s.left_m, r.left_m, 1e-9) << "case " << n;
        // Twice the ground sample distance for the same pixels: twice the metres.
        const aerloc::OdometryResult d = odo.estimate(f1, f2, 2 * kGsd);
        EXPECT_NEAR(d.forward_m, 2 * r.forward_m, 1e-9) << "case " << n;
        EXPECT_NEAR(d.dyaw_rad, r.dyaw_rad, 1e-12) << "case " << n;
        ++n;
      }
    }
  }
}

TEST(FlowOdometry, LimitsRejectTooLargeAScaleChange) {
  // The validity limits are HomographyOdometry's (decompose_motion): a 10 % altitude change
  // is refused by a 5 % scale window and accepted by the default one.
  const cv::Mat aerial = aerloc_test::load_aerial("1.jpg");
  if (aerial.empty()) FAIL() << "dataset not found under " << aerloc_test::dataset_dir();
  cv::Mat f1, f2;
  render_pair(aerial, 0.4, {6.0, 2.0, 1 * kDeg}, &f1, &f2, 1.1);
  aerloc::FlowOdometryParams tight;
  tight.limits.min_scale = 0.95;
  tight.limits.max_scale = 1.05;
  EXPECT_TRUE(aerloc::FlowOdometry().estimate(f1, f2, kGsd).valid);
  const aerloc::OdometryResult r = aerloc::FlowOdometry(tight).estimate(f1, f2, kGsd);
  EXPECT_FALSE(r.valid);
  EXPECT_GE(r.inliers, tight.min_inliers);  // tracked and fitted, then refused
}

TEST(FlowOdometry, StatefulUpdateMatchesStatelessAndReset) {
  const cv::Mat aerial = aerloc_test::load_aerial("1.jpg");
  if (aerial.empty()) FAIL() << "dataset not found";
  cv::Mat f1, f2;
  render_pair(aerial, 0.3, {10.0, 2.0, 2 * kDeg}, &f1, &f2);
  aerloc::FlowOdometry stateful, stateless;
  EXPECT_FALSE(stateful.update(f1, kGsd).valid);  // first frame: nothing to track from
  const aerloc::OdometryResult a = stateful.update(f2, kGsd);
  const aerloc::OdometryResult b = stateless.estimate(f1, f2, kGsd);
  ASSERT_TRUE(a.valid);
  EXPECT_NEAR(a.forward_m, b.forward_m, 1e-9);
  EXPECT_NEAR(a.left_m, b.left_m, 1e-9);
  EXPECT_NEAR(a.dyaw_rad, b.dyaw_rad, 1e-12);
  EXPECT_EQ(a.matches, b.matches);
  EXPECT_NEAR(a.forward_m, 10.0, 1.0);
  stateful.reset();
  EXPECT_FALSE(stateful.update(f2, kGsd).valid);
  // After reset() f2 is the previous frame: f2 -> f1 is the inverse motion.
  const aerloc::OdometryResult back = stateful.update(f1, kGsd);
  ASSERT_TRUE(back.valid);
  EXPECT_NEAR(back.dyaw_rad, -2 * kDeg, 0.5 * kDeg);
}

TEST(FlowOdometry, TracksAFlightFrameAfterFrame) {
  // A turning flight at 5 m/s, one frame per second (bench/README.md's circle): every step
  // through update(), whose pyramids are swapped and reused, gives the true motion.
  const cv::Mat aerial = aerloc_test::load_aerial("1.jpg");
  if (aerial.empty()) FAIL() << "dataset not found";
  const aerloc::NorthUpRaster raster{aerial, 0, 0, kGsd};
  const double turn = 1.5 * kDeg, radius = 5.0 / turn, cx = 300 * kGsd, cy = -300 * kGsd;
  aerloc::FlowOdometry odo;
  for (int t = 0; t < 12; ++t) {
    const double angle = t * turn;
    cv::Mat frame = aerloc::render_camera_view(raster, cx + 0.5 * radius * std::cos(angle),
                                               cy + 0.5 * radius * std::sin(angle),
                                               angle + kPi / 2, kS, kGsd);
    const aerloc::OdometryResult r = odo.update(frame, kGsd);
    if (t == 0) {
      EXPECT_FALSE(r.valid);
      continue;
    }
    // Chord of the half-radius circle, seen from the previous pose: it points forward and
    // turns left by half the turn.
    const double chord = 2 * 0.5 * radius * std::sin(turn / 2);
    ASSERT_TRUE(r.valid) << "step " << t;
    EXPECT_NEAR(r.forward_m, chord * std::cos(turn / 2), 0.5) << "step " << t;
    EXPECT_NEAR(r.left_m, chord * std::sin(turn / 2), 0.5) << "step " << t;
    EXPECT_NEAR(r.dyaw_rad, turn, 0.5 * kDeg) << "step " << t;
  }
}

TEST(FlowOdometry, AgreesWithHomographyOdometry) {
  // Two independent front ends (descriptor matching vs tracking) on the same pairs: within
  // the sum of their test tolerances of each other.
  const cv::Mat aerial = aerloc_test::load_aerial("11.jpg");
  if (aerial.empty()) FAIL() << "dataset not found";
  int n = 0;
  for (const Motion& m : kMotions) {
    for (double yaw1 : {0.2, 2.5}) {
      cv::Mat f1, f2;
      render_pair(aerial, yaw1, m, &f1, &f2);
      const aerloc::OdometryResult h = aerloc::HomographyOdometry().estimate(f1, f2, kGsd);
      const aerloc::OdometryResult f = aerloc::FlowOdometry().estimate(f1, f2, kGsd);
      ASSERT_TRUE(h.valid) << "case " << n;
      ASSERT_TRUE(f.valid) << "case " << n;
      EXPECT_NEAR(f.forward_m, h.forward_m, 2.0) << "case " << n;
      EXPECT_NEAR(f.left_m, h.left_m, 2.0) << "case " << n;
      EXPECT_NEAR(f.dyaw_rad, h.dyaw_rad, 1.0 * kDeg) << "case " << n;
      ++n;
    }
  }
}

TEST(FlowOdometry, ColourAndGreyFramesGiveTheSameMotion) {
  const cv::Mat aerial = aerloc_test::load_aerial("1.jpg");
  if (aerial.empty()) FAIL() << "dataset not found";
  cv::Mat f1, f2, c1, c2, a1, a2;
  render_pair(aerial, 1.0, {7.0, -2.0, 1 * kDeg}, &f1, &f2);
  cv::cvtColor(f1, c1, cv::COLOR_GRAY2BGR);
  cv::cvtColor(f2, c2, cv::COLOR_GRAY2BGR);
  cv::cvtColor(f1, a1, cv::COLOR_GRAY2BGRA);
  cv::cvtColor(f2, a2, cv::COLOR_GRAY2BGRA);
  aerloc::FlowOdometry odo;
  const aerloc::OdometryResult g = odo.estimate(f1, f2, kGsd);
  ASSERT_TRUE(g.valid);
  for (const auto& [p, q] : {std::pair{c1, c2}, std::pair{a1, a2}}) {
    const aerloc::OdometryResult c = odo.estimate(p, q, kGsd);
    ASSERT_TRUE(c.valid);
    EXPECT_NEAR(c.forward_m, g.forward_m, 1e-9);
    EXPECT_NEAR(c.dyaw_rad, g.dyaw_rad, 1e-12);
  }
}

TEST(FlowOdometry, MaskedPixelsGiveNoTracks) {
  // As HomographyOdometry's test: 55% of both frames is the same static texture, which tracked
  // says the aircraft stood still. Masked, no keypoint is detected there and no track kept.
  const Motion m{12.0, 3.0, 2 * kDeg};
  cv::Mat f1, f2;
  const cv::Mat ground = aerloc_test::render_partly_static_pair(kGsd, m, &f1, &f2);
  if (ground.empty()) FAIL() << "dataset not found under " << aerloc_test::dataset_dir();
  aerloc::FlowOdometry odo;
  const aerloc::OdometryResult unmasked = odo.estimate(f1, f2, kGsd);
  EXPECT_FALSE(unmasked.valid && std::abs(unmasked.forward_m - m.forward) < 1.0)
      << "the test's static part should have won: forward " << unmasked.forward_m;
  const aerloc::OdometryResult r = odo.estimate(f1, f2, kGsd, ground, ground);
  ASSERT_TRUE(r.valid) << "tracks " << r.matches << " inliers " << r.inliers;
  EXPECT_NEAR(r.forward_m, m.forward, 1.0);
  EXPECT_NEAR(r.left_m, m.left, 1.0);
  EXPECT_NEAR(r.dyaw_rad, m.dyaw, 0.5 * kDeg);
  // Tracks that land on the current frame's blank part are dropped too: with only frame 2
  // masked, frame 1's keypoints on the static patch stay put, inside frame 2's blank part.
  const aerloc::OdometryResult landed = odo.estimate(f1, f2, kGsd, cv::Mat(), ground);
  ASSERT_TRUE(landed.valid) << "tracks " << landed.matches;
  EXPECT_NEAR(landed.forward_m, m.forward, 1.0);
  EXPECT_FALSE(odo.update(f1, kGsd, cv::Mat(10, 10, CV_8UC1, cv::Scalar(255))).valid);
}

TEST(FlowOdometry, TexturelessAndBadInputFailCleanly) {
  aerloc::FlowOdometry odo;
  const cv::Mat grey(kS, kS, CV_8UC1, cv::Scalar(128));
  aerloc::OdometryResult r = odo.estimate(grey, grey, kGsd);
  EXPECT_FALSE(r.valid);  // no corners to track
  EXPECT_EQ(r.forward_m, 0.0);
  EXPECT_EQ(r.matches, 0);
  EXPECT_FALSE(odo.update(grey, kGsd).valid);
  EXPECT_FALSE(odo.update(grey, kGsd).valid);
  EXPECT_FALSE(odo.estimate(cv::Mat(), grey, kGsd).valid);                                // empty
  EXPECT_FALSE(odo.estimate(grey, cv::Mat(64, 64, CV_8UC1, cv::Scalar(0)), kGsd).valid);  // sizes differ
  EXPECT_FALSE(odo.estimate(cv::Mat(kS, kS, CV_32FC1, cv::Scalar(0.5)), grey, kGsd).valid);  // not 8-bit
  EXPECT_FALSE(odo.estimate(cv::Mat(kS, kS, CV_8UC2, cv::Scalar(0)), grey, kGsd).valid);  // 2 channels
  EXPECT_FALSE(odo.estimate(cv::Mat(4, 4, CV_8UC1, cv::Scalar(9)), cv::Mat(4, 4, CV_8UC1), kGsd).valid);
  cv::Mat noise(kS, kS, CV_8UC1);
  cv::randu(noise, 0, 255);
  EXPECT_FALSE(odo.estimate(noise, noise, std::nan("")).valid);  // unknown scale
  EXPECT_FALSE(odo.estimate(noise, noise, -1.0).valid);
  cv::Mat other(kS, kS, CV_8UC1);
  cv::randu(other, 0, 255);
  EXPECT_NO_THROW(odo.estimate(noise, other, kGsd));  // unrelated frames: whatever, no crash
  // Stateful: a bad frame makes this step and the next invalid, then tracking resumes.
  const cv::Mat aerial = aerloc_test::load_aerial("1.jpg");
  if (aerial.empty()) return;
  cv::Mat f1, f2;
  render_pair(aerial, 0.0, {8.0, 0.0, 0.0}, &f1, &f2);
  aerloc::FlowOdometry stateful;
  stateful.update(f1, kGsd);
  EXPECT_FALSE(stateful.update(cv::Mat(), kGsd).valid);
  EXPECT_FALSE(stateful.update(f1, kGsd).valid);
  EXPECT_TRUE(stateful.update(f2, kGsd).valid);
}

TEST(FlowOdometry, RecoversKnownMotionAtAnyResolution) {
  // As test_odometry.cpp's: one 115.2 m footprint at 96 px to 1280 × 720 px. At 1280 × 720
  // (0.16 m/px) 12 m is 75 px, beyond what 3 LK levels of an 11-px window capture unless the
  // frame is worked at 256 px (docs/camera.md).
  const cv::Mat aerial = aerloc_test::load_aerial("1.jpg");
  if (aerial.empty()) FAIL() << "dataset not found under " << aerloc_test::dataset_dir();
  for (const cv::Size size : {cv::Size(96, 96), cv::Size(640, 480), cv::Size(1280, 720)}) {
    const double gsd = 115.2 / std::min(size.width, size.height);
    int n = 0;
    for (const Motion& m : kMotions) {
      for (double yaw1 : {0.0, 0.7, -2.0}) {
        cv::Mat f1, f2;
        aerloc_test::render_motion_pair(aerial, kGsd, size, gsd, yaw1, m, &f1, &f2);
        aerloc::FlowOdometry odo;
        const aerloc::OdometryResult r = odo.estimate(f1, f2, gsd);
        ASSERT_TRUE(r.valid) << size << " case " << n << " tracks " << r.matches;
        EXPECT_NEAR(r.forward_m, m.forward, 1.0) << size << " case " << n;
        EXPECT_NEAR(r.left_m, m.left, 1.0) << size << " case " << n;
        EXPECT_NEAR(r.dyaw_rad, m.dyaw, 0.5 * kDeg) << size << " case " << n;
        ++n;
      }
    }
  }
}
