// Copyright aerloc authors.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <stdexcept>

#include "aerloc/grid.hpp"
#include "test_util.hpp"

using aerloc::DescriptorGrid;
using aerloc_test::GridSpec;

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kBin = 2 * kPi / 8;

// Linear in i, j, k and d, and exactly representable in float16 for the small grid.
float value(double i, double j, double k, int d) { return static_cast<float>(i + 4 * j + 16 * k + 0.25 * d); }

std::vector<float> linear_values(const GridSpec& s) {
  std::vector<float> v;
  for (uint32_t j = 0; j < s.height; ++j)
    for (uint32_t i = 0; i < s.width; ++i)
      for (uint32_t k = 0; k < s.orientations; ++k)
        for (uint32_t d = 0; d < s.dim; ++d) v.push_back(value(i, j, k, static_cast<int>(d)));
  return v;
}

std::string write_linear(const std::string& name, uint32_t dtype) {
  GridSpec s;
  s.dtype = dtype;
  const std::string path = aerloc_test::tmp_path(name);
  aerloc_test::write_bytes(path, aerloc_test::grid_bytes(s, linear_values(s)));
  return path;
}

std::string load_error(const std::string& path) {
  try {
    DescriptorGrid::load(path);
  } catch (const std::runtime_error& e) {
    return e.what();
  }
  return "";
}

class GridDtype : public ::testing::TestWithParam<uint32_t> {};

}  // namespace

TEST_P(GridDtype, HeaderAndAccessors) {
  const DescriptorGrid g = DescriptorGrid::load(write_linear("acc.bin", GetParam()));
  EXPECT_EQ(g.width(), 4);
  EXPECT_EQ(g.height(), 3);
  EXPECT_EQ(g.orientations(), 8);
  EXPECT_EQ(g.dim(), 4);
  EXPECT_DOUBLE_EQ(g.spacing(), 10.0);
  EXPECT_DOUBLE_EQ(g.footprint_m(), 115.2);
  EXPECT_DOUBLE_EQ(g.radius(), 32.0);
  EXPECT_EQ(g.input_px(), 64);
  EXPECT_EQ(g.crs(), "EPSG:32618");
  EXPECT_EQ(g.model_sha256().size(), 64u);
  const aerloc::Bounds b = g.bounds();
  EXPECT_DOUBLE_EQ(b.min_x, 1000.0);
  EXPECT_DOUBLE_EQ(b.max_x, 1030.0);
  EXPECT_DOUBLE_EQ(b.max_y, 5000.0);
  EXPECT_DOUBLE_EQ(b.min_y, 4980.0);
  // Stored layout [j][i][k][d].
  EXPECT_EQ(g.at(2, 1, 3)[1], value(2, 1, 3, 1));
  EXPECT_EQ(g.data()[((1 * 4 + 2) * 8 + 3) * 4 + 1], value(2, 1, 3, 1));
}

TEST_P(GridDtype, ExactAtNodes) {
  const DescriptorGrid g = DescriptorGrid::load(write_linear("nodes.bin", GetParam()));
  float out[4];
  for (int j = 0; j < 3; ++j)
    for (int i = 0; i < 4; ++i)
      for (int k = 0; k < 8; ++k) {
        ASSERT_TRUE(g.interpolate(g.node_x(i), g.node_y(j), k * kBin, out));
        for (int d = 0; d < 4; ++d) EXPECT_NEAR(out[d], value(i, j, k, d), 1e-4) << i << j << k << d;
      }
}

TEST_P(GridDtype, TrilinearAtMidpoints) {
  const DescriptorGrid g = DescriptorGrid::load(write_linear("mid.bin", GetParam()));
  float out[4];
  // Midpoint of a cell, between bins 2 and 3.
  ASSERT_TRUE(g.interpolate(1015.0, 4985.0, 2.5 * kBin, out));
  for (int d = 0; d < 4; ++d) EXPECT_NEAR(out[d], value(1.5, 1.5, 2.5, d), 1e-4);
  // Arbitrary fractional point: a trilinear interpolant reproduces a linear function.
  ASSERT_TRUE(g.interpolate(1000.0 + 10 * 2.25, 5000.0 - 10 * 0.7, 5.1 * kBin, out));
  for (int d = 0; d < 4; ++d) EXPECT_NEAR(out[d], value(2.25, 0.7, 5.1, d), 1e-3);
  // The right/bottom edge is inside (uses the last cell with weight 1).
  ASSERT_TRUE(g.interpolate(1030.0, 4980.0, 0.0, out));
  for (int d = 0; d < 4; ++d) EXPECT_NEAR(out[d], value(3, 2, 0, d), 1e-4);
}

