// Copyright aerloc authors.
#include <gtest/gtest.h>

#include <cmath>
#include <memory>
#include <random>
#include <cstdio>
#include <cstdlib>

#include "aerloc/measurement_model.hpp"
#include "aerloc/particle_filter.hpp"
#include "constant_likelihood.hpp"

namespace {
constexpr double kPi = 3.14159265358979323846;

aerloc::ParticleFilterParams small_params(int n, int min, uint64_t seed = 1) {
  aerloc::ParticleFilterParams p;
  p.initial_particles = n;
  p.min_particles = p.kld.min_particles = min;
  p.kld.max_particles = n;
  p.seed = seed;
  return p;
}

// A smooth synthetic map: each of the 16 components is a sum of a few plane waves in (x, y)
// (wavelengths 100-250 m, like real descriptors whose footprint is much larger than the node
// spacing) with a first-harmonic dependence on yaw, normalised to the sphere of radius 32.
std::shared_ptr<const aerloc::DescriptorGrid> smooth_grid(int w, int h, double spacing, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  struct Wave { double kx, ky, phase, amp; int n; };
  std::vector<Wave> waves(16 * 4);
  for (Wave& wv : waves) {
    const double lambda = 100.0 + 150.0 * u(rng), dir = 2 * kPi * u(rng);
    wv = {2 * kPi / lambda * std::cos(dir), 2 * kPi / lambda * std::sin(dir), 2 * kPi * u(rng),
          0.5 + u(rng), u(rng) < 0.5 ? 1 : 0};
  }
  std::vector<float> data;
  for (int j = 0; j < h; ++j)
    for (int i = 0; i < w; ++i)
      for (int k = 0; k < 8; ++k) {
        const double x = i * spacing, y = (h - 1 - j) * spacing, yaw = k * 2 * kPi / 8;
        double v[16], s = 0;
        for (int d = 0; d < 16; ++d) {
          v[d] = 0;
          for (int m = 0; m < 4; ++m) {
            const Wave& wv = waves[d * 4 + m];
            v[d] += wv.amp * std::cos(wv.kx * x + wv.ky * y + wv.n * yaw + wv.phase);
          }
          s += v[d] * v[d];
        }
        for (int d = 0; d < 16; ++d) data.push_back(static_cast<float>(32.0 * v[d] / std::sqrt(s)));
      }
  return std::make_shared<const aerloc::DescriptorGrid>(
      w, h, 8, 16, std::array<double, 6>{0.0, spacing, 0.0, (h - 1) * spacing, 0.0, -spacing}, data);
}
}  // namespace

TEST(ParticleFilter, DefaultsArePaperValuesWithKldSampling) {
  const aerloc::ParticleFilterParams p;
  EXPECT_EQ(p.initial_particles, 20000);
  EXPECT_EQ(p.schedule, aerloc::ParticleSchedule::kKld);
  EXPECT_EQ(p.kld.max_particles, 20000);
  EXPECT_EQ(p.min_particles, 5000);
  EXPECT_DOUBLE_EQ(p.reduction, 0.9);
  EXPECT_NEAR(p.resample_threshold, 2.0 / 3.0, 1e-15);
}

TEST(ParticleFilter, UniformInitialisationCoversTheBounds) {
  aerloc::ParticleFilter f(small_params(20000, 5000));
  f.init_uniform({100.0, 200.0, 500.0, 400.0});
  const auto& p = f.particles();
  ASSERT_EQ(p.size(), 20000);
  EXPECT_GE(p.x.minCoeff(), 100.0);
  EXPECT_LE(p.x.maxCoeff(), 500.0);
  EXPECT_GE(p.y.minCoeff(), 200.0);
  EXPECT_LE(p.y.maxCoeff(), 400.0);
  EXPECT_NEAR(p.x.mean(), 300.0, 4.0);
  EXPECT_GT(p.yaw.minCoeff(), -kPi);
  EXPECT_LE(p.yaw.maxCoeff(), kPi);
  EXPECT_NEAR(p.yaw.mean(), 0.0, 0.05);
  EXPECT_NEAR(f.weights().sum(), 1.0, 1e-9);
  EXPECT_NEAR(f.effective_particles(), 20000.0, 1e-6);
}

