// Copyright aerloc authors.
//
// The object detector standing in for the second reference paper's YOLOv3 (§IV.B): camera
// frame -> per-class object counts for the class-count measurement model, run with OpenCV DNN
// from models/detector.onnx.
#pragma once

#include <opencv2/core.hpp>
#include <string>

#include "aerloc/class_count_measurement_model.hpp"
#include "aerloc/dense_model.hpp"

namespace aerloc {

/// Parameters of ObjectDetector; the geometry and the threshold come from the model's metadata.
struct ObjectDetectorParams {
  /// ONNX model: input `image` N×3×S×S float RGB 0–255, output `heatmap` N×K×h×w in [0, 1]
  /// (docs/model_format.md, "Second-paper models"); other outputs are ignored.
  std::string model_path = "models/detector.onnx";
  /// Overrides the model's aerloc.detection_threshold when in [0, 1]; < 0: the model's.
  double threshold = -1.0;
};

/// Counts objects in camera frames. Not thread-safe (cv::dnn::Net keeps state): one per thread.
class ObjectDetector {
 public:
  /// Loads the model (DenseModel: metadata checks, one trial forward pass); throws
  /// std::runtime_error naming the path.
  explicit ObjectDetector(const ObjectDetectorParams& params = {});

  /// Object counts of `frame` (8-bit gray, BGR or BGRA), source kObjects: for each class, the
  /// heatmap cells that are local maxima (count_peaks) at or above threshold(). The frame is
  /// cropped and resampled as TerrainClassifier::classify does; footprint_m is the ground side
  /// of that crop (the model's footprint when metres_per_pixel is unknown).
  ClassCounts detect(const cv::Mat& frame, double metres_per_pixel);

  /// Cells of a rows×cols heatmap (row-major) whose value is ≥ threshold and ≥ each of its up
  /// to 8 neighbours (the 3×3 max-pool peaks of docs/model_format.md; a plateau of equal
  /// values counts every cell, as heat == max_pool3x3(heat) does).
  static int count_peaks(const float* heat, int rows, int cols, float threshold);

  double threshold() const { return threshold_; }
  const DenseModelInfo& info() const { return model_.info(); }

 private:
  DenseModel model_;
  double threshold_;
};

}  // namespace aerloc
