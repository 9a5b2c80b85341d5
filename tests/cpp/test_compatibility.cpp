// Copyright aerloc authors.
//
// cpp/include/aerloc/compatibility.hpp: which grid / model / terrain map combinations are
// refused at start-up, and that the refusal names what differs.
#include <gtest/gtest.h>

#include <array>
#include <string>
#include <vector>

#include "aerloc/compatibility.hpp"

namespace {

const std::string kSha(64, 'a');

// A 4×3-node grid at 10 m spacing from (1000, 2000) southward, 16-D, 115.2 m crops of 64 px.
aerloc::DescriptorGrid grid(int dim = 16, double footprint_m = 115.2, int input_px = 64,
                            const std::string& sha = kSha) {
  const std::array<double, 6> gt{1000.0, 10.0, 0.0, 2000.0, 0.0, -10.0};
  return aerloc::DescriptorGrid(4, 3, 1, dim, gt, std::vector<float>(4 * 3 * 1 * dim, 0.0f), footprint_m, 32.0,
                                input_px, "EPSG:32633", sha);
}

// What a model's metadata declares: every key, as python -m train.export writes them.
aerloc::EmbedderInfo declared_model(int dim = 16, double footprint_m = 115.2, int input_px = 64,
                                    const std::string& sha = kSha) {
  aerloc::EmbedderInfo info;
  info.embedding_dim = dim;
  info.footprint_m = footprint_m;
  info.input_px = input_px;
  info.map_model_sha256 = sha;
  info.metadata = {{"aerloc.embedding_dim", std::to_string(dim)},
                   {"aerloc.footprint_m", std::to_string(footprint_m)},
                   {"aerloc.input_px", std::to_string(input_px)},
                   {"aerloc.map_model_sha256", sha}};
  return info;
}

aerloc::TerrainMap terrain_map(double x0, double y0, const std::string& crs) {
  const std::array<double, 6> gt{x0, 5.0, 0.0, y0, 0.0, -5.0};
  return aerloc::TerrainMap(8, 8, 2, gt, std::vector<uint8_t>(64, 0), {}, {"a", "b"}, "building", crs);
}

std::string problem(const aerloc::DescriptorGrid& g, const aerloc::EmbedderInfo& m) {
  return aerloc::grid_model_problem(g, "g.bin", m, "m.onnx");
}

TEST(GridModelProblem, MatchingGridAndModelPass) { EXPECT_EQ(problem(grid(), declared_model()), ""); }

TEST(GridModelProblem, AnotherDescriptorDimensionIsRefused) {
  const std::string p = problem(grid(16), declared_model(32));
  EXPECT_NE(p.find("16-D descriptors"), std::string::npos) << p;
  EXPECT_NE(p.find("32-D"), std::string::npos) << p;
  EXPECT_NE(p.find("g.bin"), std::string::npos) << p;
  EXPECT_NE(p.find("m.onnx"), std::string::npos) << p;
}

TEST(GridModelProblem, AnotherInputSizeIsRefused) {
  const std::string p = problem(grid(16, 115.2, 64), declared_model(16, 115.2, 128));
  EXPECT_NE(p.find("64-px crops"), std::string::npos) << p;
  EXPECT_NE(p.find("128-px"), std::string::npos) << p;
}

TEST(GridModelProblem, AnotherMapModelIsRefused) {
  const std::string p = problem(grid(16, 115.2, 64, std::string(64, 'b')), declared_model());
  EXPECT_NE(p.find("another map model"), std::string::npos) << p;
  EXPECT_NE(p.find(std::string(64, 'b')), std::string::npos) << p;
}

TEST(GridModelProblem, AnotherFootprintIsRefusedButRoundingIsNot) {
  EXPECT_NE(problem(grid(16, 100.0), declared_model()).find("100 m crops"), std::string::npos);
  EXPECT_EQ(problem(grid(16, 115.2 * (1 + 1e-9)), declared_model()), "");
}

TEST(GridModelProblem, OnlyWhatTheModelDeclaresIsChecked) {
  aerloc::EmbedderInfo undeclared = declared_model(32, 50.0, 128, std::string(64, 'c'));
  undeclared.metadata.clear();
  undeclared.map_model_sha256.clear();
  EXPECT_EQ(problem(grid(), undeclared), "");
  // A grid that does not say is not refused either.
  EXPECT_EQ(problem(grid(16, 0.0, 0, ""), declared_model()), "");
}

TEST(TerrainMapGridProblem, OverlappingMapInTheSameCrsPasses) {
  EXPECT_EQ(aerloc::terrain_map_grid_problem(terrain_map(990.0, 2010.0, "EPSG:32633"), "t.tmap", grid(), "g.bin"), "");
  // A map that does not declare its CRS is taken to be in the grid's.
  EXPECT_EQ(aerloc::terrain_map_grid_problem(terrain_map(990.0, 2010.0, ""), "t.tmap", grid(), "g.bin"), "");
}

TEST(TerrainMapGridProblem, AnotherCrsIsRefused) {
  const std::string p =
      aerloc::terrain_map_grid_problem(terrain_map(990.0, 2010.0, "EPSG:32632"), "t.tmap", grid(), "g.bin");
  EXPECT_NE(p.find("is in EPSG:32632 but descriptor grid 'g.bin' in EPSG:32633"), std::string::npos) << p;
}

TEST(TerrainMapGridProblem, AMapElsewhereIsRefused) {
  // The grid spans x 1000..1030, y 1980..2000; the map 40 m east of it.
  const std::string p =
      aerloc::terrain_map_grid_problem(terrain_map(1070.0, 2000.0, "EPSG:32633"), "t.tmap", grid(), "g.bin");
  EXPECT_NE(p.find("does not overlap"), std::string::npos) << p;
}

}  // namespace