TEST(ParticleFilter, NormaliseIsLogSumExp) {
  aerloc::ParticleFilter f(small_params(4, 1));
  f.init_uniform({0, 0, 1, 1});
  f.particles().log_weight << -1000.0, -1000.0 + std::log(3.0), -2000.0, -1000.0;
  const double neff = f.normalise();
  const Eigen::ArrayXd w = f.weights();
  EXPECT_NEAR(w[0], 0.2, 1e-12);
  EXPECT_NEAR(w[1], 0.6, 1e-12);
  EXPECT_NEAR(w[2], 0.0, 1e-12);
  EXPECT_NEAR(neff, 1.0 / (0.04 + 0.36 + 0.04), 1e-9);
}

TEST(ParticleFilter, LowVarianceResamplingPreservesProportions) {
  const int n = 1000, trials = 400;
  aerloc::ParticleFilter f(small_params(n, 10, 42));
  // Particle i is identified by x = i and has weight ∝ (i mod 4) + 1.
  Eigen::ArrayXd w(n);
  for (int i = 0; i < n; ++i) w[i] = (i % 4) + 1;
  w /= w.sum();
  std::vector<double> mean_copies(n, 0.0);
  for (int t = 0; t < trials; ++t) {
    f.init_uniform({0, 0, 1, 1});
    auto& p = f.particles();
    for (int i = 0; i < n; ++i) p.x[i] = i;
    p.log_weight = w.log();
    f.resample(n);
    ASSERT_EQ(f.particles().size(), n);
    std::vector<int> copies(n, 0);
    for (int m = 0; m < n; ++m) ++copies[static_cast<int>(f.particles().x[m])];
    // Low variance: the cumulative copy count never strays a whole particle from M·Σw.
    double expected = 0.0;
    int cumulative = 0;
    for (int i = 0; i < n; ++i) {
      expected += n * w[i];
      cumulative += copies[i];
      ASSERT_LE(std::abs(cumulative - expected), 1.0 + 1e-6) << "trial " << t << " particle " << i;
      mean_copies[i] += copies[i] / static_cast<double>(trials);
    }
    EXPECT_NEAR(f.weights().sum(), 1.0, 1e-9);
    EXPECT_NEAR(f.effective_particles(), n, 1e-6);
  }
  // Unbiased: on average each particle is copied M·w times (0.4, 0.8, 1.2, 1.6).
  std::vector<double> per_class(4, 0.0);
  for (int i = 0; i < n; ++i) per_class[i % 4] += mean_copies[i] / (n / 4);
  for (int c = 0; c < 4; ++c) EXPECT_NEAR(per_class[c], 0.4 * (c + 1), 0.04) << "class " << c;
}

TEST(ParticleFilter, PaperScheduleShrinksByTenPercentDownToMinimum) {
  aerloc::ParticleFilterParams params = small_params(20000, 5000, 3);
  params.schedule = aerloc::ParticleSchedule::kPaperDecay;
  aerloc::ParticleFilter f(params);
  f.init_uniform({0, 0, 100, 100});
  std::vector<int> sizes;
  for (int step = 0; step < 20; ++step) {
    // Very uneven weights: Neff ≪ 2N/3.
    auto& p = f.particles();
    for (int i = 0; i < p.size(); ++i) p.log_weight[i] = (i % 10 == 0) ? 0.0 : -50.0;
    f.normalise();
    ASSERT_TRUE(f.resample_if_needed());
    sizes.push_back(f.particles().size());
  }
  EXPECT_EQ(sizes[0], 18000);
  EXPECT_EQ(sizes[1], 16200);
  EXPECT_EQ(sizes[2], 14580);
  for (size_t s = 1; s < sizes.size(); ++s) EXPECT_LE(sizes[s], sizes[s - 1]);
  EXPECT_EQ(sizes.back(), 5000);
  // Uniform weights: Neff = N, no resampling.
  EXPECT_FALSE(f.resample_if_needed());
  EXPECT_EQ(f.particles().size(), 5000);
}

