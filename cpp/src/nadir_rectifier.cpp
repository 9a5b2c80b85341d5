// Copyright aerloc authors.
#include "aerloc/nadir_rectifier.hpp"

#include <algorithm>
#include <cmath>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>
#include <stdexcept>
#include <vector>

namespace aerloc {

namespace {

// Body attitude without its yaw: the rotation from the body frame (forward, right, down) to the
// level frame of the same heading, Ry(pitch)·Rx(roll) (aerospace Z-Y-X Euler angles).
cv::Matx33d level_from_body(const Attitude& a) {
  const double cr = std::cos(a.roll_rad), sr = std::sin(a.roll_rad);
  const double cp = std::cos(a.pitch_rad), sp = std::sin(a.pitch_rad);
  const cv::Matx33d Rx(1, 0, 0, 0, cr, -sr, 0, sr, cr);
  const cv::Matx33d Ry(cp, 0, sp, 0, 1, 0, -sp, 0, cp);
  return Ry * Rx;
}

// Points along the border of a w × h image (OpenCV pixel coordinates: the border runs along
// −0.5 and size − 0.5), `per_side` per side, corners included.
std::vector<cv::Point2d> border(const cv::Size& size, int per_side) {
  std::vector<cv::Point2d> p;
  const double x0 = -0.5, y0 = -0.5, x1 = size.width - 0.5, y1 = size.height - 0.5;
  for (int k = 0; k < per_side; ++k) {
    const double t = static_cast<double>(k) / per_side;
    p.emplace_back(x0 + t * (x1 - x0), y0);
    p.emplace_back(x1, y0 + t * (y1 - y0));
    p.emplace_back(x1 - t * (x1 - x0), y1);
    p.emplace_back(x0, y1 - t * (y1 - y0));
  }
  return p;
}

}  // namespace

const char* to_string(RectifyStatus status) {
  switch (status) {
    case RectifyStatus::kOk: return "ok";
    case RectifyStatus::kScaleUnknown: return "scale unknown";
    case RectifyStatus::kTooTilted: return "too tilted";
    case RectifyStatus::kOutsideFrame: return "outside frame";
    case RectifyStatus::kBadFrame: return "bad frame";
  }
  return "?";
}

NadirRectifier::NadirRectifier(const CameraModel& camera, const NadirRectifierParams& params)
    : camera_(camera), params_(params) {
  camera_.validate("NadirRectifier camera");
  if (params_.working_size.width < 1 || params_.working_size.height < 1)
    throw std::runtime_error("NadirRectifier: working size must be positive");
  if (!(params_.working_metres_per_pixel > 0) || !std::isfinite(params_.working_metres_per_pixel))
    throw std::runtime_error("NadirRectifier: working metres per pixel must be positive");
  if (!(params_.max_tilt_rad > 0) || !(params_.attitude_step_rad > 0) || !(params_.scale_step > 0))
    throw std::runtime_error("NadirRectifier: tilt limit and cache steps must be positive");
  if (!(params_.odometry_max_tilt_rad >= 0 && params_.odometry_max_tilt_rad < M_PI / 2) ||
      !(params_.odometry_min_coverage > 0 && params_.odometry_min_coverage <= 1))
    throw std::runtime_error("NadirRectifier: odometry tilt limit must be in [0, 90) degrees and its coverage in (0, 1]");
  // The calibrated field of view, as the largest normalised radius of the raw frame's border:
  // beyond it the distortion polynomial is extrapolated (and may fold back into the frame).
  const std::vector<cv::Point2d> edge = border(camera_.image_size, 16);
  std::vector<cv::Point2d> normalised;
  cv::undistortPoints(edge, normalised, camera_.camera_matrix, camera_.distortion);
  for (const cv::Point2d& q : normalised)
    max_undistorted_radius2_ = std::max(max_undistorted_radius2_, q.dot(q));
}

double NadirRectifier::tilt(const Attitude& attitude) const {
  const cv::Vec3d axis = level_from_body(attitude) * params_.body_from_camera * cv::Vec3d(0, 0, 1);
  return std::acos(std::clamp(axis[2], -1.0, 1.0));
}

void NadirRectifier::build(const CameraModel& camera, const cv::Matx33d& R, double f_working, bool too_tilted,
                           Maps* maps) const {
  const cv::Size w = params_.working_size;
  const cv::Matx33d Kw(f_working, 0, w.width / 2.0 - 0.5, 0, f_working, w.height / 2.0 - 0.5, 0, 0, 1);
  // A ray of the raw camera can be mapped when it lies in front of the camera and within the
  // calibrated field of view (beyond, the distortion polynomial is extrapolated).
  const cv::Matx33d back = R.t() * Kw.inv();
  const auto in_view = [&](const cv::Vec3d& d) {
    return d[2] > 0 && d[0] * d[0] + d[1] * d[1] <= max_undistorted_radius2_ * d[2] * d[2];
  };
  const auto in_frame = [&](double u, double v) {
    return u >= -0.5 && v >= -0.5 && u <= camera.image_size.width - 0.5 && v <= camera.image_size.height - 0.5;
  };
  // The embedding's rule: the working footprint's border, as rays in the raw camera, all in
  // view and projecting inside the raw frame.
  maps->status = too_tilted ? RectifyStatus::kTooTilted : RectifyStatus::kOk;
  std::vector<cv::Point3d> rays;
  for (const cv::Point2d& p : border(w, 8)) {
    if (maps->status != RectifyStatus::kOk) break;
    const cv::Vec3d d = back * cv::Vec3d(p.x, p.y, 1.0);
    if (!in_view(d)) maps->status = RectifyStatus::kOutsideFrame;
    rays.emplace_back(d[0], d[1], d[2]);
  }
  if (maps->status == RectifyStatus::kOk) {
    std::vector<cv::Point2d> raw;
    cv::projectPoints(rays, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), camera.camera_matrix, camera.distortion, raw);
    for (const cv::Point2d& q : raw)
      if (!in_frame(q.x, q.y)) maps->status = RectifyStatus::kOutsideFrame;
  }
  if (maps->status == RectifyStatus::kOk) {
    cv::initUndistortRectifyMap(camera.camera_matrix, camera.distortion, R, Kw, w, CV_16SC2, maps->map1, maps->map2);
    maps->coverage = 1;
    return;
  }
  if (params_.odometry_max_tilt_rad == 0) return;
  // The odometry view: the same map, with the pixels whose source is not in view or not inside
  // the raw frame (their bilinear neighbours included) masked and sent outside it, where the
  // constant border makes them black.
  cv::Mat map_x, map_y;
  cv::initUndistortRectifyMap(camera.camera_matrix, camera.distortion, R, Kw, w, CV_32FC1, map_x, map_y);
  maps->valid_mask = cv::Mat(w, CV_8UC1);
  int valid = 0;
  for (int v = 0; v < w.height; ++v) {
    float* mx = map_x.ptr<float>(v);
    float* my = map_y.ptr<float>(v);
    uchar* m = maps->valid_mask.ptr<uchar>(v);
    for (int u = 0; u < w.width; ++u) {
      const bool ok = in_view(back * cv::Vec3d(u, v, 1.0)) && mx[u] >= 0 && my[u] >= 0 &&
                      mx[u] <= camera.image_size.width - 1 && my[u] <= camera.image_size.height - 1;
      m[u] = ok ? 255 : 0;
      valid += ok;
      if (!ok) mx[u] = my[u] = -2.0f;
    }
  }
  maps->coverage = static_cast<double>(valid) / w.area();
  if (maps->coverage < params_.odometry_min_coverage) {
    maps->valid_mask.release();
    return;
  }
  cv::convertMaps(map_x, map_y, maps->map1, maps->map2, CV_16SC2);
}

