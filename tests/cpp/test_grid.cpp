// Copyright aerloc authors.
#include <gtest/gtest.h>
#include <sys/stat.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <dirent.h>
#include <unistd.h>

#include <fstream>
#include <iterator>
#include <random>
#include <limits>
#include <stdexcept>

#include "aerloc/grid.hpp"
#include "test_util.hpp"

using aerloc::DescriptorGrid;
using aerloc::GridDtype;
using aerloc_test::GridSpec;

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kBin = 2 * kPi / 8;
// The int8 step of the test files: every value() below is a multiple of it within ±127 steps.
constexpr double kStep = 0.25;

// Linear in i, j, k and d, and exactly representable in float16 and in int8 at kStep.
float value(double i, double j, double k, int d) {
  return static_cast<float>(kStep * (i + 4 * j + 12 * k + 32 * d - 127));
}

std::vector<float> linear_values(const GridSpec& s) {
  std::vector<float> v;
  for (uint32_t j = 0; j < s.height; ++j)
    for (uint32_t i = 0; i < s.width; ++i)
      for (uint32_t k = 0; k < s.orientations; ++k)
        for (uint32_t d = 0; d < s.dim; ++d) v.push_back(value(i, j, k, static_cast<int>(d)));
  return v;
}

// The bytes of a dtype-3 file, written independently of the library: test_util's header
// with the int8 data, dtype, quant_scale and crc32 of docs/grid_format.md patched in.
std::vector<unsigned char> int8_grid_bytes(GridSpec s, const std::vector<float>& values,
                                           double quant_scale) {
  s.dtype = 1;
  std::vector<unsigned char> out = aerloc_test::grid_bytes(s, values);
  out.resize(512);
  std::vector<unsigned char> data;
  for (float v : values) data.push_back(static_cast<unsigned char>(static_cast<int8_t>(std::lround(v / quant_scale))));
  aerloc_test::put32(out, 32, 3);
  aerloc_test::put32(out, 36, static_cast<uint32_t>(crc32(0L, data.data(), static_cast<uInt>(data.size()))));
  aerloc_test::put64f(out, 304, quant_scale);
  out.insert(out.end(), data.begin(), data.end());
  return out;
}

// The int4 step of the test files (D = 4, radius 32): 0.3 · radius / √D.
constexpr double kInt4Step = 0.3 * 32.0 / 2.0;

// The bytes of a dtype-4 file, written independently of the library as docs/grid_format.md
// says: components 2b and 2b + 1 of an entry in byte b, low nibble first, each q = v / step as a
// 4-bit two's complement integer. `values` must be multiples of the step within ±8 steps.
std::vector<unsigned char> int4_grid_bytes(GridSpec s, const std::vector<float>& values,
                                           double quant_scale) {
  s.dtype = 1;
  std::vector<unsigned char> out = aerloc_test::grid_bytes(s, values);
  out.resize(512);
  std::vector<unsigned char> data(values.size() / 2, 0);
  for (size_t n = 0; n < values.size(); ++n) {
    const long q = std::lround(values[n] / quant_scale);
    data[n / 2] |= static_cast<unsigned char>((static_cast<unsigned>(q) & 0xfu) << (4 * (n % 2)));
  }
  aerloc_test::put32(out, 32, 4);
  aerloc_test::put32(out, 36, static_cast<uint32_t>(crc32(0L, data.data(), static_cast<uInt>(data.size()))));
  aerloc_test::put64f(out, 304, quant_scale);
  out.insert(out.end(), data.begin(), data.end());
  return out;
}

// Every q of [−8, 7] (−8 only from other writers: ours clamps to ±7) at some entry, times the
// int4 step in float, as the reader decodes it.
std::vector<float> int4_values(const GridSpec& s) {
  std::vector<float> v;
  for (uint32_t n = 0; n < s.width * s.height * s.orientations * s.dim; ++n)
    v.push_back(static_cast<float>(kInt4Step) * static_cast<float>(static_cast<int>((7 * n + n / 5) % 16) - 8));
  return v;
}

std::vector<unsigned char> linear_bytes(uint32_t dtype) {
  GridSpec s;
  if (dtype == 3) return int8_grid_bytes(s, linear_values(s), kStep);
  s.dtype = dtype;
  return aerloc_test::grid_bytes(s, linear_values(s));
}

