// Copyright aerloc authors.
//
// The rectifier against frames rendered here by forward projection (cv::projectPoints of ground
// discs through a pinhole + distortion camera at a known attitude), not through the rectifier's
// own maps: each disc must land, in the working frame, where a nadir camera at the working
// resolution sees its centre.
#include "aerloc/nadir_rectifier.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>
#include <vector>

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180.0;
constexpr double kAltitude = 100.0;  // m above the ground

// 640 × 480, 500 px focal length (65° across): 0.2 m/px at nadir from 100 m; noticeable barrel
// distortion (k1 = −0.12: 9 px at the corners) and decentring.
aerloc::CameraModel test_camera() {
  aerloc::CameraModel m;
  m.camera_matrix = cv::Matx33d(500, 0, 322.4, 0, 498, 237.1, 0, 0, 1);
  m.distortion = (cv::Mat_<double>(1, 5) << -0.12, 0.03, 0.0008, -0.0005, 0.0);
  m.image_size = cv::Size(640, 480);
  return m;
}

// World-to-camera rotation of the test's camera, built independently of the rectifier: level
// frame (forward, right, down); the body is the level frame turned by pitch about its y axis,
// then by roll about the body x axis (aerospace Z-Y-X), here through Rodrigues vectors; the
// camera looks down the body z axis with image right = body right and image down = body aft.
cv::Matx33d camera_from_level(double roll, double pitch) {
  cv::Matx33d Rp, Rr;
  cv::Rodrigues(cv::Vec3d(0, pitch, 0), Rp);
  cv::Rodrigues(cv::Vec3d(roll, 0, 0), Rr);
  const cv::Matx33d level_from_body = Rp * Rr;
  const cv::Matx33d camera_from_body(0, 1, 0,   // camera x = body right
                                     -1, 0, 0,  // camera y = body aft
                                     0, 0, 1);  // camera z = body down
  return camera_from_body * level_from_body.t();
}

struct Disc {
  double forward, right;  // ground position, metres from the point below the camera
};

// The raw frame: white ground, a black disc of radius 0.8 m every 6 m, each drawn as the
// polygon of 24 points of its rim projected through the camera (anti-aliased).
cv::Mat render(const aerloc::CameraModel& camera, double roll, double pitch, double altitude,
               std::vector<Disc>* discs) {
  cv::Mat image(camera.image_size, CV_8UC3, cv::Scalar(255, 255, 255));
  cv::Vec3d rvec;
  cv::Rodrigues(camera_from_level(roll, pitch), rvec);
  const cv::Vec3d tvec(0, 0, 0);  // the camera at the level frame's origin
  for (double f = -72; f <= 72; f += 6) {
    for (double r = -90; r <= 90; r += 6) {
      std::vector<cv::Point3d> rim;
      for (int k = 0; k < 24; ++k)
        rim.emplace_back(f + 0.8 * std::cos(k * kPi / 12), r + 0.8 * std::sin(k * kPi / 12), altitude);
      // Only discs well in front of the camera and inside its calibrated field of view.
      bool visible = true;
      for (const cv::Point3d& p : rim) {
        const cv::Vec3d c = camera_from_level(roll, pitch) * cv::Vec3d(p.x, p.y, p.z);
        if (c[2] <= 0 || std::abs(c[0] / c[2]) > 0.75 || std::abs(c[1] / c[2]) > 0.55) visible = false;
      }
      if (!visible) continue;
      std::vector<cv::Point2d> px;
      cv::projectPoints(rim, rvec, tvec, camera.camera_matrix, camera.distortion, px);
      std::vector<cv::Point> poly;
      for (const cv::Point2d& q : px) poly.emplace_back(cvRound(q.x * 16), cvRound(q.y * 16));
      cv::fillPoly(image, std::vector<std::vector<cv::Point>>{poly}, cv::Scalar(0, 0, 0), cv::LINE_AA, 4);
      discs->push_back({f, r});
    }
  }
  return image;
}

// Where a nadir camera of the working resolution sees the ground point (OpenCV pixel
// coordinates: image centre at size/2 − 0.5; image up = forward, right = right).
cv::Point2d nadir_pixel(const Disc& d, const cv::Size& working, double mpp) {
  return {working.width / 2.0 - 0.5 + d.right / mpp, working.height / 2.0 - 0.5 - d.forward / mpp};
}

