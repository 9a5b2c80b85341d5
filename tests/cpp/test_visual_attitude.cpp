// Copyright aerloc authors.
//
// The visual attitude estimator against frames rendered here by ray casting: every raw pixel's
// ray (undistorted, turned by a known attitude) meets flat textured ground. The roll and pitch it
// estimates must follow the rendered ones, which the level assumption misses by their whole size.
#include "aerloc/visual_attitude.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>
#include <random>
#include <vector>

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180.0;
constexpr double kAltitude = 150.0;  // m above the ground
constexpr double kGroundGsd = 0.5;   // m per texture pixel

// 640 × 480, 400 px focal length (77° across), barrel distortion and decentring.
aerloc::CameraModel test_camera() {
  aerloc::CameraModel m;
  m.camera_matrix = cv::Matx33d(400, 0, 321.5, 0, 399, 238.2, 0, 0, 1);
  m.distortion = (cv::Mat_<double>(1, 5) << -0.08, 0.01, 0.0005, -0.0004, 0.0);
  m.image_size = cv::Size(640, 480);
  return m;
}

// Blobs at three scales (random grey levels, upsampled bilinearly), 1 km square: corners for ORB
// everywhere, nothing periodic.
cv::Mat ground_texture() {
  cv::RNG rng(7);
  cv::Mat texture(2000, 2000, CV_32F, cv::Scalar(0));
  for (int cells : {40, 160, 500}) {
    cv::Mat noise(cells, cells, CV_32F), up;
    rng.fill(noise, cv::RNG::UNIFORM, 0.0, 1.0);
    cv::resize(noise, up, texture.size(), 0, 0, cv::INTER_LINEAR);
    texture += up;
  }
  cv::Mat out;
  texture.convertTo(out, CV_8U, 255.0 / 3.0);
  return out;
}

// Level frame (forward, right, down) → camera, at heading `yaw` and the aerospace roll and pitch
// (R = Rz(yaw)·Ry(pitch)·Rx(roll) takes body to level), built through Rodrigues vectors.
cv::Matx33d camera_from_level(double yaw, double roll, double pitch) {
  cv::Matx33d Ry, Rp, Rr;
  cv::Rodrigues(cv::Vec3d(0, 0, yaw), Ry);
  cv::Rodrigues(cv::Vec3d(0, pitch, 0), Rp);
  cv::Rodrigues(cv::Vec3d(roll, 0, 0), Rr);
  const cv::Matx33d camera_from_body(0, 1, 0,   // camera x = body right
                                     -1, 0, 0,  // camera y = body aft
                                     0, 0, 1);  // camera z = body down
  return camera_from_body * (Ry * Rp * Rr).t();
}

// The raw frame at ground position (forward, right) metres from the texture's centre.
cv::Mat render(const cv::Mat& texture, const aerloc::CameraModel& camera, double forward, double right,
               double yaw, double roll, double pitch) {
  const cv::Size size = camera.image_size;
  std::vector<cv::Point2f> pixels;
  for (int v = 0; v < size.height; ++v)
    for (int u = 0; u < size.width; ++u) pixels.emplace_back(static_cast<float>(u), static_cast<float>(v));
  std::vector<cv::Point2f> rays;
  cv::undistortPoints(pixels, rays, camera.camera_matrix, camera.distortion);
  const cv::Matx33d level_from_camera = camera_from_level(yaw, roll, pitch).t();
  cv::Mat map_x(size, CV_32F), map_y(size, CV_32F);
  for (int i = 0; i < static_cast<int>(rays.size()); ++i) {
    const cv::Vec3d r = level_from_camera * cv::Vec3d(rays[i].x, rays[i].y, 1.0);
    const double reach = kAltitude / r[2];
    const double f = forward + reach * r[0], g = right + reach * r[1];
    map_x.at<float>(i / size.width, i % size.width) = static_cast<float>(texture.cols / 2.0 + g / kGroundGsd);
    map_y.at<float>(i / size.width, i % size.width) = static_cast<float>(texture.rows / 2.0 - f / kGroundGsd);
  }
  cv::Mat frame;
  cv::remap(texture, frame, map_x, map_y, cv::INTER_LINEAR, cv::BORDER_REFLECT);
  return frame;
}

