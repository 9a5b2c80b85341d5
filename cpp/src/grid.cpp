// Copyright aerloc authors.
#include "aerloc/grid.hpp"

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <sstream>
#include <stdexcept>

#include "file_header.hpp"

namespace aerloc {

using file_header::crc32_of;
using file_header::fixed_string;
using file_header::read;
using file_header::write;

// The format is little-endian and float32 / int8 data is read in place from the mapping.
static_assert(__BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__,
              "grid files are read in place: little-endian hosts only");

namespace {

constexpr char kMagic[8] = {'A', 'E', 'R', 'L', 'G', 'R', 'I', 'D'};
constexpr uint32_t kVersion = 1;
constexpr uint32_t kHeaderBytes = 512;
constexpr double kTwoPi = 6.283185307179586476925286766559;


[[noreturn]] void fail(const std::string& path, const std::string& problem) {
  throw std::runtime_error("descriptor grid '" + path + "': " + problem);
}

size_t item_bytes(GridDtype t) {
  switch (t) {
    case GridDtype::kFloat32: return 4;
    case GridDtype::kFloat16: return 2;
    case GridDtype::kInt8: return 1;
  }
  return 0;
}


// A read-only private mapping of a whole file, unmapped when the last grid sharing it goes.
class Mapping {
 public:
  Mapping(void* addr, size_t size) : addr_(addr), size_(size) {}
  ~Mapping() { munmap(addr_, size_); }
  Mapping(const Mapping&) = delete;
  Mapping& operator=(const Mapping&) = delete;
  const unsigned char* bytes() const { return static_cast<const unsigned char*>(addr_); }
  size_t size() const { return size_; }

 private:
  void* addr_;
  size_t size_;
};

std::shared_ptr<const Mapping> map_file(const std::string& path) {
  const int fd = open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) fail(path, std::string("cannot open file: ") + std::strerror(errno));
  struct stat st {};
  if (fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) {
    close(fd);
    fail(path, "cannot open file: not a regular file");
  }
  const size_t size = static_cast<size_t>(st.st_size);
  if (size < kHeaderBytes) {
    close(fd);
    fail(path, "truncated header (" + std::to_string(size) + " bytes, need 512)");
  }
  void* addr = mmap(nullptr, size, PROT_READ, MAP_PRIVATE, fd, 0);
  const int err = errno;
  close(fd);  // the mapping keeps the file open
  if (addr == MAP_FAILED) fail(path, std::string("cannot map file: ") + std::strerror(err));
  return std::make_shared<const Mapping>(addr, size);
}

// Whether any of `count` float32 components has all exponent bits set (inf or NaN).
// Written as an integer OR-reduction, which the compiler vectorises.
bool any_non_finite_f32(const unsigned char* p, uint64_t count) {
  uint32_t bad = 0;
  for (uint64_t n = 0; n < count; ++n) bad |= (read<uint32_t>(p + 4 * n) & 0x7f800000u) == 0x7f800000u;
  return bad != 0;
}

// Every binary16 bit pattern's float value: converting a large float16 grid costs one load
// per component instead of the bit manipulation of half_to_float.
const float* half_table() {
  static const std::vector<float> table = [] {
    std::vector<float> t(65536);
    for (uint32_t h = 0; h < 65536; ++h) t[h] = half_to_float(static_cast<uint16_t>(h));
    return t;
  }();
  return table.data();
}

// Σ c[n]·p[n][d] over the 8 neighbours; int8 components are dequantised through c, which the
// caller has scaled by quant_scale.
template <typename T>
void blend(const T* const p[8], const float c[8], int dim, float* out) {
  for (int d = 0; d < dim; ++d) {
    out[d] = c[0] * static_cast<float>(p[0][d]) + c[1] * static_cast<float>(p[1][d]) +
             c[2] * static_cast<float>(p[2][d]) + c[3] * static_cast<float>(p[3][d]) +
             c[4] * static_cast<float>(p[4][d]) + c[5] * static_cast<float>(p[5][d]) +
             c[6] * static_cast<float>(p[6][d]) + c[7] * static_cast<float>(p[7][d]);
  }
}

}  // namespace

const char* grid_dtype_name(GridDtype dtype) {
  switch (dtype) {
    case GridDtype::kFloat32: return "float32";
    case GridDtype::kFloat16: return "float16";
    case GridDtype::kInt8: return "int8";
  }
  return "unknown";
}

