// Copyright aerloc authors.
#include <gtest/gtest.h>

#include <cmath>

#include "aerloc/odometry.hpp"
#include "test_util.hpp"

namespace {
constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180.0;
constexpr double kGsd = 0.9;  // pix2pix-maps: ~0.9 m per pixel
constexpr int kS = 128;

using aerloc_test::Motion;

void render_pair(const cv::Mat& aerial, double yaw1, const Motion& m, cv::Mat* f1, cv::Mat* f2,
                 double scale = 1.0) {
  aerloc_test::render_motion_pair(aerial, kGsd, kS, yaw1, m, f1, f2, scale);
}

}  // namespace

TEST(Odometry, DecomposeFollowsConventions) {
  // Pure translation: the ground moves down in the image when flying forward.
  aerloc::HomographyOdometry odo;
  const double c = 64.0;
  cv::Matx33d H(1, 0, 0, 0, 1, 10, 0, 0, 1);  // content shifted 10 px down = flew 10 px forward
  aerloc::OdometryResult r = odo.decompose(H, c, c, 0.5);
  ASSERT_TRUE(r.valid);
  EXPECT_NEAR(r.forward_m, 5.0, 1e-12);
  EXPECT_NEAR(r.left_m, 0.0, 1e-12);
  EXPECT_NEAR(r.dyaw_rad, 0.0, 1e-12);
  // Content shifted right = flew left.
  H = cv::Matx33d(1, 0, 4, 0, 1, 0, 0, 0, 1);
  r = odo.decompose(H, c, c, 1.0);
  EXPECT_NEAR(r.left_m, 4.0, 1e-12);
  // Rotation about the centre: H = T(c)·R(φ)·T(−c) in (u, v) maps to dyaw = φ, no translation.
  const double phi = 0.1;
  const cv::Matx33d T(1, 0, c, 0, 1, c, 0, 0, 1), Ti(1, 0, -c, 0, 1, -c, 0, 0, 1);
  const cv::Matx33d R(std::cos(phi), -std::sin(phi), 0, std::sin(phi), std::cos(phi), 0, 0, 0, 1);
  r = odo.decompose(T * R * Ti, c, c, 1.0);
  ASSERT_TRUE(r.valid);
  EXPECT_NEAR(r.dyaw_rad, phi, 1e-12);
  EXPECT_NEAR(r.forward_m, 0.0, 1e-9);
  EXPECT_NEAR(r.left_m, 0.0, 1e-9);
}

TEST(Odometry, DegenerateHomographiesAreInvalid) {
  aerloc::HomographyOdometry odo;
  const double nan = std::nan("");
  EXPECT_FALSE(odo.decompose(cv::Matx33d(nan, 0, 0, 0, 1, 0, 0, 0, 1), 64, 64, 1).valid);
  EXPECT_FALSE(odo.decompose(cv::Matx33d(3, 0, 0, 0, 3, 0, 0, 0, 1), 64, 64, 1).valid);      // scale 3
  EXPECT_FALSE(odo.decompose(cv::Matx33d(0.3, 0, 0, 0, 0.3, 0, 0, 0, 1), 64, 64, 1).valid);  // scale 0.3
  EXPECT_FALSE(odo.decompose(cv::Matx33d(-1, 0, 0, 0, 1, 0, 0, 0, 1), 64, 64, 1).valid);     // mirror
  EXPECT_FALSE(odo.decompose(cv::Matx33d(1, 0.6, 0, 0, 1, 0, 0, 0, 1), 64, 64, 1).valid);    // shear
  EXPECT_FALSE(odo.decompose(cv::Matx33d(1, 0, 0, 0, 1, 0, 0.1, 0, 1), 64, 64, 1).valid);    // perspective
  EXPECT_FALSE(odo.decompose(cv::Matx33d(0, 0, 0, 0, 0, 0, 0, 0, 0), 64, 64, 1).valid);
}