RectifiedFrame NadirRectifier::rectify(const cv::Mat& raw, const std::optional<Attitude>& attitude,
                                       const GroundScale& scale) {
  RectifiedFrame out;
  if (raw.empty() || raw.depth() != CV_8U || raw.channels() == 2 || raw.channels() > 4) return out;
  CameraModel camera;
  try {
    camera = camera_.for_frame_size(raw.size());
  } catch (const std::runtime_error&) {
    return out;
  }
  const Attitude a = attitude.value_or(Attitude{});
  if (!std::isfinite(a.roll_rad) || !std::isfinite(a.pitch_rad)) return out;
  out.tilt_rad = tilt(a);
  const bool too_tilted = out.tilt_rad > params_.max_tilt_rad;
  if (too_tilted && !(out.tilt_rad <= params_.odometry_max_tilt_rad)) {
    out.status = RectifyStatus::kTooTilted;
    return out;
  }

  // Focal length of the working view: f_w = f·m_raw/m_w, so that it sees the ground at m_w.
  const double f = std::sqrt(camera.fx() * camera.fy());
  double raw_mpp = std::numeric_limits<double>::quiet_NaN();
  if (scale.metres_per_pixel > 0 && std::isfinite(scale.metres_per_pixel))
    raw_mpp = scale.metres_per_pixel;
  else if (scale.altitude_m > 0 && std::isfinite(scale.altitude_m))
    raw_mpp = scale.altitude_m / f;
  const bool known = std::isfinite(raw_mpp);
  // Unknown scale: keep the raw field of view across the shorter side.
  double f_working =
      known ? f * raw_mpp / params_.working_metres_per_pixel
            : f * std::min(params_.working_size.width, params_.working_size.height) /
                  std::min(raw.cols, raw.rows);

  // Cache key: attitude and scale on their steps; the maps are built for the stepped values.
  auto step = [](double v, double s) { return std::lround(v / s); };
  const long roll_step = step(a.roll_rad, params_.attitude_step_rad);
  const long pitch_step = step(a.pitch_rad, params_.attitude_step_rad);
  const long scale_step = step(std::log(f_working), params_.scale_step);
  f_working = std::exp(scale_step * params_.scale_step);
  const Attitude stepped{roll_step * params_.attitude_step_rad, pitch_step * params_.attitude_step_rad};
  // n × n block average first when the working view is 2× or more coarser (anti-aliasing).
  const int block = std::max(1, static_cast<int>(std::floor(f / f_working)));
  if (!(maps_.valid && maps_.roll_step == roll_step && maps_.pitch_step == pitch_step &&
        maps_.scale_step == scale_step && maps_.raw_size == raw.size() &&
        (maps_.status == RectifyStatus::kTooTilted) == too_tilted)) {
    maps_ = Maps{};
    maps_.roll_step = roll_step;
    maps_.pitch_step = pitch_step;
    maps_.scale_step = scale_step;
    maps_.raw_size = raw.size();
    maps_.block = block;
    CameraModel blocked = camera;
    if (block > 1) {
      // INTER_AREA over n × n blocks: block pixel j averages raw pixels n·j … n·j + n − 1, whose
      // centre is n·j + (n − 1)/2 in OpenCV's coordinates.
      blocked.image_size = cv::Size(raw.cols / block, raw.rows / block);
      blocked.camera_matrix(0, 0) /= block;
      blocked.camera_matrix(1, 1) /= block;
      blocked.camera_matrix(0, 2) = (camera.cx() - (block - 1) / 2.0) / block;
      blocked.camera_matrix(1, 2) = (camera.cy() - (block - 1) / 2.0) / block;
    }
    const cv::Matx33d C = params_.body_from_camera;
    const cv::Matx33d R = C.t() * level_from_body(stepped) * C;
    build(blocked, R, f_working, too_tilted, &maps_);
    maps_.valid = true;
  }
  if (maps_.status != RectifyStatus::kOk) out.status = maps_.status;
  if (maps_.map1.empty()) return out;
  const cv::Mat* source = &raw;
  if (maps_.block > 1) {
    const int n = maps_.block;
    cv::resize(raw(cv::Rect(0, 0, raw.cols / n * n, raw.rows / n * n)), block_buffer_,
               cv::Size(raw.cols / n, raw.rows / n), 0, 0, cv::INTER_AREA);
    source = &block_buffer_;
  }
  // Replicated: bilinear taps of the footprint's edge pixels; constant: an odometry view's
  // masked pixels (sent outside the frame) black.
  const bool odometry_view = maps_.status != RectifyStatus::kOk;
  cv::remap(*source, out.image, maps_.map1, maps_.map2, cv::INTER_LINEAR,
            odometry_view ? cv::BORDER_CONSTANT : cv::BORDER_REPLICATE);
  out.valid_mask = maps_.valid_mask.clone();  // the cached one must not change under the caller
  out.coverage = maps_.coverage;
  if (!odometry_view) out.status = known ? RectifyStatus::kOk : RectifyStatus::kScaleUnknown;
  if (known) {
    // The map's own resolution (f_working on its step), not the requested one.
    out.metres_per_pixel = raw_mpp * f / f_working;
    out.upsampling = f_working / f;
  }
  return out;
}

}  // namespace aerloc