float half_to_float(uint16_t h) {
  const uint32_t sign = static_cast<uint32_t>(h & 0x8000u) << 16;
  const uint32_t exponent = (h >> 10) & 0x1fu;
  uint32_t mantissa = h & 0x3ffu;
  uint32_t bits;
  if (exponent == 0) {
    if (mantissa == 0) {
      bits = sign;  // ±0
    } else {        // subnormal: normalise
      int e = -1;
      do {
        ++e;
        mantissa <<= 1;
      } while ((mantissa & 0x400u) == 0);
      bits = sign | (static_cast<uint32_t>(127 - 15 - e) << 23) | ((mantissa & 0x3ffu) << 13);
    }
  } else if (exponent == 0x1f) {
    bits = sign | 0x7f800000u | (mantissa << 13);  // inf / nan
  } else {
    bits = sign | ((exponent + (127 - 15)) << 23) | (mantissa << 13);
  }
  float f;
  std::memcpy(&f, &bits, sizeof f);
  return f;
}

uint16_t float_to_half(float f) {
  uint32_t x;
  std::memcpy(&x, &f, sizeof x);
  const uint16_t sign = static_cast<uint16_t>((x >> 16) & 0x8000u);
  const uint32_t abs = x & 0x7fffffffu;
  if (abs >= 0x7f800000u) return sign | 0x7c00u | (abs > 0x7f800000u ? 0x200u : 0u);
  if (abs >= 0x477ff000u) return sign | 0x7c00u;  // rounds to >= 65520: overflow to inf
  if (abs < 0x38800000u) {                         // below the smallest normal half
    if (abs < 0x33000000u) return sign;            // rounds to zero
    const uint32_t e = abs >> 23;
    const uint32_t m = (abs & 0x7fffffu) | 0x800000u;
    const uint32_t shift = 126 - e;  // half subnormal mantissa = value / 2^-24 = m >> (126 - e)
    uint32_t half_m = m >> (shift);
    const uint32_t rem = m & ((1u << shift) - 1);
    const uint32_t halfway = 1u << (shift - 1);
    if (rem > halfway || (rem == halfway && (half_m & 1u))) ++half_m;
    return sign | static_cast<uint16_t>(half_m);
  }
  uint32_t h = ((abs >> 13) - ((127 - 15) << 10));
  const uint32_t rem = abs & 0x1fffu;
  if (rem > 0x1000u || (rem == 0x1000u && (h & 1u))) ++h;
  return sign | static_cast<uint16_t>(h);
}

DescriptorGrid::DescriptorGrid(int width, int height, int orientations, int dim,
                               const std::array<double, 6>& geotransform,
                               std::vector<float> data, double footprint_m, double radius,
                               int input_px, std::string crs, std::string model_sha256)
    : width_(width), height_(height), orientations_(orientations), dim_(dim),
      gt_(geotransform), spacing_(geotransform[1]), footprint_m_(footprint_m), radius_(radius),
      input_px_(input_px), crs_(std::move(crs)), model_sha256_(std::move(model_sha256)) {
  if (width <= 0 || height <= 0 || orientations <= 0 || dim <= 0)
    throw std::invalid_argument("DescriptorGrid: dimensions must be > 0");
  if (data.size() != static_cast<size_t>(width) * height * orientations * dim)
    throw std::invalid_argument("DescriptorGrid: data size does not match W*H*Θ*D");
  if (!(gt_[1] > 0.0) || gt_[2] != 0.0 || gt_[4] != 0.0 || gt_[5] != -gt_[1])
    throw std::invalid_argument("DescriptorGrid: geotransform must be north-up (gt1 = -gt5 > 0)");
  auto owned = std::make_shared<const std::vector<float>>(std::move(data));
  f32_ = owned->data();
  storage_ = std::move(owned);
}

size_t DescriptorGrid::data_bytes() const {
  return static_cast<size_t>(width_) * height_ * orientations_ * dim_ * (f32_ ? 4 : 1);
}

Bounds DescriptorGrid::bounds() const {
  Bounds b;
  b.min_x = gt_[0];
  b.max_x = gt_[0] + (width_ - 1) * spacing_;
  b.max_y = gt_[3];
  b.min_y = gt_[3] - (height_ - 1) * spacing_;
  return b;
}

