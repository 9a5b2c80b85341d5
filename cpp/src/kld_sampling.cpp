// Copyright aerloc authors.
#include "aerloc/kld_sampling.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <vector>

namespace aerloc {

int kld_sample_size(int bins, double epsilon, double z) {
  if (!(epsilon > 0.0) || !std::isfinite(z))
    throw std::invalid_argument("kld_sample_size: need epsilon > 0 and a finite z");
  if (bins <= 1) return 1;
  const double k1 = bins - 1.0;
  const double a = 2.0 / (9.0 * k1);
  const double b = 1.0 - a + std::sqrt(a) * z;
  const double n = k1 / (2.0 * epsilon) * b * b * b;
  return n >= 2e9 ? 2000000000 : static_cast<int>(std::ceil(n));
}

int kld_particle_count(const Particles& particles, const Eigen::ArrayXd& weights, const KldParams& params) {
  const int n = particles.size();
  const int draws = params.max_particles;
  std::vector<uint64_t> keys;
  keys.reserve(static_cast<size_t>(std::min(n, draws)));
  if (n > 0 && draws > 0) {
    const double step = 1.0 / draws;
    double cumulative = weights[0];
    int i = 0, last = -1;
    for (int m = 0; m < draws; ++m) {
      const double pointer = (m + 0.5) * step;
      while (pointer > cumulative && i < n - 1) cumulative += weights[++i];
      if (i == last) continue;
      last = i;
      const Cell c = cell_of(particles.x[i], particles.y[i], particles.yaw[i], params.bins);
      if (c.valid) keys.push_back(pack_cell(c.i, c.j, c.k));
    }
  }
  std::sort(keys.begin(), keys.end());
  const int bins = static_cast<int>(std::unique(keys.begin(), keys.end()) - keys.begin());
  return std::clamp(kld_sample_size(bins, params.epsilon, params.z), std::min(params.min_particles, params.max_particles),
                    params.max_particles);
}

}  // namespace aerloc
