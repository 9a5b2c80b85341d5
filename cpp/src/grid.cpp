// Copyright aerloc authors.
#include "aerloc/grid.hpp"

#include <zlib.h>

#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <sstream>
#include <stdexcept>

namespace aerloc {
namespace {

constexpr char kMagic[8] = {'A', 'E', 'R', 'L', 'G', 'R', 'I', 'D'};
constexpr uint32_t kVersion = 1;
constexpr uint32_t kHeaderBytes = 512;
constexpr double kTwoPi = 6.283185307179586476925286766559;

// Little-endian readers (the format is little-endian whatever the host).
uint32_t read_u32(const unsigned char* p) {
  return static_cast<uint32_t>(p[0]) | (static_cast<uint32_t>(p[1]) << 8) |
         (static_cast<uint32_t>(p[2]) << 16) | (static_cast<uint32_t>(p[3]) << 24);
}
uint64_t read_u64(const unsigned char* p) {
  return static_cast<uint64_t>(read_u32(p)) | (static_cast<uint64_t>(read_u32(p + 4)) << 32);
}
double read_f64(const unsigned char* p) {
  const uint64_t bits = read_u64(p);
  double v;
  std::memcpy(&v, &bits, sizeof v);
  return v;
}
void put_u32(unsigned char* p, uint32_t v) {
  for (int b = 0; b < 4; ++b) p[b] = static_cast<unsigned char>(v >> (8 * b));
}
void put_f64(unsigned char* p, double v) {
  uint64_t bits;
  std::memcpy(&bits, &v, sizeof v);
  for (int b = 0; b < 8; ++b) p[b] = static_cast<unsigned char>(bits >> (8 * b));
}
std::string fixed_string(const unsigned char* p, size_t n) {
  size_t len = 0;
  while (len < n && p[len] != 0) ++len;
  return std::string(reinterpret_cast<const char*>(p), len);
}

[[noreturn]] void fail(const std::string& path, const std::string& problem) {
  throw std::runtime_error("descriptor grid '" + path + "': " + problem);
}

}  // namespace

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
      gt_(geotransform), footprint_m_(footprint_m), radius_(radius), input_px_(input_px),
      crs_(std::move(crs)), model_sha256_(std::move(model_sha256)), data_(std::move(data)) {
  if (width <= 0 || height <= 0 || orientations <= 0 || dim <= 0)
    throw std::invalid_argument("DescriptorGrid: dimensions must be > 0");
  if (data_.size() != static_cast<size_t>(width) * height * orientations * dim)
    throw std::invalid_argument("DescriptorGrid: data size does not match W*H*Θ*D");
  if (!(gt_[1] > 0.0) || gt_[2] != 0.0 || gt_[4] != 0.0 || gt_[5] != -gt_[1])
    throw std::invalid_argument("DescriptorGrid: geotransform must be north-up (gt1 = -gt5 > 0)");
  finish();
}

void DescriptorGrid::finish() { spacing_ = gt_[1]; }

Bounds DescriptorGrid::bounds() const {
  Bounds b;
  b.min_x = gt_[0];
  b.max_x = gt_[0] + (width_ - 1) * spacing_;
  b.max_y = gt_[3];
  b.min_y = gt_[3] - (height_ - 1) * spacing_;
  return b;
}

DescriptorGrid DescriptorGrid::load(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) fail(path, "cannot open file");
  in.seekg(0, std::ios::end);
  const std::streamoff file_size = in.tellg();
  in.seekg(0, std::ios::beg);
  if (file_size < static_cast<std::streamoff>(kHeaderBytes))
    fail(path, "truncated header (" + std::to_string(file_size) + " bytes, need 512)");