double median_of(std::vector<double> v) {
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

}  // namespace

TEST(VisualAttitude, FollowsATiltingCameraOverFlatGround) {
  const cv::Mat texture = ground_texture();
  const aerloc::CameraModel camera = test_camera();
  aerloc::VisualAttitude estimator(camera);
  // Roll and pitch random walks from level (2° per frame, within ±15°), 5 m forward and 1° of
  // heading per frame.
  std::mt19937_64 rng(3);
  std::normal_distribution<double> step(0.0, 2.0 * kDeg);
  double roll = 0, pitch = 0;
  std::vector<double> errors, tilts;
  int measured = 0;
  const int frames = 40;
  for (int k = 0; k < frames; ++k) {
    if (k > 0) {
      roll = std::clamp(roll + step(rng), -15 * kDeg, 15 * kDeg);
      pitch = std::clamp(pitch + step(rng), -15 * kDeg, 15 * kDeg);
    }
    const double yaw = k * kDeg;
    const aerloc::VisualAttitudeResult r =
        estimator.update(render(texture, camera, 5.0 * k * std::cos(yaw), 5.0 * k * std::sin(yaw), yaw, roll, pitch));
    measured += r.measured;
    if (k >= 10) {
      errors.push_back(std::max(std::abs(r.attitude.roll_rad - roll), std::abs(r.attitude.pitch_rad - pitch)));
      tilts.push_back(std::max(std::abs(roll), std::abs(pitch)));
    }
  }
  EXPECT_GE(measured, frames - 2);  // all but the first
  // The level assumption would be off by the tilt itself.
  EXPECT_GT(median_of(tilts), 5 * kDeg);
  EXPECT_LT(median_of(errors), 2.0 * kDeg);
  EXPECT_LT(*std::max_element(errors.begin(), errors.end()), 5.0 * kDeg);
}

TEST(VisualAttitude, HoveringTheRotationIsFollowedAndTheUndeterminedNormalIgnored) {
  // In place, the homography is the rotation alone: the ground's normal is undetermined, and
  // only the rotation may move the estimate.
  const cv::Mat texture = ground_texture();
  const aerloc::CameraModel camera = test_camera();
  aerloc::VisualAttitude estimator(camera);
  estimator.reset({0.1, 0.05});
  double worst = 0;
  for (int k = 0; k < 30; ++k) {
    const double roll = 0.1 + 0.05 * std::sin(0.4 * k), pitch = 0.05 - 0.04 * std::sin(0.3 * k);
    const aerloc::VisualAttitudeResult r = estimator.update(render(texture, camera, 0, 0, 0.01 * k, roll, pitch));
    if (k == 0) continue;
    EXPECT_TRUE(r.measured) << k;
    EXPECT_FALSE(r.normal_used) << k << ": |t|/d " << r.translation;
    worst = std::max({worst, std::abs(r.attitude.roll_rad - roll), std::abs(r.attitude.pitch_rad - pitch)});
  }
  EXPECT_LT(worst, 1.0 * kDeg);
}

TEST(VisualAttitude, TheFirstFrameAfterResetHasTheResetAttitude) {
  const cv::Mat texture = ground_texture();
  const aerloc::CameraModel camera = test_camera();
  aerloc::VisualAttitude estimator(camera);
  const aerloc::VisualAttitudeResult level = estimator.update(render(texture, camera, 0, 0, 0, 0, 0));
  EXPECT_FALSE(level.measured);
  EXPECT_NEAR(level.attitude.roll_rad, 0.0, 1e-12);
  EXPECT_NEAR(level.attitude.pitch_rad, 0.0, 1e-12);
  estimator.reset({0.1, -0.2});
  const aerloc::VisualAttitudeResult held = estimator.update(render(texture, camera, 5, 0, 0, 0.1, -0.2));
  EXPECT_FALSE(held.measured);  // the previous frame was forgotten
  EXPECT_NEAR(held.attitude.roll_rad, 0.1, 1e-12);
  EXPECT_NEAR(held.attitude.pitch_rad, -0.2, 1e-12);
  // The next frame is matched against that one and starts from the held attitude.
  const aerloc::VisualAttitudeResult next = estimator.update(render(texture, camera, 10, 0, 0, 0.12, -0.18));
  EXPECT_TRUE(next.measured);
  EXPECT_NEAR(next.attitude.roll_rad, 0.12, 0.5 * kDeg);
  EXPECT_NEAR(next.attitude.pitch_rad, -0.18, 0.5 * kDeg);
}