// Darkness-weighted centroid of each disc in the working frame, within a window around where
// it should be; distance to that point. Discs whose window leaves the frame are skipped.
std::vector<double> disc_errors(const cv::Mat& working, const std::vector<Disc>& discs, double mpp) {
  cv::Mat grey;
  cv::cvtColor(working, grey, cv::COLOR_BGR2GRAY);
  const int half = static_cast<int>(std::ceil(0.8 / mpp)) + 3;
  std::vector<double> errors;
  for (const Disc& d : discs) {
    const cv::Point2d e = nadir_pixel(d, working.size(), mpp);
    const int u0 = cvRound(e.x) - half, v0 = cvRound(e.y) - half;
    if (u0 < 0 || v0 < 0 || u0 + 2 * half >= grey.cols || v0 + 2 * half >= grey.rows) continue;
    double sw = 0, su = 0, sv = 0;
    for (int v = v0; v <= v0 + 2 * half; ++v)
      for (int u = u0; u <= u0 + 2 * half; ++u) {
        const double w = 255.0 - grey.at<uchar>(v, u);
        sw += w;
        su += w * u;
        sv += w * v;
      }
    if (sw < 1) {
      errors.push_back(1e9);  // no disc where there should be one
      continue;
    }
    errors.push_back(std::hypot(su / sw - e.x, sv / sw - e.y));
  }
  return errors;
}

double max_of(const std::vector<double>& v) { return *std::max_element(v.begin(), v.end()); }
double median_of(std::vector<double> v) {
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

aerloc::NadirRectifierParams working(double mpp, cv::Size size) {
  aerloc::NadirRectifierParams p;
  p.working_metres_per_pixel = mpp;
  p.working_size = size;
  return p;
}

}  // namespace

TEST(NadirRectifier, TheTestRendererFollowsTheAttitudeConvention) {
  // Independent of any matrix: nose up by θ, the optical axis meets the ground h·tan θ ahead;
  // right wing down by φ, h·tan φ to the left.
  const aerloc::CameraModel camera = test_camera();
  const double theta = 10 * kDeg, phi = 8 * kDeg;
  for (const auto& [roll, pitch, forward, right] :
       {std::tuple{0.0, theta, kAltitude * std::tan(theta), 0.0},
        std::tuple{phi, 0.0, 0.0, -kAltitude * std::tan(phi)}}) {
    cv::Vec3d rvec;
    cv::Rodrigues(camera_from_level(roll, pitch), rvec);
    std::vector<cv::Point2d> px;
    cv::projectPoints(std::vector<cv::Point3d>{{forward, right, kAltitude}}, rvec, cv::Vec3d(),
                      camera.camera_matrix, camera.distortion, px);
    EXPECT_NEAR(px[0].x, camera.cx(), 1e-6);
    EXPECT_NEAR(px[0].y, camera.cy(), 1e-6);
  }
}

TEST(NadirRectifier, NadirFrameIsUndistortedAndResampled) {
  const aerloc::CameraModel camera = test_camera();
  std::vector<Disc> discs;
  const cv::Mat raw = render(camera, 0, 0, kAltitude, &discs);
  // 0.5 m/px: 2.5× coarser than the raw 0.2 m/px, so the 2 × 2 block average is used; 0.25 m/px
  // (1.25×) remaps the raw frame directly.
  for (const double mpp : {0.5, 0.25}) {
    const cv::Size size = mpp == 0.5 ? cv::Size(200, 150) : cv::Size(400, 300);
    aerloc::NadirRectifier rectifier(camera, working(mpp, size));
    aerloc::GroundScale scale;
    scale.altitude_m = kAltitude;
    const aerloc::RectifiedFrame w = rectifier.rectify(raw, std::nullopt, scale);
    ASSERT_EQ(w.status, aerloc::RectifyStatus::kOk) << aerloc::to_string(w.status);
    ASSERT_EQ(w.image.size(), size);
    EXPECT_EQ(w.image.type(), raw.type());
    EXPECT_NEAR(w.metres_per_pixel, mpp, 1e-3 * mpp);
    EXPECT_NEAR(w.upsampling, kAltitude / std::sqrt(500.0 * 498.0) / mpp, 1e-3);
    const std::vector<double> e = disc_errors(w.image, discs, w.metres_per_pixel);
    ASSERT_GE(e.size(), 150u);
    EXPECT_LT(max_of(e), 0.3) << mpp;
    EXPECT_LT(median_of(e), 0.1) << mpp;
  }
}

