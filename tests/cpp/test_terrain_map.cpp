// Copyright aerloc authors.
#include "aerloc/terrain_map.hpp"

#include <gtest/gtest.h>
#include <zlib.h>

#include <cmath>
#include <fstream>
#include <limits>
#include <random>
#include <stdexcept>

#include "test_util.hpp"

namespace {

using aerloc_test::put32;
using aerloc_test::put64f;

// An independent writer of docs/terrain_map_format.md, so that the reader is checked against
// the document.
struct TmapSpec {
  uint32_t width = 5, height = 4, classes = 3;
  std::array<double, 6> gt{1000.0, 2.0, 0.0, 5000.0, 0.0, -2.0};
  std::vector<uint8_t> cls;  // default: (row + col) % classes
  std::vector<aerloc::MapObject> objects{{1001.0, 4999.0}, {1009.5, 4992.25}};
  std::vector<std::string> names{"building", "road", "water"};
  std::string crs = "EPSG:32618", object_class = "building", sha = std::string(64, 'a');
};

std::vector<unsigned char> tmap_bytes(const TmapSpec& s) {
  std::vector<unsigned char> body;
  for (uint32_t r = 0; r < s.height; ++r)
    for (uint32_t c = 0; c < s.width; ++c)
      body.push_back(s.cls.empty() ? static_cast<uint8_t>((r + c) % s.classes) : s.cls[r * s.width + c]);
  for (const aerloc::MapObject& o : s.objects) {
    std::vector<unsigned char> xy(16);
    put64f(xy, 0, o.x);
    put64f(xy, 8, o.y);
    body.insert(body.end(), xy.begin(), xy.end());
  }
  std::vector<unsigned char> out(1024, 0);
  std::memcpy(out.data(), "AERLTMAP", 8);
  put32(out, 8, 1);
  put32(out, 12, 1024);
  put32(out, 16, s.width);
  put32(out, 20, s.height);
  put32(out, 24, s.classes);
  put32(out, 28, static_cast<uint32_t>(crc32(0L, body.data(), static_cast<uInt>(body.size()))));
  for (int n = 0; n < 6; ++n) put64f(out, 32 + 8 * n, s.gt[n]);
  const uint64_t n_obj = s.objects.size();
  for (int b = 0; b < 8; ++b) out[80 + b] = static_cast<unsigned char>(n_obj >> (8 * b));
  std::memcpy(out.data() + 88, s.crs.data(), s.crs.size());
  for (size_t k = 0; k < s.names.size(); ++k) std::memcpy(out.data() + 216 + 32 * k, s.names[k].data(), s.names[k].size());
  std::memcpy(out.data() + 472, s.object_class.data(), s.object_class.size());
  std::memcpy(out.data() + 504, s.sha.data(), s.sha.size());
  out.insert(out.end(), body.begin(), body.end());
  return out;
}

std::string write_tmap(const std::vector<unsigned char>& bytes, const std::string& name) {
  const std::string path = aerloc_test::tmp_path(name);
  aerloc_test::write_bytes(path, bytes);
  return path;
}

// The message of the error loading `bytes`, or "" when it loads.
std::string load_error(const std::vector<unsigned char>& bytes) {
  const std::string path = write_tmap(bytes, "bad.tmap");
  try {
    aerloc::TerrainMap::load(path);
  } catch (const std::runtime_error& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find(path), std::string::npos) << msg;
    EXPECT_EQ(msg.find('\n'), std::string::npos) << msg;
    return msg;
  }
  return "";
}

// Recomputes the crc32 of a tampered file, so that a later check is what rejects it.
void fix_crc(std::vector<unsigned char>& bytes) {
  put32(bytes, 28, static_cast<uint32_t>(crc32(0L, bytes.data() + 1024, static_cast<uInt>(bytes.size() - 1024))));
}

}  // namespace

