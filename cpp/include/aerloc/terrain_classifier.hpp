// Copyright aerloc authors.
//
// The terrain classifier of the second reference paper (§IV.A): camera frame -> per-cell class
// probabilities over the camera footprint, run with OpenCV DNN from models/terrain.onnx.
#pragma once

#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "aerloc/dense_model.hpp"

namespace aerloc {

/// The prediction tensor Î of the paper (§IV.C): C class probabilities for each of h×w cells
/// covering the camera's square footprint. Cell (row a, column b) is centred on normalised
/// image coordinates (u, v) = ((b + 0.5)/w − 0.5, (a + 0.5)/h − 0.5), u to the image's right
/// and v down, which docs/conventions.md maps to the ground point x_b = −v·footprint
/// (forward), y_b = −u·footprint (left) of the camera's body frame.
struct ClassProbabilities {
  int classes = 0;  ///< C
  int rows = 0;     ///< h
  int cols = 0;     ///< w
  double cell_m = 0.0;  ///< ground side of one cell, metres
  std::vector<std::string> names;  ///< class names in channel order (aerloc.classes)
  std::vector<float> data;         ///< [c][row][col], C·h·w values

  float at(int c, int row, int col) const {
    return data[(static_cast<size_t>(c) * rows + row) * cols + col];
  }
  /// Ground side of the square the cells cover, metres.
  double footprint_m() const { return cols * cell_m; }
};

/// Parameters of TerrainClassifier; the geometry comes from the model's metadata.
struct TerrainClassifierParams {
  /// ONNX model: input `image` N×3×S×S float RGB 0–255, output `probabilities` N×C×h×w
  /// (docs/model_format.md, "Second-paper models").
  std::string model_path = "models/terrain.onnx";
};

/// Classifies camera frames. Not thread-safe (cv::dnn::Net keeps state): one per thread.
class TerrainClassifier {
 public:
  /// Loads the model (DenseModel: metadata checks, one trial forward pass); throws
  /// std::runtime_error naming the path.
  explicit TerrainClassifier(const TerrainClassifierParams& params = {});

  /// Class probabilities of `frame` (8-bit gray, BGR or BGRA). The centre square of
  /// info().footprint_m / metres_per_pixel pixels (clamped to the frame) is resampled to the
  /// model's input, as ImageEmbedder does; cell_m is then that square's ground side over the
  /// cells, so a frame smaller than the footprint yields a smaller footprint. With unknown
  /// metres_per_pixel (≤ 0 or NaN) the largest centre square is taken to be the model's
  /// footprint.
  ClassProbabilities classify(const cv::Mat& frame, double metres_per_pixel);

  const DenseModelInfo& info() const { return model_.info(); }

 private:
  DenseModel model_;
};

}  // namespace aerloc