TEST_P(GridDtype, YawWrapsBetweenLastBinAndFirst) {
  const DescriptorGrid g = DescriptorGrid::load(write_linear("wrap.bin", GetParam()));
  float out[4];
  // Halfway between bin 7 (k·16 = 112) and bin 0 (0): the k-term is 56, not 120 (extrapolation).
  for (double yaw : {7.5 * kBin, -0.5 * kBin, 7.5 * kBin - 4 * kPi}) {
    ASSERT_TRUE(g.interpolate(1000.0, 5000.0, yaw, out));
    for (int d = 0; d < 4; ++d) EXPECT_NEAR(out[d], 0.5 * value(0, 0, 7, d) + 0.5 * value(0, 0, 0, d), 1e-3) << yaw;
  }
  // A quarter of the way from bin 7 to bin 0.
  ASSERT_TRUE(g.interpolate(1000.0, 5000.0, 7.25 * kBin, out));
  EXPECT_NEAR(out[0], 0.75 * 112.0, 1e-3);
  // 2π is bin 0.
  ASSERT_TRUE(g.interpolate(1000.0, 5000.0, 2 * kPi, out));
  EXPECT_NEAR(out[0], 0.0, 1e-4);
}

TEST_P(GridDtype, OutsideReturnsFalse) {
  const DescriptorGrid g = DescriptorGrid::load(write_linear("out.bin", GetParam()));
  float out[4] = {-7, -7, -7, -7};
  EXPECT_FALSE(g.interpolate(999.99, 4990.0, 0.0, out));
  EXPECT_FALSE(g.interpolate(1030.01, 4990.0, 0.0, out));
  EXPECT_FALSE(g.interpolate(1010.0, 5000.01, 0.0, out));
  EXPECT_FALSE(g.interpolate(1010.0, 4979.99, 0.0, out));
  EXPECT_FALSE(g.interpolate(std::nan(""), 4990.0, 0.0, out));
  EXPECT_FALSE(g.interpolate(1010.0, 4990.0, std::numeric_limits<double>::infinity(), out));
  EXPECT_EQ(out[0], -7.f);  // untouched
}

INSTANTIATE_TEST_SUITE_P(Float32AndFloat16, GridDtype, ::testing::Values(1u, 2u));

TEST(Grid, Float16ConversionMatchesFloat32) {
  const DescriptorGrid a = DescriptorGrid::load(write_linear("f32.bin", 1));
  const DescriptorGrid b = DescriptorGrid::load(write_linear("f16.bin", 2));
  ASSERT_EQ(a.data().size(), b.data().size());
  for (size_t n = 0; n < a.data().size(); ++n) EXPECT_EQ(a.data()[n], b.data()[n]);
}

TEST(Grid, HalfPrecisionConversion) {
  for (float v : {0.f, -0.f, 1.f, -2.5f, 0.333251953125f, 65504.f, 6.103515625e-05f, 5.9604645e-08f})
    EXPECT_EQ(aerloc::half_to_float(aerloc::float_to_half(v)), v) << v;
  EXPECT_EQ(aerloc::float_to_half(1.f), 0x3c00);
  EXPECT_EQ(aerloc::half_to_float(0xc000), -2.f);
  EXPECT_TRUE(std::isinf(aerloc::half_to_float(0x7c00)));
  EXPECT_TRUE(std::isnan(aerloc::half_to_float(0x7e00)));
  EXPECT_NEAR(aerloc::half_to_float(aerloc::float_to_half(3.14159f)), 3.14159f, 2e-3);
}

TEST(Grid, LibraryWriterRoundTrip) {
  const DescriptorGrid a = DescriptorGrid::load(write_linear("rt_src.bin", 1));
  for (uint32_t dtype : {1u, 2u}) {
    const std::string path = aerloc_test::tmp_path("rt_" + std::to_string(dtype) + ".bin");
    aerloc::write_grid_file(path, a, dtype);
    const DescriptorGrid b = DescriptorGrid::load(path);
    EXPECT_EQ(b.data(), a.data());
    EXPECT_EQ(b.crs(), a.crs());
    EXPECT_EQ(b.model_sha256(), a.model_sha256());
    EXPECT_EQ(b.geotransform(), a.geotransform());
  }
}

