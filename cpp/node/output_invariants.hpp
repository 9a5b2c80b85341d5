// Copyright aerloc authors.
//
// The invariants of what aerloc_node publishes, enforced at the boundary whatever the core
// computed (issue 15, docs/reliability.md §5): nothing non-finite leaves the node, latitude and
// longitude are in range, the covariance is finite, symmetric and positive semi-definite, and
// `converged` is never true unless the estimate and its spread are finite and inside the grid.
//
// A pose that breaks one is still published, once per frame as the pose_t contract says, but
// with converged = false and the broken fields replaced: an unusable position becomes the grid's
// centre with the covariance of a uniform distribution over the grid ("somewhere on the map"),
// a broken covariance that same uniform covariance (or, when it is only slightly indefinite,
// its nearest PSD matrix), a non-finite yaw 0 with the variance of a uniform yaw. An autopilot
// that reads the flag and the covariance gets "unknown", never a confident number that is not.
// Every function returns the reason in `problem` (empty: published as computed), for the log.
#pragma once

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <string>

#include "aerloc/georeference.hpp"
#include "aerloc/grid.hpp"
#include "aerloc/localiser.hpp"
#include "aerloc/odometry_t.hpp"
#include "aerloc/particle_filter.hpp"
#include "aerloc/particles.hpp"
#include "aerloc/pose_t.hpp"
#include "aerloc/status_t.hpp"

