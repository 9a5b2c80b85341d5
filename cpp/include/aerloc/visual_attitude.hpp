// Copyright aerloc authors.
//
// Roll and pitch from the camera itself, for frames that come without the autopilot's attitude
// (issue 19, item 2; docs/camera.md, "Attitude from the frames").
//
// Why it works where the working view cannot: over the working view (about a fifth of a lens's
// field) a small rotation and a translation move the image alike, so an unmeasured tilt change
// reads as motion. Over the whole calibrated frame they do not: a rotation shifts the edges of a
// 60–90° field by up to a third more than its centre, a translation of planar ground by the same
// amount everywhere. Consecutive raw frames of flat ground are related by the homography
// H = R + t·nᵀ/d in normalised camera coordinates (R, t: the camera's motion; n, d: the ground
// plane's normal and distance in the first camera), and its decomposition gives both the rotation
// between the frames (accurate: the whole field constrains it) and the ground's normal (noisy:
// it shows only through t/d, a hundredth at 5 m per frame from 300 m).
//
// The estimator is a complementary filter on the direction of "down" in the camera: the rotation
// carries the previous estimate to the new frame (a visual gyro, which alone would drift), and
// each frame's normal pulls it by normal_gain (which alone would be noisy). Assumes flat ground, as
// the rectifier does; buildings' parallax is absorbed by RANSAC where it is a minority.
#pragma once

#include <opencv2/core.hpp>
#include <opencv2/features2d.hpp>
#include <vector>

#include "aerloc/camera_model.hpp"
#include "aerloc/nadir_rectifier.hpp"

namespace aerloc {

/// Parameters of VisualAttitude.
struct VisualAttitudeParams {
  /// Frames larger than this (longest side, pixels) are downscaled (INTER_AREA) before ORB, as
  /// the odometry's frames are (LocaliserParams::odometry_max_side).
  int max_side = 640;
  int orb_features = 600;           ///< ORB keypoints per frame, over the whole frame
  /// ORB pyramid levels: consecutive frames differ little in scale, so fewer than the
  /// odometry's 8 suffice, and each level costs detection time.
  int orb_levels = 1;
  int orb_fast_threshold = 10;       ///< FAST threshold (low: aerial frames are soft)
  double ratio_test = 0.8;           ///< Lowe ratio (best / second best Hamming distance)
  /// Fewer RANSAC inliers: the frame is not measured (the estimate is held). The decomposition
  /// needs points spread over the field, more than the odometry's 10.
  int min_inliers = 40;
  double ransac_threshold_px = 2.0;  ///< RANSAC reprojection threshold, downscaled pixels
  /// Weight of each frame's ground normal in the complementary filter (0: a pure visual gyro
  /// from the first estimate; 1: each frame's noisy normal alone).
  double normal_gain = 0.05;
  /// A frame whose normal is further than this from the propagated estimate only propagates it
  /// (a decomposition of a poorly conditioned homography).
  double max_normal_change_rad = 30.0 * M_PI / 180.0;
  /// ... and so does a frame that moved less than this share of the height (|t|/d): the normal
  /// shows only through t·nᵀ/d, and hovering leaves it undetermined (at 300 m, 0.005 is 1.5 m).
  double min_translation = 0.005;
  /// A rotation between consecutive frames larger than this is taken as a mismatch: not measured.
  double max_rotation_rad = 30.0 * M_PI / 180.0;
  /// The camera's mounting (as NadirRectifierParams::body_from_camera).
  cv::Matx33d body_from_camera = NadirRectifierParams{}.body_from_camera;
};

/// What one frame gave.
struct VisualAttitudeResult {
  Attitude attitude;      ///< the estimate for this frame (held when !measured)
  bool measured = false;  ///< the rotation from the previous frame was measured
  int inliers = 0;        ///< RANSAC inliers of the full-frame homography
  double rotation_rad = 0;        ///< angle of the measured rotation between the frames
  double translation = 0;         ///< |t|/d of the measured motion (metres per metre of height)
  bool normal_used = false;       ///< this frame's ground normal entered the filter
};

/// Estimates roll and pitch of each raw frame of one calibrated camera from the previous one.
class VisualAttitude {
 public:
  /// Throws std::runtime_error for invalid params (a max_side < 64, feature count < 8, levels < 1,
  /// min_inliers < 8, a ratio outside (0, 1], a threshold ≤ 0, a gain outside [0, 1], an angle
  /// limit outside (0, 90°], a min_translation < 0) or camera.
  explicit VisualAttitude(const CameraModel& camera, const VisualAttitudeParams& params = {});

  /// The attitude of `raw` (8-bit, 1, 3 or 4 channels; any size with the calibration's aspect
  /// ratio): the previous estimate carried by the measured rotation and pulled towards this
  /// frame's ground normal. The first frame after construction or reset() gets the held attitude
  /// (level, or reset()'s). A frame that cannot be matched (texture, the wrong size, too few
  /// inliers) holds the estimate and becomes the frame the next one is matched against.
  VisualAttitudeResult update(const cv::Mat& raw);

  /// Forgets the previous frame and holds `attitude` (e.g. the autopilot's last attitude_t).
  void reset(const Attitude& attitude = {});

  const VisualAttitudeParams& params() const { return params_; }

 private:
  Attitude attitude_from_down() const;

  CameraModel camera_;
  VisualAttitudeParams params_;
  cv::Ptr<cv::ORB> orb_;
  cv::BFMatcher matcher_{cv::NORM_HAMMING};
  cv::Vec3d down_{0, 0, 1};  // unit "down" (the ground normal) in the camera's axes
  bool has_previous_ = false;
  std::vector<cv::Point2f> previous_points_;  // undistorted, normalised camera coordinates
  cv::Mat previous_descriptors_;
  cv::Mat grey_, small_;
};

}  // namespace aerloc