// The dtype is part of the file name: ctest runs each dtype's case as its own process, in parallel
// with -j.
std::string write_linear(const std::string& name, uint32_t dtype) {
  const std::string path = aerloc_test::tmp_path(std::to_string(dtype) + "_" + name);
  aerloc_test::write_bytes(path, linear_bytes(dtype));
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

std::string write_bytes_error(const std::string& name, const std::vector<unsigned char>& bytes) {
  const std::string path = aerloc_test::tmp_path(name);
  aerloc_test::write_bytes(path, bytes);
  return load_error(path);
}

std::vector<float> all_descriptors(const DescriptorGrid& g) {
  std::vector<float> v(static_cast<size_t>(g.width()) * g.height() * g.orientations() * g.dim());
  size_t n = 0;
  for (int j = 0; j < g.height(); ++j)
    for (int i = 0; i < g.width(); ++i)
      for (int k = 0; k < g.orientations(); ++k, n += g.dim()) g.descriptor(i, j, k, &v[n]);
  return v;
}

class GridByDtype : public ::testing::TestWithParam<uint32_t> {};

}  // namespace

TEST_P(GridByDtype, HeaderAndAccessors) {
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
  EXPECT_EQ(static_cast<uint32_t>(g.file_dtype()), GetParam());
  EXPECT_EQ(g.quant_scale(), GetParam() == 3 ? kStep : 0.0);
  // Stored layout [j][i][k][d].
  float d[4];
  g.descriptor(2, 1, 3, d);
  for (int c = 0; c < 4; ++c) EXPECT_EQ(d[c], value(2, 1, 3, c));
  EXPECT_EQ(all_descriptors(g), linear_values(GridSpec{}));
}

TEST_P(GridByDtype, ExactAtNodes) {
  const DescriptorGrid g = DescriptorGrid::load(write_linear("nodes.bin", GetParam()));
  float out[4];
  for (int j = 0; j < 3; ++j)
    for (int i = 0; i < 4; ++i)
      for (int k = 0; k < 8; ++k) {
        ASSERT_TRUE(g.interpolate(g.node_x(i), g.node_y(j), k * kBin, out));
        for (int d = 0; d < 4; ++d) EXPECT_NEAR(out[d], value(i, j, k, d), 1e-4) << i << j << k << d;
      }
}

