// Copyright aerloc authors.
#include <gtest/gtest.h>

#include <cmath>

#include "aerloc/camera_view.hpp"

namespace {

constexpr double kPi = 3.14159265358979323846;

// A raster whose every pixel is distinct, so a misplaced sample shows.
aerloc::NorthUpRaster ramp() {
  aerloc::NorthUpRaster r;
  r.image.create(100, 120, CV_32F);
  for (int row = 0; row < r.image.rows; ++row)
    for (int col = 0; col < r.image.cols; ++col) r.image.at<float>(row, col) = row * 120.0f + col;
  r.x0 = 1000.0;
  r.y0 = 5000.0;
  r.gsd = 2.0;
  return r;
}

// The view centred on the corner of raster pixel (60, 50), 10 px at the raster's own gsd.
cv::Mat view_at_pixel_corner(const aerloc::NorthUpRaster& r, double yaw) {
  return aerloc::render_camera_view(r, r.x0 + 60 * r.gsd, r.y0 - 50 * r.gsd, yaw, 10, r.gsd);
}

double max_difference(const cv::Mat& a, const cv::Mat& b) {
  return cv::norm(a, b, cv::NORM_INF);
}

TEST(CameraView, FlyingNorthSeesTheNorthUpCrop) {
  const auto r = ramp();
  EXPECT_LT(max_difference(view_at_pixel_corner(r, kPi / 2), r.image(cv::Rect(55, 45, 10, 10))), 1e-3);
}

TEST(CameraView, ImageUpIsTheFlightDirection) {
  // Flying east: image up is east and image right is south, i.e. the crop turned a quarter
  // counter-clockwise (docs/conventions.md; same check as tests/python/train/core/test_geometry.py).
  const auto r = ramp();
  cv::Mat expected;
  cv::rotate(r.image(cv::Rect(55, 45, 10, 10)), expected, cv::ROTATE_90_COUNTERCLOCKWISE);
  EXPECT_LT(max_difference(view_at_pixel_corner(r, 0.0), expected), 1e-3);
}

TEST(CameraView, CoarserGroundSampleDistanceWidensTheView) {
  const auto r = ramp();
  const cv::Mat wide = aerloc::render_camera_view(r, r.x0 + 60 * r.gsd, r.y0 - 50 * r.gsd, kPi / 2, 10,
                                                  2 * r.gsd);
  // Output pixel (0, 0) now spans raster pixels 50–51 × 40–41: bilinear sampling at its centre.
  const double expected = (40 * 120 + 50 + 41 * 120 + 51) / 2.0;
  EXPECT_NEAR(wide.at<float>(0, 0), expected, 1e-3);
}

}  // namespace
