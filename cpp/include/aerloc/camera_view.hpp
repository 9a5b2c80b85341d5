// Copyright aerloc authors.
//
// The nadir camera frame seen at a pose, rendered from a north-up raster: the C++ twin of
// train.core.geometry.render_views, for tests, benchmarks and simulations on the C++ side.
#pragma once

#include <cmath>
#include <opencv2/imgproc.hpp>

namespace aerloc {

/// A north-up raster whose top-left pixel corner lies at map-frame (x0, y0), gsd m/px.
struct NorthUpRaster {
  cv::Mat image;
  double x0 = 0, y0 = 0, gsd = 1;
};

/// The width × height frame seen at (x, y, yaw) with gsd_image m/px, following
/// docs/conventions.md with the image centre at (cx, cy) = (width / 2, height / 2): pixel
/// (u, v) sees x_b = −(v + 0.5 − cy)·g, y_b = −(u + 0.5 − cx)·g, world = p + R(yaw)·(x_b, y_b).
/// Built as one inverse affine map into the raster (OpenCV puts pixel centres at integers,
/// hence the −0.5); borders reflect.
inline cv::Mat render_camera_view(const NorthUpRaster& raster, double x, double y, double yaw,
                                  const cv::Size& size, double gsd_image) {
  const double k = gsd_image / raster.gsd;
  const double cs = std::cos(yaw), sn = std::sin(yaw);
  const double col = (x - raster.x0) / raster.gsd - 0.5, row = (raster.y0 - y) / raster.gsd - 0.5;
  const double ou = 0.5 - size.width / 2.0, ov = 0.5 - size.height / 2.0;  // at u = 0, v = 0
  const cv::Matx23d inverse(k * sn, -k * cs, col + k * (sn * ou - cs * ov),
                            k * cs, k * sn, row + k * (cs * ou + sn * ov));
  cv::Mat out;
  cv::warpAffine(raster.image, out, inverse, size, cv::INTER_LINEAR | cv::WARP_INVERSE_MAP,
                 cv::BORDER_REFLECT);
  return out;
}

/// The square size_px × size_px frame (docs/conventions.md's nadir camera image).
inline cv::Mat render_camera_view(const NorthUpRaster& raster, double x, double y, double yaw,
                                  int size_px, double gsd_image) {
  return render_camera_view(raster, x, y, yaw, cv::Size(size_px, size_px), gsd_image);
}

}  // namespace aerloc