TEST(NadirRectifier, TiltedFramesAreRectifiedBackToNadir) {
  const aerloc::CameraModel camera = test_camera();
  aerloc::NadirRectifier rectifier(camera, working(0.5, {160, 120}));
  aerloc::GroundScale scale;
  scale.altitude_m = kAltitude;
  const double cases[][2] = {{8, 0}, {0, -8}, {-6, 7}, {7, 7}, {-3, -9}};
  for (const auto& c : cases) {
    std::vector<Disc> discs;
    const cv::Mat raw = render(camera, c[0] * kDeg, c[1] * kDeg, kAltitude, &discs);
    const aerloc::RectifiedFrame w =
        rectifier.rectify(raw, aerloc::Attitude{c[0] * kDeg, c[1] * kDeg}, scale);
    ASSERT_EQ(w.status, aerloc::RectifyStatus::kOk) << c[0] << ", " << c[1];
    EXPECT_NEAR(w.tilt_rad, std::acos(std::cos(c[0] * kDeg) * std::cos(c[1] * kDeg)), 1e-9);
    const std::vector<double> e = disc_errors(w.image, discs, w.metres_per_pixel);
    ASSERT_GE(e.size(), 100u);
    EXPECT_LT(max_of(e), 0.35) << c[0] << ", " << c[1];
    EXPECT_LT(median_of(e), 0.12) << c[0] << ", " << c[1];
    // Without the attitude the discs are metres from where they should be (the windowed
    // centroid then lands pixels off): the rectification is what puts them back.
    const aerloc::RectifiedFrame level = rectifier.rectify(raw, std::nullopt, scale);
    ASSERT_EQ(level.status, aerloc::RectifyStatus::kOk);
    EXPECT_GT(median_of(disc_errors(level.image, discs, level.metres_per_pixel)), 1.5);
  }
}

TEST(NadirRectifier, TooTiltedAndOutsideTheFrameAreReported) {
  const aerloc::CameraModel camera = test_camera();
  aerloc::GroundScale scale;
  scale.altitude_m = kAltitude;
  std::vector<Disc> discs;
  const cv::Mat raw = render(camera, 0, 0, kAltitude, &discs);
  aerloc::NadirRectifierParams p = working(0.5, {200, 150});  // 100 × 75 m of the raw 128 × 96 m
  p.max_tilt_rad = 25 * kDeg;
  p.odometry_max_tilt_rad = 0;  // no odometry views (the next test)
  aerloc::NadirRectifier rectifier(camera, p);
  EXPECT_EQ(rectifier.rectify(raw, aerloc::Attitude{0, 0}, scale).status, aerloc::RectifyStatus::kOk);
  // 26° of roll: over the limit, whatever the footprint.
  aerloc::RectifiedFrame w = rectifier.rectify(raw, aerloc::Attitude{26 * kDeg, 0}, scale);
  EXPECT_EQ(w.status, aerloc::RectifyStatus::kTooTilted);
  EXPECT_TRUE(w.image.empty());
  EXPECT_FALSE(w.usable());
  EXPECT_NEAR(w.tilt_rad, 26 * kDeg, 1e-9);
  // 12° of pitch moves the footprint 21 m forward: its front edge (37.5 + 21 m) is beyond the
  // raw frame's 48 m; reported, not stretched.
  w = rectifier.rectify(raw, aerloc::Attitude{0, 12 * kDeg}, scale);
  EXPECT_EQ(w.status, aerloc::RectifyStatus::kOutsideFrame);
  EXPECT_TRUE(w.image.empty());
  // Flying lower shrinks the raw footprint below the working one.
  scale.altitude_m = 70;
  EXPECT_EQ(rectifier.rectify(raw, std::nullopt, scale).status, aerloc::RectifyStatus::kOutsideFrame);
}

