// Copyright aerloc authors.
#include "particle_cloud.hpp"

#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

namespace aerloc_node {

aerloc::particles_t particle_cloud(const aerloc::Particles& particles, int64_t utime, int max_particles,
                                   uint64_t seed) {
  aerloc::particles_t cloud;
  cloud.utime = utime;
  cloud.total = particles.size();
  std::vector<int> usable;
  usable.reserve(static_cast<size_t>(particles.size()));
  double max_log_weight = -INFINITY;
  for (int i = 0; i < particles.size(); ++i) {
    const double lw = particles.log_weight[i];
    if (!std::isfinite(particles.x[i]) || !std::isfinite(particles.y[i]) || !std::isfinite(particles.yaw[i]) ||
        std::isnan(lw) || lw == INFINITY)
      continue;
    usable.push_back(i);
    max_log_weight = std::max(max_log_weight, lw);
  }
  // Relative to the largest, so that log-weights far below 0 do not all underflow to zero.
  std::vector<double> w(usable.size());
  double sum = 0.0;
  for (size_t k = 0; k < usable.size(); ++k) {
    w[k] = std::isfinite(max_log_weight) ? std::exp(particles.log_weight[usable[k]] - max_log_weight) : 0.0;
    sum += w[k];
  }
  if (sum > 0.0 && std::isfinite(sum)) {
    // Zero weights can never be drawn: left out, so that no pointer stops on one.
    size_t kept = 0;
    for (size_t k = 0; k < usable.size(); ++k)
      if (w[k] > 0.0) usable[kept] = usable[k], w[kept++] = w[k];
    usable.resize(kept);
    w.resize(kept);
  } else {
    std::fill(w.begin(), w.end(), 1.0);
    sum = static_cast<double>(w.size());
  }
  const int m = std::min(std::max(max_particles, 0), static_cast<int>(usable.size()));
  cloud.count = m;
  cloud.x.resize(static_cast<size_t>(m));
  cloud.y.resize(static_cast<size_t>(m));
  cloud.yaw.resize(static_cast<size_t>(m));
  if (m == 0) return cloud;

  const double step = sum / m;  // pointers in units of the unnormalised cumulative weight
  std::seed_seq sequence{static_cast<uint32_t>(seed), static_cast<uint32_t>(seed >> 32),
                         static_cast<uint32_t>(static_cast<uint64_t>(utime)),
                         static_cast<uint32_t>(static_cast<uint64_t>(utime) >> 32)};
  std::mt19937_64 rng(sequence);
  const double r = std::uniform_real_distribution<double>(0.0, step)(rng);
  double cumulative = w[0];
  size_t k = 0;
  for (int j = 0; j < m; ++j) {
    const double pointer = r + j * step;
    while (pointer > cumulative && k + 1 < w.size()) cumulative += w[++k];
    const int i = usable[k];
    cloud.x[static_cast<size_t>(j)] = particles.x[i];
    cloud.y[static_cast<size_t>(j)] = particles.y[i];
    cloud.yaw[static_cast<size_t>(j)] = aerloc::wrap_angle(particles.yaw[i]);
  }
  return cloud;
}

}  // namespace aerloc_node