TEST_P(GridByDtype, TrilinearAtMidpoints) {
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

TEST_P(GridByDtype, YawWrapsBetweenLastBinAndFirst) {
  const DescriptorGrid g = DescriptorGrid::load(write_linear("wrap.bin", GetParam()));
  float out[4];
  // Halfway between bin 7 and bin 0: the mean of the two, not an extrapolation past bin 7.
  for (double yaw : {7.5 * kBin, -0.5 * kBin, 7.5 * kBin - 4 * kPi}) {
    ASSERT_TRUE(g.interpolate(1000.0, 5000.0, yaw, out));
    for (int d = 0; d < 4; ++d) EXPECT_NEAR(out[d], 0.5 * value(0, 0, 7, d) + 0.5 * value(0, 0, 0, d), 1e-3) << yaw;
  }
  // A quarter of the way from bin 7 to bin 0.
  ASSERT_TRUE(g.interpolate(1000.0, 5000.0, 7.25 * kBin, out));
  EXPECT_NEAR(out[0], 0.75 * value(0, 0, 7, 0) + 0.25 * value(0, 0, 0, 0), 1e-3);
  // 2π is bin 0.
  ASSERT_TRUE(g.interpolate(1000.0, 5000.0, 2 * kPi, out));
  EXPECT_NEAR(out[0], value(0, 0, 0, 0), 1e-4);
}

TEST_P(GridByDtype, OutsideReturnsFalse) {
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

// |descriptor − query|² of every entry, from descriptor() (decoded, then subtracted).
std::vector<float> decoded_squared_distances(const DescriptorGrid& g, const std::vector<float>& query) {
  std::vector<float> out;
  const std::vector<float> all = all_descriptors(g);
  for (size_t e = 0; e < all.size() / g.dim(); ++e) {
    float sum = 0.f;
    for (int d = 0; d < g.dim(); ++d) sum += (all[e * g.dim() + d] - query[d]) * (all[e * g.dim() + d] - query[d]);
    out.push_back(sum);
  }
  return out;
}

// squared_distances over a run of entries that starts and ends mid-node.
void expect_fused_distances_match(const DescriptorGrid& g) {
  const std::vector<float> query = {1.5f, -2.25f, 7.0f, 0.5f};
  const std::vector<float> expected = decoded_squared_distances(g, query);
  std::vector<float> fused(expected.size() - 8);
  g.squared_distances(query.data(), 5, fused.size(), fused.data());
  for (size_t e = 0; e < fused.size(); ++e) EXPECT_NEAR(fused[e], expected[e + 5], 1e-4f * (1.f + expected[e + 5])) << e;
}

TEST_P(GridByDtype, FusedSquaredDistancesAreThoseOfTheDecodedDescriptors) {
  expect_fused_distances_match(DescriptorGrid::load(write_linear("dist.bin", GetParam())));
}

INSTANTIATE_TEST_SUITE_P(Float32Float16Int8, GridByDtype, ::testing::Values(1u, 2u, 3u));

TEST(Grid, Float16AndInt8InterpolateLikeFloat32) {
  const DescriptorGrid a = DescriptorGrid::load(write_linear("f32.bin", 1));
  for (uint32_t dtype : {2u, 3u}) {
    const DescriptorGrid b = DescriptorGrid::load(write_linear("other.bin", dtype));
    EXPECT_EQ(all_descriptors(a), all_descriptors(b));
    float fa[4], fb[4];
    ASSERT_TRUE(a.interpolate(1012.3, 4987.6, 1.234, fa));
    ASSERT_TRUE(b.interpolate(1012.3, 4987.6, 1.234, fb));
    for (int d = 0; d < 4; ++d) EXPECT_NEAR(fa[d], fb[d], 1e-5) << dtype;
  }
}

TEST(Grid, Int4FileIsReadAsDocumented) {
  GridSpec s;
  const std::vector<float> v = int4_values(s);
  const std::string path = aerloc_test::tmp_path("int4_doc.bin");
  aerloc_test::write_bytes(path, int4_grid_bytes(s, v, kInt4Step));
  const DescriptorGrid g = DescriptorGrid::load(path);
  EXPECT_EQ(g.file_dtype(), GridDtype::kInt4);
  EXPECT_DOUBLE_EQ(g.quant_scale(), kInt4Step);
  EXPECT_EQ(g.data_bytes(), 4u * 3 * 8 * 4 / 2);
  EXPECT_EQ(all_descriptors(g), v);
  expect_fused_distances_match(g);
  // The interpolation blends the decoded nibbles as float32 blends the same values.
  const DescriptorGrid f(4, 3, 8, 4, s.gt, v);
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> ux(1000.0, 1030.0), uy(4980.0, 5000.0), uyaw(-4.0, 4.0);
  for (int n = 0; n < 50; ++n) {
    const double x = ux(rng), y = uy(rng), yaw = uyaw(rng);
    float a[4], b[4];
    ASSERT_TRUE(g.interpolate(x, y, yaw, a));
    ASSERT_TRUE(f.interpolate(x, y, yaw, b));
    for (int d = 0; d < 4; ++d) EXPECT_NEAR(a[d], b[d], 1e-4) << x << " " << y << " " << yaw;
  }
}

// A 2 × 2 × 1 × 4 grid whose every node holds (just below half a step, −3.6 steps, 40, −10⁶),
// written with `dtype` and read back: node (1, 1)'s four components as the reader decodes them.
std::array<float, 4> written_and_read(GridDtype dtype, double step, const std::string& name) {
  std::vector<float> v;
  for (int n = 0; n < 4; ++n)
    for (float x : {static_cast<float>(0.49 * step), static_cast<float>(-3.6 * step), 40.f, -1e6f}) v.push_back(x);
  const std::string path = aerloc_test::tmp_path(name);
  const std::array<double, 6> gt = {0.0, 10.0, 0.0, 10.0, 0.0, -10.0};
  aerloc::write_grid_file(path, DescriptorGrid(2, 2, 1, 4, gt, v, 115.2, 32.0), dtype);
  std::array<float, 4> d{};
  DescriptorGrid::load(path).descriptor(1, 1, 0, d.data());
  return d;
}

TEST(Grid, Int4WriterRoundsAndClampsToPlusMinus7Steps) {
  // Below half a step rounds to 0, −3.6 steps to −4, beyond ±7 steps clamps to ±7.
  const std::array<float, 4> d = written_and_read(GridDtype::kInt4, kInt4Step, "clamp4.bin");
  EXPECT_EQ(d[0], 0.f);
  EXPECT_FLOAT_EQ(d[1], static_cast<float>(-4 * kInt4Step));
  EXPECT_FLOAT_EQ(d[2], static_cast<float>(7 * kInt4Step));
  EXPECT_FLOAT_EQ(d[3], static_cast<float>(-7 * kInt4Step));
}

TEST(Grid, Int4NeedsAnEvenDimension) {
  GridSpec s;
  aerloc::GridFileInfo info;
  info.width = info.height = info.orientations = 2;
  info.dim = 3;
  info.geotransform = s.gt;
  EXPECT_THROW(aerloc::GridFileWriter(aerloc_test::tmp_path("odd4.bin"), info, GridDtype::kInt4),
               std::invalid_argument);
  // A file claiming int4 with an odd D is refused by name, before its size is considered.
  s.dim = 3;
  auto bytes = aerloc_test::grid_bytes(s, std::vector<float>(4 * 3 * 8 * 3, 0.f));
  aerloc_test::put32(bytes, 32, 4);
  const std::string msg = write_bytes_error("odd4_file.bin", bytes);
  EXPECT_NE(msg.find("even D"), std::string::npos) << msg;
}

TEST(Grid, DtypeNamesAreTheToolsNames) {
  EXPECT_STREQ(aerloc::grid_dtype_name(GridDtype::kFloat32), "float32");
  EXPECT_STREQ(aerloc::grid_dtype_name(GridDtype::kFloat16), "float16");
  EXPECT_STREQ(aerloc::grid_dtype_name(GridDtype::kInt8), "int8");
  EXPECT_STREQ(aerloc::grid_dtype_name(GridDtype::kInt4), "int4");
}

TEST(Grid, MemoryFootprintFollowsTheDtype) {
  // Every dtype is read in place: 4, 2 and 1 bytes per component.
  EXPECT_EQ(DescriptorGrid::load(write_linear("b1.bin", 1)).data_bytes(), 4u * 4 * 3 * 8 * 4);
  EXPECT_EQ(DescriptorGrid::load(write_linear("b2.bin", 2)).data_bytes(), 2u * 4 * 3 * 8 * 4);
  EXPECT_EQ(DescriptorGrid::load(write_linear("b3.bin", 3)).data_bytes(), 1u * 4 * 3 * 8 * 4);
}

TEST(Grid, LoadedGridOutlivesTheFileBeingReplaced) {
  // The descriptors stay mapped: renaming a new file over the old one (what the writers do)
  // leaves a loaded grid and its copies reading the old data, even once the old name is gone,
  // and the next load reads the new file.
  const std::string path = write_linear("replaced.bin", 3);
  const DescriptorGrid g = DescriptorGrid::load(path);
  const DescriptorGrid copy = g;
  GridSpec s;
  std::vector<float> zeros(linear_values(s).size(), 0.f);
  aerloc::write_grid_file(path, DescriptorGrid(4, 3, 8, 4, s.gt, zeros), GridDtype::kInt8);
  EXPECT_EQ(all_descriptors(DescriptorGrid::load(path)), zeros);
  std::remove(path.c_str());
  EXPECT_EQ(all_descriptors(g), linear_values(s));
  EXPECT_EQ(all_descriptors(copy), linear_values(s));
}

namespace {

// The open file descriptors of this process that refer to `path`.
int descriptors_open_on(const std::string& path) {
  char resolved[4096];
  if (realpath(path.c_str(), resolved) == nullptr) return -1;
  int count = 0;
  DIR* d = opendir("/proc/self/fd");
  while (const dirent* e = readdir(d)) {
    char target[4096];
    const std::string link = std::string("/proc/self/fd/") + e->d_name;
    const ssize_t n = readlink(link.c_str(), target, sizeof target - 1);
    if (n > 0 && std::string(target, static_cast<size_t>(n)) == resolved) ++count;
  }
  closedir(d);
  return count;
}

// A field of /proc/self/status in kB (VmRSS, RssFile, ...).
long status_kb(const std::string& field) {
  std::ifstream in("/proc/self/status");
  std::string line;
  while (std::getline(in, line))
    if (line.rfind(field + ":", 0) == 0) return std::stol(line.substr(field.size() + 1));
  return -1;
}

// Naive trilinear interpolation in double over all_descriptors(g)'s layout, written from the
// definition (paper 1, §V.A; docs/conventions.md): the reference for the reader's fast path.
std::vector<double> reference_interpolation(const std::vector<float>& v, const GridSpec& s, double x, double y,
                                            double yaw) {
  const double fi = (x - s.gt[0]) / s.gt[1], fj = (s.gt[3] - y) / s.gt[1];
  const double fk = std::fmod(std::fmod(yaw / (2 * kPi) * s.orientations, s.orientations) + s.orientations,
                              s.orientations);
  const int i0 = std::min(static_cast<int>(fi), static_cast<int>(s.width) - 2);
  const int j0 = std::min(static_cast<int>(fj), static_cast<int>(s.height) - 2);
  const int k0 = static_cast<int>(fk) % static_cast<int>(s.orientations);
  std::vector<double> out(s.dim, 0.0);
  for (int dj = 0; dj < 2; ++dj)
    for (int di = 0; di < 2; ++di)
      for (int dk = 0; dk < 2; ++dk) {
        const double w = (dj ? fj - j0 : 1 - (fj - j0)) * (di ? fi - i0 : 1 - (fi - i0)) *
                         (dk ? fk - std::floor(fk) : 1 - (fk - std::floor(fk)));
        const size_t node = ((static_cast<size_t>(j0 + dj) * s.width + i0 + di) * s.orientations +
                             (k0 + dk) % s.orientations) * s.dim;
        for (uint32_t d = 0; d < s.dim; ++d) out[d] += w * v[node + d];
      }
  return out;
}

}  // namespace

TEST_P(GridByDtype, MappedReaderMatchesAReferenceInterpolation) {
  // Random values (multiples of the int8 step, so every dtype stores them exactly) on a grid
  // with Θ = 16, D = 16 as python -m train.grid writes; 500 random poses, each compared with
  // the naive interpolation of the same values.
  GridSpec s;
  s.width = 9, s.height = 7, s.orientations = 16, s.dim = 16;
  std::mt19937 rng(11);
  std::uniform_int_distribution<int> q(-127, 127);
  std::vector<float> v(static_cast<size_t>(s.width) * s.height * s.orientations * s.dim);
  for (float& x : v) x = static_cast<float>(kStep * q(rng));
  std::vector<unsigned char> bytes;
  if (GetParam() == 3) {
    bytes = int8_grid_bytes(s, v, kStep);
  } else {
    s.dtype = GetParam();
    bytes = aerloc_test::grid_bytes(s, v);
  }
  const std::string path = aerloc_test::tmp_path(std::to_string(GetParam()) + "_reference.bin");
  aerloc_test::write_bytes(path, bytes);
  const DescriptorGrid g = DescriptorGrid::load(path);
  EXPECT_EQ(all_descriptors(g), v);
  std::uniform_real_distribution<double> ux(1000.0, 1080.0), uy(4940.0, 5000.0), uyaw(-10.0, 10.0);
  float out[16];
  for (int n = 0; n < 500; ++n) {
    const double x = ux(rng), y = uy(rng), yaw = uyaw(rng);
    ASSERT_TRUE(g.interpolate(x, y, yaw, out));
    const std::vector<double> expected = reference_interpolation(v, s, x, y, yaw);
    for (int d = 0; d < 16; ++d) ASSERT_NEAR(out[d], expected[d], 1e-4) << x << " " << y << " " << yaw << " " << d;
  }
}

TEST(Grid, LoadKeepsNoDescriptorOpen) {
  // Only the mapping holds the file: nothing stops it from being renamed over or deleted.
  const std::string path = write_linear("no_fd.bin", 3);
  const DescriptorGrid g = DescriptorGrid::load(path);
  EXPECT_EQ(descriptors_open_on(path), 0);
  float out[4];
  EXPECT_TRUE(g.interpolate(1010.0, 4990.0, 0.3, out));
}

TEST(Grid, LoadLeavesTheDataOutOfResidentMemory) {
  // A 32 MB int8 grid (row by row through GridFileWriter): load() checks every byte, but
  // through pread, so the process's resident memory grows by far less than the file; reading
  // one descriptor brings in a page, not the grid.
  aerloc::GridFileInfo info;
  info.width = 1024, info.height = 128, info.orientations = 16, info.dim = 16;
  info.geotransform = {0.0, 80.0, 0.0, 0.0, 0.0, -80.0};
  info.crs = "EPSG:32618";
  const std::string path = aerloc_test::tmp_path("resident.bin");
  {
    aerloc::GridFileWriter writer(path, info, GridDtype::kInt8);
    std::vector<float> row(static_cast<size_t>(info.width) * 16 * 16);
    for (int j = 0; j < info.height; ++j) {
      for (size_t n = 0; n < row.size(); ++n) row[n] = static_cast<float>((n + j) % 61) - 30.f;
      writer.write_row(row.data());
    }
    writer.commit();
  }
  const long before = status_kb("VmRSS");
  ASSERT_GT(before, 0);
  const DescriptorGrid g = DescriptorGrid::load(path);
  EXPECT_EQ(g.data_bytes(), 32u << 20);
  float d[16];
  g.descriptor(500, 100, 3, d);
  const double step = 32.0 / 127.0, stored = static_cast<double>(((500 * 16 + 3) * 16 + 100) % 61) - 30.0;
  EXPECT_FLOAT_EQ(d[0], static_cast<float>(std::round(stored / step) * step));
  const long growth_kb = status_kb("VmRSS") - before;
  EXPECT_LT(growth_kb, 4 * 1024) << "resident memory grew by " << growth_kb << " kB for a 32 MB grid";
}

TEST(Grid, FileWriterRefusesAnIncompleteGridAndLeavesNothing) {
  const std::string dir = aerloc_test::tmp_path("writer_dir");
  mkdir(dir.c_str(), 0755);
  aerloc::GridFileInfo info;
  info.width = 2, info.height = 2, info.orientations = 1, info.dim = 2;
  info.geotransform = {0.0, 10.0, 0.0, 0.0, 0.0, -10.0};
  const std::vector<float> row(4, 1.f);
  {
    aerloc::GridFileWriter writer(dir + "/grid.bin", info, GridDtype::kFloat32);
    writer.write_row(row.data());
    EXPECT_THROW(writer.commit(), std::logic_error);
  }
  DIR* d = opendir(dir.c_str());
  ASSERT_NE(d, nullptr);
  int entries = 0;
  while (const dirent* e = readdir(d)) entries += e->d_name[0] != '.';
  closedir(d);
  EXPECT_EQ(entries, 0);
  info.geotransform[5] = 10.0;
  EXPECT_THROW(aerloc::GridFileWriter(dir + "/grid.bin", info, GridDtype::kFloat32), std::invalid_argument);
}

TEST(Grid, FileWriterWritesTheFormatByteForByte) {
  // The library's streaming writer against test_util's independent one (docs/grid_format.md).
  GridSpec s;
  const std::vector<float> v = linear_values(s);
  const std::string path = aerloc_test::tmp_path("bytes.bin");
  const std::vector<float> v4 = int4_values(s);
  for (uint32_t dtype : {1u, 2u, 4u}) {
    s.dtype = dtype;
    const std::vector<float>& values = dtype == 4 ? v4 : v;
    const DescriptorGrid g(4, 3, 8, 4, s.gt, values, s.footprint_m, s.radius, static_cast<int>(s.input_px), s.crs,
                           s.sha256);
    aerloc::write_grid_file(path, g, static_cast<GridDtype>(dtype));
    std::ifstream in(path, std::ios::binary);
    const std::vector<unsigned char> written((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    if (dtype == 4) {  // int4_values' −8 steps are clamped to −7 by the writer
      std::vector<float> clamped = v4;
      for (float& x : clamped) x = std::max(x, static_cast<float>(kInt4Step) * -7.f);
      EXPECT_EQ(written, int4_grid_bytes(s, clamped, kInt4Step));
    } else {
      EXPECT_EQ(written, aerloc_test::grid_bytes(s, values)) << dtype;
    }
  }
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
  for (GridDtype dtype : {GridDtype::kFloat32, GridDtype::kFloat16, GridDtype::kInt8, GridDtype::kInt4}) {
    const std::string path =
        aerloc_test::tmp_path("rt_" + std::to_string(static_cast<int>(dtype)) + ".bin");
    aerloc::write_grid_file(path, a, dtype);
    const DescriptorGrid b = DescriptorGrid::load(path);
    EXPECT_EQ(b.file_dtype(), dtype);
    EXPECT_EQ(b.crs(), a.crs());
    EXPECT_EQ(b.model_sha256(), a.model_sha256());
    EXPECT_EQ(b.geotransform(), a.geotransform());
    EXPECT_EQ(b.footprint_m(), a.footprint_m());
    EXPECT_EQ(b.input_px(), a.input_px());
    const std::vector<float> va = all_descriptors(a), vb = all_descriptors(b);
    if (dtype == GridDtype::kFloat32 || dtype == GridDtype::kFloat16) {
      EXPECT_EQ(vb, va);
      continue;
    }
    // int8: quant_scale = radius / 127, int4: 0.3 · radius / √D; the linear values lie within
    // ±7 int4 steps, so every component is within half a step.
    const double step = dtype == GridDtype::kInt8 ? 32.0 / 127.0 : kInt4Step;
    EXPECT_DOUBLE_EQ(b.quant_scale(), step);
    EXPECT_DOUBLE_EQ(aerloc::nominal_quant_scale(dtype, 32.0, 4), step);
    for (size_t n = 0; n < va.size(); ++n) EXPECT_LE(std::fabs(va[n] - vb[n]), 0.5 * step + 1e-5);
  }
}

TEST(Grid, Int8WriterRoundsAndClampsToPlusMinus127Steps) {
  // Below half a step rounds to 0, −3.6 steps to −4, beyond ±radius clamps to ±127 steps.
  const double step = 32.0 / 127.0;
  const std::array<float, 4> d = written_and_read(GridDtype::kInt8, step, "clamp.bin");
  EXPECT_EQ(d[0], 0.f);
  EXPECT_FLOAT_EQ(d[1], static_cast<float>(-4 * step));
  EXPECT_FLOAT_EQ(d[2], 32.f);
  EXPECT_FLOAT_EQ(d[3], -32.f);
}

TEST(Grid, WriterIsAtomic) {
  // The file is created beside its destination and renamed: nothing else is left behind, and
  // a failed write leaves no file.
  const std::string dir = aerloc_test::tmp_path("atomic_dir");
  mkdir(dir.c_str(), 0755);
  const DescriptorGrid a = DescriptorGrid::load(write_linear("atomic_src.bin", 1));
  aerloc::write_grid_file(dir + "/grid.bin", a, GridDtype::kInt8);
  aerloc::write_grid_file(dir + "/grid.bin", a, GridDtype::kFloat16);  // replaces it
  std::vector<std::string> names;
  DIR* d = opendir(dir.c_str());
  ASSERT_NE(d, nullptr);
  while (const dirent* e = readdir(d))
    if (e->d_name[0] != '.') names.push_back(e->d_name);
  closedir(d);
  EXPECT_EQ(names, std::vector<std::string>{"grid.bin"});
  EXPECT_EQ(DescriptorGrid::load(dir + "/grid.bin").file_dtype(), GridDtype::kFloat16);
  try {
    aerloc::write_grid_file(dir + "/no_such_dir/grid.bin", a);
    FAIL() << "expected an exception";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("no_such_dir/grid.bin"), std::string::npos) << e.what();
  }
}

TEST(Grid, WriterRejectsNonFiniteValues) {
  GridSpec s;
  std::vector<float> v = linear_values(s);
  v[5] = std::numeric_limits<float>::quiet_NaN();
  EXPECT_THROW(aerloc::write_grid_file(aerloc_test::tmp_path("nan.bin"), DescriptorGrid(4, 3, 8, 4, s.gt, v)),
               std::invalid_argument);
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

TEST(GridErrors, TruncatedInt8DataIsRefusedBeforeMapping) {
  // A header that promises data the file does not have: refused from the size alone, for any
  // amount missing (all of it, most of it, one byte).
  const auto good = linear_bytes(3);
  for (size_t keep : {size_t{512}, size_t{600}, good.size() - 1}) {
    const std::vector<unsigned char> bytes(good.begin(), good.begin() + static_cast<long>(keep));
    const std::string msg = write_bytes_error("truncated_int8.bin", bytes);
    EXPECT_NE(msg.find("truncated"), std::string::npos) << keep << ": " << msg;
    EXPECT_NE(msg.find("expected " + std::to_string(good.size())), std::string::npos) << msg;
  }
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
  for (uint32_t dtype : {0u, 5u}) {
    auto bytes = linear_bytes(1);
    aerloc_test::put32(bytes, 32, dtype);
    EXPECT_NE(write_bytes_error("bad_dtype.bin", bytes).find("bad dtype " + std::to_string(dtype)),
              std::string::npos);
  }
}

TEST(GridErrors, BadRadius) {
  for (double r : {0.0, -32.0, std::numeric_limits<double>::quiet_NaN(), 1e300}) {
    auto bytes = linear_bytes(1);
    aerloc_test::put64f(bytes, 96, r);
    const std::string msg = write_bytes_error("bad_radius.bin", bytes);
    EXPECT_NE(msg.find("bad radius"), std::string::npos) << r << ": " << msg;
  }
}

TEST(GridErrors, BadQuantScale) {
  // Not positive, not finite, or far from radius / 127 (1.29e161: a fuzzer's grid decoded to ±inf).
  for (double q : {0.0, -0.25, std::numeric_limits<double>::quiet_NaN(),
                   std::numeric_limits<double>::infinity(), 1.29e161, 3 * 32.0 / 127.0}) {
    auto bytes = linear_bytes(3);
    aerloc_test::put64f(bytes, 304, q);
    const std::string msg = write_bytes_error("bad_quant.bin", bytes);
    EXPECT_NE(msg.find("quant_scale"), std::string::npos) << q << ": " << msg;
    EXPECT_EQ(msg.find('\n'), std::string::npos);
  }
  // int4's nominal step is 0.3 · radius / √D: the int8 step is far from it.
  for (double q : {0.0, 32.0 / 127.0, 3 * kInt4Step}) {
    GridSpec s;
    auto bytes = int4_grid_bytes(s, int4_values(s), kInt4Step);
    aerloc_test::put64f(bytes, 304, q);
    const std::string msg = write_bytes_error("bad_quant4.bin", bytes);
    EXPECT_NE(msg.find("quant_scale"), std::string::npos) << q << ": " << msg;
  }
  // float32 and float16 ignore the field.
  auto bytes = linear_bytes(1);
  aerloc_test::put64f(bytes, 304, -1.0);
  EXPECT_EQ(write_bytes_error("f32_quant.bin", bytes), "");
}

TEST(GridErrors, Int8SizeFollowsTheDtype) {
  // An int8 header over float32-sized data is trailing bytes, not a valid file.
  auto bytes = linear_bytes(1);
  aerloc_test::put32(bytes, 32, 3);
  aerloc_test::put64f(bytes, 304, kStep);
  EXPECT_NE(write_bytes_error("int8_size.bin", bytes).find("trailing bytes"), std::string::npos);
  // And an int4 header over int8-sized data.
  bytes = linear_bytes(3);
  aerloc_test::put32(bytes, 32, 4);
  aerloc_test::put64f(bytes, 304, kInt4Step);
  EXPECT_NE(write_bytes_error("int4_size.bin", bytes).find("trailing bytes"), std::string::npos);
}

TEST(GridErrors, NonFiniteFloatValues) {
  GridSpec s;
  std::vector<float> v = linear_values(s);
  v[7] = std::numeric_limits<float>::infinity();
  for (uint32_t dtype : {1u, 2u}) {
    s.dtype = dtype;
    EXPECT_NE(write_bytes_error("inf.bin", aerloc_test::grid_bytes(s, v)).find("non-finite"), std::string::npos);
  }
}

TEST(GridErrors, DirectoryIsNotAGrid) {
  const std::string msg = load_error(AERLOC_TEST_TMP_DIR);
  EXPECT_NE(msg.find("not a regular file"), std::string::npos) << msg;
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