TEST(ParticleFilter, CircularMeanAcrossPi) {
  aerloc::ParticleFilter f(small_params(1000, 10));
  f.init_uniform({0, 0, 1, 1});
  auto& p = f.particles();
  for (int i = 0; i < p.size(); ++i) {
    p.yaw[i] = (i % 2 == 0) ? kPi - 0.1 : -kPi + 0.1;
    p.x[i] = 10.0 + (i % 2);
    p.y[i] = 5.0;
  }
  f.normalise();
  const aerloc::Estimate e = f.estimate();
  EXPECT_NEAR(std::abs(e.yaw), kPi, 1e-9);  // not 0
  EXPECT_NEAR(e.covariance(2, 2), 0.01, 1e-9);  // residuals wrapped: ±0.1, not ±(π − 0.1)
  EXPECT_NEAR(e.x, 10.5, 1e-9);
  EXPECT_NEAR(e.covariance(0, 0), 0.25, 1e-9);
  EXPECT_NEAR(e.covariance(1, 1), 0.0, 1e-12);
  EXPECT_NEAR(e.spread_m, 0.5, 1e-9);
  EXPECT_NEAR(e.cluster_weight, 1.0, 1e-9);
  EXPECT_FALSE(e.converged);  // tight, but no measurement yet: the likelihood monitor is not warm
  EXPECT_NEAR(e.effective_particles, 1000.0, 1e-6);
  EXPECT_EQ(e.particles, 1000);
}

TEST(ParticleFilter, SameSeedSameRunDifferentSeedDifferentRun) {
  auto grid = smooth_grid(11, 11, 10.0, 5);
  auto run = [&](uint64_t seed) {
    aerloc::ParticleFilter f(small_params(3000, 1000, seed));
    aerloc::OdometryMotionModel motion;
    aerloc::DescriptorMeasurementModel measurement(grid);
    f.init_uniform(grid->bounds());
    Eigen::VectorXf z(16);
    grid->interpolate(50.0, 50.0, 0.5, z.data());
    aerloc::OdometryResult u;
    u.valid = true;
    u.forward_m = 3.0;
    for (int s = 0; s < 5; ++s) {
      f.predict(motion, u);
      f.update(measurement, z);
      f.normalise();
      f.resample_if_needed();
    }
    return f.particles();
  };
  const aerloc::Particles a = run(9), b = run(9), c = run(10);
  ASSERT_EQ(a.size(), b.size());
  EXPECT_TRUE((a.x == b.x).all());
  EXPECT_TRUE((a.yaw == b.yaw).all());
  EXPECT_TRUE((a.log_weight == b.log_weight).all());
  EXPECT_FALSE(a.size() == c.size() && (a.x == c.x).all());
}