TEST(GridErrors, MissingFile) {
  const std::string msg = load_error(aerloc_test::tmp_path("does_not_exist.bin"));
  EXPECT_NE(msg.find("does_not_exist.bin"), std::string::npos) << msg;
  EXPECT_NE(msg.find("cannot open"), std::string::npos) << msg;
}

TEST(GridErrors, CorruptedMagic) {
  GridSpec s;
  auto bytes = aerloc_test::grid_bytes(s, linear_values(s));
  bytes[0] = 'X';
  const std::string path = aerloc_test::tmp_path("bad_magic.bin");
  aerloc_test::write_bytes(path, bytes);
  const std::string msg = load_error(path);
  EXPECT_NE(msg.find("magic"), std::string::npos) << msg;
  EXPECT_NE(msg.find(path), std::string::npos) << msg;
  EXPECT_EQ(msg.find('\n'), std::string::npos) << "one line";
}

TEST(GridErrors, TruncatedData) {
  GridSpec s;
  auto bytes = aerloc_test::grid_bytes(s, linear_values(s));
  bytes.resize(bytes.size() - 3);
  const std::string path = aerloc_test::tmp_path("truncated.bin");
  aerloc_test::write_bytes(path, bytes);
  const std::string msg = load_error(path);
  EXPECT_NE(msg.find("truncated"), std::string::npos) << msg;
}

TEST(GridErrors, TruncatedHeader) {
  GridSpec s;
  auto bytes = aerloc_test::grid_bytes(s, linear_values(s));
  bytes.resize(100);
  const std::string path = aerloc_test::tmp_path("truncated_header.bin");
  aerloc_test::write_bytes(path, bytes);
  EXPECT_NE(load_error(path).find("truncated"), std::string::npos);
}

TEST(GridErrors, TrailingBytes) {
  GridSpec s;
  auto bytes = aerloc_test::grid_bytes(s, linear_values(s));
  bytes.push_back(0);
  const std::string path = aerloc_test::tmp_path("trailing.bin");
  aerloc_test::write_bytes(path, bytes);
  EXPECT_NE(load_error(path).find("file size"), std::string::npos);
}

TEST(GridErrors, BadCrc) {
  GridSpec s;
  auto bytes = aerloc_test::grid_bytes(s, linear_values(s));
  bytes[600] ^= 0x01;  // flip one data bit
  const std::string path = aerloc_test::tmp_path("bad_crc.bin");
  aerloc_test::write_bytes(path, bytes);
  EXPECT_NE(load_error(path).find("crc32"), std::string::npos);
}

TEST(GridErrors, BadDtype) {
  GridSpec s;
  auto bytes = aerloc_test::grid_bytes(s, linear_values(s));
  aerloc_test::put32(bytes, 32, 3);
  const std::string path = aerloc_test::tmp_path("bad_dtype.bin");
  aerloc_test::write_bytes(path, bytes);
  EXPECT_NE(load_error(path).find("dtype"), std::string::npos);
}

TEST(GridErrors, BadVersionHeaderSizeDimsGeotransform) {
  GridSpec s;
  const auto good = aerloc_test::grid_bytes(s, linear_values(s));
  struct Case {
    size_t offset;
    bool f64;
    double v;
    const char* expect;
  };
  for (const Case& c : {Case{8, false, 2, "version"}, Case{12, false, 256, "header size"},
                        Case{16, false, 0, "dimensions"}, Case{28, false, 0, "dimensions"},
                        Case{56, true, 0.5, "north-up"}, Case{80, true, -5.0, "north-up"},
                        Case{48, true, -10.0, "north-up"}}) {
    auto bytes = good;
    if (c.f64) aerloc_test::put64f(bytes, c.offset, c.v);
    else aerloc_test::put32(bytes, c.offset, static_cast<uint32_t>(c.v));
    const std::string path = aerloc_test::tmp_path("bad_field.bin");
    aerloc_test::write_bytes(path, bytes);
    const std::string msg = load_error(path);
    EXPECT_NE(msg.find(c.expect), std::string::npos) << "offset " << c.offset << ": " << msg;
  }
}