TEST(TerrainMap, LoadsWhatTheFormatDocumentSays) {
  const TmapSpec s;
  const aerloc::TerrainMap m = aerloc::TerrainMap::load(write_tmap(tmap_bytes(s), "ok.tmap"));
  EXPECT_EQ(m.width(), 5);
  EXPECT_EQ(m.height(), 4);
  EXPECT_EQ(m.classes(), 3);
  EXPECT_DOUBLE_EQ(m.cell_size(), 2.0);
  EXPECT_EQ(m.class_names(), s.names);
  EXPECT_EQ(m.class_index("water"), 2);
  EXPECT_EQ(m.class_index("vegetation"), -1);
  EXPECT_EQ(m.object_class(), "building");
  EXPECT_EQ(m.crs(), "EPSG:32618");
  EXPECT_EQ(m.decoding_sha256(), s.sha);
  const aerloc::Bounds b = m.bounds();
  EXPECT_DOUBLE_EQ(b.min_x, 1000.0);
  EXPECT_DOUBLE_EQ(b.max_x, 1010.0);
  EXPECT_DOUBLE_EQ(b.min_y, 4992.0);
  EXPECT_DOUBLE_EQ(b.max_y, 5000.0);
  // On the raster: the cells' half-open extent, as class_at() reads it.
  EXPECT_TRUE(m.contains(1000.0, 5000.0));
  EXPECT_TRUE(m.contains(1009.99, 4992.01));
  EXPECT_FALSE(m.contains(1010.0, 4996.0));
  EXPECT_FALSE(m.contains(1005.0, 4992.0));
  EXPECT_FALSE(m.contains(999.99, 4996.0));
  EXPECT_FALSE(m.contains(std::nan(""), 4996.0));
  // Pixel-corner convention: cell (col, row) spans x ∈ [1000 + 2 col, +2), y ∈ (5000 − 2 (row+1), 5000 − 2 row].
  for (int row = 0; row < 4; ++row)
    for (int col = 0; col < 5; ++col) {
      EXPECT_EQ(m.class_at(1000.0 + 2 * col + 1.0, 5000.0 - 2 * row - 1.0), (row + col) % 3);
      EXPECT_EQ(m.class_data()[row * 5 + col], (row + col) % 3);
    }
  EXPECT_EQ(m.class_at(1000.0, 5000.0), 0);      // top-left corner belongs to cell (0, 0)
  EXPECT_EQ(m.class_at(1001.999, 4998.001), 0);  // still cell (0, 0)
  EXPECT_EQ(m.class_at(1002.0, 4999.0), 1);      // cell (1, 0)
  EXPECT_EQ(m.class_at(999.99, 4999.0), -1);
  EXPECT_EQ(m.class_at(1010.0, 4999.0), -1);
  EXPECT_EQ(m.class_at(1001.0, 5000.01), -1);
  EXPECT_EQ(m.class_at(1001.0, 4992.0), -1);
  EXPECT_EQ(m.class_at(std::nan(""), 4999.0), -1);
  ASSERT_EQ(m.objects().size(), 2u);
  // Both objects are found; the index keeps their coordinates exactly.
  EXPECT_EQ(m.count_objects(1005.0, 4996.0, 0.0, 10.0), 2);
  EXPECT_EQ(m.count_objects(1001.0, 4999.0, 0.0, 0.5), 1);
  EXPECT_EQ(m.count_objects(1009.5, 4992.25, 1.0, 0.01), 1);
}

TEST(TerrainMap, RejectsBadFilesWithOneLineErrors) {
  const TmapSpec s;
  const std::vector<unsigned char> good = tmap_bytes(s);
  EXPECT_EQ(load_error(good), "");

  auto with = [&](auto edit) {
    std::vector<unsigned char> b = good;
    edit(b);
    return load_error(b);
  };
  EXPECT_NE(with([](auto& b) { b[3] = 'X'; }).find("bad magic"), std::string::npos);
  EXPECT_NE(with([](auto& b) { put32(b, 8, 2); }).find("version 2"), std::string::npos);
  EXPECT_NE(with([](auto& b) { put32(b, 12, 512); }).find("header size"), std::string::npos);
  EXPECT_NE(with([](auto& b) { put32(b, 24, 0); }).find("C=0"), std::string::npos);
  EXPECT_NE(with([](auto& b) { put32(b, 24, 9); }).find("C=9"), std::string::npos);
  EXPECT_NE(with([](auto& b) { put32(b, 16, 0); }).find("dimensions"), std::string::npos);
  EXPECT_NE(with([](auto& b) { put64f(b, 32 + 8 * 5, -3.0); }).find("north-up"), std::string::npos);
  EXPECT_NE(with([](auto& b) { put64f(b, 32 + 8 * 2, 0.1); }).find("north-up"), std::string::npos);
  EXPECT_NE(with([](auto& b) { put64f(b, 32, std::nan("")); }).find("north-up"), std::string::npos);
  EXPECT_NE(with([](auto& b) { b.pop_back(); }).find("truncated"), std::string::npos);
  EXPECT_NE(with([](auto& b) { b.push_back(0); }).find("trailing"), std::string::npos);
  EXPECT_NE(with([](auto& b) { b.resize(100); }).find("truncated header"), std::string::npos);
  EXPECT_NE(with([](auto& b) { b[80] = 3; }).find("does not match header"), std::string::npos);
  EXPECT_NE(with([](auto& b) { b[1024 + 7] ^= 1; }).find("crc32 mismatch"), std::string::npos);
  // A class value ≥ C: cell (col 2, row 1) = 3 with C = 3, crc made consistent.
  const std::string bad_class = with([](auto& b) {
    b[1024 + 1 * 5 + 2] = 3;
    fix_crc(b);
  });
  EXPECT_NE(bad_class.find("class raster holds 3 at row 1, column 2"), std::string::npos) << bad_class;
  const std::string bad_object = with([](auto& b) {
    put64f(b, 1024 + 20 + 16 + 8, std::numeric_limits<double>::infinity());
    fix_crc(b);
  });
  EXPECT_NE(bad_object.find("object 1"), std::string::npos) << bad_object;

  try {
    aerloc::TerrainMap::load(aerloc_test::tmp_path("no_such.tmap"));
    ADD_FAILURE() << "a missing file loaded";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("cannot open"), std::string::npos) << e.what();
  }
  EXPECT_THROW(aerloc::TerrainMap::load(AERLOC_TEST_TMP_DIR), std::runtime_error);  // a directory
}