DescriptorGrid DescriptorGrid::load(const std::string& path) {
  std::shared_ptr<const Mapping> map = map_file(path);
  const unsigned char* h = map->bytes();
  if (std::memcmp(h, kMagic, 8) != 0) fail(path, "bad magic (not an AERLGRID file)");
  const uint32_t version = read<uint32_t>(h + 8);
  if (version != kVersion)
    fail(path, "unsupported version " + std::to_string(version) + " (expected 1)");
  const uint32_t header_bytes = read<uint32_t>(h + 12);
  if (header_bytes != kHeaderBytes)
    fail(path, "bad header size " + std::to_string(header_bytes) + " (expected 512)");
  const uint32_t w = read<uint32_t>(h + 16), hh = read<uint32_t>(h + 20), th = read<uint32_t>(h + 24),
                 d = read<uint32_t>(h + 28), dtype = read<uint32_t>(h + 32), crc = read<uint32_t>(h + 36);
  if (w == 0 || hh == 0 || th == 0 || d == 0 || w > (1u << 24) || hh > (1u << 24) ||
      th > 4096 || d > 4096)
    fail(path, "bad dimensions W=" + std::to_string(w) + " H=" + std::to_string(hh) +
                   " orientations=" + std::to_string(th) + " D=" + std::to_string(d));
  if (dtype < 1 || dtype > 3)
    fail(path, "bad dtype " + std::to_string(dtype) +
                   " (expected 1 = float32, 2 = float16 or 3 = int8)");

  DescriptorGrid g;
  g.file_dtype_ = static_cast<GridDtype>(dtype);
  for (int n = 0; n < 6; ++n) g.gt_[n] = read<double>(h + 40 + 8 * n);
  if (!(g.gt_[1] > 0.0) || !std::isfinite(g.gt_[1]) || !std::isfinite(g.gt_[0]) ||
      !std::isfinite(g.gt_[3]) || g.gt_[2] != 0.0 || g.gt_[4] != 0.0 || g.gt_[5] != -g.gt_[1]) {
    std::ostringstream os;
    os.precision(17);
    os << "geotransform is not north-up (need gt2 = gt4 = 0, gt1 = -gt5 > 0; got " << g.gt_[1]
       << ", " << g.gt_[2] << ", " << g.gt_[4] << ", " << g.gt_[5] << ")";
    fail(path, os.str());
  }
  g.spacing_ = g.gt_[1];
  g.footprint_m_ = read<double>(h + 88);
  g.radius_ = read<double>(h + 96);
  // Descriptors lie on the sphere of this radius; a non-finite or huge one makes every distance
  // meaningless (and, through quant_scale, overflows the int8 decode to ±inf).
  if (!(g.radius_ > 0.0) || !(g.radius_ <= 1e6)) {
    std::ostringstream os;
    os << "bad radius " << g.radius_ << " (need 0 < radius <= 1e6)";
    fail(path, os.str());
  }
  g.input_px_ = static_cast<int>(read<uint32_t>(h + 104));
  g.model_sha256_ = fixed_string(h + 112, 64);
  g.crs_ = fixed_string(h + 176, 128);
  if (g.file_dtype_ == GridDtype::kInt8) {
    g.quant_scale_ = read<double>(h + 304);
    // docs/grid_format.md: quant_scale = radius / 127, so that ±127 spans the sphere; a value
    // far from it decodes descriptors off the sphere (a fuzzed 1e161 decoded to ±inf).
    const double nominal = g.radius_ / 127.0;
    if (!(g.quant_scale_ >= 0.5 * nominal && g.quant_scale_ <= 2.0 * nominal)) {
      std::ostringstream os;
      os.precision(17);
      os << "bad quant_scale " << g.quant_scale_ << " for int8 data (need radius / 127 = "
         << nominal << " within a factor 2)";
      fail(path, os.str());
    }
  }

  // W·H·Θ ≤ 2^60 cannot overflow; the last factor can, and such a size is no real file anyway.
  const uint64_t item = item_bytes(g.file_dtype_);
  const uint64_t cells = static_cast<uint64_t>(w) * hh * th;
  if (cells > std::numeric_limits<uint64_t>::max() / 8 / d)
    fail(path, "bad dimensions: W·H·Θ·D overflows");
  const uint64_t count = cells * d;
  const uint64_t data_bytes = count * item;
  const uint64_t expected = kHeaderBytes + data_bytes;
  const uint64_t file_size = map->size();
  if (file_size != expected)
    fail(path, "file size " + std::to_string(file_size) + " bytes does not match header (expected " +
                   std::to_string(expected) + ")" +
                   (file_size < expected ? ": truncated" : ": trailing bytes"));

  const unsigned char* raw = h + kHeaderBytes;
  const uint32_t actual_crc = crc32_of(raw, data_bytes);
  if (actual_crc != crc) {
    char buf[96];
    std::snprintf(buf, sizeof buf, "crc32 mismatch (header 0x%08x, data 0x%08x)", crc, actual_crc);
    fail(path, buf);
  }

  // Non-finite components would turn every weight they touch into NaN: reject them here.
  g.width_ = static_cast<int>(w);
  g.height_ = static_cast<int>(hh);
  g.orientations_ = static_cast<int>(th);
  g.dim_ = static_cast<int>(d);
  bool non_finite = false;
  switch (g.file_dtype_) {
    case GridDtype::kFloat32:
      non_finite = any_non_finite_f32(raw, count);
      g.f32_ = reinterpret_cast<const float*>(raw);  // offset 512 of a page-aligned mapping
      g.storage_ = std::move(map);
      break;
    case GridDtype::kFloat16: {
      auto values = std::make_shared<std::vector<float>>(count);
      float* out = values->data();
      const float* table = half_table();
      for (uint64_t n = 0; n < count; ++n) {
        uint16_t bits;
        std::memcpy(&bits, raw + 2 * n, 2);
        out[n] = table[bits];
      }
      non_finite = any_non_finite_f32(reinterpret_cast<const unsigned char*>(out), count);
      g.f32_ = out;
      g.storage_ = std::move(values);  // the mapping goes here: the floats are all it held
      break;
    }
    case GridDtype::kInt8:
      g.i8_ = reinterpret_cast<const int8_t*>(raw);
      g.storage_ = std::move(map);
      break;
  }
  if (non_finite) fail(path, "descriptor data contains non-finite values");
  return g;
}

