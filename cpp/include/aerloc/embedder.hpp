// Copyright aerloc authors.
//
// The image branch F(·) of the embedding network (paper 1, §IV): camera image -> 16-D
// descriptor on the sphere of radius 32, run with OpenCV DNN from models/image.onnx.
#pragma once

#include <Eigen/Core>
#include <opencv2/core.hpp>
#include <opencv2/dnn.hpp>
#include <string>

namespace aerloc {

/// Parameters of ImageEmbedder.
struct ImageEmbedderParams {
  /// ONNX model: input `image` N×3×S×S float RGB 0–255, output `descriptor` N×D.
  std::string model_path = "models/image.onnx";
  /// S, the network's input side in pixels (grid header `input_px`, models/model.yaml).
  int input_px = 64;
  /// Ground side in metres of the square the network expects to see (grid `footprint_m`).
  double footprint_m = 115.2;
  /// Expected output dimension D (checked on the first forward pass).
  int descriptor_dim = 16;
};

/// Embeds camera frames. Not thread-safe (cv::dnn::Net keeps state): one per thread.
class ImageEmbedder {
 public:
  /// Loads the model; throws std::runtime_error naming the path if it cannot be read or
  /// does not produce `descriptor_dim` outputs for a blank input.
  explicit ImageEmbedder(const ImageEmbedderParams& params);

  /// Descriptor of `image` (8-bit gray, BGR or BGRA).
  ///
  /// The network was trained on crops covering `footprint_m` metres, so when the frame's
  /// ground sample distance is known (metres_per_pixel > 0 and finite) the centre square of
  /// side footprint_m / metres_per_pixel pixels is used (clamped to the image); otherwise the
  /// largest centre square, assuming the camera already frames the footprint. The crop is
  /// resized with INTER_AREA (anti-aliased) to input_px, converted to RGB float 0–255 and
  /// fed as an NCHW blob.
  Eigen::VectorXf embed(const cv::Mat& image, double metres_per_pixel);

  /// The centre-square crop embed() would use (exposed for tests and the localiser).
  static cv::Rect centre_crop(const cv::Size& size, double side_px);
  /// Side in pixels of the crop for `metres_per_pixel` (see embed()).
  double crop_side_px(const cv::Size& size, double metres_per_pixel) const;

  const ImageEmbedderParams& params() const { return params_; }

 private:
  ImageEmbedderParams params_;
  cv::dnn::Net net_;
  cv::Mat rgb_, resized_, floats_;  // reused buffers
};

}  // namespace aerloc
