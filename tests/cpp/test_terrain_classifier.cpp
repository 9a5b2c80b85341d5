// Copyright aerloc authors.
#include "aerloc/terrain_classifier.hpp"

#include <gtest/gtest.h>

#include <fstream>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

#include "test_util.hpp"

namespace {

// tests/cpp/data/make_tiny_terrain_models.py: 32 px at 2 m/px, 8×8 cells; red is building (0),
// green vegetation (1), blue water (2), dark "other" (3).
aerloc::TerrainClassifier tiny() {
  aerloc::TerrainClassifierParams p;
  p.model_path = AERLOC_TINY_TERRAIN;
  return aerloc::TerrainClassifier(p);
}

const cv::Scalar kRed(0, 0, 255), kGreen(0, 255, 0), kBlue(255, 0, 0);

int argmax(const aerloc::ClassProbabilities& p, int row, int col) {
  int best = 0;
  for (int c = 1; c < p.classes; ++c)
    if (p.at(c, row, col) > p.at(best, row, col)) best = c;
  return best;
}

}  // namespace

TEST(TerrainClassifier, CellsFollowTheImageLayout) {
  aerloc::TerrainClassifier classifier = tiny();
  EXPECT_EQ(classifier.info().classes, (std::vector<std::string>{"building", "vegetation", "water", "other"}));
  // A 64 m frame at 1 m/px: each 8-px square of the 64-px frame is one cell. Red top-left
  // quadrant, green top-right, blue bottom-left, black bottom-right.
  cv::Mat frame(64, 64, CV_8UC3, cv::Scalar(0, 0, 0));
  frame(cv::Rect(0, 0, 32, 32)).setTo(kRed);
  frame(cv::Rect(32, 0, 32, 32)).setTo(kGreen);
  frame(cv::Rect(0, 32, 32, 32)).setTo(kBlue);
  const aerloc::ClassProbabilities p = classifier.classify(frame, 1.0);
  ASSERT_EQ(p.classes, 4);
  ASSERT_EQ(p.rows, 8);
  ASSERT_EQ(p.cols, 8);
  ASSERT_EQ(p.data.size(), 4u * 8 * 8);
  EXPECT_EQ(p.names, classifier.info().classes);
  EXPECT_DOUBLE_EQ(p.cell_m, 8.0);
  EXPECT_DOUBLE_EQ(p.footprint_m(), 64.0);
  for (int r = 0; r < 8; ++r)
    for (int c = 0; c < 8; ++c) {
      const int expected = r < 4 ? (c < 4 ? 0 : 1) : (c < 4 ? 2 : 3);
      EXPECT_EQ(argmax(p, r, c), expected) << r << "," << c;
      float sum = 0;
      for (int k = 0; k < 4; ++k) sum += p.at(k, r, c);
      EXPECT_NEAR(sum, 1.0f, 1e-5f);  // softmax
      EXPECT_GT(p.at(expected, r, c), 0.7f);  // "other": e²/(e² + 3) = 0.71 on black
    }
}

TEST(TerrainClassifier, CropsTheFootprintAtTheFrameScale) {
  aerloc::TerrainClassifier classifier = tiny();
  // 160 px at 0.5 m/px = 80 m; the model's 64 m footprint is the centre 128 px, all red; the
  // 16-px border, blue, is cut off.
  cv::Mat frame(160, 160, CV_8UC3, kBlue);
  frame(cv::Rect(16, 16, 128, 128)).setTo(kRed);
  const aerloc::ClassProbabilities p = classifier.classify(frame, 0.5);
  EXPECT_DOUBLE_EQ(p.cell_m, 8.0);
  for (int r = 0; r < 8; ++r)
    for (int c = 0; c < 8; ++c) EXPECT_EQ(argmax(p, r, c), 0);
  // Unknown scale: the whole frame is taken as the footprint, so the blue border shows.
  const aerloc::ClassProbabilities q = classifier.classify(frame, -1.0);
  EXPECT_DOUBLE_EQ(q.cell_m, 8.0);
  EXPECT_EQ(argmax(q, 0, 0), 2);
  EXPECT_EQ(argmax(q, 4, 4), 0);
  // A frame smaller than the footprint (40 px at 1 m/px): the cells shrink with it.
  EXPECT_DOUBLE_EQ(classifier.classify(frame(cv::Rect(0, 0, 40, 40)), 1.0).cell_m, 5.0);
}

TEST(TerrainClassifier, GrayAndBgraFramesAreAccepted) {
  aerloc::TerrainClassifier classifier = tiny();
  cv::Mat bgr(32, 32, CV_8UC3, kGreen), bgra;
  cv::cvtColor(bgr, bgra, cv::COLOR_BGR2BGRA);
  EXPECT_EQ(argmax(classifier.classify(bgra, 2.0), 3, 3), 1);
  const cv::Mat gray(32, 32, CV_8UC1, cv::Scalar(90));
  EXPECT_EQ(argmax(classifier.classify(gray, 2.0), 3, 3), 3);
  EXPECT_THROW(classifier.classify(cv::Mat(), 2.0), std::invalid_argument);
}

TEST(TerrainClassifier, RefusesADetectorOrAMissingFile) {
  aerloc::TerrainClassifierParams p;
  p.model_path = AERLOC_TINY_DETECTOR;
  try {
    aerloc::TerrainClassifier c(p);
    ADD_FAILURE() << "a detector loaded as a terrain classifier";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("aerloc.kind = 'detector'"), std::string::npos) << e.what();
  }
  p.model_path = aerloc_test::tmp_path("no_such_terrain.onnx");
  try {
    aerloc::TerrainClassifier c(p);
    ADD_FAILURE() << "a missing model loaded";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(p.model_path), std::string::npos) << e.what();
  }
}

TEST(TerrainClassifier, TheShippedModelClassifiesAnAerialPhoto) {
  if (!std::ifstream(AERLOC_TERRAIN_MODEL).good()) FAIL() << AERLOC_TERRAIN_MODEL << " not found";
  const cv::Mat aerial = aerloc_test::load_aerial("1.jpg");
  if (aerial.empty()) FAIL() << "dataset not found";
  aerloc::TerrainClassifierParams p;
  p.model_path = AERLOC_TERRAIN_MODEL;
  aerloc::TerrainClassifier classifier(p);
  const aerloc::ClassProbabilities out = classifier.classify(aerial, 0.9);
  EXPECT_EQ(out.names, classifier.info().classes);
  EXPECT_EQ(out.rows, classifier.info().cells());
  EXPECT_NEAR(out.footprint_m(), std::min(classifier.info().footprint_m, 600 * 0.9), 0.9);
  for (int r = 0; r < out.rows; ++r)
    for (int c = 0; c < out.cols; ++c) {
      float sum = 0;
      for (int k = 0; k < out.classes; ++k) sum += out.at(k, r, c);
      ASSERT_NEAR(sum, 1.0f, 1e-4f);  // softmax over the classes
    }
}