TEST(VisualAttitude, FramesItCannotMatchHoldTheEstimate) {
  const cv::Mat texture = ground_texture();
  const aerloc::CameraModel camera = test_camera();
  aerloc::VisualAttitude estimator(camera);
  estimator.reset({0.05, 0.03});
  estimator.update(render(texture, camera, 0, 0, 0, 0.05, 0.03));
  // Fog: no texture, no features.
  const aerloc::VisualAttitudeResult fog = estimator.update(cv::Mat(camera.image_size, CV_8UC1, cv::Scalar(128)));
  EXPECT_FALSE(fog.measured);
  EXPECT_EQ(fog.inliers, 0);
  EXPECT_NEAR(fog.attitude.roll_rad, 0.05, 1e-12);
  EXPECT_NEAR(fog.attitude.pitch_rad, 0.03, 1e-12);
  // A frame of another aspect ratio (not this calibration's), an empty one, a 16-bit one.
  for (const cv::Mat& bad : {cv::Mat(100, 300, CV_8UC1, cv::Scalar(0)), cv::Mat(), cv::Mat(480, 640, CV_16UC1)}) {
    const aerloc::VisualAttitudeResult r = estimator.update(bad);
    EXPECT_FALSE(r.measured);
    EXPECT_NEAR(r.attitude.roll_rad, 0.05, 1e-12);
  }
  // Another scene entirely (a different part of the ground, turned): matched against nothing
  // that agrees, so not measured.
  estimator.update(render(texture, camera, 0, 0, 0, 0.05, 0.03));
  const aerloc::VisualAttitudeResult elsewhere = estimator.update(render(texture, camera, 400, -300, 2.0, 0, 0));
  EXPECT_FALSE(elsewhere.measured);
  EXPECT_NEAR(elsewhere.attitude.pitch_rad, 0.03, 1e-12);
}

TEST(VisualAttitude, RefusesInvalidParams) {
  const aerloc::CameraModel camera = test_camera();
  EXPECT_NO_THROW(aerloc::VisualAttitude(camera, {}));
  const auto refused = [&](auto change) {
    aerloc::VisualAttitudeParams p;
    change(p);
    EXPECT_THROW(aerloc::VisualAttitude(camera, p), std::runtime_error);
  };
  refused([](aerloc::VisualAttitudeParams& p) { p.max_side = 32; });
  refused([](aerloc::VisualAttitudeParams& p) { p.min_inliers = 4; });
  refused([](aerloc::VisualAttitudeParams& p) { p.ratio_test = 0; });
  refused([](aerloc::VisualAttitudeParams& p) { p.ransac_threshold_px = std::nan(""); });
  refused([](aerloc::VisualAttitudeParams& p) { p.normal_gain = 1.5; });
  refused([](aerloc::VisualAttitudeParams& p) { p.max_rotation_rad = 0; });
  refused([](aerloc::VisualAttitudeParams& p) { p.max_normal_change_rad = 2.0; });
  refused([](aerloc::VisualAttitudeParams& p) { p.min_translation = -0.1; });
  refused([](aerloc::VisualAttitudeParams& p) { p.orb_levels = 0; });
  aerloc::CameraModel broken = camera;
  broken.camera_matrix(0, 0) = -1;
  EXPECT_THROW(aerloc::VisualAttitude(broken, {}), std::runtime_error);
}
