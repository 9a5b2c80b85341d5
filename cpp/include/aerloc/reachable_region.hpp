// Copyright aerloc authors.
//
// Where the aircraft can be since a prior (issue 18, item 1). A prior, e.g. the last good GNSS
// fix, says that the aircraft was within a disc; after that it can only be as far from the
// disc's centre as it has flown. What the filter draws from the map rather than from its
// particles keeps to that disc: the retrieval candidates of the first frame's seeding, of
// recovery and of search injection come from inside it, and the injected particles stay in it. Otherwise a 1 km prior over a 152 km² grid gets particles kilometres away at look-alike
// places, where the prior had ruled them out (docs/results/large_area).
#pragma once

#include <optional>

#include "aerloc/grid.hpp"
#include "aerloc/odometry.hpp"

namespace aerloc {

/// Parameters of ReachableRegion.
struct ReachableRegionParams {
  /// false: a prior only places the initial particles (before 2026-12-22).
  bool enabled = true;
  /// Share added to each step's odometry displacement, for its scale error: a few percent on the
  /// evaluation flights (docs/odometry.md), so 0.2 bounds it with room to spare.
  double motion_margin = 0.2;
  /// Metres added at every step, so that the region still grows where the odometry reports
  /// little or no motion (a failed step before any valid one, a slow drift).
  double margin_m_per_step = 2.0;
};

/// A disc that starts as the prior's and grows by the distance flown. The centre stays where
/// the prior put it, because without a known heading the direction of each step is unknown.
class ReachableRegion {
 public:
  explicit ReachableRegion(const ReachableRegionParams& params = {}) : params_(params) {}

  /// Starts a region at a prior; no-op when disabled.
  void start(double x, double y, double radius_m);
  /// No region: the whole grid (a global start).
  void clear() { disc_.reset(); }
  /// One step: the radius grows by |applied|·(1 + motion_margin)·inflation + margin_m_per_step,
  /// where `applied` is the motion the motion model applied (the failure prior's where the
  /// odometry failed, then inflated by `failure_inflation`, as the motion noise is). Once the
  /// disc holds the whole of `grid`, the region ends: it no longer restricts anything.
  void grow(const OdometryResult& applied, bool odometry_valid, double failure_inflation, const Bounds& grid);

  /// The region, or none (no prior, disabled, or grown over the whole grid).
  const std::optional<Disc>& disc() const { return disc_; }
  const ReachableRegionParams& params() const { return params_; }

 private:
  ReachableRegionParams params_;
  std::optional<Disc> disc_;
};

}  // namespace aerloc