TEST(ParticleFilter, SyntheticGlobalLocalisationConverges) {
  // 400 m × 400 m synthetic map; the aircraft flies a gentle arc; the camera descriptor is the
  // map's descriptor at the true pose plus noise; the odometry is exact (the motion model adds
  // the paper's noise). Started uniformly over the map, the filter must find the aircraft.
  auto grid = smooth_grid(41, 41, 10.0, 17);
  aerloc::ParticleFilter f(small_params(20000, 5000, 1));
  aerloc::OdometryMotionModel motion;
  aerloc::DescriptorMeasurementModel measurement(grid);
  f.init_uniform(grid->bounds());
  std::mt19937_64 rng(99);
  std::normal_distribution<float> noise(0.f, 1.0f);
  double x = 150.0, y = 120.0, yaw = 0.4;
  aerloc::OdometryResult u;
  u.valid = true;
  u.forward_m = 6.0;
  u.left_m = 0.5;
  u.dyaw_rad = 2.0 * kPi / 180.0;
  aerloc::Estimate e;
  for (int step = 0; step < 25; ++step) {
    if (step > 0) {
      x += std::cos(yaw) * u.forward_m - std::sin(yaw) * u.left_m;
      y += std::sin(yaw) * u.forward_m + std::cos(yaw) * u.left_m;
      yaw = aerloc::wrap_angle(yaw + u.dyaw_rad);
      f.predict(motion, u);
    }
    Eigen::VectorXf z(16);
    ASSERT_TRUE(grid->interpolate(x, y, yaw, z.data()));
    for (int d = 0; d < 16; ++d) z[d] += noise(rng);
    f.update(measurement, z);
    f.normalise();
    e = f.estimate();
    if (std::getenv("AERLOC_TEST_VERBOSE"))
      std::printf("step %d error %.1f m spread %.1f m N %d\n", step, std::hypot(e.x - x, e.y - y),
                  e.spread_m, e.particles);
    f.resample_if_needed();
  }
  EXPECT_LT(std::hypot(e.x - x, e.y - y), 10.0) << "estimate " << e.x << ", " << e.y << " truth " << x << ", " << y;
  EXPECT_LT(std::abs(aerloc::wrap_angle(e.yaw - yaw)), 10.0 * kPi / 180.0);
  EXPECT_TRUE(e.converged) << "spread " << e.spread_m << " cluster weight " << e.cluster_weight;
  EXPECT_GT(e.cluster_weight, 0.9);
  EXPECT_LT(f.particles().size(), 10000);  // KLD: a found aircraft needs far fewer than the 20000
}

namespace {
// One flight over the synthetic map: converges from a uniform start, then at `teleport_step`
// the aircraft is moved (kidnapped) by (jump_x, jump_y) without the odometry knowing. Returns
// the position error after each step and whether the estimate claimed convergence.
struct Flight {
  std::vector<double> error;
  std::vector<bool> converged, recovering;
  int injected = 0;
};
Flight kidnapped_flight(bool recovery, int steps, int teleport_step, double jump_x, double jump_y,
                        uint64_t seed = 1) {
  auto grid = smooth_grid(41, 41, 10.0, 17);
  aerloc::ParticleFilterParams params = small_params(20000, 5000, seed);
  params.recovery.enabled = recovery;
  aerloc::ParticleFilter f(params);
  // Good odometry (3 m, 2° per step): the particle cloud cannot random-walk its way back to
  // the aircraft, so only a recovery mechanism can find it after the jump.
  aerloc::OdometryMotionModelParams mp;
  mp.sigma_xy_m = 3.0;
  mp.sigma_yaw_rad = 2.0 * kPi / 180.0;
  aerloc::OdometryMotionModel motion(mp);
  aerloc::DescriptorMeasurementModel measurement(grid);
  f.init_uniform(grid->bounds());
  std::mt19937_64 rng(99);
  std::normal_distribution<float> noise(0.f, 1.0f);
  // A slow circle around the map centre, so that the aircraft stays over the map.
  double x = 150.0, y = 120.0, yaw = 0.4;
  aerloc::OdometryResult u;
  u.valid = true;
  u.forward_m = 6.0;
  u.dyaw_rad = 3.0 * kPi / 180.0;
  Flight out;
  for (int step = 0; step < steps; ++step) {
    if (step > 0) {
      x += std::cos(yaw) * u.forward_m;
      y += std::sin(yaw) * u.forward_m;
      yaw = aerloc::wrap_angle(yaw + u.dyaw_rad);
      f.predict(motion, u);
    }
    if (step == teleport_step) {
      x += jump_x;
      y += jump_y;
    }
    Eigen::VectorXf z(16);
    if (!grid->interpolate(x, y, yaw, z.data())) ADD_FAILURE() << "flew off the map at step " << step;
    for (int d = 0; d < 16; ++d) z[d] += noise(rng);
    f.update(measurement, z);
    f.normalise();
    const aerloc::Estimate e = f.estimate();
    out.error.push_back(std::hypot(e.x - x, e.y - y));
    out.converged.push_back(e.converged);
    out.recovering.push_back(e.recovering);
    if (std::getenv("AERLOC_TEST_VERBOSE"))
      std::printf("recovery %d step %d error %.1f m spread %.1f m N %d lost %.3f conv %d\n", recovery,
                  step, out.error.back(), e.spread_m, e.particles, e.lost_probability, e.converged);
    out.injected += f.resample_or_inject().injected;
  }
  return out;
}
}  // namespace

