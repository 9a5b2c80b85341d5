// Copyright aerloc authors.
#include "aerloc/cluster_estimation.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <utility>

namespace aerloc {
namespace {

using Keyed = std::pair<uint64_t, int>;  // (cell key, particle index)

// Sorts `items` by key, stably, so that a list in particle order comes out in (key, index) order
// (what std::sort of the pairs gave, hence the same cells, cluster ids and summation order).
// LSD radix sort, a byte per pass: O(n), where std::sort's O(n log n) comparisons of 20000 pairs
// were a large part of the call. Only the bytes in which some keys differ take a pass: three to
// five of the eight (the low bits of i and j, and k), fewer for a tight cloud.
void sort_by_key(std::vector<Keyed>& items, std::vector<Keyed>& scratch) {
  uint64_t differ = 0;  // the bits in which some key differs from the first
  for (const Keyed& item : items) differ |= item.first ^ items.front().first;
  scratch.resize(items.size());
  for (int shift = 0; shift < 64; shift += 8) {
    if (((differ >> shift) & 0xFF) == 0) continue;
    std::array<uint32_t, 256> start{};  // count of each byte value, then its first position
    for (const Keyed& item : items) ++start[(item.first >> shift) & 0xFF];
    uint32_t offset = 0;
    for (uint32_t& c : start) offset += std::exchange(c, offset);
    for (const Keyed& item : items) scratch[start[(item.first >> shift) & 0xFF]++] = item;
    items.swap(scratch);
  }
}

// A 24-bit field of pack_cell() back to its signed cell index (|i|, |j| < 2^23 in a valid cell).
int32_t unpack24(uint64_t field) {
  const auto v = static_cast<int32_t>(field & 0xFFFFFFu);
  return v >= 0x800000 ? v - 0x1000000 : v;
}

// The (i, j) part of a cell key: cells sorted by key are sorted by column, then by yaw cell k.
uint64_t column_of(uint64_t key) { return key >> 16; }

// Open-addressing hash table (linear probing, load ≤ 1/2) from a column (i, j) to the first of its
// cells in key order; the column's other yaw cells follow that one. A candidate cell's neighbours
// are then 9 lookups and a scan of a few adjacent cells, where 26 binary searches over all the
// cells were most of the call's time on a spread cloud (a quarter of 20000 cells are candidates).
// A slot holds its column, so that a lookup (mostly a miss, on a spread cloud) reads one slot.
class ColumnTable {
 public:
  explicit ColumnTable(const std::vector<uint64_t>& cell_keys) {
    size_t columns = 0;
    for (size_t c = 0; c < cell_keys.size(); ++c)
      columns += c == 0 || column_of(cell_keys[c]) != column_of(cell_keys[c - 1]);
    int bits = 1;
    while ((size_t{1} << bits) < 2 * columns) ++bits;
    shift_ = 64 - bits;
    mask_ = (size_t{1} << bits) - 1;
    column_.assign(mask_ + 1, kEmpty);
    first_.resize(mask_ + 1);
    for (size_t c = 0; c < cell_keys.size(); ++c) {
      const uint64_t column = column_of(cell_keys[c]);
      if (c > 0 && column == column_of(cell_keys[c - 1])) continue;
      size_t s = slot(column);
      while (column_[s] != kEmpty) s = (s + 1) & mask_;
      column_[s] = column;
      first_[s] = static_cast<int32_t>(c);
    }
  }
  /// The index of the first cell of this column, or −1 when no particle is in the column.
  long find(uint64_t column) const {
    for (size_t s = slot(column);; s = (s + 1) & mask_) {
      if (column_[s] == column) return first_[s];
      if (column_[s] == kEmpty) return -1;
    }
  }

