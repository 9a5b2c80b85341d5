// Copyright aerloc authors.
#include "aerloc/camera_model.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <functional>
#include <opencv2/calib3d.hpp>
#include <string>

namespace {

std::string tmp(const std::string& name) { return std::string(AERLOC_TEST_TMP_DIR) + "/camera_model_" + name; }

// A calibration file as OpenCV's calibration sample (samples/cpp/calibration.cpp) writes it,
// written here with cv::FileStorage directly (not through CameraModel::save), with the sample's
// extra keys; `edit` may change or drop keys.
std::string write_calibration(const std::string& name,
                              const std::function<void(cv::FileStorage&)>& body) {
  const std::string path = tmp(name);
  cv::FileStorage fs(path, cv::FileStorage::WRITE);
  fs << "calibration_time" << "Thu 01 Jan 2026 12:00:00 UTC";
  fs << "nr_of_frames" << 25;
  body(fs);
  fs << "avg_reprojection_error" << 0.31;
  fs.release();
  return path;
}

const cv::Mat kK = (cv::Mat_<double>(3, 3) << 1010.5, 0, 652.25, 0, 1008.0, 355.5, 0, 0, 1);
const cv::Mat kD = (cv::Mat_<double>(5, 1) << -0.21, 0.07, 0.0012, -0.0008, -0.011);

void good_body(cv::FileStorage& fs) {
  fs << "image_width" << 1280 << "image_height" << 720;
  fs << "flags" << 0;
  fs << "camera_matrix" << kK << "distortion_coefficients" << kD;
}

std::string load_error(const std::string& path) {
  try {
    aerloc::CameraModel::load(path);
  } catch (const std::runtime_error& e) {
    return e.what();
  }
  return "";
}

}  // namespace

TEST(CameraModel, LoadsOpenCvCalibrationFile) {
  const std::string path = write_calibration("good.yaml", good_body);
  const aerloc::CameraModel m = aerloc::CameraModel::load(path);
  EXPECT_EQ(m.image_size, cv::Size(1280, 720));
  EXPECT_DOUBLE_EQ(m.fx(), 1010.5);
  EXPECT_DOUBLE_EQ(m.fy(), 1008.0);
  EXPECT_DOUBLE_EQ(m.cx(), 652.25);
  EXPECT_DOUBLE_EQ(m.cy(), 355.5);
  ASSERT_EQ(m.distortion.total(), 5u);
  EXPECT_EQ(m.distortion.rows, 1);  // a column in the file, a row in the model
  for (int k = 0; k < 5; ++k) EXPECT_DOUBLE_EQ(m.distortion.at<double>(k), kD.at<double>(k));
}

TEST(CameraModel, SaveWritesWhatLoadReads) {
  aerloc::CameraModel m;
  m.camera_matrix = cv::Matx33d(500, 0, 320, 0, 501, 240, 0, 0, 1);
  m.distortion = (cv::Mat_<double>(1, 8) << -0.1, 0.02, 0.001, 0.002, 0.0, 0.01, 0.0, 0.0);
  m.image_size = cv::Size(640, 480);
  const std::string path = tmp("saved.yaml");
  m.save(path);
  const aerloc::CameraModel back = aerloc::CameraModel::load(path);
  EXPECT_EQ(back.image_size, m.image_size);
  EXPECT_EQ(cv::norm(cv::Mat(back.camera_matrix), cv::Mat(m.camera_matrix)), 0.0);
  EXPECT_EQ(cv::norm(back.distortion, m.distortion), 0.0);
}