TEST(Odometry, RecoversKnownMotionOnRealAerialImage) {
  const cv::Mat aerial = aerloc_test::load_aerial("1.jpg");
  if (aerial.empty()) FAIL() << "dataset not found under " << aerloc_test::dataset_dir();
  const Motion motions[] = {{12.0, 0.0, 0.0},     {5.0, -3.0, 3 * kDeg}, {-4.0, 8.0, -4 * kDeg},
                            {15.0, 4.0, 2 * kDeg}, {0.0, 0.0, 5 * kDeg}, {9.0, -9.0, -2 * kDeg}};
  int n = 0;
  for (const Motion& m : motions) {
    for (double yaw1 : {0.0, 0.7, -2.0}) {
      cv::Mat f1, f2;
      render_pair(aerial, yaw1, m, &f1, &f2);
      aerloc::HomographyOdometry odo;
      const aerloc::OdometryResult r = odo.estimate(f1, f2, kGsd);
      ASSERT_TRUE(r.valid) << "case " << n << " matches " << r.matches << " inliers " << r.inliers;
      EXPECT_NEAR(r.forward_m, m.forward, 1.0) << "case " << n;
      EXPECT_NEAR(r.left_m, m.left, 1.0) << "case " << n;
      EXPECT_NEAR(r.dyaw_rad, m.dyaw, 0.5 * kDeg) << "case " << n;
      EXPECT_GE(r.inliers, 10);
      EXPECT_LE(r.inliers, r.matches);
      ++n;
    }
  }
}

TEST(Odometry, ToleratesAltitudeChangeBetweenFrames) {
  // A ×1.1 and ×1/1.1 footprint change between consecutive frames (10 % higher / lower; the
  // simulator's altitude factor drifts far less per step). The similarity fit absorbs the
  // scale; the translation is measured in frame t−1's pixels, so metres_per_pixel is frame
  // t−1's ground sample distance. Same tolerances as at constant height, 1 m and 0.5°
  // (measured: at most 0.21 m and 0.33° over these 24 cases).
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
        aerloc::HomographyOdometry odo;
        const aerloc::OdometryResult r = odo.estimate(f1, f2, kGsd);
        ASSERT_TRUE(r.valid) << "case " << n << " matches " << r.matches << " inliers " << r.inliers;
        EXPECT_NEAR(r.forward_m, m.forward, 1.0) << "case " << n << " scale " << scale;
        EXPECT_NEAR(r.left_m, m.left, 1.0) << "case " << n << " scale " << scale;
        EXPECT_NEAR(r.dyaw_rad, m.dyaw, 0.5 * kDeg) << "case " << n << " scale " << scale;
        EXPECT_GE(r.inliers, 10);
        // Stateful, as the localiser runs it: each frame comes with its own scale.
        aerloc::HomographyOdometry stateful;
        stateful.update(f1, kGsd);
        const aerloc::OdometryResult s = stateful.update(f2, kGsd * scale);
        EXPECT_NEAR(s.forward_m, r.forward_m, 1e-9) << "case " << n;
        EXPECT_NEAR(s.left_m, r.left_m, 1e-9) << "case " << n;
        ++n;
      }
    }
  }
}

TEST(Odometry, StatefulUpdateMatchesStateless) {
  const cv::Mat aerial = aerloc_test::load_aerial("1.jpg");
  if (aerial.empty()) FAIL() << "dataset not found";
  cv::Mat f1, f2;
  render_pair(aerial, 0.3, {10.0, 2.0, 2 * kDeg}, &f1, &f2);
  aerloc::HomographyOdometry stateful, stateless;
  EXPECT_FALSE(stateful.update(f1, kGsd).valid);  // first frame: nothing to compare with
  const aerloc::OdometryResult a = stateful.update(f2, kGsd);
  const aerloc::OdometryResult b = stateless.estimate(f1, f2, kGsd);
  ASSERT_TRUE(a.valid);
  EXPECT_NEAR(a.forward_m, b.forward_m, 1e-9);
  EXPECT_NEAR(a.left_m, b.left_m, 1e-9);
  EXPECT_NEAR(a.dyaw_rad, b.dyaw_rad, 1e-12);
  EXPECT_NEAR(a.forward_m, 10.0, 1.0);
  stateful.reset();
  EXPECT_FALSE(stateful.update(f2, kGsd).valid);
}

