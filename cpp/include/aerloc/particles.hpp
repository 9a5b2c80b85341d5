// Copyright aerloc authors.
//
// The particle set: structure-of-arrays over the state (x, y, yaw) and a log-weight.
#pragma once

#include <Eigen/Core>
#include <cmath>

namespace aerloc {

/// N particles x_t^n = (x, y, yaw) with log-weights (paper 1, §V). Map-frame metres
/// (docs/conventions.md), yaw in radians (kept wrapped to (−π, π]).
struct Particles {
  Eigen::ArrayXd x;
  Eigen::ArrayXd y;
  Eigen::ArrayXd yaw;
  /// log ω^n. Weights live in log space so that products of many likelihoods
  /// (eq. ω_t = ω_{t−1}·P(z|x)) never underflow; normalised means Σ exp(log_weight) = 1.
  Eigen::ArrayXd log_weight;

  int size() const { return static_cast<int>(x.size()); }
  void resize(int n) {
    x.resize(n);
    y.resize(n);
    yaw.resize(n);
    log_weight.resize(n);
  }
};

/// Wraps an angle to (−π, π]. Fast path for the common case (already wrapped, or a few
/// turns away), called for every particle at every step.
inline double wrap_angle(double a) {
  constexpr double kPi = 3.141592653589793238462643383279502884;
  constexpr double kTwoPi = 2.0 * kPi;
  if (a > -kPi && a <= kPi) return a;
  if (a > -8 * kPi && a <= 8 * kPi) {
    while (a > kPi) a -= kTwoPi;
    while (a <= -kPi) a += kTwoPi;
    return a;
  }
  // Same formula as python/train/core/geometry.py: π − ((π − a) mod 2π).
  double m = std::fmod(kPi - a, kTwoPi);
  if (m < 0) m += kTwoPi;
  return kPi - m;
}

}  // namespace aerloc
