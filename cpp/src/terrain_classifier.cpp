// Copyright aerloc authors.
#include "aerloc/terrain_classifier.hpp"

#include <cstring>

namespace aerloc {

TerrainClassifier::TerrainClassifier(const TerrainClassifierParams& params)
    : model_(params.model_path, "terrain", "probabilities") {}

ClassProbabilities TerrainClassifier::classify(const cv::Mat& frame, double metres_per_pixel) {
  const cv::Mat out = model_.run(frame, metres_per_pixel);
  const DenseModelInfo& info = model_.info();
  ClassProbabilities p;
  p.classes = static_cast<int>(info.classes.size());
  p.rows = p.cols = info.cells();
  p.names = info.classes;
  p.cell_m = model_.footprint_m(frame.size(), metres_per_pixel) / p.cols;
  p.data.resize(out.total());
  std::memcpy(p.data.data(), out.ptr<float>(), sizeof(float) * p.data.size());  // NCHW, N = 1
  return p;
}

}  // namespace aerloc