TEST(TerrainMap, InMemoryConstructorChecksItsInput) {
  const std::array<double, 6> gt{0.0, 1.0, 0.0, 10.0, 0.0, -1.0};
  EXPECT_NO_THROW(aerloc::TerrainMap(2, 2, 2, gt, {0, 1, 1, 0}, {}));
  EXPECT_THROW(aerloc::TerrainMap(2, 2, 2, gt, {0, 1, 2, 0}, {}), std::invalid_argument);  // 2 ≥ C
  EXPECT_THROW(aerloc::TerrainMap(2, 2, 2, gt, {0, 1, 1}, {}), std::invalid_argument);     // size
  EXPECT_THROW(aerloc::TerrainMap(2, 2, 9, gt, {0, 1, 1, 0}, {}), std::invalid_argument);  // C > 8
  EXPECT_THROW(aerloc::TerrainMap(2, 2, 2, {0.0, 1.0, 0.0, 10.0, 0.0, 1.0}, {0, 1, 1, 0}, {}),
               std::invalid_argument);  // south-up
  EXPECT_THROW(aerloc::TerrainMap(2, 2, 2, gt, {0, 1, 1, 0}, {}, {"a"}), std::invalid_argument);
  EXPECT_THROW(aerloc::TerrainMap(2, 2, 2, gt, {0, 1, 1, 0}, {{std::nan(""), 0.0}}), std::invalid_argument);
  EXPECT_THROW(aerloc::TerrainMap(2, 2, 2, gt, {0, 1, 1, 0}, {}, {}, "building", "", "", 0.0),
               std::invalid_argument);  // bucket size
}

TEST(TerrainMap, CountsObjectsInTheRotatedFootprint) {
  // One object 13 m east of the centre; a 20 m square reaches 10 m along its axes, 14.1 m
  // along its diagonals.
  const std::array<double, 6> gt{0.0, 1.0, 0.0, 100.0, 0.0, -1.0};
  const aerloc::TerrainMap m(100, 100, 1, gt, std::vector<uint8_t>(10000, 0), {{63.0, 50.0}});
  const double pi = 3.14159265358979323846;
  EXPECT_EQ(m.count_objects(50.0, 50.0, 0.0, 20.0), 0);
  EXPECT_EQ(m.count_objects(50.0, 50.0, pi / 4, 20.0), 1);   // on the diagonal
  EXPECT_EQ(m.count_objects(50.0, 50.0, -pi / 4, 20.0), 1);
  EXPECT_EQ(m.count_objects(50.0, 50.0, pi / 2, 20.0), 0);
  EXPECT_EQ(m.count_objects(50.0, 50.0, pi / 2, 26.0), 1);   // the edge is inside
  EXPECT_EQ(m.count_objects(50.0, 50.0, 0.3, 0.0), 0);
}

