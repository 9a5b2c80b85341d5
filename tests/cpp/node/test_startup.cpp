// Copyright aerloc authors.
//
// cpp/node/startup.hpp: what load_node loads, and the one-line refusals in their order.
#include <gtest/gtest.h>

#include <cstdio>
#include <fstream>
#include <string>

#include "startup.hpp"
#include "test_util.hpp"

namespace {

using aerloc_test::GridSpec;

aerloc_node::NodeOptions options(const std::string& grid) {
  aerloc_node::NodeOptions o;
  o.grid = grid;
  o.model = AERLOC_IMAGE_MODEL;
  return o;
}

// A small grid file in UTM 18N near its central meridian (a valid georeference).
std::string grid_file(const std::string& name, GridSpec spec) {
  spec.gt = {500000.0, 10.0, 0.0, 4500000.0, 0.0, -10.0};
  const std::vector<float> values(spec.width * spec.height * spec.orientations * spec.dim, 0.5f);
  const std::string path = aerloc_test::tmp_path(name);
  aerloc_test::write_bytes(path, aerloc_test::grid_bytes(spec, values));
  return path;
}

TEST(LoadNode, TheDemoGridAndModelLoad) {
  aerloc_node::LoadedNode loaded;
  const std::string grid = std::string(AERLOC_SOURCE_DIR) + "/demo/grid.bin";
  ASSERT_EQ(aerloc_node::load_node(options(grid), &loaded), "");
  ASSERT_TRUE(loaded.grid && loaded.geo && loaded.localiser);
  EXPECT_FALSE(loaded.rectifier);
  EXPECT_EQ(loaded.localiser->grid().width(), loaded.grid->width());
  EXPECT_EQ(loaded.ready.rfind("aerloc_node: ready: grid " + grid + " (", 0), 0u) << loaded.ready;
  EXPECT_NE(loaded.ready.find("model " + std::string(AERLOC_IMAGE_MODEL)), std::string::npos) << loaded.ready;
  // likelihood.yaml lies beside the shipped model: --likelihood auto takes the calibrated one.
  EXPECT_EQ(loaded.localiser->params().measurement.likelihood, aerloc::LikelihoodKind::kCalibrated);
}

TEST(LoadNode, AMissingGridIsNamed) {
  aerloc_node::LoadedNode loaded;
  const std::string p = aerloc_node::load_node(options("/nonexistent/g.bin"), &loaded);
  EXPECT_NE(p.find("/nonexistent/g.bin"), std::string::npos) << p;
  EXPECT_EQ(p.find('\n'), std::string::npos);
}

TEST(LoadNode, AGridWithoutACrsIsRefused) {
  GridSpec spec;
  spec.crs = "";
  aerloc_node::LoadedNode loaded;
  const std::string p = aerloc_node::load_node(options(grid_file("startup_no_crs.bin", spec)), &loaded);
  EXPECT_NE(p.find("no CRS in the header"), std::string::npos) << p;
}

TEST(LoadNode, AGridInDegreesIsRefused) {
  GridSpec spec;
  spec.crs = "EPSG:4326";
  aerloc_node::LoadedNode loaded;
  const std::string p = aerloc_node::load_node(options(grid_file("startup_degrees.bin", spec)), &loaded);
  EXPECT_NE(p.find("cannot be used"), std::string::npos) << p;
}

TEST(LoadNode, AGridMadeForAnotherModelIsRefused) {
  GridSpec spec;  // 4-D descriptors; the shipped model makes more
  aerloc_node::LoadedNode loaded;
  const std::string p = aerloc_node::load_node(options(grid_file("startup_other_model.bin", spec)), &loaded);
  EXPECT_NE(p.find("has 4-D descriptors but image model"), std::string::npos) << p;
  EXPECT_FALSE(loaded.localiser);
}

TEST(LoadNode, AMissingCalibrationIsRefusedBeforeTheGrid) {
  aerloc_node::NodeOptions o = options("/nonexistent/g.bin");
  o.camera = "/nonexistent/calib.yaml";
  aerloc_node::LoadedNode loaded;
  const std::string p = aerloc_node::load_node(o, &loaded);
  EXPECT_EQ(p.rfind("--camera '/nonexistent/calib.yaml': ", 0), 0u) << p;
}

TEST(LoadNode, OfflineFilesAreJudgedFirst) {
  const std::string log = aerloc_test::tmp_path("startup_in.lcmlog");
  std::ofstream(log) << "not a log";
  aerloc_node::NodeOptions o = options("/nonexistent/g.bin");
  o.log_in = log;
  o.log_out = log;
  aerloc_node::LoadedNode loaded;
  EXPECT_NE(aerloc_node::load_node(o, &loaded).find("is the same file as --log-in"), std::string::npos);
  o.log_out = aerloc_test::tmp_path("startup_out.lcmlog");
  std::remove(o.log_out.c_str());
  const std::string p = aerloc_node::load_node(o, &loaded);  // the input log's headers, before the grid
  EXPECT_EQ(p.find("/nonexistent/g.bin"), std::string::npos) << p;
  EXPECT_NE(p.find(log), std::string::npos) << p;
}

TEST(LoadNode, ACalibratedLikelihoodThatCannotBeReadIsRefused) {
  aerloc_node::NodeOptions o = options(std::string(AERLOC_SOURCE_DIR) + "/demo/grid.bin");
  o.likelihood = "calibrated";
  o.likelihood_file = "/nonexistent/likelihood.yaml";
  aerloc_node::LoadedNode loaded;
  EXPECT_NE(aerloc_node::load_node(o, &loaded).find("/nonexistent/likelihood.yaml"), std::string::npos);
}

TEST(DefaultModelPath, TheWorkingDirectorysModelsWithoutOneBesideTheExecutable) {
  // The test executable's ../models/ does not exist in the build tree.
  EXPECT_EQ(aerloc_node::default_model_path("no_such_model.onnx"), "models/no_such_model.onnx");
}

}  // namespace
