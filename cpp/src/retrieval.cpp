// Copyright aerloc authors.
#include "aerloc/retrieval.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <stdexcept>
#include <tuple>
#include <utility>

namespace aerloc {
namespace {

constexpr double kPi = 3.141592653589793238462643383279502884;

// Keeps the `count` smallest (distance, entry) pairs seen, offered in increasing entry order:
// a buffer of up to 2·count pairs, cut back to the count smallest (nth_element) when full. Each
// cut sets the bound that later pairs must beat, so almost every entry of a large grid is one
// comparison, and the cuts cost O(count) each, a few per scan (a heap paid log(count) per
// pair it kept: half the scan of a 1,000 km² grid at 100,000 candidates).
class NearestEntries {
 public:
  explicit NearestEntries(long long count) : count_(static_cast<size_t>(count)) { kept_.reserve(2 * count_); }
  void offer(float distance, size_t entry) {
    // A later entry at the bound's distance is behind it in the file's order: not nearer.
    if (distance >= bound_) return;
    kept_.emplace_back(distance, entry);
    if (kept_.size() == 2 * count_) cut();
  }
  std::vector<std::pair<float, size_t>> sorted() && {
    cut();
    std::sort(kept_.begin(), kept_.end());
    return std::move(kept_);
  }

 private:
  void cut() {
    if (kept_.size() <= count_) return;
    std::nth_element(kept_.begin(), kept_.begin() + static_cast<std::ptrdiff_t>(count_ - 1), kept_.end());
    bound_ = kept_[count_ - 1].first;
    kept_.resize(count_);
  }

