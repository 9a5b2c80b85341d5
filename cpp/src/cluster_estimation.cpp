// Copyright aerloc authors.
#include "aerloc/cluster_estimation.hpp"

#include <algorithm>
#include <cmath>
#include <unordered_map>

namespace aerloc {

Cluster summarise_particles(const Particles& particles, const Eigen::ArrayXd& weights,
                            const std::vector<int>& members) {
  Cluster c;
  const bool all = members.empty();
  const int count = all ? particles.size() : static_cast<int>(members.size());
  auto index = [&](int m) { return all ? m : members[static_cast<size_t>(m)]; };
  double sw = 0, sx = 0, sy = 0, ss = 0, sc = 0;
  for (int m = 0; m < count; ++m) {
    const int i = index(m);
    const double w = weights[i];
    sw += w;
    sx += w * particles.x[i];
    sy += w * particles.y[i];
    ss += w * std::sin(particles.yaw[i]);
    sc += w * std::cos(particles.yaw[i]);
  }
  c.weight = sw;
  c.particles = count;
  if (!(sw > 0.0)) return c;
  c.x = sx / sw;
  c.y = sy / sw;
  // Circular mean: average the unit vectors, so that yaws either side of ±π average to ±π.
  c.yaw = wrap_angle(std::atan2(ss, sc));
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (int m = 0; m < count; ++m) {
    const int i = index(m);
    const Eigen::Vector3d d(particles.x[i] - c.x, particles.y[i] - c.y, wrap_angle(particles.yaw[i] - c.yaw));
    cov.noalias() += weights[i] * d * d.transpose();
  }
  c.covariance = cov / sw;
  return c;
}

std::vector<Cluster> cluster_particles(const Particles& particles, const Eigen::ArrayXd& weights,
                                       const ClusterEstimationParams& params) {
  // 1. Cells: the total weight and the particles of every occupied cell.
  const int n = particles.size();
  std::unordered_map<uint64_t, int> cell_index;
  cell_index.reserve(static_cast<size_t>(n));
  std::vector<Cell> cells;
  std::vector<double> cell_weight;
  std::vector<std::vector<int>> cell_members;
  for (int i = 0; i < n; ++i) {
    if (!std::isfinite(weights[i])) continue;
    const Cell c = cell_of(particles.x[i], particles.y[i], particles.yaw[i], params.cells);
    if (!c.valid) continue;
    const auto [it, inserted] = cell_index.try_emplace(pack_cell(c.i, c.j, c.k), static_cast<int>(cells.size()));
    if (inserted) {
      cells.push_back(c);
      cell_weight.push_back(0.0);
      cell_members.emplace_back();
    }
    cell_weight[static_cast<size_t>(it->second)] += weights[i];
    cell_members[static_cast<size_t>(it->second)].push_back(i);
  }
  std::vector<Cluster> clusters;
  if (cells.empty()) return clusters;

  // 2. Candidates: the cells heavier than the quantile of the cell weights. When none is (all
  // cells weigh the same: a uniform cloud), the whole set is the one hypothesis.
  std::vector<double> sorted = cell_weight;
  const size_t q = static_cast<size_t>(params.cell_weight_quantile * static_cast<double>(sorted.size() - 1));
  std::nth_element(sorted.begin(), sorted.begin() + static_cast<long>(q), sorted.end());
  const double threshold = sorted[q];
  std::vector<int> label(cells.size(), -1);  // -2: not a candidate
  for (size_t c = 0; c < cells.size(); ++c)
    if (!(cell_weight[c] > threshold)) label[c] = -2;
  if (std::none_of(label.begin(), label.end(), [](int l) { return l == -1; })) {
    std::vector<int> members;
    for (const auto& m : cell_members) members.insert(members.end(), m.begin(), m.end());
    clusters.push_back(summarise_particles(particles, weights, members));
    return clusters;
  }

  // 3. Connected components of the candidates over the 26 neighbours (yaw wraps around); the
  // light cells that touch a component join it, so a tight cloud's rim counts in its weight.
  const int32_t yaw_count = yaw_cells(params.cells);
  std::vector<std::vector<int>> members;
  std::vector<size_t> stack;
  for (size_t seed = 0; seed < cells.size(); ++seed) {
    if (label[seed] != -1) continue;
    const int id = static_cast<int>(members.size());
    members.emplace_back();
    label[seed] = id;
    stack.assign(1, seed);
    while (!stack.empty()) {
      const size_t c = stack.back();
      stack.pop_back();
      members.back().insert(members.back().end(), cell_members[c].begin(), cell_members[c].end());
      for (int di = -1; di <= 1; ++di)
        for (int dj = -1; dj <= 1; ++dj)
          for (int dk = -1; dk <= 1; ++dk) {
            if (di == 0 && dj == 0 && dk == 0) continue;
            const int32_t k = (cells[c].k + dk + yaw_count) % yaw_count;
            const auto it = cell_index.find(pack_cell(cells[c].i + di, cells[c].j + dj, k));
            if (it == cell_index.end()) continue;
            const size_t next = static_cast<size_t>(it->second);
            if (label[next] == -2) {  // a light cell beside the cluster joins it, but grows nothing
              label[next] = id;
              members.back().insert(members.back().end(), cell_members[next].begin(), cell_members[next].end());
            } else if (label[next] == -1) {
              label[next] = id;
              stack.push_back(next);
            }
          }
    }
  }
  clusters.reserve(members.size());
  for (const auto& m : members) clusters.push_back(summarise_particles(particles, weights, m));
  std::sort(clusters.begin(), clusters.end(), [](const Cluster& a, const Cluster& b) { return a.weight > b.weight; });
  return clusters;
}

}  // namespace aerloc