 private:
  static constexpr uint64_t kEmpty = ~uint64_t{0};  // no column: a column has 48 bits
  // Fibonacci hashing: the top bits of column × 2^64/φ spread its few varying bits over the table.
  size_t slot(uint64_t column) const { return static_cast<size_t>((column * 0x9E3779B97F4A7C15ull) >> shift_); }
  std::vector<uint64_t> column_;  // the column in each slot, kEmpty if none
  std::vector<int32_t> first_;    // its first cell
  int shift_ = 0;
  size_t mask_ = 0;
};

}  // namespace

std::vector<Cluster> cluster_particles(const Particles& particles, const Eigen::ArrayXd& weights,
                                       const ClusterEstimationParams& params) {
  // 1. Cells: the particles sorted by cell key, so that each occupied cell is a run of them
  // (no allocation per cell: this runs at every step over up to 20000 particles).
  const int n = particles.size();
  std::vector<Keyed> keyed, scratch;
  keyed.reserve(static_cast<size_t>(n));
  for (int i = 0; i < n; ++i) {
    if (!std::isfinite(weights[i])) continue;
    const Cell c = cell_of(particles.x[i], particles.y[i], particles.yaw[i], params.cells);
    if (c.valid) keyed.emplace_back(pack_cell(c.i, c.j, c.k), i);
  }
  std::vector<Cluster> clusters;
  if (keyed.empty()) return clusters;
  sort_by_key(keyed, scratch);
  std::vector<uint64_t> cell_key;
  std::vector<size_t> cell_start;  // first index into `keyed`; one past the end appended below
  std::vector<double> cell_weight;
  cell_key.reserve(keyed.size());  // up to a cell per particle (a spread cloud)
  cell_start.reserve(keyed.size() + 1);
  cell_weight.reserve(keyed.size());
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
    const ColumnTable table(cell_key);
    std::vector<size_t> stack;
    for (size_t seed = 0; seed < cells; ++seed) {
      if (label[seed] != -1) continue;
      const int id = count++;
      label[seed] = id;
      stack.assign(1, seed);
      while (!stack.empty()) {
        const size_t c = stack.back();
        stack.pop_back();
        // The cell's indices from its key rather than cell_of() of one of its particles again: a
        // key holds k whole while yaw_cells() ≤ 2^16 (yaw cells wider than 0.0055°; narrower
        // ones would collide in pack_cell() already).
        const uint64_t key = cell_key[c];
        const int32_t ci = unpack24(key >> 40), cj = unpack24(key >> 16), ck = static_cast<int32_t>(key & 0xFFFFu);
        uint64_t ks[3];  // the yaw cells k − 1, k, k + 1 (wrapped) as keys hold them
        for (int dk = -1; dk <= 1; ++dk) ks[dk + 1] = pack_cell(0, 0, (ck + dk + yaw_count) % yaw_count);
        for (int di = -1; di <= 1; ++di)
          for (int dj = -1; dj <= 1; ++dj) {
            // The cells of column (i + di, j + dj) are a run in key order; those in a yaw cell of
            // ks are the neighbours (c itself among them, already labelled).
            const uint64_t column = column_of(pack_cell(ci + di, cj + dj, 0));
            const long first = table.find(column);
            if (first < 0) continue;
            for (size_t next = static_cast<size_t>(first); next < cells && column_of(cell_key[next]) == column; ++next) {
              const uint64_t k = cell_key[next] & 0xFFFFu;
              if (k != ks[0] && k != ks[1] && k != ks[2]) continue;
              int& l = label[next];
              if (l == -2) {
                l = id;  // a light cell beside the cluster joins it, but grows nothing
              } else if (l == -1) {
                l = id;
                stack.push_back(next);
              }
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
      // One load of the yaw for both: the compiler then computes them in one sincos call (a
      // store to the sums between two loads could alias the particles, which kept it from that).
      const double yaw = particles.yaw[i];
      a.w += w;
      a.x += w * particles.x[i];
      a.y += w * particles.y[i];
      a.s += w * std::sin(yaw);
      a.c += w * std::cos(yaw);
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