  unsigned char h[kHeaderBytes];
  if (!in.read(reinterpret_cast<char*>(h), kHeaderBytes)) fail(path, "cannot read header");
  if (std::memcmp(h, kMagic, 8) != 0) fail(path, "bad magic (not an AERLGRID file)");
  const uint32_t version = read_u32(h + 8);
  if (version != kVersion)
    fail(path, "unsupported version " + std::to_string(version) + " (expected 1)");
  const uint32_t header_bytes = read_u32(h + 12);
  if (header_bytes != kHeaderBytes)
    fail(path, "bad header size " + std::to_string(header_bytes) + " (expected 512)");
  const uint32_t w = read_u32(h + 16), hh = read_u32(h + 20), th = read_u32(h + 24),
                 d = read_u32(h + 28), dtype = read_u32(h + 32), crc = read_u32(h + 36);
  if (w == 0 || hh == 0 || th == 0 || d == 0 || w > (1u << 24) || hh > (1u << 24) ||
      th > 4096 || d > 4096)
    fail(path, "bad dimensions W=" + std::to_string(w) + " H=" + std::to_string(hh) +
                   " orientations=" + std::to_string(th) + " D=" + std::to_string(d));
  if (dtype != 1 && dtype != 2)
    fail(path, "bad dtype " + std::to_string(dtype) + " (expected 1 = float32 or 2 = float16)");

  DescriptorGrid g;
  for (int n = 0; n < 6; ++n) g.gt_[n] = read_f64(h + 40 + 8 * n);
  if (!(g.gt_[1] > 0.0) || !std::isfinite(g.gt_[1]) || !std::isfinite(g.gt_[0]) ||
      !std::isfinite(g.gt_[3]) || g.gt_[2] != 0.0 || g.gt_[4] != 0.0 || g.gt_[5] != -g.gt_[1]) {
    std::ostringstream os;
    os.precision(17);
    os << "geotransform is not north-up (need gt2 = gt4 = 0, gt1 = -gt5 > 0; got " << g.gt_[1]
       << ", " << g.gt_[2] << ", " << g.gt_[4] << ", " << g.gt_[5] << ")";
    fail(path, os.str());
  }
  g.footprint_m_ = read_f64(h + 88);
  g.radius_ = read_f64(h + 96);
  g.input_px_ = static_cast<int>(read_u32(h + 104));
  g.model_sha256_ = fixed_string(h + 112, 64);
  g.crs_ = fixed_string(h + 176, 128);

  const uint64_t count = static_cast<uint64_t>(w) * hh * th * d;
  const uint64_t item = dtype == 1 ? 4 : 2;
  const uint64_t data_bytes = count * item;
  const uint64_t expected = kHeaderBytes + data_bytes;
  if (static_cast<uint64_t>(file_size) != expected)
    fail(path, "file size " + std::to_string(file_size) + " bytes does not match header (expected " +
                   std::to_string(expected) + ")" +
                   (static_cast<uint64_t>(file_size) < expected ? ": truncated" : ": trailing bytes"));

  std::vector<unsigned char> raw(data_bytes);
  if (!in.read(reinterpret_cast<char*>(raw.data()), static_cast<std::streamsize>(data_bytes)))
    fail(path, "cannot read descriptor data");
  // zlib's crc32 takes uInt lengths: feed large buffers in chunks.
  uLong c = crc32(0L, Z_NULL, 0);
  for (uint64_t off = 0; off < data_bytes;) {
    const uint64_t n = std::min<uint64_t>(data_bytes - off, 1u << 30);
    c = crc32(c, raw.data() + off, static_cast<uInt>(n));
    off += n;
  }
  if (static_cast<uint32_t>(c) != crc) {
    char buf[96];
    std::snprintf(buf, sizeof buf, "crc32 mismatch (header 0x%08x, data 0x%08x)", crc,
                  static_cast<uint32_t>(c));
    fail(path, buf);
  }

