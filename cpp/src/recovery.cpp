// Copyright aerloc authors.
#include "aerloc/recovery.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace aerloc {

LikelihoodMonitor::LikelihoodMonitor(const RecoveryParams& params) : params_(params) {
  if (!(params_.alpha_slow > 0.0 && params_.alpha_slow <= 1.0) ||
      !(params_.alpha_fast > 0.0 && params_.alpha_fast <= 1.0))
    throw std::invalid_argument("RecoveryParams: alpha_slow and alpha_fast must be in (0, 1]");
  if (!(params_.alpha_slow < params_.alpha_fast))
    throw std::invalid_argument("RecoveryParams: need alpha_slow < alpha_fast");
  if (!(params_.tolerance > 0.0 && params_.tolerance <= 1.0) ||
      !(params_.doubt_tolerance > 0.0 && params_.doubt_tolerance <= 1.0))
    throw std::invalid_argument("RecoveryParams: tolerance and doubt_tolerance must be in (0, 1]");
  if (!(params_.max_injection_fraction >= 0.0 && params_.max_injection_fraction <= 1.0))
    throw std::invalid_argument("RecoveryParams: max_injection_fraction must be in [0, 1]");
  if (params_.warmup_updates < 0)
    throw std::invalid_argument("RecoveryParams: warmup_updates must be >= 0");
}

void LikelihoodMonitor::observe(double w) {
  if (!(w > 0.0) || !std::isfinite(w)) return;
  if (updates_ == 0) {
    w_slow_ = w_fast_ = w;  // start at the first level instead of at 0 (no false alarm)
  } else {
    w_slow_ += params_.alpha_slow * (w - w_slow_);
    w_fast_ += params_.alpha_fast * (w - w_fast_);
  }
  ++updates_;
}

void LikelihoodMonitor::reset() {
  w_slow_ = w_fast_ = 0.0;
  updates_ = updates_at_injection_ = 0;
}

void LikelihoodMonitor::injected() {
  if (params_.reset_after_injection) w_fast_ = w_slow_;
  updates_at_injection_ = updates_;
}

double LikelihoodMonitor::shortfall(double tolerance) const {
  if (updates_ < std::max(1, params_.warmup_updates) || !(w_slow_ > 0.0)) return 0.0;
  return std::max(0.0, 1.0 - w_fast_ / (tolerance * w_slow_));
}

double LikelihoodMonitor::lost_probability() const { return shortfall(params_.doubt_tolerance); }

double LikelihoodMonitor::injection_probability() const {
  if (!params_.enabled) return 0.0;
  return std::min(params_.max_injection_fraction, shortfall(params_.tolerance));
}

}  // namespace aerloc
