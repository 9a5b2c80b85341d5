// Copyright aerloc authors.
#include "aerloc/cluster_estimation.hpp"

#include <algorithm>
#include <cmath>
#include <utility>

namespace aerloc {

std::vector<Cluster> cluster_particles(const Particles& particles, const Eigen::ArrayXd& weights,
                                       const ClusterEstimationParams& params) {
  // 1. Cells: the particles sorted by cell key, so that each occupied cell is a run of them
  // (no allocation per cell: this runs at every step over up to 20000 particles).
  const int n = particles.size();
  std::vector<std::pair<uint64_t, int>> keyed;
  keyed.reserve(static_cast<size_t>(n));
  for (int i = 0; i < n; ++i) {
    if (!std::isfinite(weights[i])) continue;
    const Cell c = cell_of(particles.x[i], particles.y[i], particles.yaw[i], params.cells);
    if (c.valid) keyed.emplace_back(pack_cell(c.i, c.j, c.k), i);
  }
  std::vector<Cluster> clusters;
  if (keyed.empty()) return clusters;
  std::sort(keyed.begin(), keyed.end());
  std::vector<uint64_t> cell_key;
  std::vector<size_t> cell_start;  // first index into `keyed`; one past the end appended below
  std::vector<double> cell_weight;
  for (size_t m = 0; m < keyed.size(); ++m) {
    if (m == 0 || keyed[m].first != keyed[m - 1].first) {
      cell_key.push_back(keyed[m].first);
      cell_start.push_back(m);
      cell_weight.push_back(0.0);
    }
    cell_weight.back() += weights[keyed[m].second];
  }
  const size_t cells = cell_key.size();
  cell_start.push_back(keyed.size());
  auto find_cell = [&](uint64_t key) -> long {
    const auto it = std::lower_bound(cell_key.begin(), cell_key.end(), key);
    return it != cell_key.end() && *it == key ? static_cast<long>(it - cell_key.begin()) : -1;
  };

  // 2. Candidates: the cells heavier than the quantile of the cell weights.
  std::vector<double> sorted = cell_weight;
  const size_t q = static_cast<size_t>(params.cell_weight_quantile * static_cast<double>(cells - 1));
  std::nth_element(sorted.begin(), sorted.begin() + static_cast<long>(q), sorted.end());
  const double threshold = sorted[q];
  std::vector<int> label(cells, -1);  // -2: not a candidate, ≥ 0: the cluster
  for (size_t c = 0; c < cells; ++c)
    if (!(cell_weight[c] > threshold)) label[c] = -2;
  int count = 0;
  if (std::none_of(label.begin(), label.end(), [](int l) { return l == -1; })) {
    // No cell outweighs another (a uniform cloud): the whole set is the one hypothesis.
    std::fill(label.begin(), label.end(), 0);
    count = 1;
  } else {
    // 3. Connected components of the candidates over the 26 neighbours (yaw wraps around); the
    // light cells that touch a component join it, so a tight cloud's rim counts in its weight.
    const int32_t yaw_count = yaw_cells(params.cells);
    std::vector<size_t> stack;
    for (size_t seed = 0; seed < cells; ++seed) {
      if (label[seed] != -1) continue;
      const int id = count++;
      label[seed] = id;
      stack.assign(1, seed);
      while (!stack.empty()) {
        const size_t c = stack.back();
        stack.pop_back();
        const Cell cell = cell_of(particles.x[keyed[cell_start[c]].second], particles.y[keyed[cell_start[c]].second],
                                  particles.yaw[keyed[cell_start[c]].second], params.cells);
        for (int di = -1; di <= 1; ++di)
          for (int dj = -1; dj <= 1; ++dj)
            for (int dk = -1; dk <= 1; ++dk) {
              if (di == 0 && dj == 0 && dk == 0) continue;
              const int32_t k = (cell.k + dk + yaw_count) % yaw_count;
              const long next = find_cell(pack_cell(cell.i + di, cell.j + dj, k));
              if (next < 0) continue;
              int& l = label[static_cast<size_t>(next)];
              if (l == -2) {
                l = id;  // a light cell beside the cluster joins it, but grows nothing
              } else if (l == -1) {
                l = id;
                stack.push_back(static_cast<size_t>(next));
              }
            }
      }
    }
  }

  // 4. Each cluster's weighted mean, then its covariance: two passes over the particles.
  struct Sums {
    double w = 0, x = 0, y = 0, s = 0, c = 0;
    int n = 0;
  };
  std::vector<Sums> sums(static_cast<size_t>(count));
  for (size_t cell = 0; cell < cells; ++cell) {
    if (label[cell] < 0) continue;
    Sums& a = sums[static_cast<size_t>(label[cell])];
    for (size_t m = cell_start[cell]; m < cell_start[cell + 1]; ++m) {
      const int i = keyed[m].second;
      const double w = weights[i];
      a.w += w;
      a.x += w * particles.x[i];
      a.y += w * particles.y[i];
      a.s += w * std::sin(particles.yaw[i]);
      a.c += w * std::cos(particles.yaw[i]);
      ++a.n;
    }
  }
  clusters.resize(static_cast<size_t>(count));
  for (int id = 0; id < count; ++id) {
    const Sums& a = sums[static_cast<size_t>(id)];
    Cluster& cl = clusters[static_cast<size_t>(id)];
    cl.weight = a.w;
    cl.particles = a.n;
    if (a.w > 0.0) {
      cl.x = a.x / a.w;
      cl.y = a.y / a.w;
      cl.yaw = wrap_angle(std::atan2(a.s, a.c));
    }
  }
  for (size_t cell = 0; cell < cells; ++cell) {
    if (label[cell] < 0) continue;
    Cluster& cl = clusters[static_cast<size_t>(label[cell])];
    for (size_t m = cell_start[cell]; m < cell_start[cell + 1]; ++m) {
      const int i = keyed[m].second;
      const Eigen::Vector3d d(particles.x[i] - cl.x, particles.y[i] - cl.y, wrap_angle(particles.yaw[i] - cl.yaw));
      cl.covariance.noalias() += weights[i] * d * d.transpose();
    }
  }
  for (Cluster& cl : clusters)
    if (cl.weight > 0.0) cl.covariance /= cl.weight;
  std::sort(clusters.begin(), clusters.end(), [](const Cluster& a, const Cluster& b) { return a.weight > b.weight; });
  return clusters;
}

}  // namespace aerloc
