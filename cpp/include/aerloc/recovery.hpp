// Copyright aerloc authors.
//
// Lost / kidnapped-aircraft detection for Monte Carlo localisation: the augmented-MCL rule of
// Thrun, Burgard & Fox, Probabilistic Robotics §8.3.5 (Table 8.3). Two exponential averages
// of the measurement likelihood, a slow one (w_slow, the level the filter is used to) and a
// fast one (w_fast, the level now), tell when the observations stopped agreeing with the
// particles: while w_fast < w_slow, particles drawn uniformly over the map are injected with
// probability max(0, 1 − w_fast / (tolerance · w_slow)).
#pragma once

#include <cstdint>

namespace aerloc {

/// Parameters of LikelihoodMonitor (and of the injection the particle filter does with it).
struct RecoveryParams {
  /// Master switch. Off: the monitor still tracks w_slow / w_fast (reported), nothing is
  /// injected and the filter behaves exactly as without recovery.
  bool enabled = true;
  /// Smoothing of the long-term average, w_slow += α_slow (w_avg − w_slow). Thrun: α_slow ≪
  /// α_fast. 0.01 ≈ the last 100 frames.
  double alpha_slow = 0.01;
  /// Smoothing of the short-term average. 0.2 ≈ the last 5 frames.
  double alpha_fast = 0.2;
  /// Injection starts when w_fast < tolerance · w_slow: Thrun's rule, tolerance = 1. With the
  /// calibrated likelihood the recovery gate (localiser.hpp) decides whether the estimate still
  /// matches; a slack below 1 here only cut short the few steps of doubt after a kidnap, so that
  /// fewer kidnapped flights recovered (chosen on train tiles: docs/reliability.md §1.9).
  double tolerance = 1.0;
  /// The monitor doubts (lost_probability() > 0, which withholds the converged flag and is
  /// reported in status_t) when w_fast < doubt_tolerance · w_slow. The descriptor likelihood of
  /// one frame varies a lot even at the true pose, so the flag keeps a little slack.
  double doubt_tolerance = 0.9;
  /// Cap on the fraction of particles replaced in one step, so a filter that is only unsure
  /// keeps most of its hypotheses.
  double max_injection_fraction = 0.25;
  /// Frames after start-up (or a reset) before injection may happen: w_slow needs a few
  /// likelihoods before it means anything. The converged flag waits for them too.
  int warmup_updates = 10;
  /// After an injection, restart w_fast at w_slow (after Beluga's thrun_recovery_probability_
  /// estimator, which resets both): without it, w_fast stays low while the new particles
  /// settle and the filter injects at every step, up to max_injection_fraction, for as long as
  /// w_fast takes to climb back. w_slow is kept: Beluga's full reset makes the monitor start
  /// from the lost level, which it then takes as normal (docs/reliability.md §1.3).
  bool reset_after_injection = true;
};

/// w_slow / w_fast tracker. Feed it the average measurement likelihood of each update,
/// w_avg = Σ_n ω_{t−1}^n · P(z_t | x_t^n) (the weights normalised before the update, so
/// after resampling this is Thrun's (1/M) Σ w).
class LikelihoodMonitor {
 public:
  explicit LikelihoodMonitor(const RecoveryParams& params = {});

  /// Records one update's average likelihood (ignored unless finite and > 0).
  void observe(double average_likelihood);
  /// Forgets the averages (global re-initialisation).
  void reset();
  /// Records an injection: w_fast restarts at w_slow when reset_after_injection.
  void injected();
  /// Updates since start-up, a reset or the last injection ≥ warmup_updates: the averages
  /// describe the current particles (the converged flag waits for this).
  bool settled() const { return updates_ - updates_at_injection_ >= params_.warmup_updates && updates_ > 0; }

  /// max(0, 1 − w_fast / (tolerance · w_slow)), capped at max_injection_fraction; 0 while
  /// disabled or warming up.
  double injection_probability() const;
  /// max(0, 1 − w_fast / (doubt_tolerance · w_slow)), whether or not injection is enabled (0
  /// while warming up): > 0 means "looks lost".
  double lost_probability() const;

  double w_slow() const { return w_slow_; }
  double w_fast() const { return w_fast_; }
  int64_t updates() const { return updates_; }
  const RecoveryParams& params() const { return params_; }

 private:
  /// max(0, 1 − w_fast / (tolerance · w_slow)); 0 while warming up.
  double shortfall(double tolerance) const;

  RecoveryParams params_;
  double w_slow_ = 0.0, w_fast_ = 0.0;
  int64_t updates_ = 0;
  int64_t updates_at_injection_ = 0;
};

}  // namespace aerloc