TEST(TerrainMap, ObjectCountsMatchBruteForceForAnyBucketSize) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> coord(0.0, 1000.0), pos(-100.0, 1100.0), yaw(-4.0, 4.0),
      side(1.0, 300.0);
  std::vector<aerloc::MapObject> objects(3000);
  for (auto& o : objects) o = {coord(rng), coord(rng)};
  objects.push_back({0.0, 0.0});  // on the index's edges
  objects.push_back({1000.0, 1000.0});
  const std::array<double, 6> gt{0.0, 10.0, 0.0, 1000.0, 0.0, -10.0};
  for (double bucket : {3.0, 25.0, 2000.0}) {
    const aerloc::TerrainMap m(100, 100, 1, gt, std::vector<uint8_t>(10000, 0), objects, {}, "building",
                               "", "", bucket);
    for (int q = 0; q < 300; ++q) {
      const double x = pos(rng), y = pos(rng), a = yaw(rng), s = side(rng);
      // docs/conventions.md: the body axes at yaw are forward (cos, sin), left (−sin, cos).
      int expected = 0;
      for (const auto& o : objects) {
        const double f = (o.x - x) * std::cos(a) + (o.y - y) * std::sin(a);
        const double l = -(o.x - x) * std::sin(a) + (o.y - y) * std::cos(a);
        expected += std::abs(f) <= s / 2 && std::abs(l) <= s / 2;
      }
      ASSERT_EQ(m.count_objects(x, y, a, s), expected) << "bucket " << bucket << " query " << q;
    }
  }
}

namespace {

// Random classes in every cell (the worst case for placement), 8 classes, 3 m cells.
aerloc::TerrainMap random_map(int n) {
  std::mt19937 rng(9);
  std::uniform_int_distribution<int> klass(0, 7);
  std::vector<uint8_t> cls(static_cast<size_t>(n) * n);
  for (auto& c : cls) c = static_cast<uint8_t>(klass(rng));
  return aerloc::TerrainMap(n, n, 8, {100.0, 3.0, 0.0, 900.0, 0.0, -3.0}, std::move(cls), {});
}

std::vector<std::array<double, 2>> random_points(int count) {
  std::mt19937 rng(10);
  std::uniform_real_distribution<double> u(-0.5, 0.5);
  std::vector<std::array<double, 2>> points(count);
  for (auto& p : points) p = {u(rng), u(rng)};
  points.push_back({-0.5, -0.5});  // the corners
  points.push_back({0.5, 0.5});
  return points;
}

}  // namespace

TEST(FootprintSampler, PlacesPointsAsDocumented) {
  const aerloc::TerrainMap m = random_map(200);  // 600 m
  const std::vector<std::array<double, 2>> points = random_points(200);
  const int bins = 90;
  aerloc::FootprintSampler sampler(m, points, bins);
  const double f = 80.0;
  sampler.set_footprint(f);
  EXPECT_EQ(sampler.size(), points.size());
  std::mt19937 rng(12);
  std::uniform_real_distribution<double> pos(40.0, 1060.0), yaw(-10.0, 10.0);
  std::vector<uint8_t> got(points.size());
  for (int t = 0; t < 300; ++t) {
    const double x = t == 0 ? 400.0 : pos(rng) - 100.0 * (t % 2), y = t == 0 ? 500.0 : pos(rng), a = yaw(rng);
    sampler.sample(x, y, a, got.data());
    // The rule of the header, written out: the particle's cell, the nearest yaw bin, each
    // offset (forward −v·F, left −u·F, rotated by the bin's yaw) rounded to whole cells.
    const int col = static_cast<int>(std::floor((x - 100.0) / 3.0)), row = static_cast<int>(std::floor((900.0 - y) / 3.0));
    const long k = ((std::lround(a * bins / (2 * 3.14159265358979323846)) % bins) + bins) % bins;
    const double q = k * (2 * 3.14159265358979323846 / bins);
    for (size_t p = 0; p < points.size(); ++p) {
      const double fwd = -points[p][1] * f / 3.0, left = -points[p][0] * f / 3.0;
      const int c = col + static_cast<int>(std::lround(std::cos(q) * fwd - std::sin(q) * left));
      const int r = row + static_cast<int>(std::lround(-(std::sin(q) * fwd + std::cos(q) * left)));
      const int want = c >= 0 && c < 200 && r >= 0 && r < 200 ? m.class_data()[r * 200 + c] : 8;
      ASSERT_EQ(got[p], want) << "pose " << t << " point " << p;
    }
  }
  // Far away or not finite: every point is off the map.
  for (const auto& pose : std::vector<std::array<double, 3>>{{-1e9, 500, 0}, {400, 1e300, 0}, {400, 500, std::nan("")}}) {
    sampler.sample(pose[0], pose[1], pose[2], got.data());
    for (const uint8_t c : got) ASSERT_EQ(c, 8);
  }
}

