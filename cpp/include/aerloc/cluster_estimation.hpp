// Copyright aerloc authors.
//
// Cluster-based estimation (after Beluga's cluster_based_estimation): the particles are hashed
// into (x, y, yaw) cells, the heavier cells are joined into clusters by connectivity, and the
// estimate is the heaviest cluster's mean and covariance, so that a cloud split between two
// places reports one of them, not the empty ground between them.
#pragma once

#include <Eigen/Core>
#include <vector>

#include "aerloc/particles.hpp"
#include "aerloc/spatial_hash.hpp"

namespace aerloc {

/// Parameters of cluster_particles().
struct ClusterEstimationParams {
  /// Cell size. 20 m is a fifth of the camera footprint (115 m) and a quarter of the grid
  /// spacing: a tracked cloud covers a few cells, two aliased places hundreds of metres apart
  /// never touch. Yaw cells of 30°: a cloud that agrees on the place but not on the heading
  /// (±180° aliases of a symmetric scene) splits.
  CellResolution cells{20.0, 30.0 * 3.14159265358979323846 / 180.0};
  /// Only cells heavier than this quantile of the occupied cells' weights seed and grow
  /// clusters (Beluga's weight_cluster_threshold); a lighter cell joins a cluster it touches but
  /// connects nothing, so the thin tails of a cloud do not bridge two hypotheses.
  double cell_weight_quantile = 0.75;
};

/// One hypothesis: the particles of a connected set of heavy cells (26-neighbourhood, yaw
/// wrapping) and of the light cells touching it.
struct Cluster {
  double weight = 0;  ///< Σ of its particles' normalised weights
  int particles = 0;
  double x = 0, y = 0, yaw = 0;  ///< weighted mean; yaw circular, in (−π, π]
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Zero();  ///< of (x, y, yaw), yaw residuals wrapped
};

/// The clusters of the weighted set, heaviest first. `weights` are normalised. Particles with a
/// non-finite state or weight join none. Empty when no particle has a finite state and weight.
std::vector<Cluster> cluster_particles(const Particles& particles, const Eigen::ArrayXd& weights,
                                       const ClusterEstimationParams& params = {});

}  // namespace aerloc
