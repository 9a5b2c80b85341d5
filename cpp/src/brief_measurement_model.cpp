// Copyright aerloc authors.
#include "aerloc/brief_measurement_model.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <random>
#include <stdexcept>
#include <string>

namespace aerloc {
namespace {

// Set bits of every byte: the disagreements of one pair are popcount(camera mask ^ map mask).
constexpr std::array<uint8_t, 256> kPopcount = [] {
  std::array<uint8_t, 256> t{};
  for (int b = 0; b < 256; ++b) t[b] = static_cast<uint8_t>((b & 1) + t[b / 2]);
  return t;
}();

// The cell of a ClassProbabilities grid of `n` cells per side containing normalised t.
int cell_of(double t, int n) { return std::clamp(static_cast<int>((t + 0.5) * n), 0, n - 1); }

// BRIEF's pattern (Calonder et al.'s G I): both points of a pair uniform over the patch.
std::vector<PointPair> draw_pairs(int count, uint64_t seed) {
  if (count < 1) throw std::invalid_argument("BriefMeasurementModel: pairs must be >= 1");
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> uniform(-0.5, 0.5);
  std::vector<PointPair> pairs(static_cast<size_t>(count));
  for (PointPair& p : pairs) {
    p.u1 = uniform(rng);
    p.v1 = uniform(rng);
    p.u2 = uniform(rng);
    p.v2 = uniform(rng);
  }
  return pairs;
}

std::vector<std::array<double, 2>> pair_points(const std::vector<PointPair>& pairs) {
  std::vector<std::array<double, 2>> points;
  for (const PointPair& p : pairs) {
    points.push_back({p.u1, p.v1});
    points.push_back({p.u2, p.v2});
  }
  return points;
}

const TerrainMap& checked(const std::shared_ptr<const TerrainMap>& map) {
  if (!map) throw std::invalid_argument("BriefMeasurementModel: null terrain map");
  return *map;
}

}  // namespace

BriefMeasurementModel::BriefMeasurementModel(std::shared_ptr<const TerrainMap> map,
                                             const BriefMeasurementModelParams& params)
    : map_(std::move(map)),
      params_(params),
      shaping_(likelihood_shaping("BriefMeasurementModel", params.min_likelihood, params.off_map_likelihood,
                                  params.sharpness)),
      pairs_(draw_pairs(params.pairs, params.seed)),
      sampler_(checked(map_), pair_points(pairs_), params.yaw_bins) {
  // One-hot map: [P_c(p1) > P_c(p2)] = [k1 = c and k2 ≠ c]; off the raster (k = C) all P = 0.
  const int c = map_->classes();
  map_mask_.assign(static_cast<size_t>(c + 1) * (c + 1), 0);
  for (int k1 = 0; k1 < c; ++k1)
    for (int k2 = 0; k2 <= c; ++k2)
      if (k1 != k2) map_mask_[static_cast<size_t>(k1) * (c + 1) + k2] = static_cast<uint8_t>(1u << k1);
  disagreement_.resize(pairs_.size() * map_mask_.size());
  classes_.resize(2 * pairs_.size());
}

void BriefMeasurementModel::prepare(const ClassProbabilities& camera) {
  const int c = map_->classes();
  if (camera.classes != c)
    throw std::invalid_argument("BriefMeasurementModel: camera prediction has " +
                                std::to_string(camera.classes) + " classes, the terrain map " +
                                std::to_string(c));
  if (!camera.names.empty() && camera.names != map_->class_names())
    throw std::invalid_argument("BriefMeasurementModel: camera prediction's class names differ "
                                "from the terrain map's");
  if (camera.rows <= 0 || camera.cols <= 0 ||
      camera.data.size() != static_cast<size_t>(c) * camera.rows * camera.cols)
    throw std::invalid_argument("BriefMeasurementModel: camera prediction is not C x h x w");
  if (!(camera.cell_m > 0.0) || !std::isfinite(camera.cell_m))
    throw std::invalid_argument("BriefMeasurementModel: camera prediction needs cell_m > 0");
  // Eq. 1, camera side: the C comparisons of each pair, once per frame.
  for (size_t p = 0; p < pairs_.size(); ++p) {
    const PointPair& q = pairs_[p];
    const int r1 = cell_of(q.v1, camera.rows), c1 = cell_of(q.u1, camera.cols);
    const int r2 = cell_of(q.v2, camera.rows), c2 = cell_of(q.u2, camera.cols);
    uint8_t mask = 0;
    for (int k = 0; k < c; ++k)
      if (camera.at(k, r1, c1) > camera.at(k, r2, c2)) mask |= static_cast<uint8_t>(1u << k);
    // Its disagreements with the map side of every pair of classes (eq. 1: XNOR = not XOR).
    uint8_t* row = disagreement_.data() + p * map_mask_.size();
    for (size_t m = 0; m < map_mask_.size(); ++m) row[m] = kPopcount[mask ^ map_mask_[m]];
  }
  sampler_.set_footprint(camera.footprint_m());
}

int BriefMeasurementModel::disagreements(double x, double y, double yaw) {
  sampler_.sample(x, y, yaw, classes_.data());
  const int stride = map_->classes() + 1;
  const size_t table = map_mask_.size();
  const uint8_t* k = classes_.data();
  const uint8_t* row = disagreement_.data();
  int wrong = 0;
  const size_t n = pairs_.size();
  for (size_t p = 0; p < n; ++p, row += table) wrong += row[k[2 * p] * stride + k[2 * p + 1]];
  return wrong;
}

double BriefMeasurementModel::similarity_at(double x, double y, double yaw) {
  const double comparisons = static_cast<double>(pairs_.size()) * map_->classes();
  return 1.0 - disagreements(x, y, yaw) / comparisons;  // eq. 2
}

double BriefMeasurementModel::similarity(const ClassProbabilities& camera, double x, double y,
                                         double yaw) {
  prepare(camera);
  return similarity_at(x, y, yaw);
}

std::optional<double> BriefMeasurementModel::log_similarity_at(double x, double y, double yaw) {
  if (!map_->contains(x, y)) return std::nullopt;
  return std::log(similarity_at(x, y, yaw));
}

}  // namespace aerloc
