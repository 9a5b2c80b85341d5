// Copyright aerloc authors.
//
// The calibrated camera (issue 19, item 1): pinhole intrinsics and lens distortion as OpenCV's
// calibration writes them. File format and conventions: docs/camera.md.
#pragma once

#include <opencv2/core.hpp>
#include <string>

namespace aerloc {

/// Intrinsics and distortion of one camera, in OpenCV's conventions (pixel centres at integer
/// coordinates, distortion model of cv::projectPoints: k1, k2, p1, p2[, k3[, k4, k5, k6[, s1..s4
/// [, τx, τy]]]]), for frames of `image_size`.
struct CameraModel {
  cv::Matx33d camera_matrix;  ///< [[fx, 0, cx], [0, fy, cy], [0, 0, 1]]
  cv::Mat distortion;         ///< 1×N CV_64F, N ∈ {4, 5, 8, 12, 14}
  cv::Size image_size;        ///< the calibrated frame size, pixels

  double fx() const { return camera_matrix(0, 0); }
  double fy() const { return camera_matrix(1, 1); }
  double cx() const { return camera_matrix(0, 2); }
  double cy() const { return camera_matrix(1, 2); }

  /// Reads the YAML/XML/JSON that cv::FileStorage reads, with the keys OpenCV's calibration
  /// sample (samples/cpp/calibration.cpp) writes: `camera_matrix` (3×3), `distortion_coefficients`
  /// (4, 5, 8, 12 or 14 values, row or column), `image_width`, `image_height`; other keys are
  /// ignored. Throws std::runtime_error, one line naming the file and the problem, when the file
  /// cannot be read, a key is missing, or validate() refuses the values.
  static CameraModel load(const std::string& path);

  /// Writes the same keys with cv::FileStorage (YAML when `path` ends in .yaml/.yml). Throws
  /// std::runtime_error when the file cannot be written.
  void save(const std::string& path) const;

  /// Throws std::runtime_error("<source>: <problem>") unless: the image size is positive; every
  /// value is finite; fx, fy > 0 and within [1/8, 8] of each other (anything else is a unit or
  /// transposition error); fx, fy ≤ 100 × the longer image side (a field of view under 0.6°);
  /// zero skew; the last row is (0, 0, 1); the principal point lies inside the image (OpenCV's
  /// pixel centres: [−0.5, width − 0.5] × [−0.5, height − 0.5]); the
  /// distortion has 4, 5, 8, 12 or 14 coefficients, each |k| ≤ 1000.
  void validate(const std::string& source) const;

  /// This camera for frames of `size`: the same sensor delivered scaled (a driver's binning or
  /// resize) has K scaled about the pixel-centre convention, distortion unchanged. Throws
  /// std::runtime_error when `size`'s aspect ratio differs from the calibrated one by more than
  /// 1% (a crop, which the calibration does not describe).
  CameraModel for_frame_size(const cv::Size& size) const;
};

}  // namespace aerloc