TEST(Odometry, TexturelessAndBadInputFailCleanly) {
  aerloc::HomographyOdometry odo;
  const cv::Mat grey(kS, kS, CV_8UC1, cv::Scalar(128));
  aerloc::OdometryResult r = odo.estimate(grey, grey, kGsd);
  EXPECT_FALSE(r.valid);
  EXPECT_EQ(r.forward_m, 0.0);
  EXPECT_FALSE(odo.update(grey, kGsd).valid);
  EXPECT_FALSE(odo.update(grey, kGsd).valid);
  EXPECT_FALSE(odo.estimate(cv::Mat(), grey, kGsd).valid);                       // empty frame
  EXPECT_FALSE(odo.estimate(grey, cv::Mat(64, 64, CV_8UC1, cv::Scalar(0)), kGsd).valid);  // sizes differ
  cv::Mat noise(kS, kS, CV_8UC1);
  cv::randu(noise, 0, 255);
  EXPECT_FALSE(odo.estimate(noise, noise, std::nan("")).valid);  // unknown scale
  cv::Mat other(kS, kS, CV_8UC1);
  cv::randu(other, 0, 255);
  EXPECT_NO_THROW(odo.estimate(noise, other, kGsd));  // unrelated frames: whatever, no crash
}

TEST(Odometry, MaskedPixelsGiveNoFeatures) {
  // A frame that shows the ground only in part (NadirRectifier's odometry view): here 55% of
  // both frames is the same static texture. Matched, it says the aircraft stood still; masked,
  // the rest of the frames measures the motion.
  const Motion m{12.0, 3.0, 2 * kDeg};
  cv::Mat f1, f2;
  const cv::Mat ground = aerloc_test::render_partly_static_pair(kGsd, m, &f1, &f2);
  if (ground.empty()) FAIL() << "dataset not found under " << aerloc_test::dataset_dir();
  aerloc::HomographyOdometry odo;
  const aerloc::OdometryResult unmasked = odo.estimate(f1, f2, kGsd);
  EXPECT_FALSE(unmasked.valid && std::abs(unmasked.forward_m - m.forward) < 1.0)
      << "the test's static part should have won: forward " << unmasked.forward_m;
  const aerloc::OdometryResult r = odo.estimate(f1, f2, kGsd, ground, ground);
  ASSERT_TRUE(r.valid) << "matches " << r.matches << " inliers " << r.inliers;
  EXPECT_NEAR(r.forward_m, m.forward, 1.0);
  EXPECT_NEAR(r.left_m, m.left, 1.0);
  EXPECT_NEAR(r.dyaw_rad, m.dyaw, 0.5 * kDeg);
  // The stateful form takes each frame's mask with the frame.
  EXPECT_FALSE(odo.update(f1, kGsd, ground).valid);
  const aerloc::OdometryResult u = odo.update(f2, kGsd, ground);
  ASSERT_TRUE(u.valid);
  EXPECT_NEAR(u.forward_m, r.forward_m, 1e-9);
  // A mask that is not the frame's: the frame is unusable.
  EXPECT_FALSE(odo.update(f1, kGsd, cv::Mat(10, 10, CV_8UC1, cv::Scalar(255))).valid);
  EXPECT_FALSE(odo.estimate(f1, f2, kGsd, ground, cv::Mat(f2.size(), CV_32FC1, cv::Scalar(1))).valid);
}

TEST(Odometry, WorkingMaskIsResampledAndShrunkByTheMargin) {
  cv::Mat valid(100, 200, CV_8UC1, cv::Scalar(255));
  valid(cv::Rect(0, 0, 80, 100)).setTo(0);  // the left 80 columns show nothing
  cv::Mat m;
  ASSERT_TRUE(aerloc::odometry_working_mask(valid, {200, 100}, {400, 200}, 10, &m));
  ASSERT_EQ(m.size(), cv::Size(400, 200));
  ASSERT_EQ(m.type(), CV_8UC1);
  // Blank up to working column 159 (2×), then 10 columns more.
  EXPECT_EQ(m.at<uchar>(100, 169), 0);
  EXPECT_EQ(m.at<uchar>(100, 170), 255);
  // The frame's own edges are not shrunk (the detectors' borders do that).
  EXPECT_EQ(m.at<uchar>(0, 399), 255);
  EXPECT_EQ(m.at<uchar>(199, 170), 255);
  EXPECT_TRUE(aerloc::odometry_working_mask(cv::Mat(), {200, 100}, {400, 200}, 10, &m));
  EXPECT_TRUE(m.empty());  // no mask: everywhere
  EXPECT_FALSE(aerloc::odometry_working_mask(valid, {100, 200}, {400, 200}, 10, &m));
  EXPECT_FALSE(aerloc::odometry_working_mask(cv::Mat(100, 200, CV_8UC3), {200, 100}, {400, 200}, 10, &m));
}

