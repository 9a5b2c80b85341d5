// Copyright aerloc authors.
//
// Class-count measurement model of the second reference paper (§IV.C, eqs. 3–6): class sums
// of the camera's prediction compared with the particle's footprint on the terrain map,
// disregarding where in the footprint the instances lie.
#pragma once

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "aerloc/measurement_update.hpp"
#include "aerloc/terrain_classifier.hpp"
#include "aerloc/terrain_map.hpp"

namespace aerloc {

/// Where the class sums of a ClassCounts come from.
enum class CountSource {
  kTerrain,  ///< terrain probabilities summed over the cells (class_sums); map: class raster
  kObjects,  ///< object detections counted by ObjectDetector; map: the map's objects
};

/// s(Î) of eq. 3 for one camera frame, and what the particle side needs to be comparable.
struct ClassCounts {
  CountSource source = CountSource::kTerrain;
  std::vector<std::string> names;  ///< class names, in the order of `counts`
  std::vector<double> counts;      ///< s_k(Î), one per class
  double footprint_m = 0.0;        ///< ground side of the camera square the counts cover
  /// kTerrain: h (= w) of the probability map, so that Σ_k s_k(Î) = cells_per_side² for a
  /// softmax. kObjects: 0.
  int cells_per_side = 0;
};

/// Eq. 3: s_k(Î) = Σ_{i,j} Î_{i,j,k}, source kTerrain.
ClassCounts class_sums(const ClassProbabilities& probabilities);

/// The form of the weight (eq. 6).
enum class CountWeightForm {
  /// Eq. 6 as written: w = (|ln(S_I/S_P)|·|ln(s_a/p_a)|·SSE + 1)⁻¹, S the totals, a the
  /// architecture (building) class. A ratio with a zero term is taken as (a + 1)/(b + 1)
  /// ("managed by the software implementation"): no instance on one side is a large, finite
  /// disagreement, none on either side is agreement. Degenerate in aerloc's two uses: with
  /// terrain sums S_I = S_P (a softmax sums to 1 per cell and the lattice counts are scaled to
  /// the camera's cells) so w ≡ 1 wherever the footprint lies on the map, and with the map's
  /// single object class SSE ≡ 0 so w ≡ 1 unless one side counts no object (its normalised
  /// vector is then 0, SSE = 1). Offered to reproduce the paper, not to localise.
  kPaper,
  /// The default, each factor of eq. 6 made non-vanishing:
  ///   E = (1 + |ln((S_I + 1)/(S_P + 1))|)·(1 + |ln((s_a + 1)/(p_a + 1))|)·(1 + SSE) − 1,
  ///   w = (gain·E + 1)⁻¹  ∈ (0, 1].
  /// E = 0 exactly when the totals, the architecture sums and the normalised vectors all
  /// agree, and each disagreement alone lowers w. +1 inside the logarithms keeps zero counts
  /// finite and damps small ones (the paper's softening of the density factor).
  kSmoothed,
};

/// Parameters of ClassCountMeasurementModel.
struct ClassCountMeasurementModelParams {
  CountWeightForm form = CountWeightForm::kSmoothed;
  /// kSmoothed: the gain on E; 1 gives w = 1/2 at E = 1, e.g. equal totals, twice as many
  /// buildings on one side and a normalised SSE of 0.2: E ≈ (1 + ln 2)·1.2 − 1 ≈ 1.
  double gain = 1.0;
  /// Exponent applied to the weight, w^sharpness (as DescriptorMeasurementModelParams).
  double sharpness = 1.0;
  /// Name of the architecture class a of eq. 6 (the terrain map's class names). With object
  /// counts the map's object class (buildings) is the architecture class.
  std::string architecture_class = "building";
  /// kTerrain: the G×G lattice of cell-centre points sampled from the class raster over the
  /// particle's footprint; 0 = the camera's cells_per_side (one sample per camera cell).
  /// The lattice counts are scaled by cells_per_side²/G² to the camera's number of cells.
  int lattice = 0;
  /// Lower bound on the weight before the exponent (log 0 = −∞ must not kill a particle).
  double min_likelihood = 1e-3;
  /// Likelihood of a particle whose position lies outside the terrain map's bounds().
  double off_map_likelihood = 1e-3;
  /// kTerrain: yaw resolution of the precomputed lattice offsets (FootprintSampler).
  int yaw_bins = FootprintSampler::kDefaultYawBins;
};

/// P(z|x) = w_sse(s(Î), s(P̂(x)))^sharpness, eqs. 5–6, with s(P̂) from the terrain map:
/// - kTerrain: the class raster sampled on a G×G lattice over the rotated footprint of side
///   counts.footprint_m (docs/conventions.md; to the map cell, as FootprintSampler places
///   them), scaled to the camera's number of cells. Lattice points beyond the raster's edge
///   count for no class (the map says nothing there), which lowers S_P near the edge.
/// - kObjects: the map's objects inside the rotated footprint (TerrainMap::count_objects),
///   compared with the camera count of the map's object class (the map shows one class).
/// A measurement model as measurement_update.hpp describes: the observation is s(Î), the map
/// is the terrain map's bounds().
class ClassCountMeasurementModel {
 public:
  using Observation = ClassCounts;  ///< s(Î)