// Where a working pixel's ground point appears in the raw frame, by forward projection through
// the test's own camera (not the rectifier's maps): false when it falls outside the frame, true
// when inside; *near_edge when within `band` px of the frame's border (either answer is right).
bool seen_in_raw(const aerloc::CameraModel& camera, double roll, double pitch, const cv::Point& working_px,
                 const cv::Size& working_size, double mpp, double band, bool* near_edge) {
  const double forward = (working_size.height / 2.0 - 0.5 - working_px.y) * mpp;
  const double right = (working_px.x - (working_size.width / 2.0 - 0.5)) * mpp;
  const cv::Vec3d c = camera_from_level(roll, pitch) * cv::Vec3d(forward, right, kAltitude);
  // Behind the camera or beyond the rendered field of view: not seen.
  if (c[2] <= 0 || std::abs(c[0] / c[2]) > 0.75 || std::abs(c[1] / c[2]) > 0.55) {
    *near_edge = false;
    return false;
  }
  cv::Vec3d rvec;
  cv::Rodrigues(camera_from_level(roll, pitch), rvec);
  std::vector<cv::Point2d> q;
  cv::projectPoints(std::vector<cv::Point3d>{{forward, right, kAltitude}}, rvec, cv::Vec3d(), camera.camera_matrix,
                    camera.distortion, q);
  const double w = camera.image_size.width - 1, h = camera.image_size.height - 1;
  const double inside = std::min({q[0].x, q[0].y, w - q[0].x, h - q[0].y});  // < 0: outside
  *near_edge = std::abs(inside) <= band;
  return inside >= 0;
}

TEST(NadirRectifier, FramesRefusedForTheEmbeddingGetAMaskedViewForTheOdometry) {
  const aerloc::CameraModel camera = test_camera();
  aerloc::GroundScale scale;
  scale.altitude_m = kAltitude;
  aerloc::NadirRectifierParams p = working(0.5, {160, 120});
  p.max_tilt_rad = 25 * kDeg;
  p.odometry_max_tilt_rad = 45 * kDeg;
  aerloc::NadirRectifier rectifier(camera, p);
  // 28° of roll: too tilted for the embedding; 14° of pitch: the footprint's front leaves the
  // raw frame. Both within the odometry's limit.
  for (const auto& [roll, pitch, status] : {std::tuple{28 * kDeg, 0.0, aerloc::RectifyStatus::kTooTilted},
                                            std::tuple{0.0, 14 * kDeg, aerloc::RectifyStatus::kOutsideFrame}}) {
    std::vector<Disc> discs;
    const cv::Mat raw = render(camera, roll, pitch, kAltitude, &discs);
    const aerloc::RectifiedFrame w = rectifier.rectify(raw, aerloc::Attitude{roll, pitch}, scale);
    ASSERT_EQ(w.status, status) << aerloc::to_string(w.status);
    EXPECT_FALSE(w.usable());
    ASSERT_TRUE(w.odometry_only());
    ASSERT_EQ(w.image.size(), cv::Size(160, 120));
    ASSERT_EQ(w.valid_mask.size(), w.image.size());
    ASSERT_EQ(w.valid_mask.type(), CV_8UC1);
    EXPECT_NEAR(w.metres_per_pixel, 0.5, 1e-3);
    // Part of the footprint is seen, and the mask says which part: a working pixel is valid
    // exactly where its ground point projects into the raw frame (but within a pixel of its edge).
    const int valid = cv::countNonZero(w.valid_mask);
    EXPECT_NEAR(w.coverage, static_cast<double>(valid) / w.image.total(), 1e-12);
    EXPECT_GT(w.coverage, 0.5);
    EXPECT_LT(w.coverage, 0.97);
    int disagree = 0;
    for (int v = 0; v < w.image.rows; ++v)
      for (int u = 0; u < w.image.cols; ++u) {
        bool near_edge = false;
        const bool seen = seen_in_raw(camera, roll, pitch, {u, v}, w.image.size(), 0.5, 1.0, &near_edge);
        if (!near_edge && seen != (w.valid_mask.at<uchar>(v, u) != 0)) ++disagree;
      }
    EXPECT_EQ(disagree, 0);
    // Masked pixels are black; the seen part is the nadir view (the discs where they belong).
    cv::Mat grey;
    cv::cvtColor(w.image, grey, cv::COLOR_BGR2GRAY);
    double brightest = 0;
    cv::minMaxLoc(grey, nullptr, &brightest, nullptr, nullptr, w.valid_mask == 0);
    EXPECT_EQ(brightest, 0.0);
    cv::Mat seen_discs = w.image.clone();
    seen_discs.setTo(cv::Scalar::all(255), w.valid_mask == 0);  // white ground where nothing is seen
    std::vector<Disc> inside;
    for (const Disc& d : discs) {
      const cv::Point2d e = nadir_pixel(d, w.image.size(), 0.5);
      const cv::Rect window(cvRound(e.x) - 6, cvRound(e.y) - 6, 13, 13);
      if ((window & cv::Rect(0, 0, 160, 120)) == window && cv::countNonZero(w.valid_mask(window)) == 169)
        inside.push_back(d);
    }
    const std::vector<double> e = disc_errors(seen_discs, inside, 0.5);
    ASSERT_GE(e.size(), 60u);
    EXPECT_LT(max_of(e), 0.35);
  }
}

