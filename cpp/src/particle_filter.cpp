// Copyright aerloc authors.
#include "aerloc/particle_filter.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <vector>

namespace aerloc {
namespace {
constexpr double kPi = 3.141592653589793238462643383279502884;
}

ParticleFilter::ParticleFilter(const ParticleFilterParams& params)
    : params_(params), rng_(params.seed), monitor_(params.recovery) {
  if (params_.initial_particles <= 0 || params_.min_particles <= 0)
    throw std::invalid_argument("ParticleFilter: particle counts must be > 0");
  if (!(params_.reduction > 0.0 && params_.reduction <= 1.0))
    throw std::invalid_argument("ParticleFilter: reduction must be in (0, 1]");
  const KldParams& k = params_.kld;
  if (k.min_particles <= 0 || k.max_particles <= 0 || !(k.epsilon > 0.0) || !std::isfinite(k.z) ||
      !(k.bins.xy_m > 0.0) || !(k.bins.yaw_rad > 0.0))
    throw std::invalid_argument("ParticleFilter: KLD needs particle bounds > 0, epsilon > 0, a finite z, bins > 0");
  const ClusterEstimationParams& c = params_.clusters;
  if (!(c.cells.xy_m > 0.0) || !(c.cells.yaw_rad > 0.0) ||
      !(c.cell_weight_quantile >= 0.0 && c.cell_weight_quantile <= 1.0))
    throw std::invalid_argument("ParticleFilter: cluster cells must be > 0 and the quantile in [0, 1]");
}

void ParticleFilter::set_injection_bounds(const Bounds& b) {
  injection_bounds_ = b;
  has_injection_bounds_ = true;
}

void ParticleFilter::init_uniform(const Bounds& b) {
  set_injection_bounds(b);
  monitor_.reset();
  const int n = params_.initial_particles;
  particles_.resize(n);
  std::uniform_real_distribution<double> ux(b.min_x, b.max_x), uy(b.min_y, b.max_y),
      uyaw(-kPi, kPi);
  for (int i = 0; i < n; ++i) {
    particles_.x[i] = ux(rng_);
    particles_.y[i] = uy(rng_);
    particles_.yaw[i] = wrap_angle(uyaw(rng_));
  }
  particles_.log_weight.setConstant(-std::log(static_cast<double>(n)));
}

void ParticleFilter::init_gaussian(double x, double y, double yaw, double sigma_xy,
                                   double sigma_yaw) {
  monitor_.reset();
  const int n = params_.initial_particles;
  particles_.resize(n);
  std::normal_distribution<double> normal(0.0, 1.0);
  for (int i = 0; i < n; ++i) {
    particles_.x[i] = x + sigma_xy * normal(rng_);
    particles_.y[i] = y + sigma_xy * normal(rng_);
    particles_.yaw[i] = wrap_angle(yaw + sigma_yaw * normal(rng_));
  }
  particles_.log_weight.setConstant(-std::log(static_cast<double>(n)));
}

void ParticleFilter::predict(OdometryMotionModel& motion, const OdometryResult& odometry) {
  motion.apply(particles_, odometry, rng_);
}

double ParticleFilter::weigh_heading(const Heading& heading, const HeadingModelParams& params) {
  for (int i = 0; i < particles_.size(); ++i)
    particles_.log_weight[i] += heading_log_likelihood(particles_.yaw[i], heading, params);
  update_frames_ = 0.0;  // not an update of the camera's
  return normalise();
}

double ParticleFilter::normalise() {
  // log-sum-exp: subtract the maximum before exponentiating so nothing underflows to 0/0.
  const double max = particles_.log_weight.maxCoeff();
  double neff = 0.0;
  if (!std::isfinite(max)) {  // all −∞ or NaN: restart from uniform weights
    particles_.log_weight.setConstant(-std::log(static_cast<double>(particles_.size())));
    neff = effective_particles();
  } else {
    const Eigen::ArrayXd scaled = (particles_.log_weight - max).exp();  // w_i · Σ/e^max
    const double sum = scaled.sum();
    const double log_total = max + std::log(sum);
    // The weights were normalised before the update, so their new total is the weighted
    // average likelihood of the observation: what the lost-aircraft monitor follows.
    // An update standing for F frames is F frames' likelihoods multiplied: its F-th root keeps
    // the monitor's averages on one frame's scale whether or not frames were left unmeasured.
    if (update_frames_ > 0.0) {
      average_likelihood_ = std::exp(log_total / update_frames_);
      monitor_.observe(average_likelihood_);
    }
    particles_.log_weight -= log_total;
    neff = sum * sum / scaled.square().sum();  // 1/Σw² from the same exponentials
  }
  update_frames_ = 0.0;
  return neff;
}

double ParticleFilter::effective_particles() const {
  return 1.0 / (2.0 * particles_.log_weight).exp().sum();  // 1/Σw²
}

Estimate ParticleFilter::estimate(const std::optional<Eigen::Vector2d>& follow) const {
  Estimate e;
  e.particles = particles_.size();
  e.lost_probability = monitor_.lost_probability();
  e.recovering = monitor_.injection_probability() > 0.0;
  e.spread_m = std::numeric_limits<double>::quiet_NaN();
  if (e.particles == 0) return e;
  const Eigen::ArrayXd w = weights();
  e.effective_particles = 1.0 / (w * w).sum();
  const std::vector<Cluster> clusters = cluster_particles(particles_, w, params_.clusters);
  e.clusters = static_cast<int>(clusters.size());
  if (clusters.empty()) {
    e.x = e.y = e.yaw = std::numeric_limits<double>::quiet_NaN();
    return e;
  }
  const Cluster* chosen = &clusters.front();  // the heaviest
  if (follow && params_.follow_switch_ratio > 1.0) {
    const Cluster* kept = nullptr;
    double nearest = params_.follow_radius_m;
    for (const Cluster& c : clusters)
      if (const double d = std::hypot(c.x - follow->x(), c.y - follow->y()); d < nearest) nearest = d, kept = &c;
    if (kept && kept->weight * params_.follow_switch_ratio >= chosen->weight) chosen = kept;
  }
  const Cluster& best = *chosen;
  e.x = best.x;
  e.y = best.y;
  e.yaw = best.yaw;
  e.covariance = best.covariance;
  e.cluster_weight = best.weight;
  if (e.covariance.allFinite()) {
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig(e.covariance.topLeftCorner<2, 2>(),
                                                             Eigen::EigenvaluesOnly);
    const double largest = eig.eigenvalues().maxCoeff();
    e.spread_m = largest > 0.0 ? std::sqrt(largest) : (largest >= 0.0 ? 0.0 : e.spread_m);
  }
  const bool finite = std::isfinite(e.x) && std::isfinite(e.y) && std::isfinite(e.yaw) &&
                      std::isfinite(e.spread_m) && std::isfinite(e.cluster_weight);
  const bool monitor_ready = monitor_.settled();
  e.converged = finite && e.spread_m < params_.convergence_threshold_m &&
                e.cluster_weight >= params_.convergence_min_weight && monitor_ready &&
                !(e.lost_probability > 0.0);
  return e;
}

int ParticleFilter::resample_count(bool reduce) const {
  const int n = particles_.size();
  if (params_.schedule == ParticleSchedule::kKld) return kld_particle_count(particles_, weights(), params_.kld);
  // Paper 1 §V: drop 10 % at every resampling until only the minimum remains. Never grow:
  // a filter started below the minimum keeps its size.
  if (!reduce) return n;
  return std::min(n, std::max(params_.min_particles, static_cast<int>(std::lround(params_.reduction * n))));
}

bool ParticleFilter::resample_if_needed() {
  const int n = particles_.size();
  if (n == 0 || effective_particles() >= params_.resample_threshold * n) return false;
  resample(resample_count(true));
  return true;
}

ResampleResult ParticleFilter::resample_or_inject(const InjectionSampler& sampler, bool allow_injection) {
  ResampleResult result;
  const double p = allow_injection ? monitor_.injection_probability() : 0.0;
  const int n = particles_.size();
  if (!(p > 0.0) || n == 0 || !has_injection_bounds_) {
    result.resampled = resample_if_needed();
    return result;
  }
  // Thrun's augmented MCL resamples every step and draws each new particle at random with
  // probability p; the count follows the schedule (the paper's decay only when Neff is low).
  const int count = resample_count(effective_particles() < params_.resample_threshold * n);
  resample(count);
  result.resampled = true;
  result.injected = redraw(p, sampler);
  // The averages described the cloud before the injection (RecoveryParams::reset_after_injection).
  monitor_.injected();
  return result;
}

int ParticleFilter::inject(double share, const InjectionSampler& sampler) {
  if (!(share > 0.0) || particles_.size() == 0 || !sampler) return 0;
  const int injected = redraw(std::min(share, 1.0), sampler);
  if (injected > 0) normalise();  // no update since the last normalise(): the monitor is not fed
  return injected;
}

int ParticleFilter::redraw(double probability, const InjectionSampler& sampler) {
  const int n = particles_.size();
  const double mean_log_weight = -std::log(static_cast<double>(n));
  const Bounds& b = injection_bounds_;
  std::bernoulli_distribution replace(probability);
  std::uniform_real_distribution<double> ux(b.min_x, b.max_x), uy(b.min_y, b.max_y), uyaw(-kPi, kPi);
  int redrawn = 0;
  for (int i = 0; i < n; ++i) {
    if (!replace(rng_)) continue;
    if (sampler) {
      sampler(rng_, particles_.x[i], particles_.y[i], particles_.yaw[i]);
      particles_.yaw[i] = wrap_angle(particles_.yaw[i]);
    } else {
      particles_.x[i] = ux(rng_);
      particles_.y[i] = uy(rng_);
      particles_.yaw[i] = wrap_angle(uyaw(rng_));
    }
    particles_.log_weight[i] = mean_log_weight;
    ++redrawn;
  }
  return redrawn;
}

void ParticleFilter::resample(int count) {
  // Low-variance (systematic) resampling (Thrun et al., Probabilistic Robotics, Table 4.4):
  // one random offset r ∈ [0, 1/M) and M evenly spaced pointers r + m/M walk the cumulative
  // weights once — O(N + M), and the copy counts deviate from M·w by less than one.
  const int n = particles_.size();
  if (count <= 0 || n == 0) return;
  const Eigen::ArrayXd w = weights();
  scratch_.resize(count);
  const double step = 1.0 / count;
  std::uniform_real_distribution<double> u(0.0, step);
  const double r = u(rng_);
  double cumulative = w[0];
  int i = 0;
  for (int m = 0; m < count; ++m) {
    const double pointer = r + m * step;
    while (pointer > cumulative && i < n - 1) cumulative += w[++i];
    scratch_.x[m] = particles_.x[i];
    scratch_.y[m] = particles_.y[i];
    scratch_.yaw[m] = particles_.yaw[i];
  }
  scratch_.log_weight.setConstant(-std::log(static_cast<double>(count)));
  std::swap(particles_, scratch_);
}

}  // namespace aerloc
