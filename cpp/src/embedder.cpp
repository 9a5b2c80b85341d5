// Copyright aerloc authors.
#include "aerloc/embedder.hpp"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

#include "aerloc/onnx_metadata.hpp"

namespace aerloc {
EmbedderInfo read_embedder_info(const ImageEmbedderParams& params) {
  EmbedderInfo info;
  info.metadata = read_onnx_metadata(params.model_path);
  const std::string& m = params.model_path;
  info.input_px = static_cast<int>(
      metadata_number(info.metadata, m, "aerloc.input_px", params.input_px, 1, 16384, true));
  info.embedding_dim = static_cast<int>(metadata_number(info.metadata, m, "aerloc.embedding_dim",
                                                       params.descriptor_dim, 1, 4096, true));
  info.footprint_m =
      metadata_number(info.metadata, m, "aerloc.footprint_m", params.footprint_m, 1e-6, 1e9, false);
  info.metres_per_pixel = metadata_number(info.metadata, m, "aerloc.metres_per_pixel",
                                          info.footprint_m / info.input_px, 1e-9, 1e9, false);
  info.radius = metadata_number(info.metadata, m, "aerloc.radius", info.radius, 1e-9, 1e9, false);
  const auto sha = info.metadata.find("aerloc.map_model_sha256");
  if (sha != info.metadata.end()) info.map_model_sha256 = sha->second;
  return info;
}

ImageEmbedder::ImageEmbedder(const ImageEmbedderParams& params) : params_(params) {
  if (params_.input_px <= 0) throw std::invalid_argument("ImageEmbedder: input_px must be > 0");
  // Reads the file first, so that a missing or non-ONNX file is a one-line error naming it.
  info_ = read_embedder_info(params_);
  try {
    net_ = cv::dnn::readNetFromONNX(params_.model_path);
  } catch (const cv::Exception& e) {
    throw std::runtime_error("cannot load ONNX model '" + params_.model_path +
                             "': " + std::string(e.what()).substr(0, 200));
  }
  if (net_.empty()) throw std::runtime_error("cannot load ONNX model '" + params_.model_path + "'");
  net_.setPreferableBackend(cv::dnn::DNN_BACKEND_OPENCV);
  net_.setPreferableTarget(cv::dnn::DNN_TARGET_CPU);
  // One forward pass now, so that a model with the wrong output fails at start-up.
  const int s = info_.input_px;
  cv::Mat grey(s, s, CV_8UC3, cv::Scalar(128, 128, 128));
  Eigen::VectorXf d;
  try {
    d = embed(grey, -1.0);
  } catch (const cv::Exception& e) {
    throw std::runtime_error("ONNX model '" + params_.model_path + "' failed on a " +
                             std::to_string(s) + "x" + std::to_string(s) +
                             " input: " + std::string(e.what()).substr(0, 200));
  }
  (void)d;
}

cv::Rect ImageEmbedder::centre_crop(const cv::Size& size, double side_px) {
  const int max_side = std::min(size.width, size.height);
  int side = static_cast<int>(std::lround(side_px));
  side = std::clamp(side, 1, std::max(max_side, 1));
  return cv::Rect((size.width - side) / 2, (size.height - side) / 2, side, side);
}

double ImageEmbedder::crop_side_px(const cv::Size& size, double metres_per_pixel,
                                   double footprint_m) {
  const double max_side = std::min(size.width, size.height);
  if (metres_per_pixel > 0.0 && std::isfinite(metres_per_pixel))
    return std::min(max_side, footprint_m / metres_per_pixel);
  return max_side;
}

double ImageEmbedder::crop_side_px(const cv::Size& size, double metres_per_pixel) const {
  return crop_side_px(size, metres_per_pixel, info_.footprint_m);
}

cv::Mat ImageEmbedder::input_blob(const cv::Mat& image, double side_px, int input_px) {
  if (image.empty()) throw std::invalid_argument("camera frame: empty image");
  if (image.depth() != CV_8U) throw std::invalid_argument("camera frame: need an 8-bit image");
  const cv::Mat crop = image(centre_crop(image.size(), side_px));
  cv::Mat rgb, resized, floats;
  switch (crop.channels()) {
    case 1: cv::cvtColor(crop, rgb, cv::COLOR_GRAY2RGB); break;
    case 3: cv::cvtColor(crop, rgb, cv::COLOR_BGR2RGB); break;
    case 4: cv::cvtColor(crop, rgb, cv::COLOR_BGRA2RGB); break;
    default: throw std::invalid_argument("camera frame: need 1, 3 or 4 channels");
  }
  cv::resize(rgb, resized, cv::Size(input_px, input_px), 0, 0, cv::INTER_AREA);
  resized.convertTo(floats, CV_32F);  // raw 0-255: normalisation is inside the graph
  return cv::dnn::blobFromImage(floats, 1.0, cv::Size(), cv::Scalar(), false, false, CV_32F);
}

Eigen::VectorXf ImageEmbedder::embed(const cv::Mat& image, double metres_per_pixel) {
  const cv::Mat blob =
      input_blob(image, crop_side_px(image.size(), metres_per_pixel), info_.input_px);
  net_.setInput(blob, "image");
  const cv::Mat out = net_.forward();
  if (static_cast<int>(out.total()) != info_.embedding_dim)
    throw std::runtime_error("ONNX model '" + params_.model_path + "' produced " +
                             std::to_string(out.total()) + " values, expected " +
                             std::to_string(info_.embedding_dim));
  const cv::Mat flat = out.reshape(1, 1);
  Eigen::VectorXf d(info_.embedding_dim);
  for (int n = 0; n < info_.embedding_dim; ++n) d[n] = flat.at<float>(0, n);
  return d;
}

}  // namespace aerloc
