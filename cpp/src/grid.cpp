// Copyright aerloc authors.
#include "aerloc/grid.hpp"

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <sstream>
#include <stdexcept>

#include "file_header.hpp"
#include "read_exactly.hpp"

namespace aerloc {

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

bool known_dtype(uint32_t code) { return code >= 1 && code <= 4; }

// Bytes that `components` descriptor components take in `dtype` (int4: two a byte; callers
// keep `components` even).
uint64_t data_size(GridDtype dtype, uint64_t components) {
  switch (dtype) {
    case GridDtype::kFloat32: return 4 * components;
    case GridDtype::kFloat16: return 2 * components;
    case GridDtype::kInt8: return components;
    case GridDtype::kInt4: return components / 2;
  }
  return 0;
}

// The two signed 4-bit components of every byte (low nibble first) as floats: one load per
// pair in the interpolation instead of shifts and sign extension.
using NibblePair = std::array<float, 2>;
const NibblePair* nibble_table() {
  static const std::array<NibblePair, 256> table = [] {
    std::array<NibblePair, 256> t{};
    const auto signed4 = [](unsigned v) { return static_cast<float>(v >= 8 ? static_cast<int>(v) - 16 : static_cast<int>(v)); };
    for (unsigned b = 0; b < 256; ++b) t[b] = {signed4(b & 0xfu), signed4(b >> 4)};
    return t;
  }();
  return table.data();
}


// A read-only private mapping of a whole file, unmapped when the last grid sharing it goes.
class Mapping {
 public:
  Mapping(void* addr, size_t size) : addr_(addr), size_(size) {}
  ~Mapping() { munmap(addr_, size_); }
  Mapping(const Mapping&) = delete;
  Mapping& operator=(const Mapping&) = delete;
  const unsigned char* bytes() const { return static_cast<const unsigned char*>(addr_); }

 private:
  void* addr_;
  size_t size_;
};

// Closes a file descriptor when load() returns or throws: only the mapping outlives it.
struct FdCloser {
  int fd;
  ~FdCloser() { close(fd); }
};

// Whether any of `count` float32 components has all exponent bits set (inf or NaN).
// Written as an integer OR-reduction, which the compiler vectorises.
bool any_non_finite_f32(const unsigned char* p, size_t count) {
  uint32_t bad = 0;
  for (size_t n = 0; n < count; ++n) bad |= (read<uint32_t>(p + 4 * n) & 0x7f800000u) == 0x7f800000u;
  return bad != 0;
}

// The same for binary16 components (exponent bits 0x7c00).
bool any_non_finite_f16(const unsigned char* p, size_t count) {
  uint32_t bad = 0;
  for (size_t n = 0; n < count; ++n) bad |= (read<uint16_t>(p + 2 * n) & 0x7c00u) == 0x7c00u;
  return bad != 0;
}

// What one pass over the data found.
struct DataCheck {
  uint32_t crc = 0;
  bool non_finite = false;
};

// The crc32 of the `data_bytes` bytes after the header, and whether any float component is
// inf or NaN, read with pread() through a fixed buffer: the check costs one read of the file
// and leaves none of it mapped or resident (page-cache pages are not the process's).
DataCheck check_data(int fd, const std::string& path, GridDtype dtype, uint64_t data_bytes) {
  constexpr size_t kChunk = size_t{1} << 20;  // a multiple of every item size
  std::vector<unsigned char> buffer(static_cast<size_t>(std::min<uint64_t>(kChunk, data_bytes)));
  DataCheck out;
  uLong crc = crc32(0L, Z_NULL, 0);
  for (uint64_t done = 0; done < data_bytes;) {
    const size_t n = static_cast<size_t>(std::min<uint64_t>(kChunk, data_bytes - done));
    errno = 0;  // a file shrunk since fstat reads short without an error
    if (!detail::read_exactly(fd, kHeaderBytes + done, buffer.data(), n))
      fail(path, std::string("cannot read file: ") + (errno != 0 ? std::strerror(errno) : "short read"));
    crc = crc32(crc, buffer.data(), static_cast<uInt>(n));
    if (dtype == GridDtype::kFloat32) out.non_finite |= any_non_finite_f32(buffer.data(), n / 4);
    if (dtype == GridDtype::kFloat16) out.non_finite |= any_non_finite_f16(buffer.data(), n / 2);
    done += n;
  }
  out.crc = static_cast<uint32_t>(crc);
  return out;
}

// Every binary16 bit pattern's float value: one load per component in the interpolation
// instead of the bit manipulation of half_to_float.
const float* half_table() {
  static const std::vector<float> table = [] {
    std::vector<float> t(65536);
    for (uint32_t h = 0; h < 65536; ++h) t[h] = half_to_float(static_cast<uint16_t>(h));
    return t;
  }();
  return table.data();
}

// Σ c[n]·decode(p[n][d]) over the 8 neighbours; int8 components are dequantised through c,
// which the caller has scaled by quant_scale.
template <typename T, typename Decode>
void blend(const T* const p[8], const float c[8], int dim, float* out, Decode decode) {
  for (int d = 0; d < dim; ++d) {
    out[d] = c[0] * decode(p[0][d]) + c[1] * decode(p[1][d]) + c[2] * decode(p[2][d]) +
             c[3] * decode(p[3][d]) + c[4] * decode(p[4][d]) + c[5] * decode(p[5][d]) +
             c[6] * decode(p[6][d]) + c[7] * decode(p[7][d]);
  }
}

template <typename T>
float widen(T v) {
  return static_cast<float>(v);
}

}  // namespace

