// Copyright aerloc authors.
//
// aerloc_embed MODEL INPUT_PX IMAGE [IMAGE ...]
// Prints, one line per image file, the descriptor F(image) that the node computes (OpenCV DNN,
// aerloc::ImageEmbedder, ground sample distance unknown: the largest centre square), as
// space-separated %.9g values. Used by the Python test that compares OpenCV DNN with
// onnxruntime. Errors: one line on stderr, exit 1.
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <opencv2/imgcodecs.hpp>
#include <string>

#include "aerloc/embedder.hpp"

int main(int argc, char** argv) {
  if (argc < 4 || std::string(argv[1]) == "--help") {
    std::fprintf(stderr, "usage: aerloc_embed MODEL INPUT_PX IMAGE [IMAGE ...]\n");
    return 1;
  }
  char* end = nullptr;
  const long input_px = std::strtol(argv[2], &end, 10);
  if (end == argv[2] || *end != '\0' || input_px < 8 || input_px > 4096) {
    std::fprintf(stderr, "aerloc_embed: bad INPUT_PX '%s' (need an integer in [8, 4096])\n", argv[2]);
    return 1;
  }
  try {
    aerloc::ImageEmbedderParams params;
    params.model_path = argv[1];
    params.input_px = static_cast<int>(input_px);
    aerloc::ImageEmbedder embedder(params);
    for (int a = 3; a < argc; ++a) {
      const cv::Mat image = cv::imread(argv[a], cv::IMREAD_COLOR);
      if (image.empty()) {
        std::fprintf(stderr, "aerloc_embed: cannot read image '%s'\n", argv[a]);
        return 1;
      }
      const Eigen::VectorXf d = embedder.embed(image, -1.0);
      for (int c = 0; c < d.size(); ++c) std::printf(c ? " %.9g" : "%.9g", d[c]);
      std::printf("\n");
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "aerloc_embed: %s\n", e.what());
    return 1;
  }
  return 0;
}
