// Copyright aerloc authors.
#include "aerloc/particle_filter.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <stdexcept>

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

double ParticleFilter::normalise() {
  // log-sum-exp: subtract the maximum before exponentiating so nothing underflows to 0/0.
  const double max = particles_.log_weight.maxCoeff();
  if (!std::isfinite(max)) {  // all −∞ or NaN: restart from uniform weights
    particles_.log_weight.setConstant(-std::log(static_cast<double>(particles_.size())));
  } else {
    const double sum = (particles_.log_weight - max).exp().sum();
    const double log_total = max + std::log(sum);
    // The weights were normalised before the update, so their new total is the weighted
    // average likelihood of the observation: what the lost-aircraft monitor follows.
    if (updated_) {
      average_likelihood_ = std::exp(log_total);
      monitor_.observe(average_likelihood_);
    }
    particles_.log_weight -= log_total;
  }
  updated_ = false;
  return effective_particles();
}

double ParticleFilter::effective_particles() const {
  return 1.0 / (2.0 * particles_.log_weight).exp().sum();  // 1/Σw²
}

Estimate ParticleFilter::estimate() const {
  Estimate e;
  const Eigen::ArrayXd w = weights();
  const double sw = w.sum();
  e.particles = particles_.size();
  if (e.particles == 0 || !(sw > 0.0)) return e;
  e.x = (w * particles_.x).sum() / sw;
  e.y = (w * particles_.y).sum() / sw;
  // Circular mean: average the unit vectors, so that yaws either side of ±π average to ±π
  // rather than to 0.
  e.yaw = wrap_angle(std::atan2((w * particles_.yaw.sin()).sum(), (w * particles_.yaw.cos()).sum()));
  const Eigen::ArrayXd dx = particles_.x - e.x;
  const Eigen::ArrayXd dy = particles_.y - e.y;
  const Eigen::ArrayXd dyaw = (particles_.yaw - e.yaw).unaryExpr([](double a) { return wrap_angle(a); });
  auto cov = [&](const Eigen::ArrayXd& a, const Eigen::ArrayXd& b) { return (w * a * b).sum() / sw; };
  e.covariance << cov(dx, dx), cov(dx, dy), cov(dx, dyaw),  //
      cov(dy, dx), cov(dy, dy), cov(dy, dyaw),               //
      cov(dyaw, dx), cov(dyaw, dy), cov(dyaw, dyaw);
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig(e.covariance.topLeftCorner<2, 2>(),
                                                           Eigen::EigenvaluesOnly);
  e.spread_m = std::sqrt(std::max(0.0, eig.eigenvalues().maxCoeff()));
  e.lost_probability = monitor_.lost_probability();
  e.recovering = monitor_.injection_probability() > 0.0;
  e.converged = e.spread_m < params_.convergence_threshold_m && !(e.lost_probability > 0.0);
  e.effective_particles = 1.0 / (w * w).sum() * sw * sw;
  return e;
}

bool ParticleFilter::resample_if_needed() {
  const int n = particles_.size();
  if (n == 0 || effective_particles() >= params_.resample_threshold * n) return false;
  // Paper 1 §V: drop 10 % at every resampling until only the minimum remains. Never grow:
  // a filter started below the minimum keeps its size.
  const int reduced = static_cast<int>(std::lround(params_.reduction * n));
  resample(std::min(n, std::max(params_.min_particles, reduced)));
  return true;
}

int ParticleFilter::inject_if_lost() {
  const double p = monitor_.injection_probability();
  const int n = particles_.size();
  if (!(p > 0.0) || n == 0 || !has_injection_bounds_) return 0;
  // Thrun's augmented MCL resamples every step and draws each new particle at random with
  // probability p; the size reduction of paper 1 still applies when Neff is low.
  int count = n;
  if (effective_particles() < params_.resample_threshold * n)
    count = std::min(n, std::max(params_.min_particles,
                                 static_cast<int>(std::lround(params_.reduction * n))));
  resample(count);
  const Bounds& b = injection_bounds_;
  std::bernoulli_distribution inject(p);
  std::uniform_real_distribution<double> ux(b.min_x, b.max_x), uy(b.min_y, b.max_y), uyaw(-kPi, kPi);
  int injected = 0;
  for (int i = 0; i < count; ++i) {
    if (!inject(rng_)) continue;
    particles_.x[i] = ux(rng_);
    particles_.y[i] = uy(rng_);
    particles_.yaw[i] = wrap_angle(uyaw(rng_));
    ++injected;
  }
  return injected;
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