namespace aerloc_node {

/// How far from the grid an estimate may be and still be published as one (default: one grid
/// extent on every side; the particles start inside the grid, and only odometry moves them out).
struct OutputLimits {
  double max_outside_extents = 1.0;
  /// Eigenvalues of the covariance down to −tolerance·(largest |eigenvalue|) are rounding and
  /// clipped silently; below that the covariance is indefinite: a problem.
  double psd_tolerance = 1e-9;
};

/// A message ready to publish and why any of its fields was replaced (empty: none was).
template <class Message>
struct Checked {
  Message message;
  std::string problem;
};

namespace detail {

inline void add(std::string* problem, const std::string& what) {
  if (!problem->empty()) *problem += "; ";
  *problem += what;
}

inline bool inside(const aerloc::Bounds& b, double x, double y, double margin) {
  return x >= b.min_x - margin && x <= b.max_x + margin && y >= b.min_y - margin && y <= b.max_y + margin;
}

inline bool valid_latlon(const aerloc::LatLon& ll) {
  return std::isfinite(ll.latitude) && std::isfinite(ll.longitude) && std::fabs(ll.latitude) <= 90.0 &&
         std::fabs(ll.longitude) <= 180.0;
}

}  // namespace detail

/// Covariance of (x, y, yaw) uniform over the grid's node rectangle and over yaw: what the node
/// publishes when it does not know.
inline Eigen::Matrix3d uniform_covariance(const aerloc::Bounds& grid) {
  constexpr double kPi = 3.14159265358979323846;
  const double w = grid.max_x - grid.min_x, h = grid.max_y - grid.min_y;
  return Eigen::Vector3d(w * w / 12.0, h * h / 12.0, kPi * kPi / 3.0).asDiagonal();
}

/// The pose_t of an estimate, with every invariant enforced. `grid` is the grid's node
/// rectangle (it must have a positive area: the node refuses smaller grids at start-up), `geo`
/// the grid CRS's georeference.
inline Checked<aerloc::pose_t> checked_pose(const aerloc::Estimate& e, int64_t utime, const aerloc::Bounds& grid,
                                            const aerloc::Georeference& geo, const OutputLimits& limits = {}) {
  Checked<aerloc::pose_t> out;
  aerloc::pose_t& p = out.message;
  std::string* problem = &out.problem;
  const double extent = std::max(grid.max_x - grid.min_x, grid.max_y - grid.min_y);
  bool known = true;  // a position worth publishing
  aerloc::LatLon ll;
  if (!std::isfinite(e.x) || !std::isfinite(e.y)) {
    detail::add(problem, "position not finite");
    known = false;
  } else if (!detail::inside(grid, e.x, e.y, limits.max_outside_extents * extent)) {
    detail::add(problem, "position far outside the grid");
    known = false;
  } else {
    ll = geo.to_latlon(e.x, e.y);
    if (!detail::valid_latlon(ll)) {
      detail::add(problem, "position has no valid latitude/longitude");
      known = false;
    }
  }
  if (!known) {
    p.x = 0.5 * (grid.min_x + grid.max_x);
    p.y = 0.5 * (grid.min_y + grid.max_y);
    ll = geo.to_latlon(p.x, p.y);  // valid: checked at start-up (grid_georeference_problem)
  } else {
    p.x = e.x;
    p.y = e.y;
  }
  p.utime = utime;
  p.latitude = ll.latitude;
  p.longitude = ll.longitude;

  const Eigen::Matrix3d uniform = uniform_covariance(grid);
  Eigen::Matrix3d c = e.covariance;
  if (!known) {
    c = uniform;
  } else if (!c.allFinite()) {
    detail::add(problem, "covariance not finite");
    c = uniform;
  } else {
    c = 0.5 * (c + c.transpose()).eval();
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(c);
    Eigen::Vector3d values = eig.eigenvalues();
    const double scale = values.cwiseAbs().maxCoeff();
    if (values.minCoeff() < -limits.psd_tolerance * scale) detail::add(problem, "covariance not positive semi-definite");
    if (values.minCoeff() < 0.0) {
      values = values.cwiseMax(0.0);
      c = eig.eigenvectors() * values.asDiagonal() * eig.eigenvectors().transpose();
      c = 0.5 * (c + c.transpose()).eval();
    }
  }
  if (std::isfinite(e.yaw)) {
    p.yaw = aerloc::wrap_angle(e.yaw);
  } else {
    detail::add(problem, "yaw not finite");
    p.yaw = 0.0;
    c.row(2).setZero();
    c.col(2).setZero();
    c(2, 2) = uniform(2, 2);
  }
  for (int a = 0; a < 3; ++a)
    for (int b = 0; b < 3; ++b) p.covariance[a][b] = c(a, b);

  p.particles = std::max(0, e.particles);
  p.cluster_weight = std::isfinite(e.cluster_weight) ? std::clamp(e.cluster_weight, 0.0, 1.0) : 0.0;
  p.effective_particles = std::isfinite(e.effective_particles)
                              ? std::clamp(e.effective_particles, 0.0, static_cast<double>(p.particles))
                              : 0.0;

  // The flag: only the core's own verdict, and only for a pose published as computed whose
  // spread (as published) is finite and smaller than the grid, at a position inside the grid.
  const double spread = std::sqrt(std::max(0.0, Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d>(
                                                    c.topLeftCorner<2, 2>(), Eigen::EigenvaluesOnly)
                                                    .eigenvalues()
                                                    .maxCoeff()));
  const double half_side = 0.5 * std::min(grid.max_x - grid.min_x, grid.max_y - grid.min_y);
  p.converged = e.converged && problem->empty() && std::isfinite(e.spread_m) && spread < half_side &&
                detail::inside(grid, p.x, p.y, 0.0);
  return out;
}

/// The odometry_t of an odometry result: a non-finite motion is published as invalid (zeros).
inline Checked<aerloc::odometry_t> checked_odometry(const aerloc::OdometryResult& r, int64_t utime) {
  Checked<aerloc::odometry_t> out;
  aerloc::odometry_t& o = out.message;
  o.utime = utime;
  const bool finite = std::isfinite(r.forward_m) && std::isfinite(r.left_m) && std::isfinite(r.dyaw_rad);
  if (r.valid && !finite) out.problem = "odometry not finite";
  o.valid = r.valid && finite;
  o.forward = o.valid ? r.forward_m : 0.0;
  o.left = o.valid ? r.left_m : 0.0;
  o.dyaw = o.valid ? r.dyaw_rad : 0.0;
  o.matches = r.matches;
  o.inliers = r.inliers;
  return out;
}

/// A status_t's floating-point fields made finite and in range: times ≥ 0 (else 0), the lost
/// probability in [0, 1] (NaN: 1, a monitor that cannot tell is not sure the filter is fine),
/// the average likelihood ≥ 0 (else 0), the estimate's LLR finite (NaN: 0 and not known). The
/// counters are integers and need nothing.
inline Checked<aerloc::status_t> checked_status(const aerloc::status_t& s) {
  Checked<aerloc::status_t> out{s, {}};
  aerloc::status_t& t = out.message;
  const auto fix = [&](double* v, double replacement, double lo, double hi, const char* name) {
    if (std::isfinite(*v) && *v >= lo && *v <= hi) return;
    detail::add(&out.problem, std::string(name) + " out of range");
    *v = std::isnan(*v) ? replacement : std::clamp(*v, lo, hi);
  };
  constexpr double kHuge = 1e300;  // clamp target for +inf, itself finite
  fix(&t.step_ms, 0.0, 0.0, kHuge, "step_ms");
  fix(&t.mean_step_ms, 0.0, 0.0, kHuge, "mean_step_ms");
  fix(&t.lost_probability, 1.0, 0.0, 1.0, "lost_probability");
  fix(&t.average_likelihood, 0.0, 0.0, kHuge, "average_likelihood");
  if (std::isnan(t.estimate_log_ratio)) t.estimate_log_ratio_known = false;  // nothing measured
  fix(&t.estimate_log_ratio, 0.0, -kHuge, kHuge, "estimate_log_ratio");
  return out;
}

/// Why the grid cannot be published from (empty: it can): the node refuses it at start-up, so
/// that checked_pose always has a centre with a valid latitude/longitude to fall back on. The
/// grid must have at least 2×2 nodes, and its corners and centre must map to valid latitudes and
/// longitudes that map back to within a metre of them (PROJ answers for UTM coordinates far
/// outside any zone too, with a latitude that does not come back).
inline std::string grid_georeference_problem(const aerloc::DescriptorGrid& grid, const aerloc::Georeference& geo) {
  if (grid.width() < 2 || grid.height() < 2)
    return "has " + std::to_string(grid.width()) + "x" + std::to_string(grid.height()) +
           " nodes; a grid needs at least 2x2 (remake it with python -m train.grid)";
  const aerloc::Bounds b = grid.bounds();
  for (const double x : {b.min_x, b.max_x, 0.5 * (b.min_x + b.max_x)})
    for (const double y : {b.min_y, b.max_y, 0.5 * (b.min_y + b.max_y)}) {
      const aerloc::LatLon ll = geo.to_latlon(x, y);
      double bx = 0.0, by = 0.0;
      if (detail::valid_latlon(ll)) geo.from_latlon(ll, &bx, &by);
      if (!detail::valid_latlon(ll) || !(std::hypot(bx - x, by - y) < 1.0)) {
        char text[200];
        std::snprintf(text, sizeof text,
                      "has a point (%.1f, %.1f) with no valid latitude/longitude in its CRS %s: the CRS "
                      "does not describe these coordinates",
                      x, y, geo.crs().c_str());
        return text;
      }
    }
  return {};
}

}  // namespace aerloc_node