TEST(ParticleFilter, KidnappedAircraftRelocalisesWithRecoveryAndStaysLostWithout) {
  const int teleport = 40, steps = 40 + 60;
  const Flight on = kidnapped_flight(true, steps, teleport, 170.0, -100.0);
  const Flight off = kidnapped_flight(false, steps, teleport, 170.0, -100.0);
  // Before the jump both converge, and recovery has not touched the converging filter.
  EXPECT_LT(on.error[teleport - 1], 15.0);
  EXPECT_LT(off.error[teleport - 1], 15.0);
  EXPECT_TRUE(on.converged[teleport - 1] && off.converged[teleport - 1]);
  for (int s = 0; s < teleport; ++s) EXPECT_FALSE(on.recovering[s]) << "step " << s;
  // After it: with recovery the filter notices, stops claiming convergence, and finds the
  // aircraft again within the remaining 60 steps; without it, it stays lost.
  EXPECT_GT(on.injected, 0);
  bool noticed = false;
  for (int s = teleport; s < steps; ++s) noticed = noticed || (on.recovering[s] && !on.converged[s]);
  EXPECT_TRUE(noticed);
  EXPECT_LT(on.error.back(), 15.0);
  EXPECT_TRUE(on.converged.back());
  EXPECT_GT(off.error.back(), 100.0);
  EXPECT_EQ(off.injected, 0);
}

TEST(ParticleFilter, RecoveryOffIsExactlyThePlainFilter) {
  // Same seed, recovery disabled vs. a tracking flight where the monitor never fires: same run.
  const Flight a = kidnapped_flight(false, 30, 1000, 0.0, 0.0, 3);
  const Flight b = kidnapped_flight(true, 30, 1000, 0.0, 0.0, 3);
  EXPECT_EQ(b.injected, 0);
  EXPECT_EQ(a.error, b.error);
}

TEST(ParticleFilter, AverageLikelihoodIsTheWeightedMeanOfTheUpdate) {
  auto grid = smooth_grid(11, 11, 10.0, 5);
  aerloc::ParticleFilter f(small_params(2, 1));
  f.init_uniform(grid->bounds());
  aerloc::DescriptorMeasurementModel measurement(grid);
  auto& p = f.particles();
  p.x << 20.0, 70.0;
  p.y << 30.0, 60.0;
  p.yaw << 0.1, 1.0;
  p.log_weight << std::log(0.25), std::log(0.75);
  Eigen::VectorXf z(16), g(16);
  grid->interpolate(20.0, 30.0, 0.1, z.data());
  grid->interpolate(70.0, 60.0, 1.0, g.data());
  f.update(measurement, z);
  f.normalise();
  const double expected = 0.25 * measurement.likelihood(0.0) + 0.75 * measurement.likelihood((z - g).norm());
  EXPECT_NEAR(f.average_likelihood(), expected, 1e-6);
  EXPECT_EQ(f.monitor().updates(), 1);
  f.normalise();  // without an update: not observed again
  EXPECT_EQ(f.monitor().updates(), 1);
  // An update standing for 3 frames (thinning once converged): the monitor sees one frame's
  // average, the cube root of Σ ω P³, once.
  p.log_weight << std::log(0.25), std::log(0.75);
  f.update(measurement, z, 3.0);
  f.normalise();
  const double cubed = 0.25 * std::pow(measurement.likelihood(0.0), 3) +
                       0.75 * std::pow(measurement.likelihood((z - g).norm()), 3);
  EXPECT_NEAR(f.average_likelihood(), std::cbrt(cubed), 1e-6);
  EXPECT_EQ(f.monitor().updates(), 2);
}