  g.width_ = static_cast<int>(w);
  g.height_ = static_cast<int>(hh);
  g.orientations_ = static_cast<int>(th);
  g.dim_ = static_cast<int>(d);
  g.data_.resize(count);
  if (dtype == 1) {
    for (uint64_t n = 0; n < count; ++n) {
      const uint32_t bits = read_u32(raw.data() + 4 * n);
      std::memcpy(&g.data_[n], &bits, 4);
    }
  } else {
    for (uint64_t n = 0; n < count; ++n)
      g.data_[n] = half_to_float(static_cast<uint16_t>(raw[2 * n] | (raw[2 * n + 1] << 8)));
  }
  for (float v : g.data_)
    if (!std::isfinite(v)) fail(path, "descriptor data contains non-finite values");
  g.finish();
  return g;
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

  const float w00 = (1.f - ti) * (1.f - tj), w10 = ti * (1.f - tj);
  const float w01 = (1.f - ti) * tj, w11 = ti * tj;
  const float a = 1.f - tk, b = tk;
  const float* p000 = at(i0, j0, k0);
  const float* p001 = at(i0, j0, k1);
  const float* p100 = at(i1, j0, k0);
  const float* p101 = at(i1, j0, k1);
  const float* p010 = at(i0, j1, k0);
  const float* p011 = at(i0, j1, k1);
  const float* p110 = at(i1, j1, k0);
  const float* p111 = at(i1, j1, k1);
  const float c000 = w00 * a, c001 = w00 * b, c100 = w10 * a, c101 = w10 * b;
  const float c010 = w01 * a, c011 = w01 * b, c110 = w11 * a, c111 = w11 * b;
  for (int d = 0; d < dim_; ++d) {
    out[d] = c000 * p000[d] + c001 * p001[d] + c100 * p100[d] + c101 * p101[d] +
             c010 * p010[d] + c011 * p011[d] + c110 * p110[d] + c111 * p111[d];
  }
  return true;
}

void write_grid_file(const std::string& path, const DescriptorGrid& grid, uint32_t dtype) {
  if (dtype != 1 && dtype != 2) throw std::invalid_argument("write_grid_file: dtype must be 1 or 2");
  const auto& values = grid.data();
  std::vector<unsigned char> data(values.size() * (dtype == 1 ? 4 : 2));
  for (size_t n = 0; n < values.size(); ++n) {
    if (dtype == 1) {
      uint32_t bits;
      std::memcpy(&bits, &values[n], 4);
      put_u32(&data[4 * n], bits);
    } else {
      const uint16_t hb = float_to_half(values[n]);
      data[2 * n] = static_cast<unsigned char>(hb & 0xff);
      data[2 * n + 1] = static_cast<unsigned char>(hb >> 8);
    }
  }
  unsigned char h[kHeaderBytes] = {};
  std::memcpy(h, kMagic, 8);
  put_u32(h + 8, kVersion);
  put_u32(h + 12, kHeaderBytes);
  put_u32(h + 16, static_cast<uint32_t>(grid.width()));
  put_u32(h + 20, static_cast<uint32_t>(grid.height()));
  put_u32(h + 24, static_cast<uint32_t>(grid.orientations()));
  put_u32(h + 28, static_cast<uint32_t>(grid.dim()));
  put_u32(h + 32, dtype);
  put_u32(h + 36, static_cast<uint32_t>(crc32(crc32(0L, Z_NULL, 0), data.data(),
                                              static_cast<uInt>(data.size()))));
  for (int n = 0; n < 6; ++n) put_f64(h + 40 + 8 * n, grid.geotransform()[n]);
  put_f64(h + 88, grid.footprint_m());
  put_f64(h + 96, grid.radius());
  put_u32(h + 104, static_cast<uint32_t>(grid.input_px()));
  std::strncpy(reinterpret_cast<char*>(h + 112), grid.model_sha256().c_str(), 64);
  std::strncpy(reinterpret_cast<char*>(h + 176), grid.crs().c_str(), 127);
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  if (!out) throw std::runtime_error("cannot write grid file '" + path + "'");
  out.write(reinterpret_cast<const char*>(h), kHeaderBytes);
  out.write(reinterpret_cast<const char*>(data.data()), static_cast<std::streamsize>(data.size()));
  if (!out) throw std::runtime_error("cannot write grid file '" + path + "'");
}

}  // namespace aerloc
