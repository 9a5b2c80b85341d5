// Copyright aerloc authors.
#include "aerloc/visual_attitude.hpp"

#include <algorithm>
#include <cmath>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

#include "aerloc/odometry.hpp"

namespace aerloc {

namespace {

double rotation_angle(const cv::Matx33d& R) {
  return std::acos(std::clamp((cv::trace(R) - 1.0) / 2.0, -1.0, 1.0));
}

double angle_between(const cv::Vec3d& a, const cv::Vec3d& b) {
  return std::acos(std::clamp(a.dot(b) / (cv::norm(a) * cv::norm(b)), -1.0, 1.0));
}

}  // namespace

VisualAttitude::VisualAttitude(const CameraModel& camera, const VisualAttitudeParams& params)
    : camera_(camera), params_(params) {
  camera_.validate("visual attitude camera");
  const auto angle_ok = [](double a) { return a > 0 && a <= M_PI / 2; };
  if (params.max_side < 64 || params.orb_features < 8 || params.orb_levels < 1 || params.min_inliers < 8 || !(params.ratio_test > 0) ||
      !(params.ratio_test <= 1) || !(params.ransac_threshold_px > 0) || !(params.normal_gain >= 0) ||
      !(params.normal_gain <= 1) || !angle_ok(params.max_normal_change_rad) || !angle_ok(params.max_rotation_rad) || !(params.min_translation >= 0))
    throw std::runtime_error("visual attitude: max_side >= 64, orb_features >= 8, orb_levels >= 1, min_inliers >= 8, ratio_test in "
                             "(0, 1], ransac_threshold_px > 0, normal_gain in [0, 1], angle limits in (0, 90] deg and "
                             "min_translation >= 0");
  orb_ = cv::ORB::create(params.orb_features, 1.2f, params.orb_levels, 31, 0, 2, cv::ORB::HARRIS_SCORE, 31, params.orb_fast_threshold);
}

void VisualAttitude::reset(const Attitude& attitude) {
  // "Down" in the body axes at this roll and pitch (R = Rz·Ry(θ)·Rx(φ): Rᵀ·e3), then in the camera's.
  const double sr = std::sin(attitude.roll_rad), cr = std::cos(attitude.roll_rad);
  const double sp = std::sin(attitude.pitch_rad), cp = std::cos(attitude.pitch_rad);
  down_ = params_.body_from_camera.t() * cv::Vec3d(-sp, sr * cp, cr * cp);
  has_previous_ = false;
}

Attitude VisualAttitude::attitude_from_down() const {
  const cv::Vec3d d = params_.body_from_camera * down_;  // (−sin θ, sin φ cos θ, cos φ cos θ)
  return {std::atan2(d[1], d[2]), std::asin(std::clamp(-d[0], -1.0, 1.0))};
}

VisualAttitudeResult VisualAttitude::update(const cv::Mat& raw) {
  VisualAttitudeResult result;
  result.attitude = attitude_from_down();
  const cv::Mat grey = odometry_grey(raw, grey_);
  CameraModel camera;
  try {
    if (grey.empty()) throw std::runtime_error("not an 8-bit frame");
    camera = camera_.for_frame_size(grey.size());
  } catch (const std::exception&) {
    has_previous_ = false;  // nothing to match the next frame against
    return result;
  }
  // Features on the frame downscaled to max_side; their pixel coordinates in the full frame
  // (pixel centres at integers on both: x = (x_small + ½)/s − ½), then undistorted to
  // normalised camera coordinates, where the ground's homography is R + t·nᵀ/d.
  const double s = std::min(1.0, static_cast<double>(params_.max_side) / std::max(grey.cols, grey.rows));
  const cv::Mat* detect_on = &grey;
  if (s < 1.0) {
    cv::resize(grey, small_, cv::Size(), s, s, cv::INTER_AREA);
    detect_on = &small_;
  }
  std::vector<cv::KeyPoint> keypoints;
  cv::Mat descriptors;
  orb_->detectAndCompute(*detect_on, cv::noArray(), keypoints, descriptors);
  std::vector<cv::Point2f> pixels, points;
  pixels.reserve(keypoints.size());
  for (const cv::KeyPoint& k : keypoints)
    pixels.emplace_back(static_cast<float>((k.pt.x + 0.5) / s - 0.5), static_cast<float>((k.pt.y + 0.5) / s - 0.5));
  if (!pixels.empty()) cv::undistortPoints(pixels, points, camera.camera_matrix, camera.distortion);

  std::vector<cv::Point2f> before, after;
  if (has_previous_ && !descriptors.empty() && !previous_descriptors_.empty()) {
    std::vector<std::vector<cv::DMatch>> knn;
    matcher_.knnMatch(previous_descriptors_, descriptors, knn, 2);
    for (const auto& m : knn)
      if (m.size() == 2 && m[0].distance < params_.ratio_test * m[1].distance) {
        before.push_back(previous_points_[m[0].queryIdx]);
        after.push_back(points[m[0].trainIdx]);
      }
  }
  has_previous_ = !descriptors.empty();
  previous_points_ = points;
  previous_descriptors_ = descriptors;
  if (static_cast<int>(before.size()) < params_.min_inliers) return result;

  // The threshold in normalised coordinates: downscaled pixels over the downscaled focal length.
  const double threshold = params_.ransac_threshold_px / (s * camera.fx());
  std::vector<uchar> mask;
  const cv::Mat H = cv::findHomography(before, after, cv::RANSAC, threshold, mask, 2000, 0.995);
  if (H.empty()) return result;
  std::vector<cv::Point2f> inlier_before, inlier_after;
  for (size_t i = 0; i < mask.size(); ++i)
    if (mask[i]) inlier_before.push_back(before[i]), inlier_after.push_back(after[i]);
  result.inliers = static_cast<int>(inlier_before.size());
  if (result.inliers < params_.min_inliers || !cv::checkRange(H)) return result;

  std::vector<cv::Mat> rotations, translations, normals;
  cv::decomposeHomographyMat(H, cv::Matx33d::eye(), rotations, translations, normals);
  // Of the (up to four) decompositions, those that put every inlier in front of both cameras,
  // and of these the one whose ground normal is nearest the current estimate of down.
  std::vector<int> candidates;
  cv::filterHomographyDecompByVisibleRefpoints(rotations, normals, inlier_before, inlier_after, candidates);
  if (candidates.empty())
    for (int i = 0; i < static_cast<int>(rotations.size()); ++i) candidates.push_back(i);
  int best = -1;
  double best_angle = 0;
  for (int i : candidates) {
    const double a = angle_between(cv::Vec3d(normals[i]), down_);
    if (best < 0 || a < best_angle) best = i, best_angle = a;
  }
  if (best < 0) return result;
  const cv::Matx33d R(rotations[best]);
  const cv::Vec3d normal(normals[best]);
  result.rotation_rad = rotation_angle(R);
  result.translation = cv::norm(cv::Vec3d(translations[best]));
  if (!(result.rotation_rad <= params_.max_rotation_rad) || !cv::checkRange(normal)) return result;

  // Complementary filter: the previous down carried into this frame by R, pulled towards this
  // pair's normal (measured in the previous frame's axes, so carried by R too).
  cv::Vec3d down = R * down_;
  result.normal_used = best_angle <= params_.max_normal_change_rad && result.translation >= params_.min_translation;
  if (result.normal_used) down = (1.0 - params_.normal_gain) * down + params_.normal_gain * (R * cv::normalize(normal));
  if (!cv::checkRange(down) || cv::norm(down) < 1e-9) return result;
  down_ = cv::normalize(down);
  result.measured = true;
  result.attitude = attitude_from_down();
  return result;
}

}  // namespace aerloc
