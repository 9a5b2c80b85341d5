// Copyright aerloc authors.
//
// Visual odometry by sparse optical flow (paper 2, "Motion model"): ORB keypoints detected in
// frame t−1 are tracked into frame t by the iterative pyramidal Lucas–Kanade method, checked by
// tracking them back, and the motion is fitted with RANSAC. The same interface, decomposition
// and validity checks as HomographyOdometry (odometry.hpp), so either can drive the filter.
#pragma once

#include <opencv2/core.hpp>
#include <opencv2/features2d.hpp>
#include <vector>

#include "aerloc/odometry.hpp"

namespace aerloc {

/// Parameters of FlowOdometry.
struct FlowOdometryParams {
  /// ORB keypoints detected per frame (detection only: no descriptors). Tracking cost is
  /// linear in it; 150 tracked points fit the motion as well as 300 (docs/odometry.md).
  int orb_features = 150;
  float orb_scale_factor = 1.2f;  ///< ORB pyramid ratio (only used when orb_levels > 1).
  /// ORB pyramid levels: LK needs well-localised corners at full resolution, not
  /// scale-invariant ones; one level was as accurate as three and cheaper.
  int orb_levels = 1;
  int orb_fast_threshold = 10;  ///< FAST threshold (low: aerial frames are soft).
  /// No keypoint closer than this to the frame edge (ORB's edgeThreshold). Smaller than the
  /// matcher's 31 px, which its descriptors need: on a 128-px frame that border alone would
  /// leave only the central 66 × 66 px to detect in.
  int orb_border_px = 8;
  /// Side of the Lucas–Kanade integration window, pixels. Small windows track rotating and
  /// scaling content better (the window is assumed to translate) and cost less: 11 px beat 15
  /// and 21 px in accuracy on 128-px frames.
  int lk_window_px = 11;
  /// LK pyramid levels above the image (0 = the image only). Three (down to 16 px on a 128-px
  /// frame) keep displacements of 25+ px (≈ 25 m/s at 0.9 m/px) trackable with an 11-px window.
  int lk_levels = 3;
  int lk_max_iterations = 10;   ///< LK termination: at most this many iterations per level ...
  double lk_epsilon_px = 0.03;  ///< ... or an update smaller than this (pixels).
  /// Forward–backward check: each point tracked t−1 -> t is tracked back t -> t−1 and rejected
  /// when it lands farther than this from where it started (pixels).
  double fb_threshold_px = 0.5;
  int min_tracked = 15;              ///< fewer points surviving the checks -> invalid.
  int min_inliers = 10;              ///< fewer RANSAC inliers -> invalid.
  double ransac_threshold_px = 1.5;  ///< RANSAC reprojection threshold in pixels.
  OdometryLimits limits;             ///< validity checks of the fitted motion (frame pixels).
  /// The working image size, shorter side in [128, 256] px: every pixel parameter above is in
  /// working pixels. Beyond 256 px a 15 m/s flight moves more pixels per frame than 3 LK levels
  /// of an 11-px window capture (1280 × 720 frames: 72–91% valid unscaled, 100% at 256); 128 px
  /// frames stay as they were (docs/camera.md).
  OdometryResolution resolution{128, 256};
};

/// ORB keypoints + pyramidal Lucas–Kanade + RANSAC similarity odometry.
///
/// Why a similarity (cv::estimateAffinePartial2D: rotation, uniform scale, translation) rather
/// than a homography: a nadir camera over flat ground sees consecutive frames related by a
/// similarity, and HomographyOdometry already has to re-fit one on its inliers because the 4
/// extra degrees of freedom of a homography absorb noise and bias the yaw on small frames
/// (odometry.hpp). Fitting the similarity directly needs 2-point instead of 4-point RANSAC
/// samples, and the tracks are already filtered by the forward–backward check, which
/// replaces the homography's "far from a similarity means bad matches" test.
///
/// The fitted similarity goes through decompose_motion() with `limits`, exactly as
/// HomographyOdometry's does. Pixel coordinates follow docs/conventions.md (pixel centres at
/// half-integers): OpenCV's points are shifted by +0.5 before the fit. Never throws on bad
/// input: failures give valid = false.
class FlowOdometry {
 public:
  explicit FlowOdometry(const FlowOdometryParams& params = {});

  /// Stateful use: builds this frame's LK pyramid once, tracks the keypoints detected in the
  /// previous frame given to update() into it (invalid on the first call), then detects this
  /// frame's keypoints and keeps them with the pyramid for the next call.
  /// `metres_per_pixel` is this frame's ground sample distance; the translation is measured
  /// in the previous frame's pixels, so it is scaled by the previous frame's. `valid_mask`:
  /// where the frame shows ground (odometry_working_mask(), shrunk by the larger of
  /// orb_border_px and half the LK window): no keypoint is detected outside it, and no track
  /// that lands outside it is kept; empty = everywhere; one of another size or type makes
  /// the frame unusable.
  OdometryResult update(const cv::Mat& frame, double metres_per_pixel, const cv::Mat& valid_mask = cv::Mat());

  /// Stateless: the motion between two frames; `metres_per_pixel` is that of `previous`;
  /// masks as update()'s.
  OdometryResult estimate(const cv::Mat& previous, const cv::Mat& current, double metres_per_pixel,
                          const cv::Mat& previous_mask = cv::Mat(), const cv::Mat& current_mask = cv::Mat());

  /// Forgets the previous frame (next update() is invalid).
  void reset();

  const FlowOdometryParams& params() const { return params_; }

 private:
  struct Frame {
    std::vector<cv::Mat> pyramid;     // cv::buildOpticalFlowPyramid, with derivatives
    std::vector<cv::Point2f> points;  // ORB keypoints (OpenCV pixel coordinates, working image)
    cv::Size size;                    // the frame's
    cv::Size working;                 // the working image's
    double sx = 1, sy = 1;            // working pixels per frame pixel
    cv::Mat mask;                     // odometry_working_mask() of the working image; empty: all
  };
  // Grey conversion, pyramid (reusing f's buffers), mask and keypoints; false on an unusable frame.
  bool prepare(const cv::Mat& frame, const cv::Mat& valid_mask, Frame* f);
  OdometryResult track(const Frame& previous, const Frame& current, double metres_per_pixel);

  FlowOdometryParams params_;
  cv::Ptr<cv::ORB> orb_;
  cv::TermCriteria criteria_;
  Frame previous_, current_;  // swapped after each update(): the pyramid buffers are reused
  double previous_metres_per_pixel_ = 0;
  bool has_previous_ = false;
  cv::Mat grey_, working_;
};

}  // namespace aerloc