const char* grid_dtype_name(GridDtype dtype) {
  switch (dtype) {
    case GridDtype::kFloat32: return "float32";
    case GridDtype::kFloat16: return "float16";
    case GridDtype::kInt8: return "int8";
    case GridDtype::kInt4: return "int4";
  }
  return "unknown";
}

double nominal_quant_scale(GridDtype dtype, double radius, int dim) {
  if (dtype == GridDtype::kInt8) return radius / 127.0;
  if (dtype == GridDtype::kInt4) return 0.3 * radius / std::sqrt(static_cast<double>(dim));
  return 0.0;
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
  return static_cast<size_t>(data_size(file_dtype_, static_cast<uint64_t>(width_) * height_ * orientations_ * dim_));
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
  const int fd = open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) fail(path, std::string("cannot open file: ") + std::strerror(errno));
  const FdCloser closer{fd};
  struct stat st {};
  if (fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) fail(path, "cannot open file: not a regular file");
  const uint64_t file_size = static_cast<uint64_t>(st.st_size);
  if (file_size < kHeaderBytes)
    fail(path, "truncated header (" + std::to_string(file_size) + " bytes, need 512)");
  unsigned char h[kHeaderBytes];
  if (!detail::read_exactly(fd, 0, h, kHeaderBytes)) fail(path, "cannot read the header");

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
  if (!known_dtype(dtype))
    fail(path, "bad dtype " + std::to_string(dtype) +
                   " (expected 1 = float32, 2 = float16, 3 = int8 or 4 = int4)");
  if (dtype == static_cast<uint32_t>(GridDtype::kInt4) && d % 2 != 0)
    fail(path, "int4 data needs an even D (two components a byte), got D=" + std::to_string(d));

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
  const double nominal = nominal_quant_scale(g.file_dtype_, g.radius_, static_cast<int>(d));
  if (nominal > 0.0) {
    g.quant_scale_ = read<double>(h + 304);
    // docs/grid_format.md: the writers' quant_scale spans the sphere; a value far from it
    // decodes descriptors off the sphere (a fuzzed 1e161 decoded to ±inf).
    if (!(g.quant_scale_ >= 0.5 * nominal && g.quant_scale_ <= 2.0 * nominal)) {
      std::ostringstream os;
      os.precision(17);
      os << "bad quant_scale " << g.quant_scale_ << " for " << grid_dtype_name(g.file_dtype_)
         << " data (need " << nominal << " within a factor 2)";
      fail(path, os.str());
    }
  }

  // W·H·Θ ≤ 2^60 cannot overflow; the last factor can, and such a size is no real file anyway.
  const uint64_t cells = static_cast<uint64_t>(w) * hh * th;
  if (cells > std::numeric_limits<uint64_t>::max() / 8 / d)
    fail(path, "bad dimensions: W·H·Θ·D overflows");
  const uint64_t data_bytes = data_size(g.file_dtype_, cells * d);
  const uint64_t expected = kHeaderBytes + data_bytes;
  if (file_size != expected)
    fail(path, "file size " + std::to_string(file_size) + " bytes does not match header (expected " +
                   std::to_string(expected) + ")" +
                   (file_size < expected ? ": truncated" : ": trailing bytes"));

  const DataCheck check = check_data(fd, path, g.file_dtype_, data_bytes);
  if (check.crc != crc) {
    char buf[96];
    std::snprintf(buf, sizeof buf, "crc32 mismatch (header 0x%08x, data 0x%08x)", crc, check.crc);
    fail(path, buf);
  }
  // Non-finite components would turn every weight they touch into NaN: reject them here.
  if (check.non_finite) fail(path, "descriptor data contains non-finite values");

  // Only now, with the header, the size and the data checked, is the file mapped. The data
  // starts at offset 512 of a page-aligned mapping: aligned for every dtype.
  void* addr = mmap(nullptr, static_cast<size_t>(file_size), PROT_READ, MAP_PRIVATE, fd, 0);
  if (addr == MAP_FAILED) fail(path, std::string("cannot map file: ") + std::strerror(errno));
  auto map = std::make_shared<const Mapping>(addr, static_cast<size_t>(file_size));
  const unsigned char* raw = map->bytes() + kHeaderBytes;
  g.width_ = static_cast<int>(w);
  g.height_ = static_cast<int>(hh);
  g.orientations_ = static_cast<int>(th);
  g.dim_ = static_cast<int>(d);
  switch (g.file_dtype_) {
    case GridDtype::kFloat32: g.f32_ = reinterpret_cast<const float*>(raw); break;
    case GridDtype::kFloat16: g.f16_ = reinterpret_cast<const uint16_t*>(raw); break;
    case GridDtype::kInt8: g.i8_ = reinterpret_cast<const int8_t*>(raw); break;
    case GridDtype::kInt4: g.i4_ = raw; break;
  }
  g.storage_ = std::move(map);
  return g;
}

