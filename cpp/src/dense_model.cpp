// Copyright aerloc authors.
#include "aerloc/dense_model.hpp"

#include <cmath>
#include <sstream>
#include <stdexcept>

#include "aerloc/embedder.hpp"
#include "aerloc/onnx_metadata.hpp"

namespace aerloc {
namespace {

[[noreturn]] void fail(const std::string& path, const std::string& problem) {
  throw std::runtime_error("ONNX model '" + path + "': " + problem);
}

const std::string& required(const std::map<std::string, std::string>& metadata,
                            const std::string& path, const std::string& key) {
  const auto it = metadata.find(key);
  if (it == metadata.end()) fail(path, "metadata has no " + key);
  return it->second;
}

double required_number(const std::map<std::string, std::string>& metadata,
                       const std::string& path, const std::string& key, double lo, double hi,
                       bool integer) {
  required(metadata, path, key);
  return metadata_number(metadata, path, key, 0.0, lo, hi, integer);
}

std::vector<std::string> split_names(const std::string& text) {
  std::vector<std::string> out;
  std::stringstream in(text);
  for (std::string name; std::getline(in, name, ',');) out.push_back(name);
  if (!text.empty() && text.back() == ',') out.emplace_back();
  return out;
}

}  // namespace

DenseModelInfo read_dense_model_info(const std::string& path, const std::string& kind) {
  DenseModelInfo info;
  info.metadata = read_onnx_metadata(path);
  const auto& md = info.metadata;
  info.kind = required(md, path, "aerloc.kind");
  if (info.kind != kind)
    fail(path, "metadata aerloc.kind = '" + info.kind + "', expected '" + kind + "'");
  info.input_px = static_cast<int>(required_number(md, path, "aerloc.input_px", 1, 16384, true));
  info.output_stride_px =
      static_cast<int>(required_number(md, path, "aerloc.output_stride_px", 1, 16384, true));
  if (info.input_px % info.output_stride_px != 0)
    fail(path, "metadata aerloc.input_px = " + std::to_string(info.input_px) +
                   " is not a multiple of aerloc.output_stride_px = " +
                   std::to_string(info.output_stride_px));
  info.metres_per_pixel = required_number(md, path, "aerloc.metres_per_pixel", 1e-9, 1e9, false);
  info.footprint_m = required_number(md, path, "aerloc.footprint_m", 1e-9, 1e12, false);
  if (std::abs(info.footprint_m - info.input_px * info.metres_per_pixel) > 1e-3 * info.footprint_m) {
    std::ostringstream os;
    os << "metadata aerloc.footprint_m = " << info.footprint_m << " is not aerloc.input_px · "
       << "aerloc.metres_per_pixel = " << info.input_px * info.metres_per_pixel;
    fail(path, os.str());
  }
  const std::string classes_key = kind == "detector" ? "aerloc.object_classes" : "aerloc.classes";
  info.classes = split_names(required(md, path, classes_key));
  for (const std::string& name : info.classes)
    if (name.empty()) fail(path, "metadata " + classes_key + " has an empty class name");
  if (info.classes.empty()) fail(path, "metadata " + classes_key + " names no class");
  const auto sha = md.find("aerloc.decoding_sha256");  // both kinds learnt from decoded maps
  if (sha != md.end()) info.decoding_sha256 = sha->second;
  if (kind == "terrain") {
    info.patch_px = static_cast<int>(required_number(md, path, "aerloc.patch_px", 1, 16384, true));
  } else {
    info.detection_threshold =
        required_number(md, path, "aerloc.detection_threshold", 0.0, 1.0, false);
  }
  const auto version = md.find("aerloc.model_version");
  if (version != md.end()) info.model_version = version->second;
  return info;
}

DenseModel::DenseModel(const std::string& path, const std::string& kind, const std::string& output)
    : path_(path), output_(output), info_(read_dense_model_info(path, kind)) {
  try {
    net_ = cv::dnn::readNetFromONNX(path_);
  } catch (const cv::Exception& e) {
    fail(path_, "cannot load: " + std::string(e.what()).substr(0, 200));
  }
  if (net_.empty()) fail(path_, "cannot load");
  net_.setPreferableBackend(cv::dnn::DNN_BACKEND_OPENCV);
  net_.setPreferableTarget(cv::dnn::DNN_TARGET_CPU);
  // One forward pass now, so that a model with the wrong output fails at start-up.
  const int s = info_.input_px;
  try {
    run(cv::Mat(s, s, CV_8UC3, cv::Scalar(128, 128, 128)), -1.0);
  } catch (const cv::Exception& e) {
    fail(path_, "failed on a " + std::to_string(s) + "x" + std::to_string(s) +
                    " input: " + std::string(e.what()).substr(0, 200));
  }
}

cv::Mat DenseModel::run(const cv::Mat& image, double metres_per_pixel) {
  const double side = ImageEmbedder::crop_side_px(image.size(), metres_per_pixel, info_.footprint_m);
  net_.setInput(ImageEmbedder::input_blob(image, side, info_.input_px), "image");
  cv::Mat out = net_.forward(output_);
  const int k = static_cast<int>(info_.classes.size()), n = info_.cells();
  if (out.dims != 4 || out.size[0] != 1 || out.size[1] != k || out.size[2] != n ||
      out.size[3] != n || out.type() != CV_32F) {
    std::ostringstream os;
    os << "output '" << output_ << "' has shape";
    for (int d = 0; d < out.dims; ++d) os << (d ? "x" : " ") << out.size[d];
    os << ", expected 1x" << k << "x" << n << "x" << n << " float32";
    fail(path_, os.str());
  }
  return out;
}

double DenseModel::footprint_m(const cv::Size& size, double metres_per_pixel) const {
  if (!(metres_per_pixel > 0.0 && std::isfinite(metres_per_pixel))) return info_.footprint_m;
  const double side = ImageEmbedder::crop_side_px(size, metres_per_pixel, info_.footprint_m);
  return ImageEmbedder::centre_crop(size, side).width * metres_per_pixel;
}

}  // namespace aerloc
