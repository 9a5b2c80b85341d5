// Copyright aerloc authors.
#include "aerloc/onnx_metadata.hpp"

#include <sys/stat.h>

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

namespace aerloc {
namespace {

// Protobuf wire types (https://protobuf.dev/programming-guides/encoding/).
constexpr int kVarint = 0, kFixed64 = 1, kLengthDelimited = 2, kFixed32 = 5;
// ModelProto field numbers (onnx/onnx.proto).
constexpr uint64_t kGraphField = 7, kMetadataField = 14;

// Reads protobuf fields from a byte source: the file (top level, seeking past what it skips)
// or an in-memory entry. `get` returns the next byte or -1 at the end.
class WireReader {
 public:
  WireReader(const std::string& path, uint64_t size) : path_(path), size_(size) {}
  virtual ~WireReader() = default;

  uint64_t position() const { return pos_; }
  bool at_end() const { return pos_ >= size_; }

  uint64_t varint(const char* what) {
    uint64_t v = 0;
    for (int shift = 0; shift < 64; shift += 7) {
      if (at_end()) fail("truncated (" + std::string(what) + " runs past the end)");
      const int b = get();
      ++pos_;
      v |= static_cast<uint64_t>(b & 0x7f) << shift;
      if ((b & 0x80) == 0) return v;
    }
    not_onnx("varint longer than 10 bytes at byte " + std::to_string(pos_));
  }

  /// Skips the payload of a field of wire type `type` (tag already read); returns the length
  /// of a length-delimited payload and leaves it unread when `keep` is set.
  uint64_t payload(int type, uint64_t field, bool keep = false) {
    uint64_t n = 0;
    switch (type) {
      case kVarint: varint("a varint"); return 0;
      case kFixed64: n = 8; break;
      case kFixed32: n = 4; break;
      case kLengthDelimited: n = varint("a length"); break;
      default:
        not_onnx("protobuf wire type " + std::to_string(type) + " at byte " + std::to_string(pos_));
    }
    if (n > size_ - pos_)
      fail("truncated (field " + std::to_string(field) + " of " + std::to_string(n) + " bytes at byte " +
           std::to_string(pos_) + " runs past the end of the " + std::to_string(size_) + " bytes)");
    if (!keep) skip(n);
    return n;
  }

  [[noreturn]] void fail(const std::string& problem) const {
    throw std::runtime_error("ONNX model '" + path_ + "': " + problem);
  }
  [[noreturn]] void not_onnx(const std::string& why) const { fail("not an ONNX model (" + why + ")"); }

 protected:
  virtual int get() = 0;
  virtual void skip(uint64_t n) { pos_ += n; }
  uint64_t pos_ = 0;

 private:
  const std::string& path_;
  uint64_t size_;
};

class FileReader : public WireReader {
 public:
  FileReader(const std::string& path, std::ifstream& in, uint64_t size) : WireReader(path, size), in_(in) {}
  std::string bytes(uint64_t n) {
    std::string s(n, '\0');
    if (!in_.read(s.data(), static_cast<std::streamsize>(n)))
      fail("cannot read " + std::to_string(n) + " bytes");
    pos_ += n;
    return s;
  }

 protected:
  int get() override { return in_.get(); }
  void skip(uint64_t n) override {
    in_.seekg(static_cast<std::streamoff>(n), std::ios::cur);
    pos_ += n;
  }

 private:
  std::ifstream& in_;
};

class BufferReader : public WireReader {
 public:
  BufferReader(const std::string& path, const std::string& buffer)
      : WireReader(path, buffer.size()), buffer_(buffer) {}
  std::string bytes(uint64_t n) {
    std::string s = buffer_.substr(pos_, n);
    pos_ += n;
    return s;
  }

 protected:
  int get() override { return static_cast<unsigned char>(buffer_[pos_]); }

 private:
  const std::string& buffer_;
};

}  // namespace

std::map<std::string, std::string> read_onnx_metadata(const std::string& path) {
  const std::string what = "ONNX model '" + path + "': ";
  struct stat st {};
  if (stat(path.c_str(), &st) != 0)
    throw std::runtime_error(what + "cannot open file: " + std::strerror(errno));
  // A directory opens as a stream too, and would then read as garbage.
  if (!S_ISREG(st.st_mode)) throw std::runtime_error(what + "cannot open file: not a regular file");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error(what + "cannot open file: " + std::strerror(errno));
  if (st.st_size == 0) throw std::runtime_error(what + "empty file");

  FileReader top(path, in, static_cast<uint64_t>(st.st_size));
  std::map<std::string, std::string> metadata;
  bool has_graph = false;
  while (!top.at_end()) {
    const uint64_t start = top.position();
    const uint64_t tag = top.varint("a field tag");
    const uint64_t field = tag >> 3;
    const int type = static_cast<int>(tag & 7);
    if (field == 0) top.not_onnx("field number 0 at byte " + std::to_string(start));
    if ((field == kGraphField || field == kMetadataField) && type != kLengthDelimited)
      top.not_onnx("field " + std::to_string(field) + " has wire type " + std::to_string(type));
    has_graph |= field == kGraphField;
    if (field != kMetadataField) {
      top.payload(type, field);
      continue;
    }
    // StringStringEntryProto {1: key, 2: value}: small, so read whole and walk in memory.
    const std::string entry = top.bytes(top.payload(type, field, /*keep=*/true));
    BufferReader r(path, entry);
    std::string key, value;
    bool has_key = false;
    try {
      while (!r.at_end()) {
        const uint64_t t = r.varint("a field tag");
        const uint64_t f = t >> 3;
        const int ft = static_cast<int>(t & 7);
        if ((f == 1 || f == 2) && ft == kLengthDelimited) {
          std::string s = r.bytes(r.payload(ft, f, /*keep=*/true));
          if (f == 1) {
            key = std::move(s);
            has_key = true;
          } else {
            value = std::move(s);
          }
        } else {
          r.payload(ft, f);
        }
      }
    } catch (const std::runtime_error&) {
      top.fail("malformed metadata_props entry at byte " + std::to_string(start));
    }
    if (!has_key) top.fail("metadata_props entry without a key at byte " + std::to_string(start));
    if (!metadata.emplace(key, std::move(value)).second)
      top.fail("metadata_props repeats the key '" + key + "'");
  }
  if (!has_graph) top.not_onnx("no graph");
  return metadata;
}

double metadata_number(const std::map<std::string, std::string>& metadata, const std::string& model,
                       const std::string& key, double fallback, double lo, double hi, bool integer) {
  const auto it = metadata.find(key);
  if (it == metadata.end()) return fallback;
  const char* text = it->second.c_str();
  errno = 0;
  char* end = nullptr;
  const double v = std::strtod(text, &end);
  if (end == text || *end != '\0' || errno == ERANGE || !(v >= lo && v <= hi) ||
      (integer && v != std::floor(v))) {
    std::ostringstream os;
    os << "ONNX model '" << model << "': metadata " << key << " = '" << it->second << "' is not "
       << (integer ? "an integer" : "a number") << " in [" << lo << ", " << hi << "]";
    throw std::runtime_error(os.str());
  }
  return v;
}

}  // namespace aerloc
