// Copyright aerloc authors.
#include "aerloc/reachable_region.hpp"

#include <algorithm>
#include <cmath>

namespace aerloc {

void ReachableRegion::start(double x, double y, double radius_m) {
  if (!params_.enabled || !(radius_m >= 0.0) || !std::isfinite(radius_m) || !std::isfinite(x) || !std::isfinite(y)) {
    disc_.reset();
    return;
  }
  disc_ = Disc{x, y, radius_m};
}

void ReachableRegion::grow(const OdometryResult& applied, bool odometry_valid, double failure_inflation,
                           const Bounds& grid) {
  if (!disc_) return;
  const double step = std::hypot(applied.forward_m, applied.left_m);
  const double inflation = odometry_valid ? 1.0 : std::max(1.0, failure_inflation);
  const double growth = (std::isfinite(step) ? step : 0.0) * (1.0 + params_.motion_margin) * inflation +
                        params_.margin_m_per_step;
  disc_->radius_m += growth;
  // The farthest grid corner inside the disc: every pose of the grid is reachable.
  const double dx = std::max(std::abs(grid.min_x - disc_->x), std::abs(grid.max_x - disc_->x));
  const double dy = std::max(std::abs(grid.min_y - disc_->y), std::abs(grid.max_y - disc_->y));
  if (std::hypot(dx, dy) <= disc_->radius_m) disc_.reset();
}

}  // namespace aerloc