void DescriptorGrid::descriptor(int i, int j, int k, float* out) const {
  const size_t o = offset(i, j, k);
  if (f32_ != nullptr) {
    std::memcpy(out, f32_ + o, sizeof(float) * dim_);
  } else {
    const float s = static_cast<float>(quant_scale_);
    for (int d = 0; d < dim_; ++d) out[d] = s * static_cast<float>(i8_[o + d]);
  }
}

bool DescriptorGrid::interpolate(double x, double y, double yaw, float* out) const {
  // Continuous node coordinates; the node rectangle is [0, W−1] × [0, H−1].
  const double fi = (x - gt_[0]) / spacing_;
  const double fj = (gt_[3] - y) / spacing_;
  if (!(fi >= 0.0 && fi <= width_ - 1 && fj >= 0.0 && fj <= height_ - 1)) return false;  // also NaN
  if (!std::isfinite(yaw)) return false;

  // Lower neighbour, clamped so that the upper neighbour exists (fi == W−1 uses ti = 1).
  int i0 = static_cast<int>(fi), j0 = static_cast<int>(fj);
  if (i0 > width_ - 2) i0 = width_ > 1 ? width_ - 2 : 0;
  if (j0 > height_ - 2) j0 = height_ > 1 ? height_ - 2 : 0;
  const int i1 = width_ > 1 ? i0 + 1 : i0;
  const int j1 = height_ > 1 ? j0 + 1 : j0;
  const float ti = static_cast<float>(fi - i0);
  const float tj = static_cast<float>(fj - j0);

  // Orientation: bins are k·2π/Θ, wrapping (bin Θ−1 interpolates into bin 0).
  double fk = yaw * (orientations_ / kTwoPi);
  fk -= orientations_ * std::floor(fk / orientations_);
  int k0 = static_cast<int>(fk);
  if (k0 >= orientations_) k0 = 0;  // fk rounded up to exactly Θ
  const float tk = static_cast<float>(fk - k0);
  const int k1 = k0 + 1 == orientations_ ? 0 : k0 + 1;

  // int8: Σ c·(s·q) = Σ (c·s)·q, so the scale folds into the 8 weights.
  const float s = f32_ != nullptr ? 1.f : static_cast<float>(quant_scale_);
  const float w00 = (1.f - ti) * (1.f - tj) * s, w10 = ti * (1.f - tj) * s;
  const float w01 = (1.f - ti) * tj * s, w11 = ti * tj * s;
  const float a = 1.f - tk, b = tk;
  const float c[8] = {w00 * a, w00 * b, w10 * a, w10 * b, w01 * a, w01 * b, w11 * a, w11 * b};
  const size_t o[8] = {offset(i0, j0, k0), offset(i0, j0, k1), offset(i1, j0, k0),
                       offset(i1, j0, k1), offset(i0, j1, k0), offset(i0, j1, k1),
                       offset(i1, j1, k0), offset(i1, j1, k1)};
  if (f32_ != nullptr) {
    const float* const p[8] = {f32_ + o[0], f32_ + o[1], f32_ + o[2], f32_ + o[3],
                               f32_ + o[4], f32_ + o[5], f32_ + o[6], f32_ + o[7]};
    blend(p, c, dim_, out);
  } else {
    const int8_t* const p[8] = {i8_ + o[0], i8_ + o[1], i8_ + o[2], i8_ + o[3],
                                i8_ + o[4], i8_ + o[5], i8_ + o[6], i8_ + o[7]};
    blend(p, c, dim_, out);
  }
  return true;
}

