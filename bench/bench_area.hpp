// Copyright aerloc authors.
//
// The aerial mosaic of an area directory (area.yaml as python/train/sim/area.py writes it), for the
// benchmarks that fly simulated cameras over it.
#pragma once

#include <cstdlib>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "aerloc/camera_view.hpp"

namespace aerloc_bench {

/// Reads `geotransform` (a block list of six numbers) and `aerial` from area_dir/area.yaml
/// (OpenCV's FileStorage rejects YAML without its own header) and loads the mosaic. Throws
/// std::runtime_error with a one-line reason.
inline aerloc::NorthUpRaster load_area_aerial(const std::string& area_dir) {
  const std::string yaml = area_dir + "/area.yaml";
  std::ifstream in(yaml);
  if (!in) throw std::runtime_error("cannot read '" + yaml + "'");
  std::vector<double> gt;
  std::string aerial, line;
  bool in_gt = false;
  while (std::getline(in, line)) {
    if (in_gt && line.rfind("- ", 0) == 0) {
      gt.push_back(std::strtod(line.c_str() + 2, nullptr));
      continue;
    }
    in_gt = line == "geotransform:";
    if (line.rfind("aerial:", 0) == 0) {
      std::istringstream value(line.substr(7));
      value >> aerial;
    }
  }
  if (gt.size() != 6 || !(gt[1] > 0) || gt[2] != 0 || gt[4] != 0 || gt[5] != -gt[1])
    throw std::runtime_error("'" + yaml + "': no north-up geotransform (x0, gsd, 0, y0, 0, -gsd)");
  if (aerial.empty()) throw std::runtime_error("'" + yaml + "': no 'aerial' image");
  aerloc::NorthUpRaster r;
  r.image = cv::imread(area_dir + "/" + aerial, cv::IMREAD_COLOR);
  if (r.image.empty())
    throw std::runtime_error("cannot read aerial mosaic '" + area_dir + "/" + aerial + "'");
  r.x0 = gt[0];
  r.y0 = gt[3];
  r.gsd = gt[1];
  return r;
}

}  // namespace aerloc_bench