TEST(FootprintSampler, SampledCellsLieNextToTheExactPoints) {
  // Classes that encode the column (mod 8): the sampled class says how far the sampled cell is
  // from the cell under the exact point. Along each axis: one cell, plus at most r·π/bins =
  // 57 m · π/360 = 0.5 m here (a cell is 1 m), so never more than 2 cells.
  const int n = 400;
  std::vector<uint8_t> by_col(static_cast<size_t>(n) * n), by_row(by_col.size());
  for (int r = 0; r < n; ++r)
    for (int c = 0; c < n; ++c) by_col[r * n + c] = static_cast<uint8_t>(c % 8), by_row[r * n + c] = static_cast<uint8_t>(r % 8);
  const std::array<double, 6> gt{0.0, 1.0, 0.0, 400.0, 0.0, -1.0};
  const aerloc::TerrainMap cols(n, n, 8, gt, by_col, {}), rows(n, n, 8, gt, by_row, {});
  const std::vector<std::array<double, 2>> points = random_points(300);
  aerloc::FootprintSampler sc(cols, points), sr(rows, points);
  sc.set_footprint(80.0);
  sr.set_footprint(80.0);
  std::mt19937 rng(13);
  std::uniform_real_distribution<double> pos(100.0, 300.0), yaw(-3.2, 3.2);
  std::vector<uint8_t> gc(points.size()), gr(points.size());
  int within_one = 0, total = 0;
  for (int t = 0; t < 200; ++t) {
    const double x = pos(rng), y = pos(rng), a = yaw(rng);
    sc.sample(x, y, a, gc.data());
    sr.sample(x, y, a, gr.data());
    for (size_t p = 0; p < points.size(); ++p) {
      const double fwd = -points[p][1] * 80.0, left = -points[p][0] * 80.0;  // docs/conventions.md
      const double gx = x + std::cos(a) * fwd - std::sin(a) * left, gy = y + std::sin(a) * fwd + std::cos(a) * left;
      const int dc = ((gc[p] - static_cast<int>(std::floor(gx)) % 8) + 12) % 8 - 4;  // in [−4, 3]
      const int dr = ((gr[p] - static_cast<int>(std::floor(400.0 - gy)) % 8) + 12) % 8 - 4;
      ASSERT_LE(std::abs(dc), 2) << t << " " << p;
      ASSERT_LE(std::abs(dr), 2) << t << " " << p;
      within_one += std::abs(dc) <= 1 && std::abs(dr) <= 1;
      ++total;
    }
  }
  EXPECT_GT(within_one, 0.98 * total);
}

TEST(FootprintSampler, RejectsBadInput) {
  const aerloc::TerrainMap m = random_map(10);
  EXPECT_THROW(aerloc::FootprintSampler(m, {}), std::invalid_argument);
  EXPECT_THROW(aerloc::FootprintSampler(m, {{0.6, 0.0}}), std::invalid_argument);
  EXPECT_THROW(aerloc::FootprintSampler(m, {{0.0, 0.0}}, 0), std::invalid_argument);
  aerloc::FootprintSampler s(m, {{0.0, 0.0}});
  EXPECT_THROW(s.set_footprint(0.0), std::invalid_argument);
  EXPECT_THROW(s.set_footprint(1e6), std::invalid_argument);  // wider than 32767 cells
}

TEST(TerrainMap, ReadsTheDemoMapWrittenByPython) {
  // demo/terrain.tmap comes from python -m train.terrain_map: the two sides agree on the format.
  if (!std::ifstream(AERLOC_DEMO_TMAP).good()) FAIL() << AERLOC_DEMO_TMAP << " not found";
  const aerloc::TerrainMap m = aerloc::TerrainMap::load(AERLOC_DEMO_TMAP);
  EXPECT_GE(m.class_index("building"), 0);
  EXPECT_EQ(m.object_class(), "building");
  EXPECT_EQ(m.crs(), "EPSG:32618");
  const aerloc::Bounds b = m.bounds();
  // Every object lies on the raster, and one footprint covering it all counts them all.
  for (const aerloc::MapObject& o : m.objects()) {
    ASSERT_GE(o.x, b.min_x);
    ASSERT_LE(o.x, b.max_x);
    ASSERT_GE(o.y, b.min_y);
    ASSERT_LE(o.y, b.max_y);
  }
  const double side = 2 * std::max(b.max_x - b.min_x, b.max_y - b.min_y);
  EXPECT_EQ(m.count_objects((b.min_x + b.max_x) / 2, (b.min_y + b.max_y) / 2, 0.3, side),
            static_cast<int>(m.objects().size()));
  // Building centroids mostly fall on building cells.
  int on_building = 0;
  for (const aerloc::MapObject& o : m.objects()) on_building += m.class_at(o.x, o.y) == m.class_index("building");
  EXPECT_GT(on_building, 0.5 * m.objects().size());
}