TEST(Odometry, WorkingSizeKeepsTheAspectRatioWithinTheBounds) {
  const aerloc::OdometryResolution r{160, 256};
  EXPECT_EQ(aerloc::odometry_working_size({96, 96}, r), cv::Size(160, 160));
  EXPECT_EQ(aerloc::odometry_working_size({200, 180}, r), cv::Size(200, 180));  // inside: as is
  EXPECT_EQ(aerloc::odometry_working_size({1280, 720}, r), cv::Size(455, 256));
  EXPECT_EQ(aerloc::odometry_working_size({480, 640}, r), cv::Size(256, 341));
  EXPECT_EQ(aerloc::odometry_working_size({0, 0}, r), cv::Size(0, 0));
  EXPECT_EQ(aerloc::odometry_working_size({1280, 720}, {0, 0}), cv::Size(1280, 720));
}

TEST(Odometry, MotionInFramePixelsUndoesTheResampling) {
  // A frame motion H seen in an image resampled by (sx, sy) is D·H·D⁻¹; mapping it back gives H,
  // and its decomposition at the frame's centre and scale is the frame motion's.
  const cv::Matx33d H(0.99, -0.07, 6.0, 0.07, 0.99, -11.0, 0, 0, 1);
  const double sx = 160.0 / 96, sy = 161.0 / 96;
  const cv::Matx33d D(sx, 0, 0, 0, sy, 0, 0, 0, 1);
  const cv::Matx33d back = aerloc::motion_in_frame_pixels(D * H * D.inv(), sx, sy);
  for (int n = 0; n < 9; ++n) EXPECT_NEAR(back.val[n], H.val[n], 1e-12);
  const aerloc::OdometryResult a = aerloc::decompose_motion(H, 48, 48, 1.2, {});
  const aerloc::OdometryResult b = aerloc::decompose_motion(back, 48, 48, 1.2, {});
  ASSERT_TRUE(a.valid && b.valid);
  EXPECT_NEAR(a.forward_m, b.forward_m, 1e-9);
  EXPECT_NEAR(a.left_m, b.left_m, 1e-9);
}

TEST(Odometry, RecoversKnownMotionAtAnyResolution) {
  // The same 115.2 m footprint (across the shorter side) seen by 96 px to 1280 × 720 px cameras:
  // the working size makes ORB's 31-px patch and the RANSAC threshold fit every one. Without it
  // 96-px frames lost 42% of the pairs in aerloc_bench_odometry --sweep (docs/camera.md).
  // Tolerances as at 128 px: 1 m, 0.5°.
  const cv::Mat aerial = aerloc_test::load_aerial("1.jpg");
  if (aerial.empty()) FAIL() << "dataset not found under " << aerloc_test::dataset_dir();
  const Motion motions[] = {{12.0, 0.0, 0.0}, {5.0, -3.0, 3 * kDeg}, {-4.0, 8.0, -4 * kDeg},
                            {9.0, -9.0, -2 * kDeg}};
  for (const cv::Size size : {cv::Size(96, 96), cv::Size(640, 480), cv::Size(720, 1280)}) {
    const double gsd = 115.2 / std::min(size.width, size.height);
    int n = 0;
    for (const Motion& m : motions) {
      for (double yaw1 : {0.0, 0.7, -2.0}) {
        cv::Mat f1, f2;
        aerloc_test::render_motion_pair(aerial, kGsd, size, gsd, yaw1, m, &f1, &f2);
        aerloc::HomographyOdometry odo;
        const aerloc::OdometryResult r = odo.estimate(f1, f2, gsd);
        ASSERT_TRUE(r.valid) << size << " case " << n << " matches " << r.matches;
        EXPECT_NEAR(r.forward_m, m.forward, 1.0) << size << " case " << n;
        EXPECT_NEAR(r.left_m, m.left, 1.0) << size << " case " << n;
        EXPECT_NEAR(r.dyaw_rad, m.dyaw, 0.5 * kDeg) << size << " case " << n;
        ++n;
      }
    }
  }
}
