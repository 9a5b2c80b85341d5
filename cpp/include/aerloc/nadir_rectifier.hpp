// Copyright aerloc authors.
//
// A raw camera frame made into the frame the localiser expects (issue 19, items 1–3): lens
// distortion removed, rotated to look straight down (roll and pitch taken out, heading kept) and
// resampled to a working ground resolution, by one cv::remap. Conventions: docs/conventions.md
// ("Camera mounting and attitude"); measurements: docs/camera.md.
#pragma once

#include <cmath>
#include <limits>
#include <opencv2/core.hpp>
#include <optional>

#include "aerloc/camera_model.hpp"

namespace aerloc {

/// Roll and pitch of the body, radians, aerospace convention (as MAVLink ATTITUDE reports them):
/// body axes forward–right–down, Euler sequence yaw–pitch–roll (R = Rz(ψ)·Ry(θ)·Rx(φ)); roll > 0
/// is right wing down, pitch > 0 is nose up. Yaw is not needed: the rectified frame keeps the
/// aircraft's heading (image up = forward projected onto the ground).
struct Attitude {
  double roll_rad = 0;
  double pitch_rad = 0;
};

/// What is known of the frame's scale; NaN or ≤ 0 = unknown. When both are known the stated
/// metres per pixel wins (it is the camera driver's own statement, as image_t carries it).
struct GroundScale {
  /// The frame's ground sample distance at its principal point for a nadir view, m/px (the
  /// frame as given, before any rectification).
  double metres_per_pixel = std::numeric_limits<double>::quiet_NaN();
  /// Height of the camera above the ground, metres (e.g. the autopilot's relative altitude
  /// over flat ground): the nadir ground sample distance is altitude / f.
  double altitude_m = std::numeric_limits<double>::quiet_NaN();
};

/// Parameters of NadirRectifier.
struct NadirRectifierParams {
  /// Ground resolution of the working frame, m/px: the node's 128-px, 115.2-m camera frame.
  double working_metres_per_pixel = 0.9;
  /// Size of the working frame, pixels (128 × 128 at 0.9 m/px = the shipped model's footprint).
  cv::Size working_size{128, 128};
  /// Frames whose optical axis is more than this from the vertical are reported too tilted
  /// (not rectified): far from nadir the ground is seen obliquely and the embedding of the
  /// rectified frame (stretched texture, parallax of buildings) is no longer a map view.
  /// Issue 19 targets ±20°.
  double max_tilt_rad = 25.0 * M_PI / 180.0;
  /// A frame refused for the embedding (kTooTilted, kOutsideFrame) still gets its working view
  /// for the odometry, which needs only enough ground seen in two consecutive frames, not the
  /// whole footprint: the same nadir view where the raw frame covers it, black elsewhere, with
  /// RectifiedFrame::valid_mask. Up to this tilt (0: never, a refused frame has no image); must
  /// be below 90° (at 90° the ground below the aircraft is on the camera's horizon). Usually
  /// the coverage below ends the views first (a lens sees nothing below it past half its field
  /// of view); the limit bounds how obliquely, and so how coarsely, a wider lens may see it
  /// (`aerloc_bench_camera --tilt-sweep`, docs/camera.md).
  double odometry_max_tilt_rad = 60.0 * M_PI / 180.0;
  /// ... and while at least this share of the working pixels has its source in the raw frame's
  /// calibrated field of view: below about half the footprint the odometry fails more often
  /// than not (the same sweep).
  double odometry_min_coverage = 0.5;
  /// Maps are reused while roll and pitch stay within the same step of this size (and the scale
  /// within the same relative step below): a gimballed or steady camera then pays one remap per
  /// frame. 0.05° moves a 128-px working frame's corner by < 0.1 px at typical heights.
  double attitude_step_rad = 0.05 * M_PI / 180.0;
  double scale_step = 1e-3;  ///< relative step of the scale (of ln f_w) for the map cache
  /// Camera axes (OpenCV: x right, y down, z along the optical axis) in the body frame
  /// (forward, right, down): columns are the camera's x, y, z. Default: looking straight down,
  /// image top towards the nose, image right towards the right wing (docs/conventions.md).
  cv::Matx33d body_from_camera{0, -1, 0,  //
                               1, 0, 0,   //
                               0, 0, 1};
};

/// Why a frame was or was not rectified.
enum class RectifyStatus {
  kOk,            ///< rectified at the working resolution; metres_per_pixel is known
  kScaleUnknown,  ///< rectified, but neither scale nor altitude was known: metres_per_pixel NaN
  kTooTilted,     ///< tilt over max_tilt_rad: no image, or an odometry view (odometry_only())
  kOutsideFrame,  ///< the working footprint is not all inside the raw frame: as kTooTilted
  kBadFrame,      ///< empty, not 8-bit, or an aspect ratio the calibration does not describe
};

/// One rectified frame.
struct RectifiedFrame {
  RectifyStatus status = RectifyStatus::kBadFrame;
  /// working_size, the raw frame's type (kScaleUnknown: the raw frame's field of view across
  /// the shorter side). Empty unless usable() (the view for the embedding and the odometry) or
  /// odometry_only() (the view for the odometry, black where valid_mask is 0).
  cv::Mat image;
  /// odometry_only(): CV_8UC1 of working_size, 255 where the working pixel's source lies
  /// inside the raw frame and its calibrated field of view, 0 elsewhere. Empty otherwise (a
  /// usable frame is covered everywhere).
  cv::Mat valid_mask;
  /// Share of the working pixels with a source: 1 when usable(), 0 without an image.
  double coverage = 0;
  /// m/px of `image` (working_metres_per_pixel), NaN when the scale is unknown.
  double metres_per_pixel = std::numeric_limits<double>::quiet_NaN();
  double tilt_rad = 0;  ///< angle of the optical axis from the vertical
  /// Working pixels per raw pixel at the principal point (> 1: upsampled; how much detail the
  /// working frame lacks). NaN when the scale is unknown.
  double upsampling = std::numeric_limits<double>::quiet_NaN();
  /// Rectified for the embedding (and the odometry): the whole footprint at a bounded tilt.
  bool usable() const { return status == RectifyStatus::kOk || status == RectifyStatus::kScaleUnknown; }
  /// Refused for the embedding, but a partial working view for the odometry (valid_mask).
  bool odometry_only() const { return !usable() && !image.empty(); }
};

/// A short name of a status ("ok", "scale unknown", "too tilted", "outside frame", "bad frame").
const char* to_string(RectifyStatus status);

/// Undistorts, rectifies to nadir and resamples raw frames of one calibrated camera.
///
/// For a working pixel p, the raw pixel it shows is distort(K, D; R⁻¹·K_w⁻¹·p), with
/// R = Cᵀ·Ry(θ)·Rx(φ)·C (C = body_from_camera) the rotation from the real camera to a camera of
/// the same heading looking straight down, and K_w = [[f_w, 0, W/2 − ½], [0, f_w, H/2 − ½],
/// [0, 0, 1]] with f_w = f·m_raw/m_w (m_raw the raw nadir ground sample distance, m_w the
/// working one): cv::initUndistortRectifyMap computes exactly this, distortion, rotation and
/// scaling in one map, on the working frame's pixels only (16 k for 128 × 128), so the maps are
/// cheap to rebuild; they are cached anyway for an unchanged attitude and scale. When the
/// working frame is coarser than the raw one by 2× or more, the raw frame is first averaged
/// over n × n blocks (INTER_AREA, n = ⌊m_w/m_raw⌋) so that the bilinear remap does not alias.
///
/// A frame refused for the embedding (too tilted, or the footprint leaving the raw frame) gets
/// the same map, up to NadirRectifierParams' odometry limits, for an odometry view: working
/// pixels whose ray misses the raw frame or its calibrated field of view, or lies behind the
/// camera, are marked in a mask (computed when the maps are built, so cached with them) and
/// left black.
///
/// Assumes flat ground below the aircraft (the homography of a plane); buildings' parallax
/// remains. Never throws on a frame: problems are reported in the status.
class NadirRectifier {
 public:
  /// Throws std::runtime_error when the camera or params are invalid (working size, resolution,
  /// tilt limit or a cache step ≤ 0; an odometry tilt limit outside [0, 90°) or a coverage
  /// outside (0, 1]).
  explicit NadirRectifier(const CameraModel& camera, const NadirRectifierParams& params = {});

