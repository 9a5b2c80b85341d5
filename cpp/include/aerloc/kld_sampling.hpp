// Copyright aerloc authors.
//
// KLD sampling (D. Fox, "Adapting the sample size in particle filters through KLD-sampling",
// IJRR 22(12), 2003): the number of particles needed so that, with probability 1 − δ, the
// Kullback–Leibler divergence between the particle approximation and the true posterior stays
// below ε, given the k histogram bins the particles occupy.
#pragma once

#include "aerloc/particles.hpp"
#include "aerloc/spatial_hash.hpp"

#include <Eigen/Core>

namespace aerloc {

/// Parameters of the KLD particle-count rule (defaults after Beluga's and Fox's).
struct KldParams {
  int min_particles = 2000;   ///< lower bound of the count (a tracked cloud sits here); at most max
  int max_particles = 20000;  ///< upper bound (the paper's initial count)
  double epsilon = 0.05;      ///< KL-divergence bound ε (Fox 2003: 0.05; Beluga's default)
  double z = 2.3263;          ///< upper 1 − δ quantile of N(0, 1); 2.3263: δ = 0.01
  /// Bin size of the histogram the bound counts (Fox 2003 uses 50 cm × 50 cm × 10° indoors; an
  /// aircraft's descriptor map has 80 m nodes and a camera footprint of ~115 m).
  CellResolution bins{20.0, 10.0 * 3.14159265358979323846 / 180.0};
};

/// Fox 2003, eq. 13 with the Wilson–Hilferty approximation of the χ² quantile:
///   n = (k − 1)/(2ε) · (1 − 2/(9(k − 1)) + sqrt(2/(9(k − 1))) · z)³, rounded up.
/// k ≤ 1 gives 1 (one bin needs no more than one sample).
int kld_sample_size(int bins, double epsilon, double z);

/// The count the next resampling draws: the bins that a low-variance draw of max_particles from
/// the weighted set would occupy (Fox counts the bins of the samples drawn; the systematic
/// pointers are fixed at the middle of each stratum, so the count needs no random numbers), then
/// kld_sample_size() clamped to [min_particles, max_particles]. `weights` are normalised.
int kld_particle_count(const Particles& particles, const Eigen::ArrayXd& weights, const KldParams& params);

}  // namespace aerloc
