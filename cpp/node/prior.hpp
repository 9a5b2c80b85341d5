// Copyright aerloc authors.
//
// A prior on the aircraft's pose (issue 18): --prior at start-up, or an aerloc.prior_t on the
// prior channel while running (e.g. the autopilot's last good GNSS fix). The particles then
// start uniformly within the prior's radius of its position, with its yaw when it has one.
#pragma once

#include <string>

#include "aerloc/georeference.hpp"
#include "aerloc/grid.hpp"
#include "aerloc/localiser.hpp"
#include "aerloc/prior_t.hpp"

namespace aerloc_node {

struct Prior {
  double latitude = 0.0;   ///< degrees, WGS84
  double longitude = 0.0;  ///< degrees, WGS84
  double radius_m = 0.0;   ///< > 0
  bool has_yaw = false;    ///< false: yaw uniform
  double yaw_rad = 0.0;        ///< ENU, as pose_t.yaw
  double yaw_sigma_rad = 0.0;  ///< > 0 when has_yaw
};

/// --prior's value, LAT,LON,RADIUS_M[,YAW_DEG,YAW_SIGMA_DEG]; returns the problem (empty: `out` set).
std::string parse_prior(const std::string& text, Prior* out);

/// The prior of a prior_t message (its fields as they are: check them with prior_problem).
Prior prior_from_message(const aerloc::prior_t& m);

/// Why a prior's values cannot be used (empty: they can): a latitude, longitude, radius, yaw or
/// yaw sigma that is not finite or out of range (|yaw| ≤ 4π, sigma > 0, radius > 0).
std::string prior_value_problem(const Prior& p);

/// Why a prior cannot be used here (empty: it can): prior_value_problem, or a disc that does
/// not reach the grid's area (`grid`:
/// the grid's node rectangle, `geo` its CRS's georeference). `x`, `y`: the prior's position in
/// the map frame, when it can be used.
std::string prior_problem(const Prior& p, const aerloc::Georeference& geo, const aerloc::Bounds& grid, double* x,
                          double* y);

/// Re-initialises the localiser's particles from the prior; returns the problem (prior_problem;
/// empty: done).
std::string apply_prior(const Prior& p, const aerloc::Georeference& geo, aerloc::Localiser& localiser);

/// "within R m of (lat, lon)[, yaw Y deg ± S deg]", for the log.
std::string describe(const Prior& p);

}  // namespace aerloc_node
