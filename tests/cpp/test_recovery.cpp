// Copyright aerloc authors.
#include <gtest/gtest.h>

#include <cmath>

#include "aerloc/particle_filter.hpp"
#include "aerloc/recovery.hpp"
#include "constant_likelihood.hpp"

TEST(LikelihoodMonitor, StartsAtTheFirstLevelAndNeverInjectsWhileSteady) {
  aerloc::LikelihoodMonitor m;
  for (int t = 0; t < 200; ++t) m.observe(0.7);
  EXPECT_DOUBLE_EQ(m.w_slow(), 0.7);
  EXPECT_DOUBLE_EQ(m.w_fast(), 0.7);
  EXPECT_EQ(m.injection_probability(), 0.0);
  EXPECT_EQ(m.lost_probability(), 0.0);
}

TEST(LikelihoodMonitor, RisingLikelihoodNeverInjects) {
  // Convergence from a global start: the average likelihood grows, w_fast leads w_slow.
  aerloc::LikelihoodMonitor m;
  for (int t = 0; t < 200; ++t) m.observe(0.4 + 0.002 * t);
  EXPECT_GT(m.w_fast(), m.w_slow());
  EXPECT_EQ(m.injection_probability(), 0.0);
}

TEST(LikelihoodMonitor, CollapseInjectsThenSettles) {
  aerloc::RecoveryParams p;
  p.max_injection_fraction = 1.0;
  aerloc::LikelihoodMonitor m(p);
  for (int t = 0; t < 100; ++t) m.observe(0.8);
  for (int t = 0; t < 10; ++t) m.observe(0.4);  // kidnapped: observations stop matching
  const double expected = 1.0 - m.w_fast() / (p.tolerance * m.w_slow());
  EXPECT_GT(expected, 0.2);
  EXPECT_DOUBLE_EQ(m.injection_probability(), expected);
  for (int t = 0; t < 2000; ++t) m.observe(0.4);  // the new level becomes the usual one:
  // w_fast approaches w_slow from below, so Thrun's rule (tolerance 1) fades without reaching 0,
  // while the monitor's doubt, with its slack, is over.
  EXPECT_LT(m.injection_probability(), 1e-6);
  EXPECT_EQ(m.lost_probability(), 0.0);
}

TEST(LikelihoodMonitor, CapWarmupDisableAndBadInput) {
  aerloc::RecoveryParams p;
  p.max_injection_fraction = 0.1;
  p.warmup_updates = 5;
  aerloc::LikelihoodMonitor m(p);
  m.observe(0.9);
  m.observe(0.01);
  EXPECT_EQ(m.injection_probability(), 0.0);  // still warming up
  for (int t = 0; t < 5; ++t) m.observe(0.01);
  EXPECT_DOUBLE_EQ(m.injection_probability(), 0.1);  // capped
  const int64_t n = m.updates();
  m.observe(std::nan(""));
  m.observe(-1.0);
  m.observe(0.0);
  m.observe(HUGE_VAL);
  EXPECT_EQ(m.updates(), n);  // ignored
  m.reset();
  EXPECT_EQ(m.updates(), 0);
  EXPECT_EQ(m.injection_probability(), 0.0);

  p.enabled = false;
  aerloc::LikelihoodMonitor off(p);
  for (int t = 0; t < 10; ++t) off.observe(0.9);
  for (int t = 0; t < 10; ++t) off.observe(0.1);
  EXPECT_EQ(off.injection_probability(), 0.0);
  EXPECT_GT(off.lost_probability(), 0.0);  // still reported
}

TEST(LikelihoodMonitor, InjectionAndDoubtHaveTheirOwnTolerances) {
  aerloc::RecoveryParams p;
  p.tolerance = 1.0;  // inject below 1.0 · w_slow (Thrun's rule), doubt only below 0.9 · w_slow
  p.doubt_tolerance = 0.9;
  aerloc::LikelihoodMonitor m(p);
  for (int t = 0; t < 100; ++t) m.observe(0.8);
  m.observe(0.6);  // a small dip: w_fast falls 5% below w_slow
  ASSERT_LT(m.w_fast(), m.w_slow());
  ASSERT_GT(m.w_fast(), 0.9 * m.w_slow());
  EXPECT_DOUBLE_EQ(m.injection_probability(), 1.0 - m.w_fast() / m.w_slow());  // Thrun's rule injects
  EXPECT_EQ(m.lost_probability(), 0.0);  // the flag's slack is not used up
  for (int t = 0; t < 5; ++t) m.observe(0.3);
  EXPECT_DOUBLE_EQ(m.lost_probability(), 1.0 - m.w_fast() / (0.9 * m.w_slow()));
}

