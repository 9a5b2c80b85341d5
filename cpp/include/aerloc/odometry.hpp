// Copyright aerloc authors.
//
// Visual odometry between consecutive nadir frames (paper 1, §V.B): ORB features, Hamming
// matching and a RANSAC homography, decomposed into (forward, left, dyaw) in the body frame
// at t−1 exactly as docs/conventions.md ("Visual odometry") prescribes.
#pragma once

#include <opencv2/core.hpp>
#include <opencv2/features2d.hpp>
#include <vector>

namespace aerloc {

/// Validity limits of a fitted inter-frame motion (a homography or a similarity), shared by
/// every odometry: estimates outside them are rejected (valid = false) by decompose_motion().
struct OdometryLimits {
  /// Accepted range of the scale of the upper-left 2×2 block (sqrt|det|): a nadir camera at
  /// roughly constant height gives ≈1; far from it means a wrong fit.
  double min_scale = 0.5;
  double max_scale = 2.0;
  /// Maximum |a−d|+|b+c| relative to the scale of the 2×2 block [[a,b],[c,d]]: how far it may
  /// be from a similarity (rotation × scale) before the estimate is rejected.
  double max_similarity_error = 0.25;
  /// Maximum |H20|, |H21| (perspective terms, 1/px) accepted.
  double max_perspective = 2e-3;
};

/// The image size an odometry works at, whatever the frame's size (issue 19, item 4). A frame
/// whose shorter side lies outside [min_side_px, max_side_px] is resampled, aspect ratio kept,
/// until it lies inside, before any feature is detected; every pixel parameter (ORB's 31-px
/// edge and patch, the LK window, the RANSAC thresholds) is then in working pixels, and the
/// fitted motion is mapped back to the frame's own pixels before decompose_motion(). Why
/// resample rather than scale each parameter: ORB's descriptor pattern and LK's capture range
/// are tuned for 128-px frames, and resampling keeps all of them in their tuned range at once
/// (the measured sweep over 96 px to 1280 × 720 is in docs/camera.md).
struct OdometryResolution {
  /// Shorter sides below this are upscaled (INTER_LINEAR) to it: on a 96-px frame ORB's 31-px
  /// border leaves a 34-px square to detect in. 0 = never upscale. Each odometry's params set
  /// their own measured value.
  int min_side_px = 128;
  /// Shorter sides above this are downscaled (INTER_AREA) to it: odometry needs a few hundred
  /// features, and a large frame's displacements in pixels outrun LK's pyramid. 0 = never.
  int max_side_px = 256;
};

/// The working size of a frame of `size` under `resolution` (`size` itself when its shorter
/// side is already inside the bounds; an empty size stays empty).
cv::Size odometry_working_size(const cv::Size& size, const OdometryResolution& resolution);

/// `grey` resampled to odometry_working_size() (into `buffer`; `grey` itself when the size is
/// unchanged). *sx, *sy receive working pixels per frame pixel along u and v: with pixel
/// centres at half-integers (docs/conventions.md) a frame point (u, v) is (sx·u, sy·v) in the
/// working image.
cv::Mat odometry_working_image(const cv::Mat& grey, const OdometryResolution& resolution,
                               cv::Mat& buffer, double* sx, double* sy);

/// Where features may be detected in a frame that shows ground only in part (an odometry
/// view of NadirRectifier: black where the raw frame does not reach). `valid_mask` (CV_8UC1 of
/// `frame_size`, 0 where the frame shows nothing) resampled to the `working` size and shrunk by
/// `margin_px` working pixels, so that no feature's patch or window reaches the blank part: its
/// edge would give corners that stay put while the ground moves. An empty `valid_mask` (all
/// valid) gives an empty *out; false when it is not a CV_8UC1 mask of `frame_size`.
bool odometry_working_mask(const cv::Mat& valid_mask, const cv::Size& frame_size, const cv::Size& working,
                           int margin_px, cv::Mat* out);

/// A motion fitted in working pixels expressed in frame pixels: D⁻¹·H·D with D = diag(sx, sy, 1).
cv::Matx33d motion_in_frame_pixels(const cv::Matx33d& H_working, double sx, double sy);

/// Parameters of HomographyOdometry.
struct HomographyOdometryParams {
  int orb_features = 500;            ///< ORB keypoints per frame.
  float orb_scale_factor = 1.2f;     ///< ORB pyramid ratio.
  int orb_levels = 8;                ///< ORB pyramid levels.
  int orb_fast_threshold = 10;       ///< FAST threshold (low: aerial frames are soft).
  double ratio_test = 0.8;           ///< Lowe ratio (best / second best Hamming distance).
  int min_matches = 15;              ///< fewer matches -> invalid.
  int min_inliers = 10;              ///< fewer RANSAC inliers -> invalid.
  double ransac_threshold_px = 3.0;  ///< RANSAC reprojection threshold, working pixels.
  OdometryLimits limits;             ///< validity checks of the fitted motion (frame pixels).
  /// A frame's valid_mask (update()) is shrunk by this many working pixels before detection:
  /// the corners of the blank part's edge, which stays put while the ground moves, and
  /// orientations measured across it (ORB's 15-px radius) are kept out. ORB's own 31-px edge
  /// would leave little of a partial 160-px frame (docs/camera.md).
  int mask_margin_px = 16;
  /// The working image size: shorter side in [160, 256] px. 160 rather than 128 because the
  /// descriptors' 31-px patch needs it: small frames upscaled to 160 px give valid motions on
  /// more frame pairs than at 128 px, 128-px frames included (the sweep: docs/camera.md).
  OdometryResolution resolution{160, 256};
  /// After RANSAC has selected (and validated) the homography's inliers, re-fit the motion
  /// on them as a least-squares similarity (H20 = H21 = 0), then decompose that. For a nadir
  /// camera over flat ground the true H is a similarity; on small frames the 4 extra degrees
  /// of freedom of a full homography absorb matching noise and bias the rotation of its
  /// upper-left block (docs/odometry.md). false = decompose the RANSAC homography itself.
  bool refine_similarity = true;
};

/// Relative motion of the aircraft between two frames, in the body frame at t−1.
struct OdometryResult {
  bool valid = false;    ///< false: too few matches/inliers or a degenerate motion.
  double forward_m = 0;  ///< along the forward axis (image up) at t−1.
  double left_m = 0;     ///< to the left (image left) at t−1.
  double dyaw_rad = 0;   ///< counter-clockwise yaw change.
  /// Point correspondences fitted: descriptor matches that passed the ratio test
  /// (HomographyOdometry), tracks that passed the forward–backward check (FlowOdometry).
  int matches = 0;
  int inliers = 0;       ///< RANSAC inliers of the fitted motion.
};

/// Decomposes a motion H (frame t−1 pixels -> frame t pixels, pixel centres at half-integers
/// as docs/conventions.md says; a homography, or a similarity with H20 = H21 = 0) with image
/// centre (cx, cy) into the body-frame motion at t−1 (docs/conventions.md, "Visual
/// odometry"); `metres_per_pixel` is frame t−1's ground sample distance. valid = false when H
/// is non-finite, singular, mirrored or outside `limits`; matches and inliers are left 0.
OdometryResult decompose_motion(const cv::Matx33d& H, double cx, double cy,
                                double metres_per_pixel, const OdometryLimits& limits);

/// The 8-bit grey image of an 8-bit 1-, 3- (BGR) or 4-channel (BGRA) frame: `frame` itself when
/// it is already grey, else converted into `buffer`. Empty for any other type or an empty frame.
cv::Mat odometry_grey(const cv::Mat& frame, cv::Mat& buffer);

/// ORB + RANSAC homography odometry.
///
/// Why a homography, and why this decomposition: a nadir camera over (approximately) planar
/// ground, flying at (approximately) constant height, sees consecutive frames related by a
/// homography that is close to a similarity (rotation + translation + near-unit scale). The
/// rotation of its upper-left 2×2 block is the yaw change, and mapping frame t's centre back
/// into frame t−1 (q = H⁻¹·(c, c, 1)) tells where the aircraft now is, seen from where it was;
/// the pixel offset times frame t−1's ground sample distance gives metres in the body frame at
/// t−1.
///
/// Pixel coordinates follow docs/conventions.md: pixel (u, v)'s centre is at (u + 0.5, v + 0.5)
/// and the image centre at c = S/2, so OpenCV keypoints (centre at integer coordinates) are
/// shifted by +0.5 before fitting H. Never throws on bad input: failures give valid = false.
class HomographyOdometry {
 public:
  explicit HomographyOdometry(const HomographyOdometryParams& params = {});

