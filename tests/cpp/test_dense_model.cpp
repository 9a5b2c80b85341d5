// Copyright aerloc authors.
#include "aerloc/dense_model.hpp"

#include <gtest/gtest.h>

#include <map>
#include <stdexcept>

#include "test_util.hpp"

namespace {

// The metadata-free tiny embedder with exactly `props` as its metadata, to exercise the checks.
// Named after the running test: ctest runs the tests of this file in parallel processes.
std::string model_with(const std::map<std::string, std::string>& props) {
  const std::string test = ::testing::UnitTest::GetInstance()->current_test_info()->name();
  return aerloc_test::model_with_metadata(AERLOC_TINY_MODEL, props, "dense_meta_" + test + ".onnx");
}

const std::map<std::string, std::string> kTerrain = {
    {"aerloc.kind", "terrain"},           {"aerloc.input_px", "64"},
    {"aerloc.output_stride_px", "8"},     {"aerloc.metres_per_pixel", "1.8"},
    {"aerloc.footprint_m", "115.2"},      {"aerloc.classes", "building,road,vegetation,water,other"},
    {"aerloc.patch_px", "28"},            {"aerloc.decoding_sha256", "abc"},
    {"aerloc.model_version", "0123456789abcdef"}};

std::string error_of(const std::map<std::string, std::string>& props, const std::string& kind) {
  const std::string path = model_with(props);
  try {
    aerloc::read_dense_model_info(path, kind);
  } catch (const std::runtime_error& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find(path), std::string::npos) << msg;
    EXPECT_EQ(msg.find('\n'), std::string::npos) << msg;
    return msg;
  }
  return "";
}

}  // namespace

TEST(DenseModelInfo, ReadsTheTerrainContract) {
  const aerloc::DenseModelInfo info = aerloc::read_dense_model_info(model_with(kTerrain), "terrain");
  EXPECT_EQ(info.kind, "terrain");
  EXPECT_EQ(info.input_px, 64);
  EXPECT_EQ(info.output_stride_px, 8);
  EXPECT_EQ(info.cells(), 8);
  EXPECT_DOUBLE_EQ(info.cell_m(), 14.4);
  EXPECT_DOUBLE_EQ(info.footprint_m, 115.2);
  EXPECT_EQ(info.classes, (std::vector<std::string>{"building", "road", "vegetation", "water", "other"}));
  EXPECT_EQ(info.patch_px, 28);
  EXPECT_EQ(info.decoding_sha256, "abc");
  EXPECT_EQ(info.model_version, "0123456789abcdef");
}

TEST(DenseModelInfo, ReadsTheDetectorContract) {
  auto props = kTerrain;
  props.erase("aerloc.classes");
  props.erase("aerloc.patch_px");
  props["aerloc.kind"] = "detector";
  props["aerloc.object_classes"] = "building";
  props["aerloc.detection_threshold"] = "0.3";
  const aerloc::DenseModelInfo info = aerloc::read_dense_model_info(model_with(props), "detector");
  EXPECT_EQ(info.classes, std::vector<std::string>{"building"});
  EXPECT_DOUBLE_EQ(info.detection_threshold, 0.3);
  EXPECT_EQ(info.patch_px, 0);
  props.erase("aerloc.detection_threshold");
  EXPECT_NE(error_of(props, "detector").find("aerloc.detection_threshold"), std::string::npos);
}

TEST(DenseModelInfo, BadMetadataIsAOneLineErrorNamingTheKey) {
  EXPECT_EQ(error_of(kTerrain, "terrain"), "");
  EXPECT_NE(error_of(kTerrain, "detector").find("aerloc.kind = 'terrain', expected 'detector'"), std::string::npos);
  for (const char* key : {"aerloc.kind", "aerloc.input_px", "aerloc.output_stride_px", "aerloc.metres_per_pixel",
                          "aerloc.footprint_m", "aerloc.classes", "aerloc.patch_px"}) {
    auto props = kTerrain;
    props.erase(key);
    EXPECT_NE(error_of(props, "terrain").find(std::string("no ") + key), std::string::npos) << key;
  }
  auto with = [](const std::string& key, const std::string& value) {
    auto props = kTerrain;
    props[key] = value;
    return error_of(props, "terrain");
  };
  EXPECT_NE(with("aerloc.output_stride_px", "7").find("not a multiple"), std::string::npos);
  EXPECT_NE(with("aerloc.footprint_m", "100").find("aerloc.footprint_m"), std::string::npos);
  EXPECT_NE(with("aerloc.input_px", "6.5").find("aerloc.input_px"), std::string::npos);
  EXPECT_NE(with("aerloc.metres_per_pixel", "-1").find("aerloc.metres_per_pixel"), std::string::npos);
  EXPECT_NE(with("aerloc.classes", "").find("names no class"), std::string::npos);
  EXPECT_NE(with("aerloc.classes", "building,,water").find("empty class name"), std::string::npos);
}

TEST(DenseModel, RejectsAModelWithoutTheNamedOutput) {
  // The tiny embedder declares a terrain contract but has no `probabilities` output.
  const std::string path = model_with(kTerrain);
  try {
    aerloc::DenseModel model(path, "terrain", "probabilities");
    ADD_FAILURE() << "loaded";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
  }
}

TEST(DenseModel, FootprintIsTheCropActuallyFed) {
  aerloc::DenseModel model(AERLOC_TINY_TERRAIN, "terrain", "probabilities");  // 32 px, 2 m/px: 64 m
  EXPECT_DOUBLE_EQ(model.footprint_m(cv::Size(200, 100), 0.5), 50.0);  // 128 px clamped to 100
  EXPECT_DOUBLE_EQ(model.footprint_m(cv::Size(200, 100), 1.0), 64.0);
  EXPECT_DOUBLE_EQ(model.footprint_m(cv::Size(200, 100), -1.0), 64.0);  // unknown: the model's
  const cv::Mat out = model.run(cv::Mat(100, 200, CV_8UC3, cv::Scalar(0, 0, 0)), 1.0);
  EXPECT_EQ(out.dims, 4);
  EXPECT_EQ(out.size[1], 4);
  EXPECT_EQ(out.size[2], 8);
}