  /// The working frame of `raw` (8-bit, 1, 3 or 4 channels; any size with the calibration's
  /// aspect ratio, see CameraModel::for_frame_size). Without `attitude` the camera is taken to
  /// look straight down.
  RectifiedFrame rectify(const cv::Mat& raw, const std::optional<Attitude>& attitude,
                         const GroundScale& scale);

  /// Angle of the optical axis from the vertical at this attitude (the tilt limit's measure).
  double tilt(const Attitude& attitude) const;

  const CameraModel& camera() const { return camera_; }
  const NadirRectifierParams& params() const { return params_; }

 private:
  struct Maps {
    bool valid = false;
    long roll_step = 0, pitch_step = 0, scale_step = 0;  // cache key
    cv::Size raw_size;
    int block = 1;                 // n of the n × n block average before the remap
    // kOk, or why the embedding refuses the frame (kTooTilted, kOutsideFrame)
    RectifyStatus status = RectifyStatus::kBadFrame;
    cv::Mat map1, map2;            // cv::convertMaps' CV_16SC2 + CV_16UC1 (fast remap); empty: no view
    cv::Mat valid_mask;            // an odometry view's (RectifiedFrame::valid_mask)
    double coverage = 0;
  };
  // The maps of rotation R and working focal length f_working on `camera` (the raw or the
  // block-averaged frame); `too_tilted`: refused for the embedding whatever the footprint.
  void build(const CameraModel& camera, const cv::Matx33d& R, double f_working, bool too_tilted, Maps* maps) const;

  CameraModel camera_;
  NadirRectifierParams params_;
  double max_undistorted_radius2_ = 0;  // squared normalised radius of the raw corners
  Maps maps_;
  cv::Mat block_buffer_;
};

}  // namespace aerloc
