// Copyright aerloc authors.
#include "aerloc/camera_model.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

namespace aerloc {

namespace {

[[noreturn]] void fail(const std::string& source, const std::string& problem) {
  throw std::runtime_error(source + ": " + problem);
}

std::string number(double v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

int read_int(const cv::FileStorage& fs, const char* key, const std::string& path) {
  const cv::FileNode n = fs[key];
  if (n.empty()) fail(path, std::string("missing '") + key + "'");
  if (!n.isInt() && !n.isReal()) fail(path, std::string("'") + key + "' is not a number");
  const double v = static_cast<double>(n);
  if (!std::isfinite(v) || v != std::floor(v) || v < 1 || v > 1e5)
    fail(path, std::string("'") + key + "' = " + number(v) + " is not an image side in pixels");
  return static_cast<int>(v);
}

}  // namespace

CameraModel CameraModel::load(const std::string& path) {
  cv::FileStorage fs;
  try {
    if (!fs.open(path, cv::FileStorage::READ)) fail(path, "cannot read the calibration file");
  } catch (const cv::Exception& e) {
    fail(path, "not a cv::FileStorage calibration file (" + e.err + ")");
  }
  CameraModel m;
  cv::Mat K, D;
  try {
    fs["camera_matrix"] >> K;
    fs["distortion_coefficients"] >> D;
  } catch (const cv::Exception& e) {
    fail(path, "unreadable matrix (" + e.err + ")");
  }
  if (K.empty()) fail(path, "missing 'camera_matrix' (a 3x3 opencv-matrix)");
  if (K.rows != 3 || K.cols != 3 || K.channels() != 1)
    fail(path, "'camera_matrix' is " + std::to_string(K.rows) + "x" + std::to_string(K.cols) +
                   ", not 3x3");
  if (D.empty()) fail(path, "missing 'distortion_coefficients'");
  if ((D.rows != 1 && D.cols != 1) || D.channels() != 1)
    fail(path, "'distortion_coefficients' is not a vector");
  m.image_size = cv::Size(read_int(fs, "image_width", path), read_int(fs, "image_height", path));
  K.convertTo(K, CV_64F);
  m.camera_matrix = cv::Matx33d(K);
  D.reshape(1, 1).convertTo(m.distortion, CV_64F);
  m.validate(path);
  return m;
}

void CameraModel::save(const std::string& path) const {
  cv::FileStorage fs;
  try {
    if (!fs.open(path, cv::FileStorage::WRITE)) fail(path, "cannot write the calibration file");
    fs << "image_width" << image_size.width << "image_height" << image_size.height;
    fs << "camera_matrix" << cv::Mat(camera_matrix) << "distortion_coefficients" << distortion;
    fs.release();
  } catch (const cv::Exception& e) {
    fail(path, "cannot write the calibration file (" + e.err + ")");
  }
}

void CameraModel::validate(const std::string& source) const {
  if (image_size.width < 1 || image_size.height < 1)
    fail(source, "image size " + std::to_string(image_size.width) + "x" +
                     std::to_string(image_size.height) + " is not positive");
  for (int n = 0; n < 9; ++n)
    if (!std::isfinite(camera_matrix.val[n])) fail(source, "'camera_matrix' has a non-finite value");
  if (!(fx() > 0) || !(fy() > 0))
    fail(source, "focal lengths fx = " + number(fx()) + ", fy = " + number(fy()) +
                     " must be positive");
  if (fx() > 8 * fy() || fy() > 8 * fx())
    fail(source, "fx = " + number(fx()) + " and fy = " + number(fy()) + " differ more than 8x");
  const double longest = std::max(image_size.width, image_size.height);
  if (fx() > 100 * longest || fy() > 100 * longest)
    fail(source, "focal length over 100x the image side (" + number(std::max(fx(), fy())) +
                     " px): not a pixel focal length");
  if (camera_matrix(0, 1) != 0 || camera_matrix(1, 0) != 0 || camera_matrix(2, 0) != 0 ||
      camera_matrix(2, 1) != 0 || camera_matrix(2, 2) != 1)
    fail(source, "'camera_matrix' is not [[fx, 0, cx], [0, fy, cy], [0, 0, 1]]");
  if (!(cx() >= -0.5 && cx() <= image_size.width - 0.5 && cy() >= -0.5 &&
        cy() <= image_size.height - 0.5))
    fail(source, "principal point (" + number(cx()) + ", " + number(cy()) + ") is outside the " +
                     std::to_string(image_size.width) + "x" + std::to_string(image_size.height) +
                     " image");
  const int n = static_cast<int>(distortion.total());
  if (distortion.type() != CV_64FC1 || (n != 4 && n != 5 && n != 8 && n != 12 && n != 14))
    fail(source, "'distortion_coefficients' has " + std::to_string(n) +
                     " values (need 4, 5, 8, 12 or 14)");
  for (int k = 0; k < n; ++k) {
    const double v = distortion.at<double>(k);
    if (!std::isfinite(v)) fail(source, "'distortion_coefficients' has a non-finite value");
    if (std::abs(v) > 1000)
      fail(source, "distortion coefficient " + std::to_string(k) + " = " + number(v) +
                       " is implausible (|k| > 1000)");
  }
}

CameraModel CameraModel::for_frame_size(const cv::Size& size) const {
  if (size == image_size) return *this;
  const double sx = static_cast<double>(size.width) / image_size.width;
  const double sy = static_cast<double>(size.height) / image_size.height;
  if (!(size.width > 0 && size.height > 0) || std::abs(sx / sy - 1.0) > 0.01)
    throw std::runtime_error("frame " + std::to_string(size.width) + "x" +
                             std::to_string(size.height) + " does not have the aspect ratio of the " +
                             std::to_string(image_size.width) + "x" +
                             std::to_string(image_size.height) + " calibration");
  CameraModel m = *this;
  m.image_size = size;
  // OpenCV's pixel centres are at integers: x' + 0.5 = s·(x + 0.5).
  m.camera_matrix(0, 0) *= sx;
  m.camera_matrix(1, 1) *= sy;
  m.camera_matrix(0, 2) = sx * (cx() + 0.5) - 0.5;
  m.camera_matrix(1, 2) = sy * (cy() + 0.5) - 0.5;
  return m;
}

}  // namespace aerloc
