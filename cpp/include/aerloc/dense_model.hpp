// Copyright aerloc authors.
//
// The common part of the second reference paper's two camera models (issue 7), the terrain
// classifier and the object detector: an ONNX network that maps the camera footprint to a
// K×h×w grid of cells, with its contract in the ONNX metadata (docs/model_format.md,
// "Second-paper models"), run with OpenCV DNN.
#pragma once

#include <map>
#include <opencv2/core.hpp>
#include <opencv2/dnn.hpp>
#include <string>
#include <vector>

namespace aerloc {

/// What a terrain or detector model is, from its ONNX metadata (docs/model_format.md). These
/// models exist only with metadata, so every key the C++ side needs is required.
struct DenseModelInfo {
  std::string kind;                ///< `aerloc.kind`: "terrain" or "detector"
  int input_px = 0;                ///< `aerloc.input_px`: S, input N×3×S×S
  int output_stride_px = 0;        ///< `aerloc.output_stride_px`: input pixels per output cell
  double metres_per_pixel = 0.0;   ///< `aerloc.metres_per_pixel`: resolution of the input
  double footprint_m = 0.0;        ///< `aerloc.footprint_m` = input_px · metres_per_pixel
  /// `aerloc.classes` (terrain) or `aerloc.object_classes` (detector), in channel order.
  std::vector<std::string> classes;
  int patch_px = 0;                ///< terrain: `aerloc.patch_px` (0 for a detector)
  double detection_threshold = 0;  ///< detector: `aerloc.detection_threshold` (0 for terrain)
  std::string decoding_sha256;     ///< `aerloc.decoding_sha256` (may be empty)
  std::string model_version;       ///< `aerloc.model_version` (may be empty)
  std::map<std::string, std::string> metadata;  ///< the whole metadata_props

  /// h = w = S / stride: output cells per side.
  int cells() const { return input_px / output_stride_px; }
  /// Ground side of one output cell, metres.
  double cell_m() const { return output_stride_px * metres_per_pixel; }
};

/// Reads and checks the metadata of the ONNX file `path` for a model of `kind` ("terrain" or
/// "detector"): the kind matches, every required key is present and valid, S is a multiple
/// of the stride, footprint_m = S · metres_per_pixel (to 0.1%), at least one class. Throws
/// std::runtime_error with one line naming the file and the key.
DenseModelInfo read_dense_model_info(const std::string& path, const std::string& kind);

/// Loads a terrain or detector model and runs it on camera frames. Not thread-safe
/// (cv::dnn::Net keeps state): one per thread.
class DenseModel {
 public:
  /// `output` is the output read by run() (`probabilities` or `heatmap`). Loads the metadata
  /// (read_dense_model_info) and the network, and runs it once on a blank input so that a
  /// model whose output is not 1×K×h×w fails here. std::runtime_error naming the path.
  DenseModel(const std::string& path, const std::string& kind, const std::string& output);

  /// The output for the camera frame `image` (8-bit gray, BGR or BGRA): its centre square of
  /// footprint_m / metres_per_pixel pixels, resized to S (ImageEmbedder::input_blob; the whole
  /// shorter side when metres_per_pixel is unknown, ≤ 0 or NaN). 1×K×h×w float32, owned by
  /// the network until the next run().
  cv::Mat run(const cv::Mat& image, double metres_per_pixel);

  /// Ground side in metres of the square run() feeds the model for a frame of `size`: the
  /// crop (whole pixels, clamped to the frame) times metres_per_pixel, or info().footprint_m
  /// when metres_per_pixel is unknown (the frame is then assumed to frame the footprint).
  double footprint_m(const cv::Size& size, double metres_per_pixel) const;

  const DenseModelInfo& info() const { return info_; }
  const std::string& path() const { return path_; }

 private:
  std::string path_, output_;
  DenseModelInfo info_;
  cv::dnn::Net net_;
};

}  // namespace aerloc