  size_t count_;
  float bound_ = std::numeric_limits<float>::infinity();
  std::vector<std::pair<float, size_t>> kept_;
};

}  // namespace

namespace {

// The node index range [lo, hi] whose positions along one axis lie within [a, b], where node n is
// at origin + n·step (step < 0 for rows, whose y falls with j); empty when lo > hi.
std::pair<int, int> nodes_between(double a, double b, double origin, double step, int count) {
  double lo = (a - origin) / step, hi = (b - origin) / step;
  if (lo > hi) std::swap(lo, hi);
  return {std::max(0, static_cast<int>(std::ceil(lo))), std::min(count - 1, static_cast<int>(std::floor(hi)))};
}

// Calls f(i, j) for every node of the grid, or of those inside `within`, in file order.
template <typename F>
void for_each_node(const DescriptorGrid& grid, const Disc* within, F f) {
  int i0 = 0, i1 = grid.width() - 1, j0 = 0, j1 = grid.height() - 1;
  if (within) {
    std::tie(i0, i1) = nodes_between(within->x - within->radius_m, within->x + within->radius_m, grid.node_x(0),
                                     grid.spacing(), grid.width());
    std::tie(j0, j1) = nodes_between(within->y - within->radius_m, within->y + within->radius_m, grid.node_y(0),
                                     -grid.spacing(), grid.height());
  }
  for (int j = j0; j <= j1; ++j)
    for (int i = i0; i <= i1; ++i)
      if (!within || within->contains(grid.node_x(i), grid.node_y(j))) f(i, j);
}

}  // namespace

std::vector<GridMatch> nearest_grid_entries(const DescriptorGrid& grid, const Eigen::VectorXf& descriptor,
                                            int count, const Disc* within) {
  const int dim = grid.dim();
  if (descriptor.size() != dim)
    throw std::invalid_argument("retrieval: descriptor has " + std::to_string(descriptor.size()) +
                                " components, the grid " + std::to_string(dim));
  if (count < 1) throw std::invalid_argument("retrieval: count must be >= 1");
  const int w = grid.width(), o = grid.orientations();
  NearestEntries nearest(std::min<long long>(count, static_cast<long long>(w) * grid.height() * o));
  std::vector<float> d2(static_cast<size_t>(o));
  // Entry e = (j·W + i)·Θ + k, the file's order (grid.hpp), so the scan reads memory in order,
  // a node's Θ entries at a time.
  for_each_node(grid, within, [&](int i, int j) {
    const size_t first = (static_cast<size_t>(j) * w + i) * o;
    grid.squared_distances(descriptor.data(), first, static_cast<size_t>(o), d2.data());
    for (int k = 0; k < o; ++k) nearest.offer(d2[static_cast<size_t>(k)], first + k);
  });
  std::vector<GridMatch> matches;
  for (const auto& [d2, e] : std::move(nearest).sorted()) {
    const size_t node = e / o;
    const int k = static_cast<int>(e % o);
    const int i = static_cast<int>(node % w), j = static_cast<int>(node / w);
    matches.push_back({grid.node_x(i), grid.node_y(j), wrap_angle(2.0 * kPi * k / o),
                       static_cast<float>(std::sqrt(d2))});
  }
  return matches;
}

long long entries_within(const DescriptorGrid& grid, const Disc* within) {
  long long nodes = 0;
  if (within)
    for_each_node(grid, within, [&](int, int) { ++nodes; });
  else
    nodes = static_cast<long long>(grid.width()) * grid.height();
  return nodes * grid.orientations();
}

int retrieval_candidates(const DescriptorGrid& grid, const RetrievalSeedingParams& params, const Disc* within) {
  const double entries = static_cast<double>(entries_within(grid, within));
  return static_cast<int>(std::max<double>(params.min_candidates,
                                           std::min(entries, std::ceil(params.share_of_entries * entries))));
}

void draw_uniform(const DescriptorGrid& grid, std::mt19937_64& rng, double& x, double& y, double& yaw,
                  const Disc* within) {
  Bounds b = grid.bounds();
  // x, y, then yaw: without a region, the same draws as before regions existed.
  const auto draw_yaw = [&] { yaw = wrap_angle(std::uniform_real_distribution<double>(-kPi, kPi)(rng)); };
  if (within) {
    b.min_x = std::max(b.min_x, within->x - within->radius_m);
    b.max_x = std::min(b.max_x, within->x + within->radius_m);
    b.min_y = std::max(b.min_y, within->y - within->radius_m);
    b.max_y = std::min(b.max_y, within->y + within->radius_m);
  }
  if (b.min_x <= b.max_x && b.min_y <= b.max_y) {
    for (int attempt = 0; attempt < 1000; ++attempt) {
      x = std::uniform_real_distribution<double>(b.min_x, b.max_x)(rng);
      y = std::uniform_real_distribution<double>(b.min_y, b.max_y)(rng);
      if (!within || within->contains(x, y)) return draw_yaw();
    }
  }
  const Bounds g = grid.bounds();
  x = std::clamp(within ? within->x : x, g.min_x, g.max_x);
  y = std::clamp(within ? within->y : y, g.min_y, g.max_y);
  draw_yaw();
}

namespace {

// A Gaussian draw around match m (σ from params), clipped to the node rectangle. `normal` is
// the caller's N(0, 1), kept across draws (it hands out its values in pairs).
void draw_near(const GridMatch& m, const DescriptorGrid& grid, const RetrievalSeedingParams& params,
               std::normal_distribution<double>& normal, std::mt19937_64& rng, double& x, double& y,
               double& yaw) {
  const Bounds b = grid.bounds();
  const double sigma_xy = params.sigma_spacings * grid.spacing();
  const double sigma_yaw = params.sigma_bins * 2.0 * kPi / grid.orientations();
  x = std::clamp(m.x + sigma_xy * normal(rng), b.min_x, b.max_x);
  y = std::clamp(m.y + sigma_xy * normal(rng), b.min_y, b.max_y);
  yaw = wrap_angle(m.yaw + sigma_yaw * normal(rng));
}

// A draw around a candidate near the rim that fell outside `within`: onto the rim, towards the
// centre. Nothing without a disc.
void onto_disc(const Disc* within, double& x, double& y) {
  if (!within || within->contains(x, y)) return;
  const double d = std::hypot(x - within->x, y - within->y);
  x = within->x + (x - within->x) * within->radius_m / d;
  y = within->y + (y - within->y) * within->radius_m / d;
}

}  // namespace

void draw_around_matches(const std::vector<GridMatch>& matches, const DescriptorGrid& grid,
                         const RetrievalSeedingParams& params, std::mt19937_64& rng, double& x, double& y,
                         double& yaw, const Disc* within) {
  if (std::bernoulli_distribution(std::clamp(params.uniform_share, 0.0, 1.0))(rng)) {
    draw_uniform(grid, rng, x, y, yaw, within);
    return;
  }
  const size_t k = std::uniform_int_distribution<size_t>(0, matches.size() - 1)(rng);
  std::normal_distribution<double> normal(0.0, 1.0);
  draw_near(matches[k], grid, params, normal, rng, x, y, yaw);
  onto_disc(within, x, y);
}

void seed_around_matches(Particles& particles, const std::vector<GridMatch>& matches,
                         const DescriptorGrid& grid, const RetrievalSeedingParams& params,
                         std::mt19937_64& rng, const Disc* within) {
  const int n = particles.size();
  if (matches.empty() || n == 0) return;
  const int seeded = static_cast<int>(std::lround((1.0 - std::clamp(params.uniform_share, 0.0, 1.0)) * n));
  std::normal_distribution<double> normal(0.0, 1.0);
  for (int p = 0; p < seeded; ++p) {  // candidates in turn, so each gets an equal share (± 1)
    draw_near(matches[static_cast<size_t>(p) % matches.size()], grid, params, normal, rng, particles.x[p],
              particles.y[p], particles.yaw[p]);
    onto_disc(within, particles.x[p], particles.y[p]);
  }
  particles.log_weight.setConstant(-std::log(static_cast<double>(n)));
}

}  // namespace aerloc
