// Copyright aerloc authors.
#include <gtest/gtest.h>

#include <fstream>
#include <map>
#include <stdexcept>

#include "aerloc/embedder.hpp"
#include "test_util.hpp"

namespace {

bool exists(const std::string& path) { return std::ifstream(path).good(); }

// The tiny model (which has no metadata) with `props` as its metadata.
std::string tiny_model_with(const std::map<std::string, std::string>& props, const std::string& name) {
  return aerloc_test::model_with_metadata(AERLOC_TINY_MODEL, props, name);
}

aerloc::ImageEmbedderParams params_for(const std::string& model) {
  aerloc::ImageEmbedderParams p;
  p.model_path = model;
  p.input_px = 64;
  p.footprint_m = 115.2;
  return p;
}

// Runs on the tiny test model (always) and on models/image.onnx (once the Python side made it).
class Embedder : public ::testing::TestWithParam<std::string> {
 protected:
  void SetUp() override {
    if (!exists(GetParam())) FAIL() << GetParam() << " not found";
  }
};

}  // namespace

TEST_P(Embedder, DescriptorHasDimension16AndNorm32) {
  aerloc::ImageEmbedder e(params_for(GetParam()));
  cv::Mat img(200, 300, CV_8UC3);
  cv::randu(img, 0, 255);
  const Eigen::VectorXf d = e.embed(img, 0.9);
  ASSERT_EQ(d.size(), 16);
  EXPECT_NEAR(d.norm(), 32.0f, 1e-3f);
}

TEST_P(Embedder, DeterministicAndDiscriminative) {
  const cv::Mat a = aerloc_test::load_aerial("1.jpg");
  const cv::Mat b = aerloc_test::load_aerial("2.jpg");
  if (a.empty() || b.empty()) FAIL() << "dataset not found";
  aerloc::ImageEmbedder e(params_for(GetParam()));
  const Eigen::VectorXf d1 = e.embed(a, 0.9);
  const Eigen::VectorXf d1b = e.embed(a.clone(), 0.9);
  const Eigen::VectorXf d2 = e.embed(b, 0.9);
  EXPECT_EQ((d1 - d1b).norm(), 0.0f);
  EXPECT_GT((d1 - d2).norm(), 0.5f);
  // A different crop of the same tile differs too.
  const Eigen::VectorXf d3 = e.embed(a(cv::Rect(0, 0, 200, 200)), 0.9);
  EXPECT_GT((d1 - d3).norm(), 0.5f);
}

TEST_P(Embedder, GrayAndBgrAreAccepted) {
  aerloc::ImageEmbedder e(params_for(GetParam()));
  cv::Mat gray(128, 128, CV_8UC1);
  cv::randu(gray, 0, 255);
  cv::Mat bgr;
  cv::cvtColor(gray, bgr, cv::COLOR_GRAY2BGR);
  const Eigen::VectorXf a = e.embed(gray, 0.9), b = e.embed(bgr, 0.9);
  EXPECT_LT((a - b).norm(), 1e-4f);
}

INSTANTIATE_TEST_SUITE_P(Models, Embedder,
                         ::testing::Values(std::string(AERLOC_TINY_MODEL), std::string(AERLOC_IMAGE_MODEL)),
                         [](const ::testing::TestParamInfo<std::string>& info) {
                           return std::string(info.index == 0 ? "TinyTestModel" : "ImageModel");
                         });

TEST(EmbedderCrop, CentreSquareOfTheFootprint) {
  // The crop geometry needs no model: check it through the static helper.
  EXPECT_EQ(aerloc::ImageEmbedder::centre_crop(cv::Size(300, 200), 128), cv::Rect(86, 36, 128, 128));
  EXPECT_EQ(aerloc::ImageEmbedder::centre_crop(cv::Size(300, 200), 1000), cv::Rect(50, 0, 200, 200));
  EXPECT_EQ(aerloc::ImageEmbedder::centre_crop(cv::Size(64, 64), 0.2), cv::Rect(31, 31, 1, 1));
}

TEST(EmbedderCrop, UnknownScaleUsesLargestSquare) {
  if (!exists(AERLOC_TINY_MODEL)) FAIL();
  aerloc::ImageEmbedder e(params_for(AERLOC_TINY_MODEL));
  EXPECT_DOUBLE_EQ(e.crop_side_px(cv::Size(300, 200), 0.9), 128.0);
  EXPECT_DOUBLE_EQ(e.crop_side_px(cv::Size(300, 200), 0.0), 200.0);
  EXPECT_DOUBLE_EQ(e.crop_side_px(cv::Size(300, 200), std::nan("")), 200.0);
  EXPECT_DOUBLE_EQ(e.crop_side_px(cv::Size(300, 200), 0.1), 200.0);  // clamped
  // Cropping 128 px at 0.9 m/px equals embedding the 128-px centre crop with unknown scale.
  cv::Mat img(200, 300, CV_8UC3);
  cv::randu(img, 0, 255);
  const Eigen::VectorXf a = e.embed(img, 0.9);
  const Eigen::VectorXf b = e.embed(img(cv::Rect(86, 36, 128, 128)).clone(), -1.0);
  EXPECT_LT((a - b).norm(), 1e-4f);
}