  /// Throws std::invalid_argument for a null map, floors outside (0, 1], a sharpness that is
  /// not finite and > 0, gain ≤ 0 or a terrain map without params.architecture_class.
  ClassCountMeasurementModel(std::shared_ptr<const TerrainMap> map,
                             const ClassCountMeasurementModelParams& params = {});

  /// Eq. 5: SSE of the two vectors, each divided by its total (a zero total: all zeros).
  static double sse(const double* s_image, const double* s_particle, int classes);
  /// Eq. 6 (params.form) for two class-sum vectors of `classes` entries whose architecture
  /// class is entry `architecture`; neither floored nor sharpened.
  double weight(const double* s_image, const double* s_particle, int classes,
                int architecture) const;

  /// s(P̂) at pose (x, y, yaw) for the observation `counts`, written to `out` (as many
  /// entries as the model compares: C for kTerrain, 1 for kObjects). Exposed for tests.
  void particle_counts(const ClassCounts& counts, double x, double y, double yaw, double* out);

  /// The state function of `counts` (measurement_update.hpp): log w_sse at a pose;
  /// std::nullopt off the map. std::invalid_argument when `counts` does not fit the map:
  /// kTerrain with other class names (or count) than the map's, or without cells_per_side;
  /// kObjects without the map's object class among its names; footprint_m not > 0.
  auto operator()(const Observation& counts) {
    prepare(counts);
    return [this](double x, double y, double yaw) { return log_weight_at(x, y, yaw); };
  }

  const LikelihoodShaping& shaping() const { return shaping_; }
  const TerrainMap& map() const { return *map_; }
  const ClassCountMeasurementModelParams& params() const { return params_; }

 private:
  // Checks `counts` and prepares the frame: the lattice, the camera vector and what is
  // compared.
  void prepare(const ClassCounts& counts);
  // s(P̂) at a pose (after prepare).
  void counts_at(double x, double y, double yaw, double* out);
  void terrain_counts(double x, double y, double yaw, double* out);
  // log w_sse at a pose (after prepare); std::nullopt off the map.
  std::optional<double> log_weight_at(double x, double y, double yaw);

  std::shared_ptr<const TerrainMap> map_;
  ClassCountMeasurementModelParams params_;
  LikelihoodShaping shaping_;
  int terrain_architecture_ = -1;  // index of architecture_class in the map's classes
  // The prepared frame: its source, footprint, compared classes and their architecture class.
  bool objects_ = false;
  double footprint_m_ = 0.0;
  int compared_ = 0;
  int architecture_ = 0;
  // The G×G lattice (rebuilt only when G changes) and reused buffers.
  std::optional<FootprintSampler> lattice_;
  int lattice_side_ = 0;
  double lattice_scale_ = 1.0;             // cells_per_side² / G²
  std::vector<uint8_t> lattice_classes_;   // the class at each lattice point
  std::vector<double> image_, particle_;   // s(Î), s(P̂) of the compared classes
  std::vector<int> histogram_;             // 4 × (C + 1) bins, the last of each off the raster
};

}  // namespace aerloc
