// Copyright aerloc authors.
//
// aerloc_bench_cluster: time per call of aerloc::cluster_particles (the estimate of every filter
// step, cluster_estimation.hpp) on two synthetic clouds: the global spread of the first steps
// (20000 particles uniform over the 26 km² of an evaluation area: nearly every particle is its own
// 20 m × 20 m × 30° cell) and a locked cloud (2000 particles, σ 8 m and 3°, KLD's locked count).
// Weights are random, as after a measurement update, so that a quarter of the cells are heavy.
// Prints a Markdown table of median and p90 of the thread CPU time per call (less sensitive to a
// loaded machine than wall time) and a checksum of the clusters' bytes, so that two builds can be
// shown to give the same output on the same clouds. Results: docs/evaluation.md (issue 14).
#include <time.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <random>
#include <string>
#include <vector>

#include "aerloc/cluster_estimation.hpp"
#include "bench_cli.hpp"

namespace {

const aerloc_bench::Cli kCli{"aerloc_bench_cluster"};
constexpr double kPi = 3.14159265358979323846;

double thread_cpu_ms() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return ts.tv_sec * 1e3 + ts.tv_nsec * 1e-6;
}

double quantile(std::vector<double> v, double q) {
  std::sort(v.begin(), v.end());
  return v[static_cast<size_t>(q * static_cast<double>(v.size() - 1))];
}

struct Cloud {
  const char* name;
  aerloc::Particles particles;
  Eigen::ArrayXd weights;
};

// Normalised weights exp(-χ²/2) of a random 3-DoF residual: a spread of about two orders of
// magnitude, as the likelihood gives after an update.
Eigen::ArrayXd random_weights(int n, std::mt19937_64& rng) {
  std::chi_squared_distribution<double> chi2(3.0);
  Eigen::ArrayXd w(n);
  for (int i = 0; i < n; ++i) w[i] = std::exp(-0.5 * chi2(rng));
  return w / w.sum();
}

Cloud spread_cloud(int n, double area_km2, std::mt19937_64& rng) {
  const double side = std::sqrt(area_km2) * 1000.0;
  std::uniform_real_distribution<double> u(0.0, 1.0);
  Cloud c{"spread", {}, {}};
  c.particles.resize(n);
  for (int i = 0; i < n; ++i) {
    c.particles.x[i] = side * u(rng);
    c.particles.y[i] = side * u(rng);
    c.particles.yaw[i] = aerloc::wrap_angle(2.0 * kPi * u(rng));
  }
  c.weights = random_weights(n, rng);
  return c;
}

Cloud tight_cloud(int n, std::mt19937_64& rng) {
  std::normal_distribution<double> normal(0.0, 1.0);
  Cloud c{"tight", {}, {}};
  c.particles.resize(n);
  for (int i = 0; i < n; ++i) {
    c.particles.x[i] = 2550.0 + 8.0 * normal(rng);
    c.particles.y[i] = 2550.0 + 8.0 * normal(rng);
    c.particles.yaw[i] = aerloc::wrap_angle(kPi + 3.0 * kPi / 180.0 * normal(rng));  // across ±π
  }
  c.weights = random_weights(n, rng);
  return c;
}

// FNV-1a over the clusters' bytes: equal only if every number is bit-identical.
uint64_t checksum(const std::vector<aerloc::Cluster>& clusters) {
  uint64_t h = 1469598103934665603ull;
  auto add = [&h](const void* data, size_t size) {
    const auto* b = static_cast<const unsigned char*>(data);
    for (size_t i = 0; i < size; ++i) h = (h ^ b[i]) * 1099511628211ull;
  };
  for (const aerloc::Cluster& c : clusters) {
    add(&c.weight, sizeof c.weight);
    add(&c.particles, sizeof c.particles);
    add(&c.x, sizeof c.x);
    add(&c.y, sizeof c.y);
    add(&c.yaw, sizeof c.yaw);
    add(c.covariance.data(), 9 * sizeof(double));
  }
  return h;
}

}  // namespace

int main(int argc, char** argv) {
  int spread_n = 20000, tight_n = 2000, calls = 300;
  double area_km2 = 26.0;
  for (int a = 1; a < argc; ++a) {
    const std::string arg = argv[a];
    if (arg == "--help" || arg == "-h") {
      std::printf(
          "usage: aerloc_bench_cluster [--spread N] [--tight N] [--area-km2 A] [--calls N]\n"
          "defaults: --spread %d --tight %d --area-km2 %g --calls %d\n",
          spread_n, tight_n, area_km2, calls);
      return 0;
    }
    if (a + 1 >= argc) kCli.fail("option " + arg + " needs a value (see aerloc_bench_cluster --help)", 2);
    const char* v = argv[++a];
    if (arg == "--spread") spread_n = kCli.count(arg, v, 1, 10000000);
    else if (arg == "--tight") tight_n = kCli.count(arg, v, 1, 10000000);
    else if (arg == "--area-km2") area_km2 = kCli.number(arg, v, 0.001, 1e6);
    else if (arg == "--calls") calls = kCli.count(arg, v, 1, 10000000);
    else kCli.fail("unknown option '" + arg + "' (see aerloc_bench_cluster --help)", 2);
  }
  std::mt19937_64 rng(14);
  const Cloud clouds[] = {spread_cloud(spread_n, area_km2, rng), tight_cloud(tight_n, rng)};
  std::printf("| cloud | particles | clusters | median ms | p90 ms | checksum |\n|---|---:|---:|---:|---:|---|\n");
  for (const Cloud& c : clouds) {
    std::vector<aerloc::Cluster> out = aerloc::cluster_particles(c.particles, c.weights);  // warm-up
    std::vector<double> ms;
    for (int r = 0; r < calls; ++r) {
      const double t0 = thread_cpu_ms();
      out = aerloc::cluster_particles(c.particles, c.weights);
      ms.push_back(thread_cpu_ms() - t0);
    }
    std::printf("| %s | %d | %zu | %.3f | %.3f | %016llx |\n", c.name, c.particles.size(), out.size(),
                quantile(ms, 0.5), quantile(ms, 0.9), static_cast<unsigned long long>(checksum(out)));
  }
  return 0;
}