TEST(NadirRectifier, NoOdometryViewBeyondTheOdometrysLimits) {
  const aerloc::CameraModel camera = test_camera();
  aerloc::GroundScale scale;
  scale.altitude_m = kAltitude;
  std::vector<Disc> discs;
  const cv::Mat raw = render(camera, 0, 0, kAltitude, &discs);
  aerloc::NadirRectifierParams p = working(0.5, {160, 120});
  p.max_tilt_rad = 25 * kDeg;
  p.odometry_max_tilt_rad = 40 * kDeg;
  p.odometry_min_coverage = 0.2;  // at 39° of roll this camera still shows about a third
  aerloc::NadirRectifier rectifier(camera, p);
  EXPECT_TRUE(rectifier.rectify(raw, aerloc::Attitude{39 * kDeg, 0}, scale).odometry_only());
  // Beyond the odometry's tilt limit: reported with no image at all.
  aerloc::RectifiedFrame w = rectifier.rectify(raw, aerloc::Attitude{41 * kDeg, 0}, scale);
  EXPECT_EQ(w.status, aerloc::RectifyStatus::kTooTilted);
  EXPECT_TRUE(w.image.empty());
  EXPECT_TRUE(w.valid_mask.empty());
  EXPECT_FALSE(w.odometry_only());
  // Within it, but too little of the footprint seen (its coverage below the minimum).
  p.odometry_min_coverage = 0.99;
  aerloc::NadirRectifier demanding(camera, p);
  w = demanding.rectify(raw, aerloc::Attitude{30 * kDeg, 0}, scale);
  EXPECT_EQ(w.status, aerloc::RectifyStatus::kTooTilted);
  EXPECT_TRUE(w.image.empty());
  EXPECT_FALSE(w.odometry_only());
  // A limit at or past the horizon, or a coverage outside (0, 1], is refused.
  for (const auto& [tilt, coverage] : {std::pair{90 * kDeg, 0.3}, std::pair{-1 * kDeg, 0.3}, std::pair{40 * kDeg, 0.0},
                                       std::pair{40 * kDeg, 1.5}}) {
    aerloc::NadirRectifierParams bad = p;
    bad.odometry_max_tilt_rad = tilt;
    bad.odometry_min_coverage = coverage;
    EXPECT_THROW(aerloc::NadirRectifier(camera, bad), std::runtime_error) << tilt << " " << coverage;
  }
}

TEST(NadirRectifier, ScaleFromAltitudeStatedScaleOrUnknown) {
  const aerloc::CameraModel camera = test_camera();
  std::vector<Disc> discs;
  const cv::Mat raw = render(camera, 0, 0, kAltitude, &discs);
  aerloc::NadirRectifier rectifier(camera, working(0.5, {160, 120}));
  aerloc::GroundScale from_altitude;
  from_altitude.altitude_m = kAltitude;
  aerloc::GroundScale stated;
  stated.metres_per_pixel = kAltitude / std::sqrt(500.0 * 498.0);  // the nadir GSD
  const aerloc::RectifiedFrame a = rectifier.rectify(raw, std::nullopt, from_altitude);
  const aerloc::RectifiedFrame b = rectifier.rectify(raw, std::nullopt, stated);
  ASSERT_EQ(a.status, aerloc::RectifyStatus::kOk);
  ASSERT_EQ(b.status, aerloc::RectifyStatus::kOk);
  EXPECT_NEAR(a.metres_per_pixel, b.metres_per_pixel, 1e-12);
  EXPECT_EQ(cv::norm(a.image, b.image, cv::NORM_INF), 0.0);
  // A stated scale wins over an altitude: a wrong altitude beside it changes nothing.
  stated.altitude_m = 3 * kAltitude;
  const aerloc::RectifiedFrame c = rectifier.rectify(raw, std::nullopt, stated);
  EXPECT_EQ(cv::norm(a.image, c.image, cv::NORM_INF), 0.0);
  // The altitude alone at 3× puts the discs at a third of their spacing: the scale is used.
  aerloc::GroundScale high;
  high.altitude_m = 3 * kAltitude;
  const aerloc::RectifiedFrame d = rectifier.rectify(raw, std::nullopt, high);
  ASSERT_EQ(d.status, aerloc::RectifyStatus::kOk);
  EXPECT_GT(median_of(disc_errors(d.image, discs, 0.5)), 2.0);
  EXPECT_LT(median_of(disc_errors(d.image, discs, 0.5 / 3)), 0.3);  // as if 1/3 the resolution
  // Neither: rectified, scale reported unknown.
  const aerloc::RectifiedFrame u = rectifier.rectify(raw, std::nullopt, aerloc::GroundScale{});
  EXPECT_EQ(u.status, aerloc::RectifyStatus::kScaleUnknown);
  EXPECT_TRUE(u.usable());
  EXPECT_EQ(u.image.size(), cv::Size(160, 120));
  EXPECT_TRUE(std::isnan(u.metres_per_pixel));
}