namespace {

// Writes all of `bytes` to `fd`, retrying short writes.
bool write_all(int fd, const unsigned char* bytes, size_t n) {
  while (n > 0) {
    const ssize_t w = ::write(fd, bytes, n);
    if (w < 0 && errno == EINTR) continue;
    if (w <= 0) return false;
    bytes += w;
    n -= static_cast<size_t>(w);
  }
  return true;
}

}  // namespace

void write_grid_file(const std::string& path, const DescriptorGrid& grid, GridDtype dtype) {
  const size_t item = item_bytes(dtype);
  if (item == 0) throw std::invalid_argument("write_grid_file: unknown dtype");
  const double quant_scale = dtype == GridDtype::kInt8 ? grid.radius() / 127.0 : 0.0;
  if (dtype == GridDtype::kInt8 && !(quant_scale > 0.0 && std::isfinite(quant_scale)))
    throw std::invalid_argument("write_grid_file: int8 needs a grid radius > 0");

  const int dim = grid.dim();
  const size_t count = static_cast<size_t>(grid.width()) * grid.height() * grid.orientations() * dim;
  std::vector<unsigned char> data(count * item);
  std::vector<float> v(static_cast<size_t>(dim));
  size_t n = 0;
  for (int j = 0; j < grid.height(); ++j)
    for (int i = 0; i < grid.width(); ++i)
      for (int k = 0; k < grid.orientations(); ++k) {
        grid.descriptor(i, j, k, v.data());
        for (int d = 0; d < dim; ++d, ++n) {
          if (!std::isfinite(v[d]))
            throw std::invalid_argument("write_grid_file: descriptor data contains non-finite values");
          switch (dtype) {
            case GridDtype::kFloat32: std::memcpy(&data[4 * n], &v[d], 4); break;
            case GridDtype::kFloat16: {
              const uint16_t hb = float_to_half(v[d]);
              std::memcpy(&data[2 * n], &hb, 2);
              break;
            }
            case GridDtype::kInt8: {
              const double q = std::clamp(std::round(v[d] / quant_scale), -127.0, 127.0);
              data[n] = static_cast<unsigned char>(static_cast<int8_t>(q));
              break;
            }
          }
        }
      }

  unsigned char h[kHeaderBytes] = {};
  std::memcpy(h, kMagic, 8);
  write<uint32_t>(h + 8, kVersion);
  write<uint32_t>(h + 12, kHeaderBytes);
  write<uint32_t>(h + 16, static_cast<uint32_t>(grid.width()));
  write<uint32_t>(h + 20, static_cast<uint32_t>(grid.height()));
  write<uint32_t>(h + 24, static_cast<uint32_t>(grid.orientations()));
  write<uint32_t>(h + 28, static_cast<uint32_t>(dim));
  write<uint32_t>(h + 32, static_cast<uint32_t>(dtype));
  write<uint32_t>(h + 36, crc32_of(data.data(), data.size()));
  for (int m = 0; m < 6; ++m) write<double>(h + 40 + 8 * m, grid.geotransform()[m]);
  write<double>(h + 88, grid.footprint_m());
  write<double>(h + 96, grid.radius());
  write<uint32_t>(h + 104, static_cast<uint32_t>(grid.input_px()));
  std::strncpy(reinterpret_cast<char*>(h + 112), grid.model_sha256().c_str(), 64);
  std::strncpy(reinterpret_cast<char*>(h + 176), grid.crs().c_str(), 127);
  write<double>(h + 304, quant_scale);

  // Atomic replace: a unique temporary beside `path` (same file system, so rename is atomic),
  // flushed to disk before the rename so that a crash leaves the old file or the new one.
  std::string tmp = path + ".XXXXXX";
  const int fd = mkstemp(tmp.data());
  if (fd < 0) throw std::runtime_error("cannot write grid file '" + path + "': " + std::strerror(errno));
  const bool ok = fchmod(fd, 0644) == 0 && write_all(fd, h, kHeaderBytes) &&
                  write_all(fd, data.data(), data.size()) && fsync(fd) == 0;
  const int err = errno;
  if (close(fd) != 0 || !ok || std::rename(tmp.c_str(), path.c_str()) != 0) {
    const int e = ok ? errno : err;
    unlink(tmp.c_str());
    throw std::runtime_error("cannot write grid file '" + path + "': " + std::strerror(e));
  }
}

}  // namespace aerloc
