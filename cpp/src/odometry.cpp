// Copyright aerloc authors.
#include "aerloc/odometry.hpp"

#include <algorithm>
#include <cmath>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

namespace aerloc {

namespace {
// ORB's edge threshold and patch size: the descriptors' rotated BRIEF pattern needs a 31-px patch.
constexpr int kOrbPatchPx = 31;
}  // namespace

HomographyOdometry::HomographyOdometry(const HomographyOdometryParams& params)
    : params_(params),
      orb_(cv::ORB::create(params.orb_features, params.orb_scale_factor, params.orb_levels, kOrbPatchPx, 0, 2,
                           cv::ORB::HARRIS_SCORE, kOrbPatchPx, params.orb_fast_threshold)),
      matcher_(cv::NORM_HAMMING, false) {}

void HomographyOdometry::reset() {
  has_previous_ = false;
  previous_ = Features{};
}

HomographyOdometry::Features HomographyOdometry::detect(const cv::Mat& frame, const cv::Mat& valid_mask) {
  Features f;
  if (frame.empty()) return f;
  f.size = frame.size();
  const cv::Mat gray = odometry_grey(frame, gray_);
  if (gray.empty()) return f;
  try {
    const cv::Mat working = odometry_working_image(gray, params_.resolution, working_, &f.sx, &f.sy);
    // ORB scales the mask to each pyramid level, so the margin shrinks with the level: the
    // coarse levels, where a ≤ 256-px working image has little room inside ORB's own border,
    // give few features anyway.
    if (!odometry_working_mask(valid_mask, f.size, working.size(), params_.mask_margin_px, &mask_)) return f;
    orb_->detectAndCompute(working, mask_, f.keypoints, f.descriptors);  // empty mask_: everywhere
  } catch (const cv::Exception&) {
    f.keypoints.clear();
    f.descriptors.release();
  }
  return f;
}

OdometryResult HomographyOdometry::update(const cv::Mat& frame, double metres_per_pixel, const cv::Mat& valid_mask) {
  Features current = detect(frame, valid_mask);
  OdometryResult r;
  if (has_previous_ && previous_.size == current.size)
    r = match(previous_, current, previous_metres_per_pixel_);
  previous_ = std::move(current);
  previous_metres_per_pixel_ = metres_per_pixel;
  has_previous_ = true;
  return r;
}

OdometryResult HomographyOdometry::estimate(const cv::Mat& previous, const cv::Mat& current, double metres_per_pixel,
                                            const cv::Mat& previous_mask, const cv::Mat& current_mask) {
  const Features a = detect(previous, previous_mask);
  const Features b = detect(current, current_mask);
  if (a.size != b.size) return {};
  return match(a, b, metres_per_pixel);
}

OdometryResult HomographyOdometry::match(const Features& previous, const Features& current,
                                         double metres_per_pixel) {
  OdometryResult r;
  if (!(metres_per_pixel > 0.0) || !std::isfinite(metres_per_pixel)) return r;
  if (previous.descriptors.rows < 2 || current.descriptors.rows < 2) return r;

  // Lowe's ratio test on the two nearest neighbours: robust on repetitive urban texture.
  std::vector<std::vector<cv::DMatch>> knn;
  try {
    matcher_.knnMatch(previous.descriptors, current.descriptors, knn, 2);
  } catch (const cv::Exception&) {
    return r;
  }
  std::vector<cv::Point2f> p0, p1;
  p0.reserve(knn.size());
  p1.reserve(knn.size());
  for (const auto& m : knn) {
    if (m.size() < 2 || m[0].distance >= params_.ratio_test * m[1].distance) continue;
    // +0.5: OpenCV puts pixel centres at integers, docs/conventions.md at half-integers.
    const cv::Point2f a = previous.keypoints[m[0].queryIdx].pt;
    const cv::Point2f b = current.keypoints[m[0].trainIdx].pt;
    p0.emplace_back(a.x + 0.5f, a.y + 0.5f);
    p1.emplace_back(b.x + 0.5f, b.y + 0.5f);
  }
  r.matches = static_cast<int>(p0.size());
  if (r.matches < std::max(params_.min_matches, 4)) return r;

  cv::Mat mask;
  cv::Mat Hm;
  try {
    Hm = cv::findHomography(p0, p1, cv::RANSAC, params_.ransac_threshold_px, mask, 2000, 0.995);
  } catch (const cv::Exception&) {
    return r;
  }
  if (Hm.empty() || Hm.rows != 3 || Hm.cols != 3) return r;
  r.inliers = cv::countNonZero(mask);
  if (r.inliers < params_.min_inliers) return r;

  cv::Matx33d H(Hm);
  if (params_.refine_similarity) {
    std::vector<cv::Point2f> a, b;
    a.reserve(static_cast<size_t>(r.inliers));
    b.reserve(static_cast<size_t>(r.inliers));
    for (size_t n = 0; n < p0.size(); ++n) {
      if (mask.at<uchar>(static_cast<int>(n)) == 0) continue;
      a.push_back(p0[n]);
      b.push_back(p1[n]);
    }
    // Validate the full homography first: a wildly non-similar H means bad matches.
    if (!decompose(motion_in_frame_pixels(H, current.sx, current.sy), current.size.width / 2.0,
                   current.size.height / 2.0, metres_per_pixel)
             .valid)
      return r;
    if (!fit_similarity(a, b, &H)) return r;
    // Two trimming passes: drop inliers whose residual under the similarity exceeds
    // max(1 px, threshold/2) (RANSAC's threshold also admits slightly wrong matches) and refit.
    const double keep = std::max(1.0, 0.5 * params_.ransac_threshold_px);
    for (int pass = 0; pass < 2; ++pass) {
      std::vector<cv::Point2f> ta, tb;
      for (size_t n = 0; n < a.size(); ++n) {
        const double u = H(0, 0) * a[n].x + H(0, 1) * a[n].y + H(0, 2) - b[n].x;
        const double v = H(1, 0) * a[n].x + H(1, 1) * a[n].y + H(1, 2) - b[n].y;
        if (u * u + v * v <= keep * keep) {
          ta.push_back(a[n]);
          tb.push_back(b[n]);
        }
      }
      if (static_cast<int>(ta.size()) < params_.min_inliers || ta.size() == a.size()) break;
      a.swap(ta);
      b.swap(tb);
      if (!fit_similarity(a, b, &H)) return r;
    }
  }
  OdometryResult d = decompose(motion_in_frame_pixels(H, current.sx, current.sy),
                               current.size.width / 2.0, current.size.height / 2.0,
                               metres_per_pixel);
  d.matches = r.matches;
  d.inliers = r.inliers;
  return d;
}

bool HomographyOdometry::fit_similarity(const std::vector<cv::Point2f>& a,
                                        const std::vector<cv::Point2f>& b, cv::Matx33d* H) {
  // Closed-form least squares for b ≈ s·R(φ)·a + t (a homography with H20 = H21 = 0 and a
  // similarity upper-left block): centre both point sets, then
  // s·cos φ = Σ(a·b)/Σ|a|², s·sin φ = Σ(a×b)/Σ|a|².
  const size_t n = a.size();
  if (n < 2 || b.size() != n) return false;
  double ax = 0, ay = 0, bx = 0, by = 0;
  for (size_t i = 0; i < n; ++i) {
    ax += a[i].x;
    ay += a[i].y;
    bx += b[i].x;
    by += b[i].y;
  }
  ax /= n;
  ay /= n;
  bx /= n;
  by /= n;
  double dot = 0, cross = 0, norm = 0;
  for (size_t i = 0; i < n; ++i) {
    const double px = a[i].x - ax, py = a[i].y - ay, qx = b[i].x - bx, qy = b[i].y - by;
    dot += px * qx + py * qy;
    cross += px * qy - py * qx;
    norm += px * px + py * py;
  }
  if (!(norm > 1e-9)) return false;
  const double sc = dot / norm, ss = cross / norm;
  *H = cv::Matx33d(sc, -ss, bx - (sc * ax - ss * ay),  //
                   ss, sc, by - (ss * ax + sc * ay),   //
                   0, 0, 1);
  return true;
}

cv::Size odometry_working_size(const cv::Size& size, const OdometryResolution& resolution) {
  const int shorter = std::min(size.width, size.height);
  if (shorter <= 0) return size;
  double f = 1.0;
  if (resolution.min_side_px > 0 && shorter < resolution.min_side_px)
    f = static_cast<double>(resolution.min_side_px) / shorter;
  else if (resolution.max_side_px > 0 && shorter > resolution.max_side_px)
    f = static_cast<double>(resolution.max_side_px) / shorter;
  if (f == 1.0) return size;
  return {std::max(1, static_cast<int>(std::lround(size.width * f))),
          std::max(1, static_cast<int>(std::lround(size.height * f)))};
}

cv::Mat odometry_working_image(const cv::Mat& grey, const OdometryResolution& resolution,
                               cv::Mat& buffer, double* sx, double* sy) {
  *sx = *sy = 1.0;
  const cv::Size w = odometry_working_size(grey.size(), resolution);
  if (w == grey.size()) return grey;
  // INTER_AREA averages when shrinking (no aliasing of fine texture into false corners);
  // INTER_LINEAR when enlarging. Both map pixel centres as docs/conventions.md does.
  cv::resize(grey, buffer, w, 0, 0, w.width < grey.cols ? cv::INTER_AREA : cv::INTER_LINEAR);
  *sx = static_cast<double>(w.width) / grey.cols;
  *sy = static_cast<double>(w.height) / grey.rows;
  return buffer;
}

bool odometry_working_mask(const cv::Mat& valid_mask, const cv::Size& frame_size, const cv::Size& working,
                           int margin_px, cv::Mat* out) {
  // *out keeps its buffer from frame to frame (copyTo, resize and erode reuse it); released only
  // where it must come out empty.
  if (valid_mask.empty() || valid_mask.type() != CV_8UC1 || valid_mask.size() != frame_size) {
    out->release();
    return valid_mask.empty();
  }
  // Nearest neighbour: the margin that follows is far wider than a pixel of resampling.
  if (working == frame_size)
    valid_mask.copyTo(*out);
  else
    cv::resize(valid_mask, *out, working, 0, 0, cv::INTER_NEAREST);
  // Outside the image counts as valid (erode's default border): the frame's own edge is each
  // detector's business.
  if (margin_px > 0)
    cv::erode(*out, *out, cv::getStructuringElement(cv::MORPH_RECT, cv::Size(2 * margin_px + 1, 2 * margin_px + 1)));
  return true;
}

cv::Matx33d motion_in_frame_pixels(const cv::Matx33d& H, double sx, double sy) {
  if (sx == 1.0 && sy == 1.0) return H;
  const cv::Matx33d D(sx, 0, 0, 0, sy, 0, 0, 0, 1), Di(1 / sx, 0, 0, 0, 1 / sy, 0, 0, 0, 1);
  return Di * H * D;
}

cv::Mat odometry_grey(const cv::Mat& frame, cv::Mat& buffer) {
  if (frame.empty() || frame.depth() != CV_8U) return {};
  if (frame.channels() == 1) return frame;
  if (frame.channels() == 3) {
    cv::cvtColor(frame, buffer, cv::COLOR_BGR2GRAY);
  } else if (frame.channels() == 4) {
    cv::cvtColor(frame, buffer, cv::COLOR_BGRA2GRAY);
  } else {
    return {};
  }
  return buffer;
}

OdometryResult decompose_motion(const cv::Matx33d& Hin, double cx, double cy,
                                double metres_per_pixel, const OdometryLimits& limits) {
  OdometryResult r;
  for (int n = 0; n < 9; ++n)
    if (!std::isfinite(Hin.val[n])) return r;
  if (std::abs(Hin(2, 2)) < 1e-12) return r;
  const cv::Matx33d H = Hin * (1.0 / Hin(2, 2));
  if (std::abs(H(2, 0)) > limits.max_perspective || std::abs(H(2, 1)) > limits.max_perspective)
    return r;
  // Upper-left block [[a, b], [c, d]]; a similarity has a = d, b = −c.
  const double a = H(0, 0), b = H(0, 1), c = H(1, 0), d = H(1, 1);
  const double det = a * d - b * c;
  if (!(det > 0.0)) return r;  // reflection or singular
  const double scale = std::sqrt(det);
  if (scale < limits.min_scale || scale > limits.max_scale) return r;
  if ((std::abs(a - d) + std::abs(b + c)) / scale > limits.max_similarity_error) return r;

  // docs/conventions.md: dyaw = atan2(H10 − H01, H00 + H11).
  r.dyaw_rad = std::atan2(c - b, a + d);
  // q = H⁻¹·(c, c, 1): where frame t's centre was in frame t−1.
  bool invertible = false;
  const cv::Matx33d Hi = H.inv(cv::DECOMP_LU, &invertible);
  if (!invertible) return r;
  const cv::Vec3d q = Hi * cv::Vec3d(cx, cy, 1.0);
  if (!(std::abs(q[2]) > 1e-12)) return r;
  const double qu = q[0] / q[2], qv = q[1] / q[2];
  r.forward_m = -(qv - cy) * metres_per_pixel;
  r.left_m = -(qu - cx) * metres_per_pixel;
  if (!std::isfinite(r.forward_m) || !std::isfinite(r.left_m) || !std::isfinite(r.dyaw_rad))
    return OdometryResult{};
  r.valid = true;
  return r;
}

}  // namespace aerloc
