// Copyright aerloc authors.
//
// Helpers shared by the C++ tests: an independent writer of the grid file format (so that the
// reader is checked against docs/grid_format.md, not against the library's own writer), and
// the dataset's aerial photos.
#pragma once

#include <zlib.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iterator>
#include <map>
#include <memory>
#include <random>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <string>
#include <vector>

#include "aerloc/camera_view.hpp"
#include "aerloc/grid.hpp"
#include "aerloc/terrain_map.hpp"

namespace aerloc_test {

struct GridSpec {
  uint32_t width = 4, height = 3, orientations = 8, dim = 4;
  uint32_t dtype = 1;  // 1 float32, 2 float16
  std::array<double, 6> gt{1000.0, 10.0, 0.0, 5000.0, 0.0, -10.0};
  double footprint_m = 115.2;
  double radius = 32.0;
  uint32_t input_px = 64;
  std::string sha256 = "0123456789abcdef0123456789abcdef0123456789abcdef0123456789abcdef";
  std::string crs = "EPSG:32618";
};

inline void put32(std::vector<unsigned char>& b, size_t off, uint32_t v) {
  for (int n = 0; n < 4; ++n) b[off + n] = static_cast<unsigned char>(v >> (8 * n));
}
inline void put64f(std::vector<unsigned char>& b, size_t off, double v) {
  uint64_t bits;
  std::memcpy(&bits, &v, 8);
  for (int n = 0; n < 8; ++n) b[off + n] = static_cast<unsigned char>(bits >> (8 * n));
}

/// The bytes of a grid file; `values` is [j][i][k][d] (float; converted to half for dtype 2).
inline std::vector<unsigned char> grid_bytes(const GridSpec& s, const std::vector<float>& values) {
  const size_t item = s.dtype == 2 ? 2 : 4;
  std::vector<unsigned char> data(values.size() * item);
  for (size_t n = 0; n < values.size(); ++n) {
    if (item == 4) {
      uint32_t bits;
      std::memcpy(&bits, &values[n], 4);
      for (int b = 0; b < 4; ++b) data[4 * n + b] = static_cast<unsigned char>(bits >> (8 * b));
    } else {
      const uint16_t h = aerloc::float_to_half(values[n]);
      data[2 * n] = static_cast<unsigned char>(h & 0xff);
      data[2 * n + 1] = static_cast<unsigned char>(h >> 8);
    }
  }
  std::vector<unsigned char> out(512, 0);
  std::memcpy(out.data(), "AERLGRID", 8);
  put32(out, 8, 1);
  put32(out, 12, 512);
  put32(out, 16, s.width);
  put32(out, 20, s.height);
  put32(out, 24, s.orientations);
  put32(out, 28, s.dim);
  put32(out, 32, s.dtype);
  put32(out, 36, static_cast<uint32_t>(crc32(0L, data.data(), static_cast<uInt>(data.size()))));
  for (int n = 0; n < 6; ++n) put64f(out, 40 + 8 * n, s.gt[n]);
  put64f(out, 88, s.footprint_m);
  put64f(out, 96, s.radius);
  put32(out, 104, s.input_px);
  std::memcpy(out.data() + 112, s.sha256.data(), std::min<size_t>(64, s.sha256.size()));
  std::memcpy(out.data() + 176, s.crs.data(), std::min<size_t>(127, s.crs.size()));
  out.insert(out.end(), data.begin(), data.end());
  return out;
}

inline void write_bytes(const std::string& path, const std::vector<unsigned char>& bytes) {
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  f.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
}

inline std::string tmp_path(const std::string& name) {
  return std::string(AERLOC_TEST_TMP_DIR) + "/" + name;
}

/// The ONNX file `base` with `props` appended as metadata_props entries, written to
/// tmp_path(name): a protobuf message may end with more fields of a repeated field, so the
/// result is a valid ModelProto (docs/model_format.md). `base` should have no metadata of its
/// own (a repeated key is rejected).
inline std::string model_with_metadata(const std::string& base, const std::map<std::string, std::string>& props,
                                       const std::string& name) {
  std::ifstream in(base, std::ios::binary);
  std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  auto len = [](size_t n) {  // varint
    std::string s;
    for (; n > 0x7f; n >>= 7) s.push_back(static_cast<char>((n & 0x7f) | 0x80));
    return s + static_cast<char>(n);
  };
  for (const auto& [key, value] : props) {
    const std::string e = "\x0a" + len(key.size()) + key + "\x12" + len(value.size()) + value;
    bytes += "\x72" + len(e.size()) + e;  // field 14, length-delimited
  }
  const std::string path = tmp_path(name);
  std::ofstream(path, std::ios::binary | std::ios::trunc) << bytes;
  return path;
}

/// The pix2pix-maps val split: $AERLOC_DATA/val when set (as for the Python tools), else the
/// data beside the checkout (AERLOC_DATASET_DIR, ../shared/data/pix2pix-maps/val).
inline std::string dataset_dir() {
  const char* root = std::getenv("AERLOC_DATA");
  return root != nullptr && *root != '\0' ? std::string(root) + "/val" : std::string(AERLOC_DATASET_DIR);
}

/// The aerial (left) half of a pix2pix-maps sample, or empty if the dataset is absent.
inline cv::Mat load_aerial(const std::string& name = "1.jpg") {
  const cv::Mat pair = cv::imread(dataset_dir() + "/" + name, cv::IMREAD_COLOR);
  if (pair.empty() || pair.cols < 2 * pair.rows - 2) return {};
  return pair(cv::Rect(0, 0, pair.cols / 2, pair.rows)).clone();
}

/// Aircraft motion between two frames, in the body frame at t−1 (docs/conventions.md).
struct Motion {
  double forward, left, dyaw;
};

/// Grey size × size frames of `aerial` (a north-up raster at `gsd` m/px, corner at (0, 0)) seen
/// from p1 = the raster's centre with yaw1 and from p2 = p1 + R(yaw1)(forward, left), yaw1 +
/// dyaw; frame 2 at `scale` times frame 1's ground sample distance `gsd` (an altitude change:
/// scale 1.1 = 10 % higher). For the odometry tests. The second form renders frames of any
/// `size` at `frame_gsd` m/px from the raster at `gsd`.
inline void render_motion_pair(const cv::Mat& aerial, double gsd, const cv::Size& size,
                               double frame_gsd, double yaw1, const Motion& m, cv::Mat* f1,
                               cv::Mat* f2, double scale = 1.0) {
  const double x1 = aerial.cols / 2 * gsd, y1 = -aerial.rows / 2 * gsd;
  const double x2 = x1 + std::cos(yaw1) * m.forward - std::sin(yaw1) * m.left;
  const double y2 = y1 + std::sin(yaw1) * m.forward + std::cos(yaw1) * m.left;
  const cv::Mat c1 = aerloc::render_camera_view({aerial, 0, 0, gsd}, x1, y1, yaw1, size, frame_gsd);
  const cv::Mat c2 = aerloc::render_camera_view({aerial, 0, 0, gsd}, x2, y2, yaw1 + m.dyaw, size,
                                                frame_gsd * scale);
  cv::cvtColor(c1, *f1, cv::COLOR_BGR2GRAY);
  cv::cvtColor(c2, *f2, cv::COLOR_BGR2GRAY);
}

inline void render_motion_pair(const cv::Mat& aerial, double gsd, int size, double yaw1,
                               const Motion& m, cv::Mat* f1, cv::Mat* f2, double scale = 1.0) {
  render_motion_pair(aerial, gsd, cv::Size(size, size), gsd, yaw1, m, f1, f2, scale);
}

/// A frame pair that shows the ground only in part: 256-px frames of motion `m` over 1.jpg
/// (render_motion_pair, yaw 0.3 rad), whose left 140 columns (55%) are in both frames the same
/// part of 3.jpg: a textured part that does not move with the ground (the blank or stale part of
/// a partial view), which an odometry that matched it would read as standing still. Returns the
/// mask of the rest (CV_8UC1, 255 where the frames show ground); empty when the dataset is missing.
inline cv::Mat render_partly_static_pair(double gsd, const Motion& m, cv::Mat* f1, cv::Mat* f2) {
  const cv::Mat aerial = load_aerial("1.jpg"), texture = load_aerial("3.jpg");
  if (aerial.empty() || texture.empty()) return {};
  render_motion_pair(aerial, gsd, 256, 0.3, m, f1, f2);
  const cv::Rect left(0, 0, 140, f1->rows);
  cv::Mat patch;
  cv::cvtColor(texture(left), patch, cv::COLOR_BGR2GRAY);
  patch.copyTo((*f1)(left));
  patch.copyTo((*f2)(left));
  cv::Mat mask(f1->size(), CV_8UC1, cv::Scalar(255));
  mask(left).setTo(0);
  return mask;
}

/// Class names of patchwork_terrain_map(), in index order.
inline const std::vector<std::string>& patchwork_class_names() {
  static const std::vector<std::string> names{"building", "road", "vegetation", "water"};
  return names;
}

/// A 400 m × 400 m terrain map of 2 m cells for the terrain measurement models' tests: road,
/// with random rectangles of every class 10–60 m across, and one object per building
/// rectangle at its centre.
inline std::shared_ptr<const aerloc::TerrainMap> patchwork_terrain_map() {
  const int n = 200;
  std::vector<uint8_t> cls(n * n, 1);
  std::vector<aerloc::MapObject> objects;
  std::mt19937 rng(11);
  std::uniform_int_distribution<int> pos(0, n - 1), size(5, 30), klass(0, 3);
  for (int r = 0; r < 150; ++r) {
    const int c0 = pos(rng), r0 = pos(rng), w = size(rng), h = size(rng), k = klass(rng);
    for (int row = r0; row < std::min(n, r0 + h); ++row)
      for (int col = c0; col < std::min(n, c0 + w); ++col) cls[row * n + col] = static_cast<uint8_t>(k);
    if (k == 0) objects.push_back({2.0 * (c0 + w / 2.0), 400.0 - 2.0 * (r0 + h / 2.0)});
  }
  return std::make_shared<const aerloc::TerrainMap>(n, n, 4, std::array<double, 6>{0.0, 2.0, 0.0, 400.0, 0.0, -2.0},
                                                    std::move(cls), std::move(objects), patchwork_class_names());
}

}  // namespace aerloc_test
