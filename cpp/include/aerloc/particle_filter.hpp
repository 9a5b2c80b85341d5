// Copyright aerloc authors.
//
// Monte Carlo localisation over (x, y, yaw), paper 1 §V: predict with the odometry motion
// model, weight with the descriptor measurement model, normalise, estimate, and resample
// with the low-variance method when the effective sample size falls below 2N/3.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <random>

#include "aerloc/grid.hpp"
#include "aerloc/motion_model.hpp"
#include "aerloc/particles.hpp"
#include "aerloc/recovery.hpp"

namespace aerloc {

/// Parameters of ParticleFilter (defaults: paper 1 §V).
struct ParticleFilterParams {
  int initial_particles = 20000;     ///< N at initialisation.
  int min_particles = 5000;          ///< N never drops below this by reduction.
  double reduction = 0.9;            ///< N ← max(min, reduction·N) at each resampling.
  double resample_threshold = 2.0 / 3.0;  ///< resample when Neff < threshold·N.
  uint64_t seed = 1;                 ///< std::mt19937_64 seed: same seed, same run.
  /// converged when sqrt(largest eigenvalue of the 2×2 position covariance) is below this
  /// (and the likelihood monitor does not say lost). 60 m, from the evaluation harness's
  /// flights (docs/reliability.md §1): the flat likelihood and 10 m / 5° of motion noise keep the
  /// cloud wide, its spread while within 95 m of the truth has a median of ~75 m, so at 30 m the
  /// flag was never set. At 60 m about a third of the steps within 95 m are flagged and under 2 %
  /// of the flagged steps are more than 95 m off; at 80 m, half to two thirds and 6–7 %.
  double convergence_threshold_m = 60.0;
  /// Lost-aircraft recovery (augmented MCL, recovery.hpp): uniform particles are injected over
  /// the bounds of init_uniform() / set_injection_bounds() when the likelihood collapses.
  RecoveryParams recovery;
};

/// The filter's summary of the particle set.
struct Estimate {
  double x = 0, y = 0, yaw = 0;     ///< weighted mean; yaw: circular mean in (−π, π]
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Zero();  ///< of (x, y, yaw), yaw residuals wrapped
  double effective_particles = 0;   ///< Neff = 1/Σw² of the normalised weights
  int particles = 0;                ///< N
  double spread_m = 0;              ///< sqrt(largest eigenvalue of the position covariance)
  /// spread_m < convergence_threshold_m and lost_probability == 0: a filter whose observations
  /// stopped matching (the monitor of recovery.hpp, which runs whether or not recovery injects)
  /// does not claim to know where it is, so the flag means the same with recovery on or off.
  bool converged = false;
  /// The likelihood monitor says the filter is lost and injection is enabled (recovery.hpp).
  bool recovering = false;
  double lost_probability = 0;      ///< max(0, 1 − w_fast/(tolerance·w_slow)), injection or not
};

class ParticleFilter {
 public:
  explicit ParticleFilter(const ParticleFilterParams& params = {});

  /// Uniform over a rectangle and over yaw ∈ (−π, π] (global localisation, paper 1 §VI).
  void init_uniform(const Bounds& bounds);
  /// Gaussian around a known pose (tracking, tests).
  void init_gaussian(double x, double y, double yaw, double sigma_xy, double sigma_yaw);

  /// Step 1 — predict: sample from the motion model (eq. 3).
  void predict(OdometryMotionModel& motion, const OdometryResult& odometry);
  /// Step 2 — update: log ω ← log ω + log P(z|x) (§V.A). Returns particles off the map.
  /// A measurement model is any type with `int update(Particles&, const Observation&)` that
  /// adds log P(z|x) to every particle's log-weight and returns how many were off its map
  /// (the descriptor model of paper 1, the terrain models of paper 2).
  template <class MeasurementModel, class Observation>
  int update(MeasurementModel& measurement, const Observation& observation) {
    const int off_map = measurement.update(particles_, observation);
    updated_ = true;
    return off_map;
  }
  /// Step 3 — normalise: ω ← η ω (log-sum-exp). Returns Neff = 1/Σω².
  double normalise();
  /// Step 4 — estimate from the weighted set.
  Estimate estimate() const;
  /// Step 5 — resample if Neff < threshold·N; returns true when it did.
  bool resample_if_needed();
  /// Low-variance (systematic) resampling to `count` particles; weights become uniform.
  void resample(int count);
  /// Step 5, recovery variant (augmented MCL): when the likelihood monitor gives an injection
  /// probability p > 0, resample (with the usual size reduction if Neff is low) and replace
  /// each particle with probability p by one drawn uniformly over the injection bounds and
  /// yaw. Returns the number injected (0: nothing happened, call resample_if_needed()).
  int inject_if_lost();
  /// Where inject_if_lost() draws from (init_uniform() sets it too).
  void set_injection_bounds(const Bounds& bounds);

  /// Average measurement likelihood of the last update, Σ ω_{t−1} P(z|x) (0 before any).
  double average_likelihood() const { return average_likelihood_; }
  const LikelihoodMonitor& monitor() const { return monitor_; }

  /// Normalised weights (exp of the log-weights), assuming normalise() ran.
  Eigen::ArrayXd weights() const { return particles_.log_weight.exp(); }
  double effective_particles() const;

  Particles& particles() { return particles_; }
  const Particles& particles() const { return particles_; }
  std::mt19937_64& rng() { return rng_; }
  const ParticleFilterParams& params() const { return params_; }

 private:
  ParticleFilterParams params_;
  std::mt19937_64 rng_;
  Particles particles_;
  Particles scratch_;  // resampling target, swapped in
  LikelihoodMonitor monitor_;
  Bounds injection_bounds_;
  bool has_injection_bounds_ = false;
  bool updated_ = false;  // update() ran since the last normalise()
  double average_likelihood_ = 0.0;
};

}  // namespace aerloc