  /// Stateful use: detects features in `frame` once, estimates the motion from the previous
  /// frame given to update() (invalid on the first call) and keeps this frame's features.
  /// `metres_per_pixel` is this frame's ground sample distance; the translation is measured
  /// in the previous frame's pixels, so it is scaled by the previous frame's (they differ
  /// when the altitude changes). `valid_mask`: where the frame shows ground
  /// (odometry_working_mask(), shrunk by mask_margin_px); empty = everywhere; one of another
  /// size or type makes the frame unusable (no features).
  OdometryResult update(const cv::Mat& frame, double metres_per_pixel, const cv::Mat& valid_mask = cv::Mat());

  /// Stateless: the motion between two frames (features of both are computed);
  /// `metres_per_pixel` is the ground sample distance of `previous`; masks as update()'s.
  OdometryResult estimate(const cv::Mat& previous, const cv::Mat& current, double metres_per_pixel,
                          const cv::Mat& previous_mask = cv::Mat(), const cv::Mat& current_mask = cv::Mat());

  /// Forgets the previous frame (next update() is invalid).
  void reset();

  /// decompose_motion() with this odometry's limits.
  OdometryResult decompose(const cv::Matx33d& H, double cx, double cy,
                           double metres_per_pixel) const {
    return decompose_motion(H, cx, cy, metres_per_pixel, params_.limits);
  }

  const HomographyOdometryParams& params() const { return params_; }

 private:
  struct Features {
    std::vector<cv::KeyPoint> keypoints;  // working-image coordinates
    cv::Mat descriptors;
    cv::Size size;           // the frame's
    double sx = 1, sy = 1;   // working pixels per frame pixel
  };
  Features detect(const cv::Mat& frame, const cv::Mat& valid_mask);
  static bool fit_similarity(const std::vector<cv::Point2f>& a, const std::vector<cv::Point2f>& b,
                             cv::Matx33d* H);
  OdometryResult match(const Features& previous, const Features& current,
                       double metres_per_pixel);

  HomographyOdometryParams params_;
  cv::Ptr<cv::ORB> orb_;
  cv::BFMatcher matcher_;
  Features previous_;
  double previous_metres_per_pixel_ = 0;
  bool has_previous_ = false;
  cv::Mat gray_, working_, mask_;
};

}  // namespace aerloc
