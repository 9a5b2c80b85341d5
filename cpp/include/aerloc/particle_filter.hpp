// Copyright aerloc authors.
//
// Monte Carlo localisation over (x, y, yaw), paper 1 §V: predict with the odometry motion
// model, weight with a measurement model, normalise, estimate (the dominant
// cluster, cluster_estimation.hpp), and resample with the low-variance method when the
// effective sample size falls below 2N/3, to a count chosen by KLD sampling (Fox 2003,
// kld_sampling.hpp) or by the paper's 10 % decay.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <functional>
#include <optional>
#include <random>

#include "aerloc/cluster_estimation.hpp"
#include "aerloc/grid.hpp"
#include "aerloc/heading_model.hpp"
#include "aerloc/kld_sampling.hpp"
#include "aerloc/measurement_update.hpp"
#include "aerloc/motion_model.hpp"
#include "aerloc/particles.hpp"
#include "aerloc/recovery.hpp"

namespace aerloc {

/// How many particles each resampling draws.
enum class ParticleSchedule {
  /// KLD sampling (Fox 2003) within [kld.min_particles, kld.max_particles]: many particles
  /// while the cloud covers many places, few once it has found one, more again after an injection.
  kKld,
  /// Paper 1 §V: 10 % fewer at each resampling, down to min_particles; never more.
  kPaperDecay,
};

/// Parameters of ParticleFilter (the particle counts of the paper's schedule: paper 1 §V).
struct ParticleFilterParams {
  int initial_particles = 20000;     ///< N at initialisation.
  ParticleSchedule schedule = ParticleSchedule::kKld;  ///< the count at each resampling
  KldParams kld;                     ///< kKld: bounds, ε, z and bin size
  int min_particles = 5000;          ///< kPaperDecay: N never drops below this by reduction.
  double reduction = 0.9;            ///< kPaperDecay: N ← max(min, reduction·N) at each resampling.
  double resample_threshold = 2.0 / 3.0;  ///< resample when Neff < threshold·N.
  uint64_t seed = 1;                 ///< std::mt19937_64 seed: same seed, same run.
  /// The estimate is a cluster of the particles (cluster_estimation.hpp): the heaviest, or the followed one.
  ClusterEstimationParams clusters;
  /// converged needs the estimate's cluster's spread (sqrt of the largest eigenvalue of its 2×2
  /// position covariance) below this... (choice of both thresholds: docs/reliability.md §1.2)
  double convergence_threshold_m = 30.0;
  /// ...and that cluster to hold at least this share of the weight: one hypothesis, not the
  /// heaviest of several (a tracked cloud's cluster holds nearly all of it).
  double convergence_min_weight = 0.95;
  /// The estimate keeps to the hypothesis it reported (estimate(follow)): the cluster whose mean
  /// lies within follow_radius_m of where the last estimate has moved to stays the estimate
  /// unless the heaviest holds more than follow_switch_ratio times its weight. Two look-alike
  /// places (Manhattan's street grid) can trade the lead for a few frames; the estimate then
  /// jumps kilometres and back. 1 = always the heaviest cluster.
  double follow_radius_m = 50.0;
  double follow_switch_ratio = 2.0;
  /// Lost-aircraft recovery (augmented MCL, recovery.hpp): uniform particles are injected over
  /// the bounds of init_uniform() / set_injection_bounds() when the likelihood collapses.
  RecoveryParams recovery;
};

/// The filter's summary of the particle set: the dominant hypothesis.
struct Estimate {
  double x = 0, y = 0, yaw = 0;     ///< the estimate's cluster's weighted mean; yaw circular, in (−π, π]
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Zero();  ///< of that cluster's (x, y, yaw), yaw residuals wrapped
  double effective_particles = 0;   ///< Neff = 1/Σw² of the normalised weights
  int particles = 0;                ///< N
  /// sqrt(largest eigenvalue of the cluster's position covariance); NaN when that is not finite.
  double spread_m = 0;
  double cluster_weight = 0;        ///< share of the weight in the estimate's cluster
  int clusters = 0;                 ///< clusters found (0: no particle with a finite state)
  /// The pose, its spread and its weight are finite, spread_m < convergence_threshold_m,
  /// cluster_weight ≥ convergence_min_weight, and the likelihood monitor has settled (warm-up
  /// updates since the start and since the last injection) and is quiet (lost_probability == 0, recovery.hpp; it runs whether or not recovery injects,
  /// so the flag means the same with recovery on or off).
  bool converged = false;
  /// The likelihood monitor says the filter is lost and injection is enabled (recovery.hpp).
  bool recovering = false;
  double lost_probability = 0;      ///< max(0, 1 − w_fast/(doubt_tolerance·w_slow)), injection or not
};

/// What the resampling step did (resample_or_inject()).
struct ResampleResult {
  bool resampled = false;  ///< the particles were resampled
  int injected = 0;        ///< uniform particles injected by recovery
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
  /// Step 2 — update: log ω ← log ω + log P(z|x) (§V.A) with any measurement model
  /// (measurement_update.hpp: the descriptor model of paper 1, the terrain models of paper 2).
  /// `frames` > 1: the observation stands for that many frames (reweight()); the likelihood
  /// monitor still sees one frame's average likelihood. Returns the number of particles off the
  /// model's map.
  template <class MeasurementModel>
  int update(MeasurementModel& model, const typename MeasurementModel::Observation& observation,
             double frames = 1.0) {
    const int off_map = reweight(particles_, model, observation, frames);
    update_frames_ = frames;
    return off_map;
  }
  /// Step 3 — normalise: ω ← η ω (log-sum-exp). Returns Neff = 1/Σω².
  double normalise();
  /// After normalise(): log ω ← log ω + log p(heading | ψ) (heading_model.hpp), normalised
  /// again. The likelihood monitor does not see it: it follows how well the camera matches the
  /// map, which the heading says nothing about. Returns Neff.
  double weigh_heading(const Heading& heading, const HeadingModelParams& params);
  /// Step 4 — estimate from the weighted set: the heaviest cluster, or, given `follow` (where
  /// the last estimate has moved to), the cluster there while it holds at least 1 /
  /// follow_switch_ratio of the heaviest's weight.
  Estimate estimate(const std::optional<Eigen::Vector2d>& follow = std::nullopt) const;
  /// Step 5 — resample if Neff < threshold·N, to resample_count(); returns true when it did.
  bool resample_if_needed();
  /// The count the next resampling draws (schedule): KLD sampling, or the paper's decay when
  /// `reduce` (Neff is low; the decay otherwise keeps N).
  int resample_count(bool reduce) const;
  /// Low-variance (systematic) resampling to `count` particles; weights become uniform.
  void resample(int count);
  /// Draws one injected pose (x, y, yaw) with the filter's generator; empty: uniform over the
  /// injection bounds and yaw.
  using InjectionSampler = std::function<void(std::mt19937_64&, double&, double&, double&)>;
  /// Step 5 with recovery (augmented MCL): when the likelihood monitor gives an injection
  /// probability p > 0, resample (to resample_count()) and replace each particle with
  /// probability p by one drawn from `sampler` (by default uniformly over the injection bounds
  /// and yaw), then tell the monitor (RecoveryParams::reset_after_injection). Otherwise, or
  /// when the caller withholds it (`allow_injection` false: Localiser's RecoveryGateParams),
  /// resample_if_needed().
  ResampleResult resample_or_inject(const InjectionSampler& sampler = {}, bool allow_injection = true);
  /// Where resample_or_inject() draws from (init_uniform() sets it too).
  void set_injection_bounds(const Bounds& bounds);
  /// After normalise(): replaces each particle with probability `share` by one drawn from
  /// `sampler`, at the mean weight 1/N, then renormalises (the likelihood monitor sees nothing).
  /// Sensor resetting while the filter searches (Localiser, SearchInjectionParams). Returns how
  /// many particles were replaced.
  int inject(double share, const InjectionSampler& sampler);

  /// Average measurement likelihood of the last update, Σ ω_{t−1} P(z|x) (0 before any); for an
  /// update standing for F frames, (Σ ω_{t−1} P(z|x)^F)^(1/F), one frame's.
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
  /// Replaces each particle with probability `probability` by one drawn from `sampler` (empty:
  /// uniform over the injection bounds and yaw) at the mean weight 1/N; returns how many.
  int redraw(double probability, const InjectionSampler& sampler);

  ParticleFilterParams params_;
  std::mt19937_64 rng_;
  Particles particles_;
  Particles scratch_;  // resampling target, swapped in
  LikelihoodMonitor monitor_;
  Bounds injection_bounds_;
  bool has_injection_bounds_ = false;
  double update_frames_ = 0.0;  // frames the update() since the last normalise() stood for; 0: none
  double average_likelihood_ = 0.0;
};

}  // namespace aerloc