TEST(ParticleFilter, NonFiniteOrAbsurdPosesNeverReadAsConverged) {
  // Issue 15: sqrt(max(0, NaN)) was 0, so a NaN spread read as converged.
  auto warm = [](aerloc::ParticleFilter& f) {
    const aerloc_test::ConstantLikelihood model;
    for (int t = 0; t < 20; ++t) {
      f.update(model, 1.0);
      f.normalise();
    }
  };
  aerloc::ParticleFilter f(small_params(500, 100));
  f.init_gaussian(100.0, 100.0, 0.0, 2.0, 0.01);
  warm(f);
  ASSERT_TRUE(f.estimate().converged);  // the tight cloud, for reference
  f.particles().x.setConstant(std::nan(""));
  aerloc::Estimate e = f.estimate();
  EXPECT_FALSE(e.converged);
  EXPECT_FALSE(std::isfinite(e.spread_m));
  EXPECT_EQ(e.clusters, 0);
  f.init_gaussian(1e300, -1e300, 0.0, 1e299, 0.01);  // the 1e300 m/px frame's poses
  warm(f);
  e = f.estimate();
  EXPECT_FALSE(e.converged);
  f.init_gaussian(100.0, 100.0, 0.0, 2.0, 0.01);
  warm(f);
  f.particles().x[0] = INFINITY;  // one bad particle is left out, the rest still count
  e = f.estimate();
  EXPECT_TRUE(e.converged);
  EXPECT_TRUE(std::isfinite(e.x) && e.covariance.allFinite());
}

// Sensor resetting (ParticleFilter::inject): about the asked share is redrawn from the sampler at
// the mean weight, the weights stay normalised, and the monitor sees no observation.
TEST(ParticleFilter, AHeadingWeighsTheParticlesByTheirYawWithoutFeedingTheMonitor) {
  aerloc::ParticleFilter f(small_params(10000, 1000));
  f.init_uniform({0.0, 1000.0, 0.0, 1000.0});
  f.normalise();
  const int updates = f.monitor().updates();
  aerloc::HeadingModelParams gaussian;
  gaussian.flat_sigmas = 0.0;
  const double neff = f.weigh_heading({kPi / 2, 10 * kPi / 180}, gaussian);
  const auto& p = f.particles();
  const Eigen::ArrayXd w = f.weights();
  EXPECT_NEAR(w.sum(), 1.0, 1e-9);
  double within_20 = 0.0, half_turned = 0.0;
  for (int i = 0; i < p.size(); ++i) {
    const double d = std::abs(aerloc::wrap_angle(p.yaw[i] - kPi / 2));
    if (d < 20 * kPi / 180) within_20 += w[i];
    if (d > 150 * kPi / 180) half_turned += w[i];
  }
  EXPECT_NEAR(within_20, 0.954, 0.01);  // ±2σ of a Gaussian
  EXPECT_LT(half_turned, 1e-20);
  // Uniform yaw through a 10° Gaussian: Neff ≈ N·σ·2√π/2π ≈ 0.098·N.
  EXPECT_NEAR(neff / p.size(), 2 * std::sqrt(kPi) * 10 * kPi / 180 / (2 * kPi), 0.01);
  EXPECT_EQ(f.monitor().updates(), updates);
}

