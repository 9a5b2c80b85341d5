// Copyright aerloc authors.
#include "aerloc/terrain_map.hpp"

#include <gtest/gtest.h>
#include <zlib.h>

#include <cmath>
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