void DescriptorGrid::descriptor(int i, int j, int k, float* out) const {
  const size_t o = offset(i, j, k);
  if (f32_ != nullptr) {
    std::memcpy(out, f32_ + o, sizeof(float) * dim_);
  } else if (f16_ != nullptr) {
    const float* table = half_table();
    for (int d = 0; d < dim_; ++d) out[d] = table[f16_[o + d]];
  } else if (i8_ != nullptr) {
    const float s = static_cast<float>(quant_scale_);
    for (int d = 0; d < dim_; ++d) out[d] = s * static_cast<float>(i8_[o + d]);
  } else {
    const float s = static_cast<float>(quant_scale_);
    const NibblePair* table = nibble_table();
    for (int b = 0; b < dim_ / 2; ++b) {
      const NibblePair& q = table[i4_[o / 2 + b]];
      out[2 * b] = s * q[0];
      out[2 * b + 1] = s * q[1];
    }
  }
}

namespace {

// Σ_d (decode(p[d]) − query[d])² for `count` entries of `dim` components from `p` onwards. The
// sum runs in 8 independent lanes (components d, d + 8, … in lane d mod 8), which the compiler
// turns into vector instructions: a single running sum is a dependency chain it may not reorder.
template <typename T, typename Decode>
void entry_distances(const T* p, const float* query, int dim, size_t count, float* out, Decode decode) {
  constexpr int kLanes = 8;
  const int whole = dim - dim % kLanes;
  for (size_t e = 0; e < count; ++e, p += dim) {
    float lane[kLanes] = {};
    for (int d = 0; d < whole; d += kLanes)
      for (int l = 0; l < kLanes; ++l) {
        const float diff = decode(p[d + l]) - query[d + l];
        lane[l] += diff * diff;
      }
    float sum = ((lane[0] + lane[4]) + (lane[1] + lane[5])) + ((lane[2] + lane[6]) + (lane[3] + lane[7]));
    for (int d = whole; d < dim; ++d) {
      const float diff = decode(p[d]) - query[d];
      sum += diff * diff;
    }
    out[e] = sum;
  }
}

}  // namespace

