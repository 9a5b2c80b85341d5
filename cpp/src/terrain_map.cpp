// Copyright aerloc authors.
#include "aerloc/terrain_map.hpp"

#include <sys/stat.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstddef>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include "file_header.hpp"

namespace aerloc {

using file_header::crc32_of;
using file_header::fixed_string;
using file_header::read;
namespace {

constexpr char kMagic[8] = {'A', 'E', 'R', 'L', 'T', 'M', 'A', 'P'};
constexpr uint32_t kVersion = 1;
constexpr size_t kHeaderBytes = 1024;
constexpr uint32_t kMaxClasses = 8;
constexpr double kTwoPi = 6.283185307179586476925286766559;


[[noreturn]] void fail(const std::string& path, const std::string& problem) {
  throw std::runtime_error("terrain map '" + path + "': " + problem);
}

bool north_up(const std::array<double, 6>& gt) {
  return gt[1] > 0.0 && std::isfinite(gt[1]) && std::isfinite(gt[0]) && std::isfinite(gt[3]) &&
         gt[2] == 0.0 && gt[4] == 0.0 && gt[5] == -gt[1];
}

// Index of the first cell holding a value ≥ classes, or −1.
int64_t first_bad_class(const uint8_t* cls, size_t n, int classes) {
  uint8_t worst = 0;  // max-reduction first: vectorised, and almost always the whole answer
  for (size_t i = 0; i < n; ++i) worst = std::max(worst, cls[i]);
  if (worst < classes) return -1;
  for (size_t i = 0; i < n; ++i)
    if (cls[i] >= classes) return static_cast<int64_t>(i);
  return -1;
}

}  // namespace

TerrainMap::TerrainMap(int width, int height, int classes, const std::array<double, 6>& geotransform,
                       std::vector<uint8_t> cls, std::vector<MapObject> objects,
                       std::vector<std::string> class_names, std::string object_class,
                       std::string crs, std::string decoding_sha256, double bucket_m)
    : width_(width), height_(height), classes_(classes), gt_(geotransform), cls_(std::move(cls)),
      class_names_(std::move(class_names)), object_class_(std::move(object_class)),
      crs_(std::move(crs)), decoding_sha256_(std::move(decoding_sha256)),
      objects_(std::move(objects)) {
  if (width <= 0 || height <= 0) throw std::invalid_argument("TerrainMap: W and H must be > 0");
  if (classes < 1 || classes > static_cast<int>(kMaxClasses))
    throw std::invalid_argument("TerrainMap: C must be in [1, 8]");
  if (cls_.size() != static_cast<size_t>(width) * height)
    throw std::invalid_argument("TerrainMap: class raster size does not match W*H");
  if (!north_up(gt_))
    throw std::invalid_argument("TerrainMap: geotransform must be north-up (gt1 = -gt5 > 0)");
  if (first_bad_class(cls_.data(), cls_.size(), classes_) >= 0)
    throw std::invalid_argument("TerrainMap: class raster holds a value >= C");
  if (class_names_.empty()) class_names_.resize(static_cast<size_t>(classes_));
  if (class_names_.size() != static_cast<size_t>(classes_))
    throw std::invalid_argument("TerrainMap: class_names must have C entries");
  for (const MapObject& o : objects_)
    if (!std::isfinite(o.x) || !std::isfinite(o.y))
      throw std::invalid_argument("TerrainMap: object coordinates must be finite");
  build_index(bucket_m);
}

TerrainMap TerrainMap::load(const std::string& path, double bucket_m) {
  struct stat st {};
  if (stat(path.c_str(), &st) != 0) fail(path, std::string("cannot open file: ") + std::strerror(errno));
  if (!S_ISREG(st.st_mode)) fail(path, "cannot open file: not a regular file");
  std::ifstream in(path, std::ios::binary | std::ios::ate);
  if (!in) fail(path, std::string("cannot open file: ") + std::strerror(errno));
  const std::streamoff size = in.tellg();
  if (size < 0) fail(path, "read error");
  std::vector<unsigned char> bytes(static_cast<size_t>(size));
  in.seekg(0);
  if (!in.read(reinterpret_cast<char*>(bytes.data()), size)) fail(path, "read error");
  if (bytes.size() < kHeaderBytes)
    fail(path, "truncated header (" + std::to_string(bytes.size()) + " bytes, need 1024)");
  const unsigned char* h = bytes.data();
  if (std::memcmp(h, kMagic, 8) != 0) fail(path, "bad magic (not an AERLTMAP file)");
  const uint32_t version = read<uint32_t>(h + 8);
  if (version != kVersion)
    fail(path, "unsupported version " + std::to_string(version) + " (expected 1)");
  const uint32_t header_bytes = read<uint32_t>(h + 12);
  if (header_bytes != kHeaderBytes)
    fail(path, "bad header size " + std::to_string(header_bytes) + " (expected 1024)");
  const uint32_t w = read<uint32_t>(h + 16), hh = read<uint32_t>(h + 20), c = read<uint32_t>(h + 24),
                 crc = read<uint32_t>(h + 28);
  if (w == 0 || hh == 0 || w > (1u << 20) || hh > (1u << 20))
    fail(path, "bad dimensions W=" + std::to_string(w) + " H=" + std::to_string(hh));
  if (c < 1 || c > kMaxClasses)
    fail(path, "bad class count C=" + std::to_string(c) + " (expected 1 to 8)");

  TerrainMap m;
  for (int n = 0; n < 6; ++n) m.gt_[n] = read<double>(h + 32 + 8 * n);
  if (!north_up(m.gt_)) {
    std::ostringstream os;
    os.precision(17);
    os << "geotransform is not north-up (need gt2 = gt4 = 0, gt1 = -gt5 > 0; got " << m.gt_[1]
       << ", " << m.gt_[2] << ", " << m.gt_[4] << ", " << m.gt_[5] << ")";
    fail(path, os.str());
  }
  const uint64_t n_objects = read<uint64_t>(h + 80);
  const uint64_t cells = static_cast<uint64_t>(w) * hh;  // ≤ 2^40
  if (n_objects >= (uint64_t{1} << 32))  // the index counts objects in uint32
    fail(path, "bad object count " + std::to_string(n_objects));
  const uint64_t expected = kHeaderBytes + cells + 16 * n_objects;
  if (bytes.size() != expected)
    fail(path, "file size " + std::to_string(bytes.size()) +
                   " bytes does not match header (expected " + std::to_string(expected) + ")" +
                   (bytes.size() < expected ? ": truncated" : ": trailing bytes"));
  const unsigned char* body = h + kHeaderBytes;
  const uint32_t actual_crc = crc32_of(body, bytes.size() - kHeaderBytes);
  if (actual_crc != crc) {
    char buf[96];
    std::snprintf(buf, sizeof buf, "crc32 mismatch (header 0x%08x, data 0x%08x)", crc, actual_crc);
    fail(path, buf);
  }
  const int64_t bad = first_bad_class(body, cells, static_cast<int>(c));
  if (bad >= 0)
    fail(path, "class raster holds " + std::to_string(body[bad]) + " at row " +
                   std::to_string(bad / w) + ", column " + std::to_string(bad % w) +
                   " (C = " + std::to_string(c) + ")");

  m.width_ = static_cast<int>(w);
  m.height_ = static_cast<int>(hh);
  m.classes_ = static_cast<int>(c);
  m.crs_ = fixed_string(h + 88, 128);
  for (uint32_t k = 0; k < c; ++k) m.class_names_.push_back(fixed_string(h + 216 + 32 * k, 32));
  m.object_class_ = fixed_string(h + 472, 32);
  m.decoding_sha256_ = fixed_string(h + 504, 64);
  m.cls_.assign(body, body + cells);
  m.objects_.resize(n_objects);
  const unsigned char* obj = body + cells;
  for (uint64_t n = 0; n < n_objects; ++n) {
    m.objects_[n] = {read<double>(obj + 16 * n), read<double>(obj + 16 * n + 8)};
    if (!std::isfinite(m.objects_[n].x) || !std::isfinite(m.objects_[n].y))
      fail(path, "object " + std::to_string(n) + " has non-finite coordinates");
  }
  m.build_index(bucket_m);
  return m;
}

void TerrainMap::build_index(double bucket_m) {
  if (!(bucket_m > 0.0) || !std::isfinite(bucket_m))
    throw std::invalid_argument("TerrainMap: bucket size must be > 0");
  bucket_m_ = bucket_m;
  double x0 = 0, y0 = 0, x1 = 0, y1 = 0;
  if (!objects_.empty()) {
    x0 = x1 = objects_[0].x;
    y0 = y1 = objects_[0].y;
  }
  for (const MapObject& o : objects_) {
    x0 = std::min(x0, o.x), x1 = std::max(x1, o.x);
    y0 = std::min(y0, o.y), y1 = std::max(y1, o.y);
  }
  index_x0_ = x0;
  index_y0_ = y0;
  // Capped so that an absurd spread of objects cannot allocate without bound; buckets then
  // just grow.
  const double span = std::max(x1 - x0, y1 - y0);
  if (span / bucket_m_ > 4096) bucket_m_ = span / 4096;
  buckets_x_ = static_cast<int>((x1 - x0) / bucket_m_) + 1;
  buckets_y_ = static_cast<int>((y1 - y0) / bucket_m_) + 1;
  auto bucket_of = [&](const MapObject& o) {
    const int bx = std::min(static_cast<int>((o.x - index_x0_) / bucket_m_), buckets_x_ - 1);
    const int by = std::min(static_cast<int>((o.y - index_y0_) / bucket_m_), buckets_y_ - 1);
    return static_cast<size_t>(by) * buckets_x_ + bx;
  };
  // Counting sort by bucket (stable: objects of one bucket keep their file order).
  bucket_start_.assign(static_cast<size_t>(buckets_x_) * buckets_y_ + 1, 0);
  for (const MapObject& o : objects_) ++bucket_start_[bucket_of(o) + 1];
  for (size_t b = 1; b < bucket_start_.size(); ++b) bucket_start_[b] += bucket_start_[b - 1];
  std::vector<MapObject> sorted(objects_.size());
  std::vector<uint32_t> next(bucket_start_.begin(), bucket_start_.end() - 1);
  for (const MapObject& o : objects_) sorted[next[bucket_of(o)]++] = o;
  objects_ = std::move(sorted);
}

int TerrainMap::class_index(const std::string& name) const {
  for (size_t k = 0; k < class_names_.size(); ++k)
    if (class_names_[k] == name) return static_cast<int>(k);
  return -1;
}

Bounds TerrainMap::bounds() const {
  Bounds b;
  b.min_x = gt_[0];
  b.max_x = gt_[0] + width_ * gt_[1];
  b.max_y = gt_[3];
  b.min_y = gt_[3] - height_ * gt_[1];
  return b;
}

int TerrainMap::class_at(double x, double y) const {
  const double col = (x - gt_[0]) / gt_[1], row = (gt_[3] - y) / gt_[1];
  if (!(col >= 0.0 && col < width_ && row >= 0.0 && row < height_)) return -1;  // also NaN
  return cls_[static_cast<size_t>(row) * width_ + static_cast<size_t>(col)];
}

int TerrainMap::count_objects(double x, double y, double yaw, double side_m) const {
  if (objects_.empty() || !(side_m > 0.0)) return 0;
  const double c = std::cos(yaw), s = std::sin(yaw), half = side_m / 2;
  // The rotated square's axis-aligned bounding box, in buckets (clamped to the index).
  const double reach = half * (std::abs(c) + std::abs(s));
  const double fx0 = std::floor((x - reach - index_x0_) / bucket_m_);
  const double fx1 = std::floor((x + reach - index_x0_) / bucket_m_);
  const double fy0 = std::floor((y - reach - index_y0_) / bucket_m_);
  const double fy1 = std::floor((y + reach - index_y0_) / bucket_m_);
  if (!(fx1 >= 0 && fy1 >= 0 && fx0 < buckets_x_ && fy0 < buckets_y_)) return 0;  // also NaN
  const int bx0 = static_cast<int>(std::max(fx0, 0.0));
  const int bx1 = static_cast<int>(std::min(fx1, buckets_x_ - 1.0));
  const int by0 = static_cast<int>(std::max(fy0, 0.0));
  const int by1 = static_cast<int>(std::min(fy1, buckets_y_ - 1.0));
  int count = 0;
  for (int by = by0; by <= by1; ++by) {
    // The buckets bx0..bx1 of one row are contiguous in objects_.
    const size_t row = static_cast<size_t>(by) * buckets_x_;
    const uint32_t end = bucket_start_[row + bx1 + 1];
    for (uint32_t n = bucket_start_[row + bx0]; n < end; ++n) {
      const double dx = objects_[n].x - x, dy = objects_[n].y - y;
      const double forward = c * dx + s * dy, left = -s * dx + c * dy;
      count += std::abs(forward) <= half && std::abs(left) <= half;
    }
  }
  return count;
}

FootprintSampler::FootprintSampler(const TerrainMap& map, std::vector<std::array<double, 2>> points,
                                   int yaw_bins)
    : map_(&map), points_(std::move(points)), yaw_bins_(yaw_bins) {
  if (points_.empty()) throw std::invalid_argument("FootprintSampler: no points");
  if (yaw_bins_ < 1) throw std::invalid_argument("FootprintSampler: yaw_bins must be >= 1");
  for (const auto& p : points_)
    if (!(std::abs(p[0]) <= 0.5 && std::abs(p[1]) <= 0.5))
      throw std::invalid_argument("FootprintSampler: points must lie in [-0.5, 0.5]^2");
}

void FootprintSampler::set_footprint(double side_m) {
  if (!(side_m > 0.0) || !std::isfinite(side_m))
    throw std::invalid_argument("FootprintSampler: footprint must be > 0");
  if (side_m == footprint_m_) return;
  const double f_cells = side_m / map_->cell_size();
  if (f_cells > 32767.0) throw std::invalid_argument("FootprintSampler: footprint wider than 32767 cells");
  const size_t n = points_.size();
  offset_.resize(n * yaw_bins_);
  offset_rc_.resize(2 * n * yaw_bins_);
  const int w = map_->width();
  int reach = 0;
  for (int k = 0; k < yaw_bins_; ++k) {
    const double yaw = k * (kTwoPi / yaw_bins_), c = std::cos(yaw), s = std::sin(yaw);
    for (size_t p = 0; p < n; ++p) {
      // docs/conventions.md: (u, v) sees forward a = −v·F, left b = −u·F; [east, north] =
      // R(yaw)·[a, b], and rows grow southward.
      const double a = -points_[p][1] * f_cells, b = -points_[p][0] * f_cells;
      const int dcol = static_cast<int>(std::lround(c * a - s * b));
      const int drow = static_cast<int>(std::lround(-(s * a + c * b)));
      const size_t i = static_cast<size_t>(k) * n + p;
      offset_[i] = drow * w + dcol;
      offset_rc_[2 * i] = static_cast<int16_t>(drow);
      offset_rc_[2 * i + 1] = static_cast<int16_t>(dcol);
      reach = std::max({reach, std::abs(dcol), std::abs(drow)});
    }
  }
  reach_ = reach;
  footprint_m_ = side_m;
}

void FootprintSampler::sample(double x, double y, double yaw, uint8_t* out) const {
  const TerrainMap& m = *map_;
  const std::array<double, 6>& gt = m.geotransform();
  const int w = m.width(), h = m.height();
  const uint8_t none = static_cast<uint8_t>(m.classes());
  const size_t n = points_.size();
  const double fc = std::floor((x - gt[0]) / gt[1]), fr = std::floor((gt[3] - y) / gt[1]);
  const double fk = std::floor(yaw * (yaw_bins_ / kTwoPi) + 0.5);
  // Beyond the raster by more than the reach (or not finite): every point is off the map.
  if (!(fc >= -reach_ && fc < w + reach_ && fr >= -reach_ && fr < h + reach_ && std::abs(fk) < 1e9)) {
    std::fill(out, out + n, none);
    return;
  }
  const int col = static_cast<int>(fc), row = static_cast<int>(fr);
  int k = static_cast<int>(fk) % yaw_bins_;
  if (k < 0) k += yaw_bins_;
  const uint8_t* cls = m.class_data();
  if (col >= reach_ && col + reach_ < w && row >= reach_ && row + reach_ < h) {
    // The whole footprint is on the raster: no checks.
    const uint8_t* centre = cls + static_cast<ptrdiff_t>(row) * w + col;
    const int32_t* off = offset_.data() + static_cast<size_t>(k) * n;
    for (size_t p = 0; p < n; ++p) out[p] = centre[off[p]];
    return;
  }
  const int16_t* rc = offset_rc_.data() + 2 * static_cast<size_t>(k) * n;
  for (size_t p = 0; p < n; ++p) {
    const int r = row + rc[2 * p], c = col + rc[2 * p + 1];
    out[p] = r >= 0 && r < h && c >= 0 && c < w ? cls[static_cast<size_t>(r) * w + c] : none;
  }
}

}  // namespace aerloc