TEST(ParticleFilter, InjectRedrawsAShareAtTheMeanWeightWithoutFeedingTheMonitor) {
  aerloc::ParticleFilter f(small_params(10000, 1000));
  f.init_uniform({0.0, 1000.0, 0.0, 1000.0});
  // Unequal weights before: the first half twice as heavy as the second.
  auto& p = f.particles();
  for (int i = 0; i < p.size(); ++i) p.log_weight[i] = i < p.size() / 2 ? std::log(2.0) : 0.0;
  f.normalise();
  const int updates = f.monitor().updates();
  const int injected = f.inject(0.2, [](std::mt19937_64&, double& x, double& y, double& yaw) {
    x = -500.0, y = -500.0, yaw = 4.0;  // outside the bounds: recognisable, and yaw to be wrapped
  });
  EXPECT_NEAR(injected, 2000, 150);
  int at_sampler = 0;
  double injected_weight = 0.0;
  const Eigen::ArrayXd w = f.weights();
  for (int i = 0; i < p.size(); ++i) {
    if (p.x[i] != -500.0) continue;
    ++at_sampler;
    injected_weight += w[i];
    EXPECT_NEAR(p.yaw[i], 4.0 - 2 * kPi, 1e-12);
  }
  EXPECT_EQ(at_sampler, injected);
  EXPECT_NEAR(w.sum(), 1.0, 1e-9);
  // Each injected particle weighs 1/N before renormalising, as much as an average particle: the
  // injected share of the weight is its share of the particles.
  EXPECT_NEAR(injected_weight, static_cast<double>(injected) / p.size(), 0.01);
  EXPECT_EQ(f.monitor().updates(), updates);
  EXPECT_EQ(f.inject(0.0, [](std::mt19937_64&, double&, double&, double&) {}), 0);
}

// The estimate keeps to its hypothesis (ParticleFilterParams::follow_switch_ratio): of two
// clouds 1 km apart, the one where the last estimate has moved to stays the estimate until the
// other holds more than twice its weight; without a hint, or with one near neither, the
// heaviest is the estimate.
TEST(ParticleFilter, EstimateFollowsItsHypothesisUntilAnotherIsTwiceAsHeavy) {
  aerloc::ParticleFilter f(small_params(2000, 1000));
  f.init_gaussian(0.0, 0.0, 0.0, 0.0, 0.0);
  auto& p = f.particles();
  std::mt19937_64 rng(3);
  std::normal_distribution<double> noise(0.0, 40.0);  // clouds of many cells
  // Equal weights, the share in particle counts: both clouds' cells weigh alike (a cluster is
  // grown from the heavier cells, cluster_estimation.hpp).
  const auto split = [&](double share_at_origin) {
    for (int i = 0; i < p.size(); ++i) {
      const bool origin = i < share_at_origin * p.size();
      p.x[i] = (origin ? 0.0 : 1000.0) + noise(rng);
      p.y[i] = noise(rng);
      p.yaw[i] = 0.001 * noise(rng);
      p.log_weight[i] = 0.0;
    }
    f.normalise();
  };
  split(0.4);
  EXPECT_NEAR(f.estimate().x, 1000.0, 10.0);
  EXPECT_NEAR(f.estimate(Eigen::Vector2d(10.0, 0.0)).x, 0.0, 10.0);
  const double kept_weight = f.estimate(Eigen::Vector2d(10.0, 0.0)).cluster_weight;  // the rim's light cells
  EXPECT_GT(kept_weight, 0.3);                                                          // may stay out
  EXPECT_LE(kept_weight, 0.4 + 1e-9);
  EXPECT_NEAR(f.estimate(Eigen::Vector2d(500.0, 0.0)).x, 1000.0, 10.0);
  split(0.3);  // the other holds 0.7 > 2 × 0.3
  EXPECT_NEAR(f.estimate(Eigen::Vector2d(10.0, 0.0)).x, 1000.0, 10.0);
  aerloc::ParticleFilterParams heaviest = small_params(2000, 1000);
  heaviest.follow_switch_ratio = 1.0;
  aerloc::ParticleFilter g(heaviest);
  g.particles() = f.particles();
  split(0.4);
  g.particles() = f.particles();
  EXPECT_NEAR(g.estimate(Eigen::Vector2d(10.0, 0.0)).x, 1000.0, 10.0);
}