TEST(EmbedderErrors, BadModelPathThrowsWithThePath) {
  const std::string path = aerloc_test::tmp_path("no_such_model.onnx");
  try {
    aerloc::ImageEmbedder e(params_for(path));
    FAIL() << "expected an exception";
  } catch (const std::runtime_error& ex) {
    EXPECT_NE(std::string(ex.what()).find(path), std::string::npos) << ex.what();
  }
}

TEST(EmbedderErrors, CorruptModelThrowsWithThePath) {
  const std::string path = aerloc_test::tmp_path("corrupt_model.onnx");
  std::ofstream(path) << "this is not an onnx file";
  try {
    aerloc::ImageEmbedder e(params_for(path));
    FAIL() << "expected an exception";
  } catch (const std::runtime_error& ex) {
    EXPECT_NE(std::string(ex.what()).find(path), std::string::npos) << ex.what();
  }
}

TEST(EmbedderErrors, WrongOutputDimensionThrows) {
  if (!exists(AERLOC_TINY_MODEL)) FAIL();
  aerloc::ImageEmbedderParams p = params_for(AERLOC_TINY_MODEL);
  p.descriptor_dim = 8;
  EXPECT_THROW(aerloc::ImageEmbedder e(p), std::runtime_error);
}

TEST(EmbedderInfo, WithoutMetadataTheParamsApply) {
  aerloc::ImageEmbedderParams p = params_for(AERLOC_TINY_MODEL);
  p.footprint_m = 96.0;
  const aerloc::EmbedderInfo info = aerloc::read_embedder_info(p);
  EXPECT_TRUE(info.metadata.empty());
  EXPECT_FALSE(info.declares("aerloc.embedding_dim"));
  EXPECT_EQ(info.input_px, 64);
  EXPECT_EQ(info.embedding_dim, 16);
  EXPECT_DOUBLE_EQ(info.footprint_m, 96.0);
  EXPECT_DOUBLE_EQ(info.metres_per_pixel, 1.5);
  EXPECT_DOUBLE_EQ(info.radius, 32.0);
  EXPECT_EQ(info.map_model_sha256, "");
}

TEST(EmbedderInfo, MetadataOverridesTheParams) {
  const std::string sha(64, 'e');
  const std::string model = tiny_model_with({{"aerloc.input_px", "64"}, {"aerloc.embedding_dim", "16"},
                                             {"aerloc.footprint_m", "57.6"}, {"aerloc.metres_per_pixel", "0.9"},
                                             {"aerloc.radius", "32"}, {"aerloc.map_model_sha256", sha}},
                                            "tiny_meta.onnx");
  aerloc::ImageEmbedderParams p = params_for(model);
  p.input_px = 128;  // what a caller guessed; the model knows better
  p.descriptor_dim = 8;
  aerloc::ImageEmbedder e(p);
  EXPECT_EQ(e.info().input_px, 64);
  EXPECT_EQ(e.info().embedding_dim, 16);
  EXPECT_DOUBLE_EQ(e.info().footprint_m, 57.6);
  EXPECT_DOUBLE_EQ(e.info().metres_per_pixel, 0.9);
  EXPECT_EQ(e.info().map_model_sha256, sha);
  EXPECT_TRUE(e.info().declares("aerloc.footprint_m"));
  // The crop follows the model's footprint: 57.6 m at 0.9 m/px is 64 px.
  EXPECT_DOUBLE_EQ(e.crop_side_px(cv::Size(300, 200), 0.9), 64.0);
  cv::Mat img(200, 300, CV_8UC3);
  cv::randu(img, 0, 255);
  EXPECT_EQ(e.embed(img, 0.9).size(), 16);
}

TEST(EmbedderInfo, MissingKeysFallBackOneByOne) {
  const std::string model = tiny_model_with({{"aerloc.footprint_m", "128"}}, "tiny_partial.onnx");
  const aerloc::EmbedderInfo info = aerloc::read_embedder_info(params_for(model));
  EXPECT_DOUBLE_EQ(info.footprint_m, 128.0);
  EXPECT_EQ(info.input_px, 64);
  EXPECT_DOUBLE_EQ(info.metres_per_pixel, 2.0);  // footprint_m / input_px
}

TEST(EmbedderInfo, BadValuesAreOneLineErrorsNamingTheKey) {
  for (const auto& [key, value] : std::map<std::string, std::string>{
           {"aerloc.input_px", "sixty-four"}, {"aerloc.embedding_dim", "16.5"}, {"aerloc.footprint_m", "-1"},
           {"aerloc.metres_per_pixel", "nan"}, {"aerloc.radius", ""}}) {
    const std::string model = tiny_model_with({{key, value}}, "tiny_bad.onnx");
    try {
      aerloc::read_embedder_info(params_for(model));
      ADD_FAILURE() << key << " = '" << value << "' accepted";
    } catch (const std::runtime_error& ex) {
      const std::string msg = ex.what();
      EXPECT_NE(msg.find(key), std::string::npos) << msg;
      EXPECT_NE(msg.find(model), std::string::npos) << msg;
      EXPECT_EQ(msg.find('\n'), std::string::npos) << msg;
    }
  }
}

TEST(EmbedderInfo, DeclaredDimensionIsCheckedAgainstTheOutput) {
  const std::string model = tiny_model_with({{"aerloc.embedding_dim", "8"}}, "tiny_dim8.onnx");
  EXPECT_THROW(aerloc::ImageEmbedder e(params_for(model)), std::runtime_error);
}