TEST(LikelihoodMonitor, RejectsBadParameters) {
  aerloc::RecoveryParams p;
  p.alpha_slow = 0.5;
  p.alpha_fast = 0.1;
  EXPECT_THROW(aerloc::LikelihoodMonitor{p}, std::invalid_argument);
  p = {};
  p.tolerance = 0.0;
  EXPECT_THROW(aerloc::LikelihoodMonitor{p}, std::invalid_argument);
  p = {};
  p.doubt_tolerance = 1.5;
  EXPECT_THROW(aerloc::LikelihoodMonitor{p}, std::invalid_argument);
  p = {};
  p.max_injection_fraction = 1.5;
  EXPECT_THROW(aerloc::LikelihoodMonitor{p}, std::invalid_argument);
}

TEST(LikelihoodMonitor, ConvergedFlagFollowsTheMonitorWithRecoveryOnOrOff) {
  for (const bool enabled : {false, true}) {
    aerloc::ParticleFilterParams params;
    params.initial_particles = params.min_particles = 500;
    params.recovery.enabled = enabled;
    aerloc::ParticleFilter f(params);
    f.set_injection_bounds({0.0, 0.0, 1000.0, 1000.0});
    f.init_gaussian(500.0, 500.0, 0.0, 5.0, 0.05);  // spread ≈ 5 m, well below the threshold
    const aerloc_test::ConstantLikelihood model;
    auto step = [&](double likelihood) {
      f.update(model, likelihood);
      f.normalise();
      return f.estimate();
    };
    aerloc::Estimate e;
    for (int t = 0; t < 100; ++t) e = step(0.8);
    EXPECT_LT(e.spread_m, params.convergence_threshold_m);
    EXPECT_TRUE(e.converged) << "steady likelihood, tight cloud, recovery " << enabled;
    for (int t = 0; t < 5; ++t) e = step(0.4);  // the observations stop matching (a kidnap)
    EXPECT_GT(e.lost_probability, 0.0);
    EXPECT_LT(e.spread_m, params.convergence_threshold_m);  // still tight: the spread alone would say converged
    EXPECT_FALSE(e.converged) << "recovery " << enabled;
    EXPECT_EQ(e.recovering, enabled);
  }
}

TEST(LikelihoodMonitor, AnInjectionRestartsTheShortAverageAndTheFlagWaits) {
  aerloc::RecoveryParams p;
  aerloc::LikelihoodMonitor m(p);
  for (int t = 0; t < 50; ++t) m.observe(0.8);
  EXPECT_TRUE(m.settled());
  for (int t = 0; t < 3; ++t) m.observe(0.2);
  ASSERT_GT(m.lost_probability(), 0.0);
  const double slow = m.w_slow();
  m.injected();
  EXPECT_DOUBLE_EQ(m.w_fast(), slow);  // w_fast restarts at the level the filter is used to
  EXPECT_DOUBLE_EQ(m.w_slow(), slow);  // which is kept: the lost level is not taken as normal
  EXPECT_EQ(m.lost_probability(), 0.0);
  EXPECT_FALSE(m.settled());
  for (int t = 0; t < p.warmup_updates - 1; ++t) m.observe(0.8);
  EXPECT_FALSE(m.settled());
  m.observe(0.8);
  EXPECT_TRUE(m.settled());
  // Still lost after the injection: the monitor fires again a few updates later.
  for (int t = 0; t < 3; ++t) m.observe(0.2);
  EXPECT_GT(m.lost_probability(), 0.0);
  // Without the restart, w_fast keeps its low value.
  p.reset_after_injection = false;
  aerloc::LikelihoodMonitor keep(p);
  for (int t = 0; t < 50; ++t) keep.observe(0.8);
  for (int t = 0; t < 3; ++t) keep.observe(0.2);
  const double fast = keep.w_fast();
  keep.injected();
  EXPECT_DOUBLE_EQ(keep.w_fast(), fast);
}

TEST(LikelihoodMonitor, ResamplingIsReportedWhenTheMonitorFiresButNothingIsInjected) {
  // Two particles and an injection probability of ~3 %: the filter resamples (augmented MCL
  // resamples whenever p > 0) but, with this seed, draws no uniform particle.
  aerloc::ParticleFilterParams params;
  params.initial_particles = 2;
  params.schedule = aerloc::ParticleSchedule::kPaperDecay;
  params.min_particles = 1;
  params.recovery.tolerance = 0.9;  // a slack, so that the dip below makes p small
  aerloc::ParticleFilter f(params);
  f.set_injection_bounds({0.0, 0.0, 1000.0, 1000.0});
  f.init_gaussian(500.0, 500.0, 0.0, 5.0, 0.05);
  const aerloc_test::ConstantLikelihood model;
  for (int t = 0; t < 20; ++t) {
    f.update(model, 0.8);
    f.normalise();
    EXPECT_FALSE(f.resample_or_inject().resampled);  // uniform weights: Neff = N
  }
  f.update(model, 0.3);
  f.normalise();
  ASSERT_GT(f.monitor().injection_probability(), 0.0);
  ASSERT_LT(f.monitor().injection_probability(), 0.05);
  const aerloc::ResampleResult r = f.resample_or_inject();
  EXPECT_TRUE(r.resampled);
  EXPECT_EQ(r.injected, 0);
  EXPECT_FALSE(f.estimate().converged);  // an injection step: the monitor has not settled
}
