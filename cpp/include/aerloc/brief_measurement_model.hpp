// Copyright aerloc authors.
//
// BRIEF measurement model of the second reference paper (§IV.C, eqs. 1–2): random point pairs
// compared per class channel on the camera's class-probability map and on the particle's
// footprint of the terrain map; the fraction of agreeing comparisons is the weight.
#pragma once

#include <cmath>
#include <cstdint>
#include <memory>
#include <optional>
#include <vector>

#include "aerloc/measurement_update.hpp"
#include "aerloc/terrain_classifier.hpp"
#include "aerloc/terrain_map.hpp"

namespace aerloc {

/// Parameters of BriefMeasurementModel.
struct BriefMeasurementModelParams {
  /// n, the number of point pairs (the paper does not say; 256 as OpenCV's BRIEF). Each pair
  /// gives C comparisons, one per class channel.
  int pairs = 256;
  /// Seed of the pairs (std::mt19937_64): drawn once, uniformly over the footprint.
  uint64_t seed = 1;
  /// Exponent applied to the weight, w^sharpness. 1 = the paper, which uses w_brief directly
  /// as the particle weight; since unrelated footprints already agree on most comparisons
  /// (the paper's §V.A finding), a larger exponent is needed to separate poses.
  double sharpness = 1.0;
  /// Lower bound on the weight before the exponent (log 0 = −∞ must not kill a particle).
  double min_likelihood = 1e-3;
  /// Likelihood of a particle whose position lies outside the terrain map's bounds().
  double off_map_likelihood = 1e-3;
  /// Yaw resolution of the precomputed point offsets (FootprintSampler): 360 bins place a
  /// point of a 115 m footprint within 0.7 m of its exact position.
  int yaw_bins = FootprintSampler::kDefaultYawBins;
};

/// One point pair in normalised image coordinates of the footprint: u to the image's right, v
/// down, both in [−0.5, 0.5) (ClassProbabilities).
struct PointPair {
  double u1 = 0, v1 = 0, u2 = 0, v2 = 0;
};

/// P(z|x) = max(w_brief, floor)^sharpness with (eqs. 1–2)
///   w_brief = (1 / (n·C)) · Σ_pairs Σ_c XNOR([P̂_c(p1) > P̂_c(p2)], [Î_c(p1) > Î_c(p2)]),
/// Î the camera's class probabilities (the cell containing each point), P̂ the terrain map's
/// one-hot classes at the same points placed on the ground by docs/conventions.md at the
/// particle's pose (footprint side: the observation's footprint_m(); to the map cell, as
/// FootprintSampler places them). The paper divides by n alone, which exceeds 1 with C
/// channels; dividing by n·C keeps its w_max = 1. A point beyond the raster's edge has P̂ = 0
/// in every channel (the map says nothing there). A measurement model as
/// measurement_update.hpp describes: the observation is Î, the map is the terrain map's bounds().
///
/// With one-hot map classes, the comparison of pair (p1, p2) in channel c is 1 exactly when p1
/// is of class c and p2 is not, so the map side of a pair is the C-bit mask of at most one bit,
/// looked up from the two classes; the camera side is one C-bit mask per pair per frame, and
/// their disagreements are tabulated per frame for every pair of map classes.
class BriefMeasurementModel {
 public:
  using Observation = ClassProbabilities;  ///< Î

  /// Draws the pairs. Throws std::invalid_argument for a null map, pairs < 1, floors outside
  /// (0, 1] or a sharpness that is not finite and > 0.
  BriefMeasurementModel(std::shared_ptr<const TerrainMap> map,
                        const BriefMeasurementModelParams& params = {});

  /// w_brief of eq. 2 at pose (x, y, yaw) for the camera prediction `camera` (unfloored).
  /// std::invalid_argument as operator().
  double similarity(const ClassProbabilities& camera, double x, double y, double yaw);
  /// log P(z|x) = sharpness · log max(w, floor) for a similarity w.
  double log_likelihood(double w) const { return shaping_.log_weight(std::log(w)); }

  /// The state function of `camera` (measurement_update.hpp): log w_brief at a pose;
  /// std::nullopt off the map. std::invalid_argument when `camera` has another number of
  /// classes (or other names) than the map, an empty grid, a data size other than C·h·w, or no
  /// positive cell size.
  auto operator()(const Observation& camera) {
    prepare(camera);
    return [this](double x, double y, double yaw) { return log_similarity_at(x, y, yaw); };
  }

  const LikelihoodShaping& shaping() const { return shaping_; }
  const std::vector<PointPair>& pairs() const { return pairs_; }
  const TerrainMap& map() const { return *map_; }
  const BriefMeasurementModelParams& params() const { return params_; }

 private:
  // Checks `camera`; tabulates the per-frame disagreements and sets the sampler's footprint.
  void prepare(const ClassProbabilities& camera);
  // Number of disagreeing comparisons at a pose (after prepare).
  int disagreements(double x, double y, double yaw);
  // Eq. 2 at a pose (after prepare).
  double similarity_at(double x, double y, double yaw);
  // log similarity_at(); std::nullopt off the map.
  std::optional<double> log_similarity_at(double x, double y, double yaw);

  std::shared_ptr<const TerrainMap> map_;
  BriefMeasurementModelParams params_;
  LikelihoodShaping shaping_;
  std::vector<PointPair> pairs_;
  // map_mask_[k1·(C+1) + k2]: the map-side mask of a pair of classes k1, k2 (C = off raster).
  std::vector<uint8_t> map_mask_;
  FootprintSampler sampler_;            // the 2n points p1, p2, p1, p2, ...
  // Per frame: disagreement_[p·(C+1)² + k1·(C+1) + k2], the comparisons of pair p on which the
  // camera and a map with classes k1, k2 at its points disagree.
  std::vector<uint8_t> disagreement_;
  std::vector<uint8_t> classes_;        // per particle: the map class at each point
};

}  // namespace aerloc
