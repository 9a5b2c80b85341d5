// Copyright aerloc authors.
#include <gtest/gtest.h>

#include <cstdint>
#include <fstream>
#include <map>
#include <stdexcept>
#include <string>

#include "aerloc/onnx_metadata.hpp"
#include "test_util.hpp"

namespace {

using Metadata = std::map<std::string, std::string>;

// A hand-encoded protobuf writer, independent of the reader under test.
std::string varint(uint64_t v) {
  std::string s;
  do {
    s.push_back(static_cast<char>((v & 0x7f) | (v > 0x7f ? 0x80 : 0)));
    v >>= 7;
  } while (v != 0);
  return s;
}
std::string tag(uint64_t field, int wire_type) { return varint(field << 3 | wire_type); }
std::string bytes_field(uint64_t field, const std::string& payload) {
  return tag(field, 2) + varint(payload.size()) + payload;
}
std::string entry(const std::string& key, const std::string& value) {
  return bytes_field(14, bytes_field(1, key) + bytes_field(2, value));
}

// A ModelProto with every kind of field around the metadata: ir_version (varint), producer
// (string), a 300 kB "graph" (field 7, skipped unread), an opset_import, fixed32/fixed64 fields.
std::string model_bytes(const std::string& metadata) {
  std::string graph = bytes_field(1, "node") + std::string(300000, '\x07');
  return tag(1, 0) + varint(8) + bytes_field(2, "pytorch") + entry("aerloc.branch", "image") +
         bytes_field(7, graph) + bytes_field(8, tag(2, 0) + varint(17)) + tag(21, 5) + "abcd" +
         tag(22, 1) + "abcdefgh" + metadata;
}

std::string write(const std::string& name, const std::string& bytes) {
  const std::string path = aerloc_test::tmp_path(name);
  std::ofstream(path, std::ios::binary | std::ios::trunc) << bytes;
  return path;
}

std::string error_of(const std::string& path) {
  try {
    aerloc::read_onnx_metadata(path);
  } catch (const std::runtime_error& e) {
    const std::string msg = e.what();
    EXPECT_EQ(msg.find('\n'), std::string::npos) << "one line: " << msg;
    EXPECT_NE(msg.find(path), std::string::npos) << "names the file: " << msg;
    return msg;
  }
  return "";
}

}  // namespace

TEST(OnnxMetadata, ReadsEveryEntryAndSkipsTheRest) {
  // An entry with an unknown field and fields in the other order; a value with a NUL byte.
  const std::string odd = bytes_field(14, tag(3, 0) + varint(1) + bytes_field(2, std::string("a\0b", 3)) +
                                              bytes_field(1, "aerloc.odd"));
  const std::string path = write("meta.onnx", model_bytes(entry("aerloc.input_px", "64") +
                                                          entry("aerloc.embedding_dim", "16") +
                                                          entry("aerloc.empty", "") + odd));
  const Metadata expected{{"aerloc.branch", "image"},
                          {"aerloc.input_px", "64"},
                          {"aerloc.embedding_dim", "16"},
                          {"aerloc.empty", ""},
                          {"aerloc.odd", std::string("a\0b", 3)}};
  EXPECT_EQ(aerloc::read_onnx_metadata(path), expected);
}

TEST(OnnxMetadata, ModelWithoutMetadataGivesAnEmptyMap) {
  EXPECT_TRUE(aerloc::read_onnx_metadata(AERLOC_TINY_MODEL).empty());
  EXPECT_TRUE(aerloc::read_onnx_metadata(write("bare.onnx", bytes_field(7, "g"))).empty());
}

TEST(OnnxMetadata, ShippedImageModelParses) {
  if (!std::ifstream(AERLOC_IMAGE_MODEL).good()) FAIL() << "models/image.onnx not found";
  const Metadata m = aerloc::read_onnx_metadata(AERLOC_IMAGE_MODEL);
  if (m.empty()) FAIL() << "models/image.onnx has no metadata yet";
  EXPECT_EQ(m.at("aerloc.branch"), "image");
  EXPECT_EQ(m.at("aerloc.map_model_sha256").size(), 64u);
}

TEST(OnnxMetadataErrors, MissingFile) {
  const std::string msg = error_of(aerloc_test::tmp_path("no_such_model.onnx"));
  EXPECT_NE(msg.find("cannot open"), std::string::npos) << msg;
}

TEST(OnnxMetadataErrors, EmptyFile) {
  EXPECT_NE(error_of(write("empty.onnx", "")).find("empty"), std::string::npos);
}

TEST(OnnxMetadataErrors, TruncatedAnywhere) {
  const std::string full = model_bytes(entry("aerloc.input_px", "64"));
  // Inside the graph, inside the trailing metadata entry, and in the middle of a tag's varint.
  for (size_t cut : {size_t{2000}, full.size() - 3, size_t{1}}) {
    const std::string msg = error_of(write("truncated.onnx", full.substr(0, cut)));
    EXPECT_NE(msg.find("truncated"), std::string::npos) << cut << ": " << msg;
  }
}

TEST(OnnxMetadataErrors, NotAnOnnxFile) {
  // Text: 't' is field 14 with wire type 4 (end group), which no ModelProto contains.
  for (const std::string& bytes : {std::string("this is not an onnx file"), std::string("\x08\x07", 2),
                                   std::string(12, '\xff'), tag(0, 0) + varint(1)}) {
    const std::string msg = error_of(write("not_onnx.onnx", bytes));
    EXPECT_NE(msg.find("not an ONNX model"), std::string::npos) << msg;
  }
  EXPECT_NE(error_of(write("no_graph.onnx", tag(1, 0) + varint(8))).find("no graph"), std::string::npos);
}

TEST(OnnxMetadataErrors, BadEntries) {
  EXPECT_NE(error_of(write("dup.onnx", model_bytes(entry("aerloc.branch", "map")))).find("repeats the key"),
            std::string::npos);
  EXPECT_NE(error_of(write("nokey.onnx", model_bytes(bytes_field(14, bytes_field(2, "v"))))).find("without a key"),
            std::string::npos);
  // The entry's own length says 5, its key field claims 9 bytes.
  EXPECT_NE(error_of(write("bad_entry.onnx", model_bytes(bytes_field(14, tag(1, 2) + varint(9) + "abc")))).find("malformed"),
            std::string::npos);
}

TEST(OnnxMetadataErrors, DirectoryIsNotAModel) {
  EXPECT_NE(error_of(AERLOC_TEST_TMP_DIR).find("not a regular file"), std::string::npos);
}
