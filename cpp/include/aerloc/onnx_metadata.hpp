// Copyright aerloc authors.
//
// The `metadata_props` of an ONNX model file: the string key/value pairs through which
// python -m train.export passes the preprocessing contract (docs/model_format.md). Read with
// a small protobuf wire-format walker, so that the core library needs no protobuf or ONNX
// dependency and skips the (large) graph without reading it.
#pragma once

#include <map>
#include <string>

namespace aerloc {

/// Reads ModelProto.metadata_props (field 14, repeated StringStringEntryProto {1: key,
/// 2: value}) of the ONNX file `path`; an empty map when the model has none.
///
/// Only the top level of the ModelProto is walked; every other field, the graph (field 7)
/// included, is skipped by seeking past it. Throws std::runtime_error with one line naming the
/// file and the problem: the file cannot be opened, a field runs past its end (truncated), the
/// bytes are not a protobuf ModelProto (bad wire type or varint, no graph), or a metadata
/// entry is malformed or repeats a key (which onnx.checker rejects too).
std::map<std::string, std::string> read_onnx_metadata(const std::string& path);

/// The value of `key` in `metadata` (read from the model file `model`) as a number in
/// [lo, hi], an integer when `integer`; `fallback` when the key is absent. Throws
/// std::runtime_error with one line naming the file and the key for any other value.
double metadata_number(const std::map<std::string, std::string>& metadata, const std::string& model,
                       const std::string& key, double fallback, double lo, double hi, bool integer);

}  // namespace aerloc
