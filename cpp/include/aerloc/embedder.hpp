// Copyright aerloc authors.
//
// The image branch F(·) of the embedding network (paper 1, §IV): camera image -> 16-D
// descriptor on the sphere of radius 32, run with OpenCV DNN from models/image.onnx.
#pragma once

#include <Eigen/Core>
#include <opencv2/core.hpp>
#include <opencv2/dnn.hpp>
#include <map>
#include <string>

namespace aerloc {

/// Parameters of ImageEmbedder. A model that declares its geometry in its ONNX metadata
/// (docs/model_format.md) overrides input_px, footprint_m and descriptor_dim: those are the
/// fallback for a model without metadata.
struct ImageEmbedderParams {
  /// ONNX model: input `image` N×3×S×S float RGB 0–255, output `descriptor` N×D.
  std::string model_path = "models/image.onnx";
  /// S, the network's input side in pixels (metadata `aerloc.input_px`, grid `input_px`).
  int input_px = 64;
  /// Ground side in metres of the square the network expects to see (metadata
  /// `aerloc.footprint_m`, grid `footprint_m`).
  double footprint_m = 115.2;
  /// Expected output dimension D (metadata `aerloc.embedding_dim`; checked on the first
  /// forward pass).
  int descriptor_dim = 16;
};

/// What an image model is, from its ONNX metadata (docs/model_format.md) where it says so and
/// from ImageEmbedderParams where it does not.
struct EmbedderInfo {
  int input_px = 0;               ///< `aerloc.input_px`, else params.input_px
  int embedding_dim = 0;          ///< `aerloc.embedding_dim`, else params.descriptor_dim
  double footprint_m = 0.0;       ///< `aerloc.footprint_m`, else params.footprint_m
  double metres_per_pixel = 0.0;  ///< `aerloc.metres_per_pixel`, else footprint_m / input_px
  double radius = 32.0;           ///< `aerloc.radius`, else 32 (paper 1, §IV)
  /// `aerloc.map_model_sha256`: the map model exported with this one; empty when undeclared.
  std::string map_model_sha256;
  /// The model's whole metadata_props (empty for a model exported without them).
  std::map<std::string, std::string> metadata;

  /// Whether the model's metadata has `key` (e.g. "aerloc.embedding_dim").
  bool declares(const std::string& key) const { return metadata.count(key) != 0; }
};

/// Reads the metadata of params.model_path (without loading the network) and fills the rest
/// from `params`. Throws std::runtime_error with one line naming the file for an unreadable
/// or non-ONNX file, or naming the key for a value that is not a valid number.
EmbedderInfo read_embedder_info(const ImageEmbedderParams& params);

/// Embeds camera frames. Not thread-safe (cv::dnn::Net keeps state): one per thread.
class ImageEmbedder {
 public:
  /// Loads the model and its metadata (read_embedder_info); throws std::runtime_error naming
  /// the path if it cannot be read or does not produce info().embedding_dim outputs for a
  /// blank input.
  explicit ImageEmbedder(const ImageEmbedderParams& params);

  /// Descriptor of `image` (8-bit gray, BGR or BGRA).
  ///
  /// The network was trained on crops covering info().footprint_m metres, so when the
  /// frame's ground sample distance is known (metres_per_pixel > 0 and finite) the centre
  /// square of side footprint_m / metres_per_pixel pixels is used (clamped to the image);
  /// otherwise the largest centre square, assuming the camera already frames the footprint.
  /// The crop is resized with INTER_AREA (anti-aliased) to info().input_px, converted to RGB
  /// float 0–255 and fed as an NCHW blob.
  Eigen::VectorXf embed(const cv::Mat& image, double metres_per_pixel);

  /// The centre-square crop embed() would use (exposed for tests and the localiser).
  static cv::Rect centre_crop(const cv::Size& size, double side_px);
  /// Side in pixels of the crop for `metres_per_pixel` (see embed()).
  double crop_side_px(const cv::Size& size, double metres_per_pixel) const;
  /// The same for a model trained on `footprint_m`: footprint_m / metres_per_pixel clamped to
  /// the shorter side, or the shorter side when metres_per_pixel is not > 0 and finite.
  static double crop_side_px(const cv::Size& size, double metres_per_pixel, double footprint_m);
  /// The network input for `image` (8-bit gray, BGR or BGRA): its centre square of side_px
  /// (centre_crop), resized with INTER_AREA to input_px, as a 1×3×S×S RGB float 0–255 blob.
  /// The input contract of every aerloc model (docs/model_format.md): the embedder, the
  /// terrain classifier and the object detector share it. std::invalid_argument for an empty,
  /// non-8-bit or 2-channel image.
  static cv::Mat input_blob(const cv::Mat& image, double side_px, int input_px);

  const ImageEmbedderParams& params() const { return params_; }
  /// The geometry the embedder uses: the model's metadata, else params().
  const EmbedderInfo& info() const { return info_; }

 private:
  ImageEmbedderParams params_;
  EmbedderInfo info_;
  cv::dnn::Net net_;
};

}  // namespace aerloc
