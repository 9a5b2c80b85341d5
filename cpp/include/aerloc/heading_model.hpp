// Copyright aerloc authors.
//
// The autopilot's heading as a second measurement (docs/heading.md). The embedding tells places
// apart far better than it tells a place from the same place turned by 180° (docs/results,
// embedding recall of the half turn), and over a large area or after a long odometry outage a
// wrong-heading hypothesis can hold for a hundred steps. A magnetometer-aided heading, however
// coarse, rules those out: each particle is weighed by how far its yaw is from the heading.
#pragma once

#include <cmath>

#include "aerloc/particles.hpp"

namespace aerloc {

/// One heading: yaw in the map frame (ENU, as the particles' yaw) and the standard deviation of
/// its error, radians.
struct Heading {
  double yaw = 0.0;
  double sigma = 0.0;
};

/// How the heading weighs the particles.
struct HeadingModelParams {
  /// A compass's error is mostly a slowly varying bias (interference, declination, calibration),
  /// not independent noise: N headings in a row carry about what one does, not N times as much.
  /// Each frame's factor is tempered by this many frames, so that a heading held over that many
  /// frames weighs as one measurement, and a biased compass cannot pull the cloud's yaw tighter
  /// than its own sigma.
  double correlation_frames = 10.0;
};

/// log p(heading | particle yaw ψ), tempered: −½ (wrap(ψ − yaw)/σ)² / correlation_frames (the
/// wrapped Gaussian's main term; the constant drops out when the weights are normalised).
inline double heading_log_likelihood(double particle_yaw, const Heading& heading, const HeadingModelParams& params) {
  const double d = wrap_angle(particle_yaw - heading.yaw) / heading.sigma;
  return -0.5 * d * d / params.correlation_frames;
}

}  // namespace aerloc
