// Copyright aerloc authors.
#include "aerloc/class_count_measurement_model.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <stdexcept>

namespace aerloc {
namespace {

// ln(a/b) of eq. 6, with the zero terms of the paper's form managed as (a + 1)/(b + 1).
double log_ratio_paper(double a, double b) {
  return a > 0.0 && b > 0.0 ? std::log(a / b) : std::log((a + 1.0) / (b + 1.0));
}

}  // namespace

ClassCounts class_sums(const ClassProbabilities& p) {
  ClassCounts out;
  out.source = CountSource::kTerrain;
  out.names = p.names;
  out.footprint_m = p.footprint_m();
  out.cells_per_side = p.cols;
  out.counts.assign(static_cast<size_t>(p.classes), 0.0);
  const size_t cells = static_cast<size_t>(p.rows) * p.cols;
  for (int c = 0; c < p.classes; ++c) {
    double sum = 0.0;  // eq. 3
    const float* channel = p.data.data() + c * cells;
    for (size_t n = 0; n < cells; ++n) sum += channel[n];
    out.counts[c] = sum;
  }
  return out;
}

ClassCountMeasurementModel::ClassCountMeasurementModel(std::shared_ptr<const TerrainMap> map,
                                                       const ClassCountMeasurementModelParams& params)
    : map_(std::move(map)),
      params_(params),
      shaping_(likelihood_shaping("ClassCountMeasurementModel", params.min_likelihood,
                                  params.off_map_likelihood, params.sharpness)) {
  if (!map_) throw std::invalid_argument("ClassCountMeasurementModel: null terrain map");
  if (!(params_.gain > 0.0) || !std::isfinite(params_.gain))
    throw std::invalid_argument("ClassCountMeasurementModel: gain must be > 0");
  if (params_.lattice < 0) throw std::invalid_argument("ClassCountMeasurementModel: lattice must be >= 0");
  terrain_architecture_ = map_->class_index(params_.architecture_class);
  if (terrain_architecture_ < 0)
    throw std::invalid_argument("ClassCountMeasurementModel: the terrain map has no class '" +
                                params_.architecture_class + "'");
  histogram_.resize(4 * (static_cast<size_t>(map_->classes()) + 1));
}

double ClassCountMeasurementModel::sse(const double* s_image, const double* s_particle, int classes) {
  double total_i = 0.0, total_p = 0.0;
  for (int k = 0; k < classes; ++k) total_i += s_image[k], total_p += s_particle[k];
  const double scale_i = total_i > 0.0 ? 1.0 / total_i : 0.0;
  const double scale_p = total_p > 0.0 ? 1.0 / total_p : 0.0;
  double sum = 0.0;  // eq. 5
  for (int k = 0; k < classes; ++k) {
    const double e = s_image[k] * scale_i - s_particle[k] * scale_p;
    sum += e * e;
  }
  return sum;
}

double ClassCountMeasurementModel::weight(const double* s_image, const double* s_particle,
                                          int classes, int architecture) const {
  double total_i = 0.0, total_p = 0.0;
  for (int k = 0; k < classes; ++k) total_i += s_image[k], total_p += s_particle[k];
  const double e5 = sse(s_image, s_particle, classes);
  const double s_a = s_image[architecture], p_a = s_particle[architecture];
  if (params_.form == CountWeightForm::kPaper) {  // eq. 6
    const double density = std::abs(log_ratio_paper(total_i, total_p));
    const double architecture_ratio = std::abs(log_ratio_paper(s_a, p_a));
    return 1.0 / (density * architecture_ratio * e5 + 1.0);
  }
  const double density = 1.0 + std::abs(std::log((total_i + 1.0) / (total_p + 1.0)));
  const double architecture_ratio = 1.0 + std::abs(std::log((s_a + 1.0) / (p_a + 1.0)));
  const double e = density * architecture_ratio * (1.0 + e5) - 1.0;
  return 1.0 / (params_.gain * e + 1.0);
}

void ClassCountMeasurementModel::prepare(const ClassCounts& counts) {
  if (!(counts.footprint_m > 0.0) || !std::isfinite(counts.footprint_m))
    throw std::invalid_argument("ClassCountMeasurementModel: observation footprint_m must be > 0");
  if (counts.names.size() != counts.counts.size())
    throw std::invalid_argument("ClassCountMeasurementModel: observation has " +
                                std::to_string(counts.names.size()) + " class names for " +
                                std::to_string(counts.counts.size()) + " counts");
  footprint_m_ = counts.footprint_m;
  objects_ = counts.source == CountSource::kObjects;
  if (objects_) {
    for (size_t k = 0; k < counts.names.size(); ++k)
      if (counts.names[k] == map_->object_class()) {
        image_.assign(1, counts.counts[k]);
        particle_.resize(1);
        compared_ = 1;
        architecture_ = 0;  // the map's object class is its architecture class
        return;
      }
    throw std::invalid_argument("ClassCountMeasurementModel: the object counts have no class '" +
                                map_->object_class() + "', the terrain map's object class");
  }
  const int classes = map_->classes();
  if (counts.names != map_->class_names()) {
    std::string a, b;
    for (const std::string& n : counts.names) a += (a.empty() ? "" : ",") + n;
    for (const std::string& n : map_->class_names()) b += (b.empty() ? "" : ",") + n;
    throw std::invalid_argument("ClassCountMeasurementModel: observation classes (" + a +
                                ") differ from the terrain map's (" + b + ")");
  }
  if (counts.cells_per_side <= 0)
    throw std::invalid_argument("ClassCountMeasurementModel: terrain counts need cells_per_side > 0");
  // The lattice: G×G cell centres of the footprint in normalised image coordinates.
  const int g = params_.lattice > 0 ? params_.lattice : counts.cells_per_side;
  if (!lattice_ || g != lattice_side_) {
    std::vector<std::array<double, 2>> points;
    for (int r = 0; r < g; ++r)
      for (int c = 0; c < g; ++c) points.push_back({(c + 0.5) / g - 0.5, (r + 0.5) / g - 0.5});
    lattice_.emplace(*map_, std::move(points), params_.yaw_bins);
    lattice_side_ = g;
    lattice_classes_.resize(static_cast<size_t>(g) * g);
  }
  lattice_->set_footprint(counts.footprint_m);
  lattice_scale_ = static_cast<double>(counts.cells_per_side) * counts.cells_per_side / (g * g);
  image_.assign(counts.counts.begin(), counts.counts.end());
  particle_.resize(static_cast<size_t>(classes));
  compared_ = classes;
  architecture_ = terrain_architecture_;
}

void ClassCountMeasurementModel::terrain_counts(double x, double y, double yaw, double* out) {
  // Eq. 4 on the one-hot class raster: class counts at the lattice points of the footprint.
  const int classes = map_->classes();
  lattice_->sample(x, y, yaw, lattice_classes_.data());
  // Four interleaved histograms: consecutive points of one class would otherwise wait on
  // each other's increment.
  int* hist = histogram_.data();
  const int bins = classes + 1;
  std::fill(hist, hist + 4 * bins, 0);
  const uint8_t* k = lattice_classes_.data();
  const size_t n = lattice_classes_.size();
  size_t p = 0;
  for (; p + 4 <= n; p += 4) {
    ++hist[k[p]];
    ++hist[bins + k[p + 1]];
    ++hist[2 * bins + k[p + 2]];
    ++hist[3 * bins + k[p + 3]];
  }
  for (; p < n; ++p) ++hist[k[p]];
  for (int c = 0; c < classes; ++c)
    out[c] = (hist[c] + hist[bins + c] + hist[2 * bins + c] + hist[3 * bins + c]) * lattice_scale_;
}

void ClassCountMeasurementModel::counts_at(double x, double y, double yaw, double* out) {
  if (objects_)
    out[0] = map_->count_objects(x, y, yaw, footprint_m_);
  else
    terrain_counts(x, y, yaw, out);
}

void ClassCountMeasurementModel::particle_counts(const ClassCounts& counts, double x, double y,
                                                 double yaw, double* out) {
  prepare(counts);
  counts_at(x, y, yaw, out);
}

std::optional<double> ClassCountMeasurementModel::log_weight_at(double x, double y, double yaw) {
  if (!map_->contains(x, y)) return std::nullopt;
  counts_at(x, y, yaw, particle_.data());
  return std::log(weight(image_.data(), particle_.data(), compared_, architecture_));
}

}  // namespace aerloc