namespace {

aerloc::DenseModelInfo dense_model(std::vector<std::string> classes, std::string decoding = "") {
  aerloc::DenseModelInfo info;
  info.classes = std::move(classes);
  info.decoding_sha256 = std::move(decoding);
  return info;
}

TEST(TerrainModelProblem, ClassesMustBeTheMapsInOrderOrHoldItsObjectClass) {
  const aerloc::TerrainMap map = terrain_map(0, 0, "");  // classes a, b; objects: building
  EXPECT_EQ(aerloc::terrain_model_problem(false, dense_model({"a", "b"}), "t.onnx", map), "");
  EXPECT_EQ(aerloc::terrain_model_problem(false, dense_model({"b", "a"}), "t.onnx", map),
            "terrain classifier 't.onnx' predicts b,a but the terrain map has a,b");
  EXPECT_EQ(aerloc::terrain_model_problem(true, dense_model({"car", "building"}), "d.onnx", map), "");
  EXPECT_EQ(aerloc::terrain_model_problem(true, dense_model({"car"}), "d.onnx", map),
            "object detector 'd.onnx' detects car but the terrain map's objects are building");
}

TEST(TerrainModelProblem, AnotherColourDecodingIsRefusedWhenBothDeclareOne) {
  const std::array<double, 6> gt{0.0, 2.0, 0.0, 0.0, 0.0, -2.0};
  const aerloc::TerrainMap map(8, 8, 2, gt, std::vector<uint8_t>(64, 0), {}, {"a", "b"}, "building", "", "abc");
  EXPECT_EQ(aerloc::terrain_model_problem(false, dense_model({"a", "b"}, "abc"), "t.onnx", map), "");
  EXPECT_EQ(aerloc::terrain_model_problem(false, dense_model({"a", "b"}), "t.onnx", map), "");  // undeclared
  EXPECT_NE(aerloc::terrain_model_problem(false, dense_model({"a", "b"}, "xyz"), "t.onnx", map)
                .find("another map colour decoding"),
            std::string::npos);
  // Without a decoding of its own the map accepts any.
  EXPECT_EQ(aerloc::terrain_model_problem(false, dense_model({"a", "b"}, "xyz"), "t.onnx", terrain_map(0, 0, "")), "");
}

}  // namespace
