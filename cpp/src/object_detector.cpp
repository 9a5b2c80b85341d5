// Copyright aerloc authors.
#include "aerloc/object_detector.hpp"

#include <algorithm>

namespace aerloc {

ObjectDetector::ObjectDetector(const ObjectDetectorParams& params)
    : model_(params.model_path, "detector", "heatmap"),
      threshold_(params.threshold >= 0.0 && params.threshold <= 1.0
                     ? params.threshold
                     : model_.info().detection_threshold) {}

int ObjectDetector::count_peaks(const float* heat, int rows, int cols, float threshold) {
  int count = 0;
  for (int r = 0; r < rows; ++r)
    for (int c = 0; c < cols; ++c) {
      const float v = heat[static_cast<size_t>(r) * cols + c];
      if (!(v >= threshold)) continue;
      bool peak = true;
      for (int rr = std::max(r - 1, 0); peak && rr <= std::min(r + 1, rows - 1); ++rr)
        for (int cc = std::max(c - 1, 0); cc <= std::min(c + 1, cols - 1); ++cc)
          if (heat[static_cast<size_t>(rr) * cols + cc] > v) {
            peak = false;
            break;
          }
      count += peak;
    }
  return count;
}

ClassCounts ObjectDetector::detect(const cv::Mat& frame, double metres_per_pixel) {
  const cv::Mat out = model_.run(frame, metres_per_pixel);
  const DenseModelInfo& info = model_.info();
  ClassCounts counts;
  counts.source = CountSource::kObjects;
  counts.names = info.classes;
  counts.footprint_m = model_.footprint_m(frame.size(), metres_per_pixel);
  const int n = info.cells();
  const float* heat = out.ptr<float>();
  for (size_t k = 0; k < info.classes.size(); ++k)
    counts.counts.push_back(count_peaks(heat + k * n * n, n, n, static_cast<float>(threshold_)));
  return counts;
}

}  // namespace aerloc
