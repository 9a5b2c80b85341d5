// Copyright aerloc authors.
//
// The autopilot's heading as a second measurement (docs/heading.md). The embedding tells places
// apart far better than it tells a place from the same place turned by 180° (docs/results,
// embedding recall of the half turn), and over a large area or after a long odometry outage a
// wrong-heading hypothesis can hold for a hundred steps. A magnetometer-aided heading, however
// coarse, rules those out: each particle is weighed by how far its yaw is from the heading.
#pragma once

#include <algorithm>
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
  /// Within this many sigma of the heading every yaw is as likely; beyond, the Gaussian's tail.
  /// A compass's error is mostly a slowly varying bias (calibration, the airframe's fields,
  /// declination), not independent noise: a likelihood peaked at its reading would, frame after
  /// frame, pull the cloud's yaw onto the bias, and every odometry step would then be turned by
  /// it (measured: docs/heading.md). Flat over the compass's own uncertainty, it only rules out
  /// what the compass rules out: the half-turned and the far-turned hypotheses.
  double flat_sigmas = 3.0;
};

/// log p(heading | particle yaw ψ) = −½ (max(0, |wrap(ψ − yaw)| − flat_sigmas·σ) / σ)², up to a
/// constant (which drops out when the weights are normalised).
inline double heading_log_likelihood(double particle_yaw, const Heading& heading, const HeadingModelParams& params) {
  const double beyond = std::max(0.0, std::abs(wrap_angle(particle_yaw - heading.yaw)) - params.flat_sigmas * heading.sigma);
  const double d = beyond / heading.sigma;
  return -0.5 * d * d;
}

}  // namespace aerloc
