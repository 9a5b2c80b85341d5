// Copyright aerloc authors.
#include "aerloc/flow_odometry.hpp"

#include <algorithm>
#include <cmath>
#include <opencv2/calib3d.hpp>
#include <opencv2/video/tracking.hpp>
#include <utility>

namespace aerloc {

FlowOdometry::FlowOdometry(const FlowOdometryParams& params)
    : params_(params),
      orb_(cv::ORB::create(params.orb_features, params.orb_scale_factor, params.orb_levels,
                           params.orb_border_px, 0, 2, cv::ORB::HARRIS_SCORE, 31,
                           params.orb_fast_threshold)),
      criteria_(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, params.lk_max_iterations,
                params.lk_epsilon_px) {}

void FlowOdometry::reset() {
  has_previous_ = false;
  previous_.points.clear();
}

bool FlowOdometry::prepare(const cv::Mat& frame, const cv::Mat& valid_mask, Frame* f) {
  f->points.clear();
  f->size = cv::Size();
  const cv::Mat frame_grey = odometry_grey(frame, grey_);
  if (frame_grey.empty()) return false;
  try {
    const cv::Mat grey = odometry_working_image(frame_grey, params_.resolution, working_, &f->sx, &f->sy);
    // A keypoint's LK window, and its detector's border, must lie on ground the frame shows.
    const int margin = std::max(params_.orb_border_px, params_.lk_window_px / 2 + 1);
    if (!odometry_working_mask(valid_mask, frame_grey.size(), grey.size(), margin, &f->mask)) return false;
    // Built once per frame: frame t's pyramid is the "next" image now and, kept, the
    // "previous" one at t+1. Derivatives are stored because LK needs them on the image it
    // tracks from, which this frame is for the backward check and at t+1.
    cv::buildOpticalFlowPyramid(grey, f->pyramid, cv::Size(params_.lk_window_px, params_.lk_window_px),
                                params_.lk_levels, true);
    std::vector<cv::KeyPoint> keypoints;
    orb_->detect(grey, keypoints, f->mask);  // an empty mask: everywhere
    f->points.reserve(keypoints.size());
    for (const cv::KeyPoint& k : keypoints) f->points.push_back(k.pt);
  } catch (const cv::Exception&) {
    f->pyramid.clear();
    f->points.clear();
    return false;
  }
  f->size = frame_grey.size();
  f->working = cv::Size(static_cast<int>(std::lround(f->size.width * f->sx)),
                        static_cast<int>(std::lround(f->size.height * f->sy)));
  return true;
}

OdometryResult FlowOdometry::update(const cv::Mat& frame, double metres_per_pixel, const cv::Mat& valid_mask) {
  OdometryResult r;
  // An unusable frame is kept as an empty one: the next update() is invalid too, as it is
  // for HomographyOdometry.
  const bool ok = prepare(frame, valid_mask, &current_);
  if (ok && has_previous_ && previous_.size == current_.size)
    r = track(previous_, current_, previous_metres_per_pixel_);
  std::swap(previous_, current_);
  previous_metres_per_pixel_ = metres_per_pixel;
  has_previous_ = true;
  return r;
}

OdometryResult FlowOdometry::estimate(const cv::Mat& previous, const cv::Mat& current, double metres_per_pixel,
                                      const cv::Mat& previous_mask, const cv::Mat& current_mask) {
  Frame a, b;
  if (!prepare(previous, previous_mask, &a) || !prepare(current, current_mask, &b) || a.size != b.size) return {};
  return track(a, b, metres_per_pixel);
}

OdometryResult FlowOdometry::track(const Frame& previous, const Frame& current,
                                   double metres_per_pixel) {
  OdometryResult r;
  if (!(metres_per_pixel > 0.0) || !std::isfinite(metres_per_pixel)) return r;
  if (static_cast<int>(previous.points.size()) < std::max(params_.min_tracked, 2)) return r;
  const cv::Size window(params_.lk_window_px, params_.lk_window_px);
  const float w = static_cast<float>(current.working.width), h = static_cast<float>(current.working.height);
  // Inside the working image and, for a frame that shows ground only in part, on its ground.
  const cv::Mat& mask = current.mask;
  auto inside = [w, h, &mask](const cv::Point2f& p) {
    return p.x >= 0 && p.y >= 0 && p.x <= w - 1 && p.y <= h - 1 &&
           (mask.empty() || mask.at<uchar>(cvRound(p.y), cvRound(p.x)) != 0);
  };

  std::vector<cv::Point2f> p0, p1;
  try {
    // Iterative pyramidal Lucas–Kanade t−1 -> t, then back t -> t−1 from where each point
    // landed, with no initial guess, so that a wrong track does not return to its start.
    std::vector<cv::Point2f> forward, back, start, landed;
    std::vector<uchar> status, status_back;
    std::vector<float> error;
    cv::calcOpticalFlowPyrLK(previous.pyramid, current.pyramid, previous.points, forward, status,
                             error, window, params_.lk_levels, criteria_);
    for (size_t n = 0; n < forward.size(); ++n) {
      if (status[n] == 0 || !inside(forward[n])) continue;
      start.push_back(previous.points[n]);
      landed.push_back(forward[n]);
    }
    if (static_cast<int>(landed.size()) < std::max(params_.min_tracked, 2)) return r;
    cv::calcOpticalFlowPyrLK(current.pyramid, previous.pyramid, landed, back, status_back, error,
                             window, params_.lk_levels, criteria_);
    const double fb2 = params_.fb_threshold_px * params_.fb_threshold_px;
    for (size_t n = 0; n < back.size(); ++n) {
      const double du = back[n].x - start[n].x, dv = back[n].y - start[n].y;
      if (status_back[n] == 0 || !(du * du + dv * dv <= fb2)) continue;
      // +0.5: OpenCV puts pixel centres at integers, docs/conventions.md at half-integers.
      p0.emplace_back(start[n].x + 0.5f, start[n].y + 0.5f);
      p1.emplace_back(landed[n].x + 0.5f, landed[n].y + 0.5f);
    }
  } catch (const cv::Exception&) {
    return r;
  }
  r.matches = static_cast<int>(p0.size());
  if (r.matches < std::max(params_.min_tracked, 2)) return r;

  cv::Mat inliers, A;
  try {
    // RANSAC on 2-point samples, then Levenberg–Marquardt refinement on the inliers.
    A = cv::estimateAffinePartial2D(p0, p1, inliers, cv::RANSAC, params_.ransac_threshold_px,
                                    2000, 0.995, 10);
  } catch (const cv::Exception&) {
    return r;
  }
  if (A.rows != 2 || A.cols != 3) return r;
  r.inliers = cv::countNonZero(inliers);
  if (r.inliers < params_.min_inliers) return r;
  A.convertTo(A, CV_64F);
  const cv::Matx33d H(A.at<double>(0, 0), A.at<double>(0, 1), A.at<double>(0, 2),  //
                      A.at<double>(1, 0), A.at<double>(1, 1), A.at<double>(1, 2),  //
                      0, 0, 1);
  OdometryResult d = decompose_motion(motion_in_frame_pixels(H, current.sx, current.sy),
                                      current.size.width / 2.0, current.size.height / 2.0,
                                      metres_per_pixel, params_.limits);
  d.matches = r.matches;
  d.inliers = r.inliers;
  return d;
}

}  // namespace aerloc