TEST(CameraModel, RefusesBadFilesWithOneLineNamingFileAndProblem) {
  struct Case {
    const char* name;
    std::function<void(cv::FileStorage&)> body;
    const char* problem;
  };
  const cv::Mat nan_K = (cv::Mat_<double>(3, 3) << NAN, 0, 640, 0, 1000, 360, 0, 0, 1);
  const cv::Mat neg_K = (cv::Mat_<double>(3, 3) << -1000, 0, 640, 0, 1000, 360, 0, 0, 1);
  const cv::Mat off_K = (cv::Mat_<double>(3, 3) << 1000, 0, 1400, 0, 1000, 360, 0, 0, 1);
  const cv::Mat skew_K = (cv::Mat_<double>(3, 3) << 1000, 3, 640, 0, 1000, 360, 0, 0, 1);
  const cv::Mat mm_K = (cv::Mat_<double>(3, 3) << 4.2, 0, 640, 0, 1000, 360, 0, 0, 1);  // mm, not px
  const cv::Mat K23 = (cv::Mat_<double>(2, 3) << 1000, 0, 640, 0, 1000, 360);
  const cv::Mat D3 = (cv::Mat_<double>(1, 3) << 0.1, 0.0, 0.0);
  const cv::Mat D_inf = (cv::Mat_<double>(1, 4) << 0.1, INFINITY, 0.0, 0.0);
  const Case cases[] = {
      {"no_matrix", [](cv::FileStorage& fs) { fs << "image_width" << 1280 << "image_height" << 720 << "distortion_coefficients" << kD; }, "missing 'camera_matrix'"},
      {"no_dist", [](cv::FileStorage& fs) { fs << "image_width" << 1280 << "image_height" << 720 << "camera_matrix" << kK; }, "missing 'distortion_coefficients'"},
      {"no_width", [](cv::FileStorage& fs) { fs << "image_height" << 720 << "camera_matrix" << kK << "distortion_coefficients" << kD; }, "missing 'image_width'"},
      {"zero_height", [](cv::FileStorage& fs) { fs << "image_width" << 1280 << "image_height" << 0 << "camera_matrix" << kK << "distortion_coefficients" << kD; }, "'image_height' = 0"},
      {"nan", [&](cv::FileStorage& fs) { fs << "image_width" << 1280 << "image_height" << 720 << "camera_matrix" << nan_K << "distortion_coefficients" << kD; }, "non-finite"},
      {"negative_f", [&](cv::FileStorage& fs) { fs << "image_width" << 1280 << "image_height" << 720 << "camera_matrix" << neg_K << "distortion_coefficients" << kD; }, "must be positive"},
      {"pp_outside", [&](cv::FileStorage& fs) { fs << "image_width" << 1280 << "image_height" << 720 << "camera_matrix" << off_K << "distortion_coefficients" << kD; }, "outside the 1280x720 image"},
      {"skew", [&](cv::FileStorage& fs) { fs << "image_width" << 1280 << "image_height" << 720 << "camera_matrix" << skew_K << "distortion_coefficients" << kD; }, "is not [[fx, 0, cx]"},
      {"mm_focal", [&](cv::FileStorage& fs) { fs << "image_width" << 1280 << "image_height" << 720 << "camera_matrix" << mm_K << "distortion_coefficients" << kD; }, "differ more than 8x"},
      {"2x3", [&](cv::FileStorage& fs) { fs << "image_width" << 1280 << "image_height" << 720 << "camera_matrix" << K23 << "distortion_coefficients" << kD; }, "is 2x3, not 3x3"},
      {"three_coefficients", [&](cv::FileStorage& fs) { fs << "image_width" << 1280 << "image_height" << 720 << "camera_matrix" << kK << "distortion_coefficients" << D3; }, "has 3 values"},
      {"inf_coefficient", [&](cv::FileStorage& fs) { fs << "image_width" << 1280 << "image_height" << 720 << "camera_matrix" << kK << "distortion_coefficients" << D_inf; }, "non-finite"},
  };
  for (const Case& c : cases) {
    const std::string path = write_calibration(std::string(c.name) + ".yaml", c.body);
    const std::string e = load_error(path);
    EXPECT_EQ(e.rfind(path + ": ", 0), 0u) << c.name << ": " << e;
    EXPECT_NE(e.find(c.problem), std::string::npos) << c.name << ": " << e;
    EXPECT_EQ(e.find('\n'), std::string::npos) << c.name;
  }
  // Not there, and not a FileStorage file at all.
  EXPECT_NE(load_error(tmp("absent.yaml")).find("cannot read"), std::string::npos);
  const std::string junk = tmp("junk.yaml");
  std::ofstream(junk) << "camera_matrix: [1, 2, 3\n";
  const std::string e = load_error(junk);
  EXPECT_EQ(e.rfind(junk + ": ", 0), 0u) << e;
  EXPECT_EQ(e.find('\n'), std::string::npos) << e;
}

TEST(CameraModel, ScaledFrameProjectsWhereTheCalibratedOneDoes) {
  aerloc::CameraModel m;
  m.camera_matrix = cv::Matx33d(1000, 0, 645.3, 0, 1002, 361.7, 0, 0, 1);
  m.distortion = (cv::Mat_<double>(1, 5) << -0.2, 0.05, 0.001, -0.002, 0.0);
  m.image_size = cv::Size(1280, 720);
  const aerloc::CameraModel half = m.for_frame_size(cv::Size(640, 360));
  // A driver that bins 2 × 2 puts full-frame pixel x (centre convention x + 0.5) at (x + 0.5)/2.
  const std::vector<cv::Point3d> points{{0.3, -0.2, 1.0}, {-0.5, 0.25, 1.0}, {0.0, 0.0, 1.0}};
  std::vector<cv::Point2d> full, binned;
  cv::projectPoints(points, cv::Vec3d(), cv::Vec3d(), m.camera_matrix, m.distortion, full);
  cv::projectPoints(points, cv::Vec3d(), cv::Vec3d(), half.camera_matrix, half.distortion, binned);
  for (size_t k = 0; k < points.size(); ++k) {
    EXPECT_NEAR(binned[k].x, (full[k].x + 0.5) / 2 - 0.5, 1e-9);
    EXPECT_NEAR(binned[k].y, (full[k].y + 0.5) / 2 - 0.5, 1e-9);
  }
  EXPECT_EQ(half.image_size, cv::Size(640, 360));
  EXPECT_THROW(m.for_frame_size(cv::Size(640, 480)), std::runtime_error);  // a crop, not a scale
}
