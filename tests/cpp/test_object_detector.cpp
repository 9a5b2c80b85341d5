// Copyright aerloc authors.
#include "aerloc/object_detector.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <fstream>
#include <opencv2/imgproc.hpp>
#include <stdexcept>
#include <vector>

#include "test_util.hpp"

namespace {

aerloc::ObjectDetector tiny(double threshold = -1.0) {
  aerloc::ObjectDetectorParams p;
  p.model_path = AERLOC_TINY_DETECTOR;
  p.threshold = threshold;
  return aerloc::ObjectDetector(p);
}

int peaks(const std::vector<float>& heat, int rows, int cols, float threshold = 0.5f) {
  return aerloc::ObjectDetector::count_peaks(heat.data(), rows, cols, threshold);
}

}  // namespace

TEST(ObjectDetectorPeaks, LocalMaximaAtOrAboveTheThreshold) {
  EXPECT_EQ(peaks({0, 0, 0, 0, .9f, 0, 0, 0, 0}, 3, 3), 1);
  EXPECT_EQ(peaks({0, 0, 0, 0, .4f, 0, 0, 0, 0}, 3, 3), 0);        // below
  EXPECT_EQ(peaks({0, 0, 0, 0, .5f, 0, 0, 0, 0}, 3, 3), 1);        // at the threshold
  EXPECT_EQ(peaks({.6f, .9f, 0, 0, 0, 0, 0, 0, 0}, 3, 3), 1);      // a slope: one peak
  EXPECT_EQ(peaks({.9f, 0, .9f, 0, 0, 0, .9f, 0, .9f}, 3, 3), 4);  // corners, not neighbours
  EXPECT_EQ(peaks({.8f, 0, 0, 0, .9f, 0, 0, 0, 0}, 3, 3), 1);      // diagonal neighbours suppress
  EXPECT_EQ(peaks({.7f, .7f, 0, 0, 0, 0}, 2, 3), 2);               // a plateau counts every cell
  EXPECT_EQ(peaks({.9f, 0, 0, 0, .9f}, 1, 5), 2);                  // one row
  EXPECT_EQ(peaks({std::nanf(""), .9f}, 1, 2), 1);                 // NaN is no object
  // Two blobs over a 10×10 map, each a ramp to its own maximum.
  std::vector<float> heat(100, 0.f);
  heat[2 * 10 + 2] = .95f, heat[2 * 10 + 3] = .8f, heat[3 * 10 + 2] = .7f;
  heat[7 * 10 + 8] = .6f, heat[8 * 10 + 8] = .55f;
  EXPECT_EQ(peaks(heat, 10, 10), 2);
}

TEST(ObjectDetector, CountsSeparateObjectsInTheFrame) {
  aerloc::ObjectDetector detector = tiny();
  EXPECT_DOUBLE_EQ(detector.threshold(), 0.5);
  EXPECT_EQ(detector.info().classes, std::vector<std::string>{"building"});
  // 192 px at 0.5 m/px: the model's 64 m footprint is the centre 128 px, one cell = 16 px.
  // Three red cell-sized squares inside it; a fourth on the border, which the crop cuts off.
  cv::Mat frame(192, 192, CV_8UC3, cv::Scalar(0, 0, 0));
  const cv::Scalar red(0, 0, 255);
  for (const cv::Point& cell : {cv::Point(1, 1), cv::Point(5, 2), cv::Point(3, 6)})
    frame(cv::Rect(32 + 16 * cell.x, 32 + 16 * cell.y, 16, 16)).setTo(red);
  frame(cv::Rect(0, 0, 16, 16)).setTo(red);
  const aerloc::ClassCounts counts = detector.detect(frame, 0.5);
  EXPECT_EQ(counts.source, aerloc::CountSource::kObjects);
  EXPECT_EQ(counts.names, std::vector<std::string>{"building"});
  ASSERT_EQ(counts.counts.size(), 1u);
  EXPECT_EQ(counts.counts[0], 3.0);
  EXPECT_DOUBLE_EQ(counts.footprint_m, 64.0);
  EXPECT_EQ(counts.cells_per_side, 0);
  // Unknown scale: the whole frame is the footprint (8-px cells of a 64-px frame), corners
  // included.
  cv::Mat small(64, 64, CV_8UC3, cv::Scalar(0, 0, 0));
  for (const cv::Point& cell : {cv::Point(0, 0), cv::Point(7, 7), cv::Point(2, 5), cv::Point(7, 0)})
    small(cv::Rect(8 * cell.x, 8 * cell.y, 8, 8)).setTo(red);
  const aerloc::ClassCounts all = detector.detect(small, -1.0);
  EXPECT_EQ(all.counts[0], 4.0);
  EXPECT_DOUBLE_EQ(all.footprint_m, 64.0);
  // An empty scene has none; a threshold above every value finds none either.
  EXPECT_EQ(detector.detect(cv::Mat(64, 64, CV_8UC3, cv::Scalar(0, 255, 0)), 1.0).counts[0], 0.0);
  EXPECT_EQ(tiny(0.99999).detect(frame, 0.5).counts[0], 0.0);
}

TEST(ObjectDetector, RefusesATerrainClassifier) {
  aerloc::ObjectDetectorParams p;
  p.model_path = AERLOC_TINY_TERRAIN;
  EXPECT_THROW(aerloc::ObjectDetector d(p), std::runtime_error);
}

// The shipped detector on real photos: it finds buildings where the city has them, none in a
// featureless frame of the same mean colour, and about as many in the photo turned by 180° (a
// count does not depend on heading, and the measurement model relies on that).
TEST(ObjectDetector, TheShippedModelCountsBuildingsInAerialPhotos) {
  if (!std::ifstream(AERLOC_DETECTOR_MODEL).good()) FAIL() << AERLOC_DETECTOR_MODEL << " not found";
  aerloc::ObjectDetectorParams p;
  p.model_path = AERLOC_DETECTOR_MODEL;
  aerloc::ObjectDetector detector(p);
  double total = 0;
  for (const char* name : {"1.jpg", "2.jpg", "3.jpg", "4.jpg"}) {
    const cv::Mat aerial = aerloc_test::load_aerial(name);
    if (aerial.empty()) FAIL() << "dataset not found under " << aerloc_test::dataset_dir();
    const aerloc::ClassCounts counts = detector.detect(aerial, 0.9);
    ASSERT_EQ(counts.counts.size(), detector.info().classes.size());
    EXPECT_NEAR(counts.footprint_m, std::min(detector.info().footprint_m, 600 * 0.9), 0.9);
    const double upright = counts.counts[0];
    cv::Mat turned;
    cv::rotate(aerial, turned, cv::ROTATE_180);
    const cv::Mat flat(aerial.size(), aerial.type(), cv::mean(aerial));
    EXPECT_GE(upright, 1.0) << name;
    EXPECT_NEAR(detector.detect(turned, 0.9).counts[0], upright, std::max(3.0, 0.25 * upright)) << name;
    EXPECT_EQ(detector.detect(flat, 0.9).counts[0], 0.0) << name;
    total += upright;
  }
  // These four val tiles are dense Manhattan blocks, tens of buildings per camera crop on the map.
  EXPECT_GE(total, 40.0);
}