TEST(NadirRectifier, ScaledFramesOfTheCalibratedCamera) {
  // The driver delivers the calibrated sensor binned 2 × 2 (320 × 240): same ground, same result.
  const aerloc::CameraModel camera = test_camera();
  const aerloc::CameraModel binned = camera.for_frame_size({320, 240});
  std::vector<Disc> discs;
  const cv::Mat raw = render(binned, 4 * kDeg, -5 * kDeg, kAltitude, &discs);
  aerloc::NadirRectifier rectifier(camera, working(0.5, {160, 120}));
  aerloc::GroundScale scale;
  scale.altitude_m = kAltitude;
  const aerloc::RectifiedFrame w = rectifier.rectify(raw, aerloc::Attitude{4 * kDeg, -5 * kDeg}, scale);
  ASSERT_EQ(w.status, aerloc::RectifyStatus::kOk);
  const std::vector<double> e = disc_errors(w.image, discs, w.metres_per_pixel);
  ASSERT_GE(e.size(), 100u);
  EXPECT_LT(max_of(e), 0.35);
}

TEST(NadirRectifier, BadFramesAndParamsAreRefused) {
  const aerloc::CameraModel camera = test_camera();
  aerloc::NadirRectifier rectifier(camera);
  aerloc::GroundScale scale;
  scale.altitude_m = kAltitude;
  EXPECT_EQ(rectifier.rectify(cv::Mat(), std::nullopt, scale).status, aerloc::RectifyStatus::kBadFrame);
  EXPECT_EQ(rectifier.rectify(cv::Mat(480, 640, CV_16UC1, cv::Scalar(0)), std::nullopt, scale).status,
            aerloc::RectifyStatus::kBadFrame);
  EXPECT_EQ(rectifier.rectify(cv::Mat(480, 480, CV_8UC3, cv::Scalar(0)), std::nullopt, scale).status,
            aerloc::RectifyStatus::kBadFrame);  // a crop: aspect ratio not the calibration's
  EXPECT_EQ(rectifier.rectify(cv::Mat(480, 640, CV_8UC1, cv::Scalar(0)), aerloc::Attitude{NAN, 0}, scale).status,
            aerloc::RectifyStatus::kBadFrame);
  aerloc::NadirRectifierParams bad;
  bad.working_metres_per_pixel = 0;
  EXPECT_THROW(aerloc::NadirRectifier(camera, bad), std::runtime_error);
  bad = {};
  bad.working_size = {0, 128};
  EXPECT_THROW(aerloc::NadirRectifier(camera, bad), std::runtime_error);
}

TEST(NadirRectifier, MapsAreReusedWithinTheAttitudeStep) {
  // Attitudes within one step give the same maps (the same image); one step further, others.
  const aerloc::CameraModel camera = test_camera();
  std::vector<Disc> discs;
  const cv::Mat raw = render(camera, 0.1, 0.05, kAltitude, &discs);
  aerloc::NadirRectifier rectifier(camera, working(0.5, {160, 120}));
  aerloc::GroundScale scale;
  scale.altitude_m = kAltitude;
  const double step = rectifier.params().attitude_step_rad;
  const cv::Mat a = rectifier.rectify(raw, aerloc::Attitude{0.1, 0.05}, scale).image.clone();
  const cv::Mat b = rectifier.rectify(raw, aerloc::Attitude{0.1 + 0.2 * step, 0.05}, scale).image.clone();
  const cv::Mat c = rectifier.rectify(raw, aerloc::Attitude{0.1 + 3 * step, 0.05}, scale).image.clone();
  EXPECT_EQ(cv::norm(a, b, cv::NORM_INF), 0.0);
  EXPECT_GT(cv::norm(a, c, cv::NORM_INF), 0.0);
}