void DescriptorGrid::squared_distances(const float* query, size_t first, size_t count, float* out) const {
  const size_t o = first * static_cast<size_t>(dim_);
  const float s = static_cast<float>(quant_scale_);
  if (f32_ != nullptr) {
    entry_distances(f32_ + o, query, dim_, count, out, widen<float>);
  } else if (f16_ != nullptr) {
    const float* table = half_table();
    entry_distances(f16_ + o, query, dim_, count, out, [table](uint16_t h) { return table[h]; });
  } else if (i8_ != nullptr) {
    entry_distances(i8_ + o, query, dim_, count, out, [s](int8_t q) { return s * static_cast<float>(q); });
  } else {
    const NibblePair* table = nibble_table();
    const uint8_t* p = i4_ + o / 2;
    for (size_t e = 0; e < count; ++e) {
      float sum = 0.f;
      for (int b = 0; b < dim_ / 2; ++b, ++p) {
        const NibblePair& q = table[*p];
        const float lo = s * q[0] - query[2 * b], hi = s * q[1] - query[2 * b + 1];
        sum += lo * lo + hi * hi;
      }
      out[e] = sum;
    }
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

  // int8 and int4: Σ c·(s·q) = Σ (c·s)·q, so the scale folds into the 8 weights.
  const float s = i8_ != nullptr || i4_ != nullptr ? static_cast<float>(quant_scale_) : 1.f;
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
    blend(p, c, dim_, out, widen<float>);
  } else if (f16_ != nullptr) {
    const uint16_t* const p[8] = {f16_ + o[0], f16_ + o[1], f16_ + o[2], f16_ + o[3],
                                  f16_ + o[4], f16_ + o[5], f16_ + o[6], f16_ + o[7]};
    const float* table = half_table();
    blend(p, c, dim_, out, [table](uint16_t h) { return table[h]; });
  } else if (i8_ != nullptr) {
    const int8_t* const p[8] = {i8_ + o[0], i8_ + o[1], i8_ + o[2], i8_ + o[3],
                                i8_ + o[4], i8_ + o[5], i8_ + o[6], i8_ + o[7]};
    blend(p, c, dim_, out, widen<int8_t>);
  } else {
    // Each byte holds components 2b and 2b + 1: blend the pairs, D / 2 bytes per neighbour.
    const uint8_t* const p[8] = {i4_ + o[0] / 2, i4_ + o[1] / 2, i4_ + o[2] / 2, i4_ + o[3] / 2,
                                 i4_ + o[4] / 2, i4_ + o[5] / 2, i4_ + o[6] / 2, i4_ + o[7] / 2};
    const NibblePair* table = nibble_table();
    for (int b = 0; b < dim_ / 2; ++b) {
      float lo = 0.f, hi = 0.f;
      for (int n = 0; n < 8; ++n) {
        const NibblePair& q = table[p[n][b]];
        lo += c[n] * q[0];
        hi += c[n] * q[1];
      }
      out[2 * b] = lo;
      out[2 * b + 1] = hi;
    }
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

GridFileInfo grid_file_info(const DescriptorGrid& grid) {
  GridFileInfo info;
  info.width = grid.width();
  info.height = grid.height();
  info.orientations = grid.orientations();
  info.dim = grid.dim();
  info.geotransform = grid.geotransform();
  info.footprint_m = grid.footprint_m();
  info.radius = grid.radius();
  info.input_px = grid.input_px();
  info.crs = grid.crs();
  info.model_sha256 = grid.model_sha256();
  return info;
}

GridFileWriter::GridFileWriter(std::string path, GridFileInfo info, GridDtype dtype)
    : path_(std::move(path)), info_(std::move(info)), dtype_(dtype) {
  if (!known_dtype(static_cast<uint32_t>(dtype_))) throw std::invalid_argument("GridFileWriter: unknown dtype");
  if (info_.width <= 0 || info_.height <= 0 || info_.orientations <= 0 || info_.dim <= 0)
    throw std::invalid_argument("GridFileWriter: dimensions must be > 0");
  const std::array<double, 6>& gt = info_.geotransform;
  if (!(gt[1] > 0.0) || gt[2] != 0.0 || gt[4] != 0.0 || gt[5] != -gt[1])
    throw std::invalid_argument("GridFileWriter: geotransform must be north-up (gt1 = -gt5 > 0)");
  const bool quantised = dtype_ == GridDtype::kInt8 || dtype_ == GridDtype::kInt4;
  if (quantised && !(info_.radius > 0.0 && std::isfinite(info_.radius)))
    throw std::invalid_argument(std::string("write_grid_file: ") + grid_dtype_name(dtype_) + " needs a grid radius > 0");
  if (dtype_ == GridDtype::kInt4 && info_.dim % 2 != 0)
    throw std::invalid_argument("write_grid_file: int4 needs an even descriptor dimension");
  encoded_.resize(static_cast<size_t>(
      data_size(dtype_, static_cast<uint64_t>(info_.width) * info_.orientations * info_.dim)));
  crc_ = static_cast<uint32_t>(crc32(0L, Z_NULL, 0));

  // A unique temporary beside `path` (same file system, so the rename is atomic); the header
  // is written last, when the crc32 is known.
  tmp_ = path_ + ".XXXXXX";
  fd_ = mkstemp(tmp_.data());
  if (fd_ < 0) throw std::runtime_error("cannot write grid file '" + path_ + "': " + std::strerror(errno));
  const unsigned char zeros[kHeaderBytes] = {};
  if (fchmod(fd_, 0644) != 0 || !write_all(fd_, zeros, kHeaderBytes)) {
    const int err = errno;
    close(fd_);  // a constructor that throws has no destructor run
    unlink(tmp_.c_str());
    throw std::runtime_error("cannot write grid file '" + path_ + "': " + std::strerror(err));
  }
}

GridFileWriter::~GridFileWriter() {
  if (fd_ < 0) return;  // committed
  close(fd_);
  unlink(tmp_.c_str());
}

void GridFileWriter::write_row(const float* values) {
  if (rows_ >= info_.height) throw std::invalid_argument("GridFileWriter: more than H rows");
  const size_t count = static_cast<size_t>(info_.width) * info_.orientations * info_.dim;
  const double quant_scale = nominal_quant_scale(dtype_, info_.radius, info_.dim);
  if (dtype_ == GridDtype::kInt4) std::fill(encoded_.begin(), encoded_.end(), 0);  // nibbles are OR-ed in
  for (size_t n = 0; n < count; ++n) {
    const float v = values[n];
    if (!std::isfinite(v))
      throw std::invalid_argument("write_grid_file: descriptor data contains non-finite values");
    switch (dtype_) {
      case GridDtype::kFloat32: std::memcpy(&encoded_[4 * n], &v, 4); break;
      case GridDtype::kFloat16: {
        const uint16_t hb = float_to_half(v);
        std::memcpy(&encoded_[2 * n], &hb, 2);
        break;
      }
      case GridDtype::kInt8: {
        const double q = std::clamp(std::round(v / quant_scale), -127.0, 127.0);
        encoded_[n] = static_cast<unsigned char>(static_cast<int8_t>(q));
        break;
      }
      case GridDtype::kInt4: {
        const int q = static_cast<int>(std::clamp(std::round(v / quant_scale), -7.0, 7.0));
        encoded_[n / 2] |= static_cast<unsigned char>((q & 0xf) << (n % 2 == 0 ? 0 : 4));
        break;
      }
    }
  }
  crc_ = static_cast<uint32_t>(crc32(crc_, encoded_.data(), static_cast<uInt>(encoded_.size())));
  if (!write_all(fd_, encoded_.data(), encoded_.size()))
    throw std::runtime_error("cannot write grid file '" + path_ + "': " + std::strerror(errno));
  ++rows_;
}

void GridFileWriter::commit() {
  if (fd_ < 0 || rows_ != info_.height)
    throw std::logic_error("GridFileWriter: commit after " + std::to_string(rows_) + " of " +
                           std::to_string(info_.height) + " rows");
  unsigned char h[kHeaderBytes] = {};
  std::memcpy(h, kMagic, 8);
  write<uint32_t>(h + 8, kVersion);
  write<uint32_t>(h + 12, kHeaderBytes);
  write<uint32_t>(h + 16, static_cast<uint32_t>(info_.width));
  write<uint32_t>(h + 20, static_cast<uint32_t>(info_.height));
  write<uint32_t>(h + 24, static_cast<uint32_t>(info_.orientations));
  write<uint32_t>(h + 28, static_cast<uint32_t>(info_.dim));
  write<uint32_t>(h + 32, static_cast<uint32_t>(dtype_));
  write<uint32_t>(h + 36, crc_);
  for (int m = 0; m < 6; ++m) write<double>(h + 40 + 8 * m, info_.geotransform[m]);
  write<double>(h + 88, info_.footprint_m);
  write<double>(h + 96, info_.radius);
  write<uint32_t>(h + 104, static_cast<uint32_t>(info_.input_px));
  std::strncpy(reinterpret_cast<char*>(h + 112), info_.model_sha256.c_str(), 64);
  std::strncpy(reinterpret_cast<char*>(h + 176), info_.crs.c_str(), 127);
  write<double>(h + 304, nominal_quant_scale(dtype_, info_.radius, info_.dim));

  // Flushed to disk before the rename, so that a crash leaves the old file or the new one.
  bool ok = lseek(fd_, 0, SEEK_SET) == 0 && write_all(fd_, h, kHeaderBytes) && fsync(fd_) == 0;
  int err = errno;
  const int fd = fd_;
  fd_ = -1;
  if (close(fd) != 0 && ok) ok = false, err = errno;
  if (ok && std::rename(tmp_.c_str(), path_.c_str()) != 0) ok = false, err = errno;
  if (!ok) {
    unlink(tmp_.c_str());
    throw std::runtime_error("cannot write grid file '" + path_ + "': " + std::strerror(err));
  }
}

void write_grid_file(const std::string& path, const DescriptorGrid& grid, GridDtype dtype) {
  GridFileWriter writer(path, grid_file_info(grid), dtype);
  const int per_node = grid.orientations() * grid.dim();
  std::vector<float> row(static_cast<size_t>(grid.width()) * per_node);
  for (int j = 0; j < grid.height(); ++j) {
    for (int i = 0; i < grid.width(); ++i)
      for (int k = 0; k < grid.orientations(); ++k)
        grid.descriptor(i, j, k, &row[static_cast<size_t>(i) * per_node + static_cast<size_t>(k) * grid.dim()]);
    writer.write_row(row.data());
  }
  writer.commit();
}

}  // namespace aerloc
