// Copyright aerloc authors.
//
// Retrieval-seeded global initialisation (issue 18): the descriptor grid is also an index of
// the map. The camera's first descriptor is compared with every stored (node, orientation)
// descriptor; the closest entries are where the aircraft most likely is, and most particles
// start around them instead of uniformly over an area too large for them to cover.
#pragma once

#include <Eigen/Core>
#include <random>
#include <vector>

#include "aerloc/grid.hpp"
#include "aerloc/particles.hpp"

namespace aerloc {

/// One grid entry: the pose of its node and orientation bin, and its descriptor's distance to
/// the query (the z of the measurement model, paper 1 §V.A).
struct GridMatch {
  double x = 0.0;
  double y = 0.0;
  double yaw = 0.0;
  float distance = 0.0f;
};

/// The `count` grid entries nearest to `descriptor` (Euclidean distance, int8 entries
/// dequantised, over all W·H·Θ entries, or only those of nodes inside `within`), nearest first;
/// ties keep the file's order. An exhaustive scan reads each entry once in file order: at D = 16
/// over the grids one node loads, an approximate index would not repay its build. Throws
/// std::invalid_argument when the descriptor's size is not the grid's dim() or count < 1.
std::vector<GridMatch> nearest_grid_entries(const DescriptorGrid& grid, const Eigen::VectorXf& descriptor,
                                            int count, const Disc* within = nullptr);

/// How a retrieval-seeded initialisation spreads the particles.
struct RetrievalSeedingParams {
  /// Entries seeded around. The truth's entry is in the top 1% of the grid for most frames
  /// (docs/results, embedding recall), so the default is sized as a share of the grid:
  /// the nearest `share_of_entries` of W·H·Θ entries, at least `min_candidates`.
  double share_of_entries = 0.01;
  int min_candidates = 50;
  /// Share of the particles still drawn uniformly over the grid, so that a frame whose
  /// retrieval misses the truth does not rule the truth out.
  double uniform_share = 0.2;
  /// Position spread around a candidate, in grid spacings (a candidate stands for its node's
  /// cell; 0.5 reaches halfway to the neighbouring nodes).
  double sigma_spacings = 0.5;
  /// Yaw spread around a candidate, in orientation bins.
  double sigma_bins = 0.5;
};

/// The grid's entries (W·H·Θ), or those of the nodes inside `within`.
long long entries_within(const DescriptorGrid& grid, const Disc* within = nullptr);

/// The number of candidates `params` asks of `grid`: its share of the entries (of the nodes
/// inside `within`, if given), at least min_candidates.
int retrieval_candidates(const DescriptorGrid& grid, const RetrievalSeedingParams& params,
                         const Disc* within = nullptr);

/// One pose drawn the way seed_around_matches() spreads its particles: with probability
/// uniform_share uniformly over the grid's node rectangle (and inside `within`, if given) and
/// yaw, else Gaussian around a candidate chosen uniformly (clipped to the rectangle, and a draw
/// outside `within` moved onto its rim). `matches`
/// must not be empty. Recovery uses it to inject particles where the current frame matches the
/// map (Localiser, RecoveryInjection::kRetrieval).
void draw_around_matches(const std::vector<GridMatch>& matches, const DescriptorGrid& grid,
                         const RetrievalSeedingParams& params, std::mt19937_64& rng, double& x, double& y,
                         double& yaw, const Disc* within = nullptr);

/// A position drawn uniformly over the grid's node rectangle, inside `within` if given (by
/// rejection within the disc's bounding box; the disc's centre, clipped to the rectangle, after
/// 1000 misses), and a yaw uniform over the circle.
void draw_uniform(const DescriptorGrid& grid, std::mt19937_64& rng, double& x, double& y, double& yaw,
                  const Disc* within = nullptr);

/// Replaces the first (1 − uniform_share)·N particles of `particles` by Gaussian draws around
/// `matches` (an equal share each, clipped to `bounds`, and a draw outside `within` moved onto its
/// rim), leaving the rest (e.g. uniform draws) as they are, and sets every weight to 1/N.
/// `matches` empty: nothing changes.
void seed_around_matches(Particles& particles, const std::vector<GridMatch>& matches,
                         const DescriptorGrid& grid, const RetrievalSeedingParams& params,
                         std::mt19937_64& rng, const Disc* within = nullptr);

}  // namespace aerloc
