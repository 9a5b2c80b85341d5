// Copyright aerloc authors.
//
// aerloc_bench: per-stage wall time of aerloc::Localiser::step on real inputs — the shipped
// image model, the demo grid and camera frames rendered from the demo aerial mosaic along a
// circular flight at 5 m/s — at a fixed particle count (the paper's schedule with
// min_particles = initial, so resampling never shrinks N). Prints a Markdown table of median and p90 per stage, with
// OpenCV single-threaded and at its default thread count; then the update stage with the
// demo grid stored in each dtype, and the load and interpolation time of generated 50 km²
// grids in each dtype. See bench/README.md.
//
// aerloc_bench --scale: the node's load time, resident memory and step time on generated int8
// grids of growing area (issue 18; docs/results/scale.md). Each area runs in a fresh process
// (this program re-executed with --scale-child), so that its memory figures are a node's.
#include <fcntl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <fstream>
#include <memory>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "aerloc/camera_view.hpp"
#include "aerloc/grid.hpp"
#include "aerloc/likelihood.hpp"
#include "aerloc/localiser.hpp"
#include "aerloc/retrieval.hpp"
#include "bench_area.hpp"
#include "bench_cli.hpp"

namespace {

const aerloc_bench::Cli kCli{"aerloc_bench"};

constexpr double kPi = 3.14159265358979323846;

// python -m train.grid's DEFAULT_SPACING_M (python/train/grid/build.py): the generated grids' node spacing.
constexpr double kGridDefaultSpacingM = 40.0;

/// What is benchmarked; defaults as in bench/README.md.
struct BenchParams {
  std::string area_dir = AERLOC_SOURCE_DIR "/demo";   ///< area.yaml, its aerial mosaic, grid.bin
  std::string model = AERLOC_SOURCE_DIR "/models/image.onnx";
  int particles = 20000;       ///< fixed N (the paper's initial count, the most expensive step)
  int steps = 200;             ///< timed steps per configuration
  int warmup = 20;             ///< untimed steps first (model, caches, filter past its first step)
  int image_px = 128;          ///< camera frame side, pixels
  double footprint_m = 115.2;  ///< camera frame side on the ground, metres (0.9 m/px)
  double speed_mps = 5.0;      ///< ground speed; one frame per second as in the paper
  double turn_deg = 1.5;       ///< yaw change per frame: a circle of radius ~190 m
  double large_km2 = 50.0;     ///< area of the generated grids whose load time is measured
  int loads = 5;               ///< loads of the large grid per dtype (best reported)
  std::string tmp_dir;         ///< where generated grids go; empty: $TMPDIR or /tmp
  bool scale = false;          ///< --scale: only the area scaling table
  std::vector<double> scale_km2 = {26.0, 1000.0, 10000.0};  ///< areas of the scaling table
  double scale_spacing_m = kGridDefaultSpacingM;  ///< node spacing of the scaling table's grids
  aerloc::GridDtype scale_dtype = aerloc::GridDtype::kInt8;  ///< their element type (int8 or int4)
  std::string scale_child;     ///< internal: measure this grid file and print one row
};

using Clock = std::chrono::steady_clock;
double ms_since(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

const aerloc::GridDtype kDtypes[] = {aerloc::GridDtype::kFloat32, aerloc::GridDtype::kFloat16,
                                     aerloc::GridDtype::kInt8, aerloc::GridDtype::kInt4};

// "26,1000,10000": areas in km², each in [1, 1e6].
std::vector<double> parse_areas(const std::string& text) {
  std::vector<double> out;
  std::stringstream in(text);
  std::string item;
  while (std::getline(in, item, ',')) out.push_back(kCli.number("--scale-km2", item.c_str(), 1, 1e6));
  if (out.empty()) kCli.fail("--scale-km2 needs at least one area", 2);
  return out;
}

BenchParams parse_options(int argc, char** argv) {
  BenchParams p;
  for (int a = 1; a < argc; ++a) {
    const std::string arg = argv[a];
    if (arg == "--scale") {
      p.scale = true;
      continue;
    }
    if (arg == "--help" || arg == "-h") {
      std::printf(
          "usage: aerloc_bench [--area DIR] [--model FILE] [--particles N] [--steps N] [--warmup N]\n"
          "                    [--large-km2 A] [--tmp DIR]\n"
          "                    [--scale [--scale-km2 A,B,...] [--scale-spacing M] [--scale-dtype int8|int4]]\n"
          "defaults: --area %s --model %s --particles %d --steps %d --warmup %d --large-km2 %g\n"
          "--tmp: where the generated grids are written (default $TMPDIR or /tmp)\n"
          "--scale: only load time, resident memory and step time on int8 grids of 26, 1000 and\n"
          "         10000 km2 (--scale-km2 to change), each in a fresh process, nodes every %g m\n"
          "         (--scale-spacing to change; python -m train.grid's default; --scale-dtype int4\n"
          "         for half the bytes)\n",
          p.area_dir.c_str(), p.model.c_str(), p.particles, p.steps, p.warmup, p.large_km2, p.scale_spacing_m);
      std::exit(0);
    }
    if (a + 1 >= argc) kCli.fail("option " + arg + " needs a value (see aerloc_bench --help)", 2);
    const char* v = argv[++a];
    if (arg == "--area") p.area_dir = v;
    else if (arg == "--model") p.model = v;
    else if (arg == "--particles") p.particles = kCli.count(arg, v, 1, 10000000);
    else if (arg == "--steps") p.steps = kCli.count(arg, v, 1, 10000000);
    else if (arg == "--warmup") p.warmup = kCli.count(arg, v, 0, 10000000);
    else if (arg == "--large-km2") p.large_km2 = kCli.count(arg, v, 1, 10000000);
    else if (arg == "--tmp") p.tmp_dir = v;
    else if (arg == "--scale-km2") p.scale_km2 = parse_areas(v);
    else if (arg == "--scale-spacing") p.scale_spacing_m = kCli.number(arg, v, 1, 10000);
    else if (arg == "--scale-dtype") {
      const std::string dtype = v;
      if (dtype != "int8" && dtype != "int4") kCli.fail("--scale-dtype must be int8 or int4, not '" + dtype + "'", 2);
      p.scale_dtype = dtype == "int8" ? aerloc::GridDtype::kInt8 : aerloc::GridDtype::kInt4;
    }
    else if (arg == "--scale-child") p.scale_child = v;
    else kCli.fail("unknown option '" + arg + "' (see aerloc_bench --help)", 2);
  }
  return p;
}

struct Pose {
  double x, y, yaw;
};
// Frame t of a circle around the mosaic's centre, flown counter-clockwise at constant speed.
Pose flight_pose(const aerloc::NorthUpRaster& r, const BenchParams& p, int t) {
  const double turn = p.turn_deg * kPi / 180.0;
  const double radius = p.speed_mps / turn;  // 1 s per frame
  const double cx = r.x0 + r.image.cols * r.gsd / 2, cy = r.y0 - r.image.rows * r.gsd / 2;
  const double angle = t * turn;  // position angle around the centre; heading = angle + 90°
  return {cx + radius * std::cos(angle), cy + radius * std::sin(angle), angle + kPi / 2};
}
std::vector<cv::Mat> render_flight(const aerloc::NorthUpRaster& r, const BenchParams& p, int frames) {
  std::vector<cv::Mat> out;
  for (int t = 0; t < frames; ++t) {
    const Pose pose = flight_pose(r, p, t);
    out.push_back(aerloc::render_camera_view(r, pose.x, pose.y, pose.yaw, p.image_px, p.footprint_m / p.image_px));
  }
  return out;
}

struct Stats {
  double median = 0, p90 = 0;
};

Stats stats(std::vector<double> v) {
  if (v.empty()) return {};
  std::sort(v.begin(), v.end());
  auto at = [&](double q) { return v[static_cast<size_t>(std::lround(q * (v.size() - 1)))]; };
  return {at(0.5), at(0.9)};
}

struct Run {
  std::vector<std::vector<double>> stages;  // one vector per row of kRows, one value per step
  std::vector<double> resample_when_done;   // resample time of the steps that resampled
  int64_t odometry_failures = 0;            // over all steps: the frames must be trackable
  std::string label;                        // how the step ran: OpenCV threads, concurrency
};

const char* const kRows[] = {"embedding", "odometry", "predict", "update (+ normalise, estimate)",
                             "resample", "odometry + filter", "total step"};

Run run(const BenchParams& p, std::shared_ptr<const aerloc::DescriptorGrid> grid,
        const std::vector<cv::Mat>& frames, int threads, bool concurrent) {
  cv::setNumThreads(threads);
  Run out;
  const int n = cv::getNumThreads();
  out.label = concurrent ? "concurrent, " + std::to_string(n) + " OpenCV thread" + (n == 1 ? "" : "s")
                         : std::to_string(n) + " thread" + (n == 1 ? "" : "s");
  aerloc::LocaliserParams lp;
  lp.concurrent_observation = concurrent;
  lp.embedder.model_path = p.model;
  lp.filter.initial_particles = p.particles;
  lp.filter.schedule = aerloc::ParticleSchedule::kPaperDecay;
  lp.filter.min_particles = p.particles;
  aerloc::Localiser localiser(lp, std::move(grid));
  out.stages.resize(std::size(kRows));
  const double mpp = p.footprint_m / p.image_px;
  for (size_t t = 0; t < frames.size(); ++t) {
    const aerloc::LocaliserResult r = localiser.step(frames[t], mpp, static_cast<int64_t>(t) * 1000000);
    if (r.estimate.particles != p.particles) kCli.fail("particle count changed: not a fixed-N benchmark", 1);
    if (static_cast<int>(t) < p.warmup) continue;
    const aerloc::StageTimings& s = r.timings;
    const double values[] = {s.embed, s.odometry, s.predict, s.update, s.resample,
                             s.odometry + s.predict + s.update + s.resample, s.total};
    for (size_t k = 0; k < std::size(kRows); ++k) out.stages[k].push_back(values[k]);
    if (r.resampled) out.resample_when_done.push_back(s.resample);
    out.odometry_failures = r.odometry_failures;
  }
  return out;
}

// Once locked: the node's own configuration (KLD sampling, the calibrated likelihood beside the
// model, the camera network on a second thread, OpenCV's default thread count,
// MeasurementThinningParams as given), started at the flight's true pose, timed over the steps
// after the converged flag is first set, and over those that follow a flagged step (where the
// thinning applies). Throughput is what a locked aircraft's computer spends, so the mean counts.
struct LockedRun {
  std::vector<double> total;    // ms per step after the first converged step
  std::vector<double> flagged;  // those of them that follow a converged step (thinning applies)
  int deferred = 0, particles = 0, first_converged = -1;
};
LockedRun run_locked(const BenchParams& p, std::shared_ptr<const aerloc::DescriptorGrid> grid,
                     const std::vector<cv::Mat>& frames, const Pose& start, int converged_every) {
  cv::setNumThreads(-1);  // OpenCV's default, as in the node
  aerloc::LocaliserParams lp;
  lp.embedder.model_path = p.model;
  lp.thinning.converged_every = converged_every;
  lp.measurement.calibrated = aerloc::read_likelihood_table(aerloc::likelihood_table_beside(p.model));
  lp.measurement.likelihood = aerloc::LikelihoodKind::kCalibrated;
  aerloc::Localiser localiser(lp, std::move(grid));
  localiser.initialise_at(start.x, start.y, start.yaw, 5.0, 0.05);
  LockedRun out;
  const double mpp = p.footprint_m / p.image_px;
  bool locked = false, flagged = false;
  for (size_t t = 0; t < frames.size(); ++t) {
    const aerloc::LocaliserResult r = localiser.step(frames[t], mpp, static_cast<int64_t>(t) * 1000000);
    if (locked) {
      out.total.push_back(r.timings.total);
      if (flagged) out.flagged.push_back(r.timings.total);
      out.deferred += r.update_deferred;
      out.particles = r.estimate.particles;
    }
    if (!locked && r.estimate.converged) out.first_converged = static_cast<int>(t);
    locked = locked || r.estimate.converged;
    flagged = r.estimate.converged;
  }
  if (out.total.size() < 20) kCli.fail("the flight locked for fewer than 20 steps: no once-locked timing", 1);
  return out;
}

double mean(const std::vector<double>& v) {
  double sum = 0;
  for (double x : v) sum += x;
  return v.empty() ? 0.0 : sum / static_cast<double>(v.size());
}

// A temporary directory for the generated grid files, removed with them at exit.
class TempDir {
 public:
  explicit TempDir(const std::string& parent) {
    std::string base = parent;
    if (base.empty()) {
      const char* env = std::getenv("TMPDIR");
      base = env != nullptr && *env != '\0' ? env : "/tmp";
    }
    std::string tmpl = base + "/aerloc_bench.XXXXXX";
    if (mkdtemp(tmpl.data()) == nullptr) kCli.fail("cannot create a directory in '" + base + "'", 1);
    dir_ = tmpl;
  }
  ~TempDir() {
    for (const std::string& f : files_) std::remove(f.c_str());
    rmdir(dir_.c_str());
  }
  std::string file(const std::string& name) {
    files_.push_back(dir_ + "/" + name);
    return files_.back();
  }

 private:
  std::string dir_;
  std::vector<std::string> files_;
};

// The grid `g` written in `dtype` and loaded back, as the node would see that file.
std::shared_ptr<const aerloc::DescriptorGrid> as_dtype(const aerloc::DescriptorGrid& g, aerloc::GridDtype dtype,
                                                       TempDir& tmp) {
  const std::string path = tmp.file(std::string("demo_") + aerloc::grid_dtype_name(dtype) + ".bin");
  aerloc::write_grid_file(path, g, dtype);
  return std::make_shared<const aerloc::DescriptorGrid>(aerloc::DescriptorGrid::load(path));
}

// The generated grids: python -m train.grid's defaults, and a denser layout (4 times the nodes,
// twice the data), where the lookups no longer fit the cache.
struct LargeGridLayout {
  double spacing_m;
  int orientations;
};
const LargeGridLayout kLargeLayouts[] = {{kGridDefaultSpacingM, 16}, {20.0, 8}};

// A square grid of `km2` with random descriptors on the sphere of radius 32.
aerloc::DescriptorGrid random_grid(double km2, const LargeGridLayout& layout) {
  const double spacing = layout.spacing_m;
  const int side = static_cast<int>(std::lround(std::sqrt(km2) * 1000.0 / spacing)) + 1;
  std::mt19937 rng(7);
  std::normal_distribution<float> normal;
  std::vector<float> data(static_cast<size_t>(side) * side * layout.orientations * 16);
  for (size_t n = 0; n < data.size(); n += 16) {
    float sq = 0;
    for (int d = 0; d < 16; ++d) sq += (data[n + d] = normal(rng)) * data[n + d];
    for (int d = 0; d < 16; ++d) data[n + d] *= 32.f / std::sqrt(sq);
  }
  return aerloc::DescriptorGrid(side, side, layout.orientations, 16,
                                {500000.0, spacing, 0.0, 4500000.0, 0.0, -spacing},
                                std::move(data), 115.2, 32.0, 64, "EPSG:32618", std::string(64, '0'));
}

struct LargeGridRow {
  double file_mb = 0, memory_mb = 0, load_warm_ms = 0, load_cold_ms = 0, interpolate_ms = 0;
};

// Load time (page cache warm: best of p.loads; cold: after posix_fadvise DONTNEED drops the
// file's pages) and the time of one update stage's worth of interpolations (p.particles
// random points over the whole grid, best of 20 batches). Best rather than median: these are
// short, memory-bound loops that other processes on the machine slow down at random.
LargeGridRow large_grid_row(const aerloc::DescriptorGrid& g, aerloc::GridDtype dtype, const BenchParams& p,
                            TempDir& tmp) {
  const std::string path = tmp.file("large_" + std::to_string(g.orientations()) + "_" +
                                    aerloc::grid_dtype_name(dtype) + ".bin");
  aerloc::write_grid_file(path, g, dtype);  // fsyncs: its pages are clean and can be dropped
  LargeGridRow row;
  std::vector<double> warm;
  for (int n = 0; n < p.loads; ++n) {
    const auto t0 = Clock::now();
    const aerloc::DescriptorGrid loaded = aerloc::DescriptorGrid::load(path);
    warm.push_back(ms_since(t0));
    row.memory_mb = loaded.data_bytes() / 1e6;
  }
  row.load_warm_ms = *std::min_element(warm.begin(), warm.end());
  const int fd = open(path.c_str(), O_RDONLY);
  if (fd >= 0) {
    posix_fadvise(fd, 0, 0, POSIX_FADV_DONTNEED);
    row.file_mb = lseek(fd, 0, SEEK_END) / 1e6;
    close(fd);
  }
  auto t0 = Clock::now();
  const aerloc::DescriptorGrid loaded = aerloc::DescriptorGrid::load(path);
  row.load_cold_ms = ms_since(t0);

  const aerloc::Bounds b = loaded.bounds();
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> ux(b.min_x, b.max_x), uy(b.min_y, b.max_y), uyaw(-kPi, kPi);
  std::vector<double> x(p.particles), y(p.particles), yaw(p.particles);
  for (int n = 0; n < p.particles; ++n) x[n] = ux(rng), y[n] = uy(rng), yaw[n] = uyaw(rng);
  std::vector<float> out(16);
  std::vector<double> batches;
  float sink = 0;
  for (int batch = 0; batch < 20; ++batch) {
    t0 = Clock::now();
    for (int n = 0; n < p.particles; ++n) {
      loaded.interpolate(x[n], y[n], yaw[n], out.data());
      sink += out[0];
    }
    batches.push_back(ms_since(t0));
  }
  if (std::isnan(sink)) kCli.fail("NaN descriptor", 1);  // keeps the loop from being optimised away
  row.interpolate_ms = *std::min_element(batches.begin(), batches.end());
  return row;
}

// ---- --scale (docs/results/scale.md) --------------------------------------------------------

// Fields of /proc/self/status, MB.
struct Memory {
  double rss = 0, rss_anon = 0, rss_file = 0, hwm = 0;
};

Memory memory_now() {
  Memory m;
  std::ifstream in("/proc/self/status");
  std::string line;
  auto field = [&](const char* name, double& out) {
    const size_t n = std::strlen(name);
    if (line.compare(0, n, name) == 0) out = std::strtod(line.c_str() + n, nullptr) / 1024.0;
  };
  while (std::getline(in, line)) {
    field("VmRSS:", m.rss);
    field("RssAnon:", m.rss_anon);
    field("RssFile:", m.rss_file);
    field("VmHWM:", m.hwm);
  }
  return m;
}

// A grid at --scale-spacing and --scale-dtype (Θ = 16, D = 16) over a square of `km2`, with
// random descriptor components (uniform over the dtype's steps: ±127 for int8, ±7 for int4),
// written row by row: any area fits in memory. The step time does not depend on what the
// descriptors hold.
void write_random_grid(const std::string& path, double km2, const BenchParams& p) {
  const double spacing = p.scale_spacing_m;
  aerloc::GridFileInfo info;
  info.width = info.height = static_cast<int>(std::lround(std::sqrt(km2) * 1000.0 / spacing)) + 1;
  info.orientations = 16;
  info.dim = 16;
  info.geotransform = {500000.0, spacing, 0.0, 4500000.0, 0.0, -spacing};
  info.footprint_m = p.footprint_m;
  info.input_px = 64;
  info.crs = "EPSG:32618";
  info.model_sha256 = std::string(64, '0');
  aerloc::GridFileWriter writer(path, info, p.scale_dtype);
  std::vector<float> row(static_cast<size_t>(info.width) * info.orientations * info.dim);
  uint64_t state = 0x9e3779b97f4a7c15ull;  // splitmix64: fast enough for 10^9 components
  const float step = static_cast<float>(aerloc::nominal_quant_scale(p.scale_dtype, info.radius, info.dim));
  const uint64_t levels = p.scale_dtype == aerloc::GridDtype::kInt8 ? 127 : 7;
  for (int j = 0; j < info.height; ++j) {
    for (float& v : row) {
      uint64_t z = (state += 0x9e3779b97f4a7c15ull);
      z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
      z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
      v = step * static_cast<float>(static_cast<int>((z ^ (z >> 31)) % (2 * levels + 1)) - static_cast<int>(levels));
    }
    writer.write_row(row.data());
  }
  writer.commit();
}

// One row of the scaling table, measured in this (fresh) process on `path`; printed as numbers
// for the parent: nodes per side, file MB, load ms cold and warm, memory before load, after it,
// after the steps and after the uniform lookups, step and update medians, lookups ms.
void scale_child(const BenchParams& p) {
  const std::string& path = p.scale_child;
  const int fd = open(path.c_str(), O_RDONLY);
  if (fd < 0) kCli.fail("cannot open '" + path + "'", 1);
  const double file_mb = lseek(fd, 0, SEEK_END) / 1e6;
  posix_fadvise(fd, 0, 0, POSIX_FADV_DONTNEED);  // the writer fsynced: its pages are clean
  close(fd);
  // The frames and the model come first, so that the memory figures around load() are the grid's.
  const std::vector<cv::Mat> frames =
      render_flight(aerloc_bench::load_area_aerial(p.area_dir), p, p.warmup + p.steps);
  const Memory before = memory_now();
  auto t0 = Clock::now();
  auto grid = std::make_shared<const aerloc::DescriptorGrid>(aerloc::DescriptorGrid::load(path));
  const double cold_ms = ms_since(t0);
  const Memory loaded = memory_now();
  double warm_ms = 1e300;
  for (int n = 0; n < p.loads; ++n) {
    t0 = Clock::now();
    const aerloc::DescriptorGrid again = aerloc::DescriptorGrid::load(path);
    warm_ms = std::min(warm_ms, ms_since(t0));
  }
  const Run r = run(p, grid, frames, 1, false);
  const Memory stepped = memory_now();

  // Worst case for memory and cache: one update's lookups at uniform random points of the whole
  // grid (a filter that has just been initialised over it), best of 20 batches.
  const aerloc::Bounds b = grid->bounds();
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> ux(b.min_x, b.max_x), uy(b.min_y, b.max_y), uyaw(-kPi, kPi);
  std::vector<float> out(16);
  float sink = 0;
  double lookups_ms = 1e300;
  for (int batch = 0; batch < 20; ++batch) {
    std::vector<double> x(p.particles), y(p.particles), yaw(p.particles);
    for (int n = 0; n < p.particles; ++n) x[n] = ux(rng), y[n] = uy(rng), yaw[n] = uyaw(rng);
    t0 = Clock::now();
    for (int n = 0; n < p.particles; ++n) {
      grid->interpolate(x[n], y[n], yaw[n], out.data());
      sink += out[0];
    }
    lookups_ms = std::min(lookups_ms, ms_since(t0));
  }
  if (std::isnan(sink)) kCli.fail("NaN descriptor", 1);
  const Memory looked = memory_now();
  // The retrieval's exhaustive scan (global initialisation, and each step that recovery
  // injects around the frame's matches), at the node's default candidate count; best of 3.
  // After the memory figures above: it reads every page of the grid.
  const Eigen::VectorXf query = Eigen::VectorXf::Constant(16, 2.0f);
  const int candidates = aerloc::retrieval_candidates(*grid, aerloc::RetrievalSeedingParams{});
  double scan_ms = 1e300;
  for (int n = 0; n < 3; ++n) {
    t0 = Clock::now();
    const std::vector<aerloc::GridMatch> matches = aerloc::nearest_grid_entries(*grid, query, candidates);
    scan_ms = std::min(scan_ms, ms_since(t0));
    if (matches.empty()) kCli.fail("the retrieval scan found nothing", 1);
  }
  std::printf("%d %.2f %.3f %.3f %.1f %.1f %.1f %.1f %.1f %.1f %.1f %.1f %.1f %.3f %.3f %.3f %d %.1f\n",
              grid->width(), file_mb, cold_ms, warm_ms, before.rss, before.rss_file, loaded.rss,
              loaded.rss_file, stepped.hwm, stepped.rss_file, looked.rss, looked.rss_file, looked.hwm,
              stats(r.stages[6]).median, stats(r.stages[3]).median, lookups_ms, candidates, scan_ms);
}

// The scaling table: each area written to a temporary file, then measured by a fresh process.
int scale_table(const BenchParams& p) {
  TempDir tmp(p.tmp_dir);
  std::printf("aerloc_bench --scale: %s grids (--scale-dtype) of random descriptors, nodes every %g m (--scale-spacing), 16 "
              "orientations, D = 16; %d particles (fixed), %d timed steps after %d warm-up, 1 "
              "thread; each area in a fresh process. Memory: VmRSS / VmHWM, in brackets RssFile (mapped "
              "file pages: the grid's and the libraries'), MB.\n\n",
              aerloc::grid_dtype_name(p.scale_dtype), p.scale_spacing_m, p.particles, p.steps, p.warmup);
  std::printf("| area km2 | nodes | file MB | load ms, cold | load ms, warm | RSS before load | after load | "
              "peak after %d steps | after %d uniform lookups | step median ms | x 1st area | update median "
              "ms | %d uniform lookups ms | retrieval scan ms (candidates) |\n"
              "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n",
              p.steps, p.particles, p.particles);
  char self[4096];
  const ssize_t self_len = readlink("/proc/self/exe", self, sizeof self - 1);
  if (self_len <= 0) kCli.fail("cannot find this program's path (/proc/self/exe)", 1);
  self[self_len] = '\0';
  double first_step = 0;
  for (double km2 : p.scale_km2) {
    const std::string path = tmp.file("scale_" + std::to_string(static_cast<long>(km2)) + ".bin");
    write_random_grid(path, km2, p);
    std::ostringstream cmd;
    cmd << "'" << self << "' --area '" << p.area_dir << "' --model '" << p.model << "' --particles "
        << p.particles << " --steps " << p.steps << " --warmup " << p.warmup << " --scale-child '" << path << "'";
    FILE* child = popen(cmd.str().c_str(), "r");
    if (child == nullptr) kCli.fail("cannot start the measuring process", 1);
    char line[512] = {};
    const bool got = std::fgets(line, sizeof line, child) != nullptr;
    if (pclose(child) != 0 || !got) kCli.fail("the measuring process failed for " + path, 1);
    int side = 0, candidates = 0;
    double v[16];
    if (std::sscanf(line, "%d %lf %lf %lf %lf %lf %lf %lf %lf %lf %lf %lf %lf %lf %lf %lf %d %lf", &side, &v[0], &v[1],
                    &v[2], &v[3], &v[4], &v[5], &v[6], &v[7], &v[8], &v[9], &v[10], &v[11], &v[12], &v[13],
                    &v[14], &candidates, &v[15]) != 18)
      kCli.fail(std::string("unreadable measurement: ") + line, 1);
    if (first_step == 0) first_step = v[12];
    std::printf("| %.0f | %dx%d | %.1f | %.2f | %.2f | %.1f (%.1f) | %.1f (%.1f) | %.1f (%.1f) | %.1f (%.1f) | "
                "%.2f | %.2f | %.2f | %.2f | %.1f (%d) |\n",
                km2, side, side, v[0], v[1], v[2], v[3], v[4], v[5], v[6], v[7], v[8], v[9], v[10], v[12],
                v[12] / first_step, v[13], v[14], v[15], candidates);
    std::fflush(stdout);
    std::remove(path.c_str());
  }
  return 0;
}
}  // namespace

int main(int argc, char** argv) {
  const BenchParams p = parse_options(argc, argv);
  try {
    if (!p.scale_child.empty()) {
      scale_child(p);
      return 0;
    }
    if (p.scale) return scale_table(p);
  } catch (const std::exception& e) {
    kCli.fail(e.what(), 1);
  }
  std::shared_ptr<const aerloc::DescriptorGrid> grid;
  try {
    grid = std::make_shared<const aerloc::DescriptorGrid>(
        aerloc::DescriptorGrid::load(p.area_dir + "/grid.bin"));
  } catch (const std::exception& e) {
    kCli.fail(e.what(), 1);
  }
  aerloc::NorthUpRaster aerial;
  try {
    aerial = aerloc_bench::load_area_aerial(p.area_dir);
  } catch (const std::exception& e) {
    kCli.fail(e.what(), 1);
  }
  const std::vector<cv::Mat> frames = render_flight(aerial, p, p.warmup + p.steps);
  // The locked runs need the ~100 steps the converged flag waits for (ConfidenceCheckParams).
  const std::vector<cv::Mat> locked_frames = render_flight(aerial, p, 150 + p.steps);

  const int default_threads = cv::getNumThreads();
  std::vector<Run> runs;
  try {
    // One core, all stages in turn; OpenCV's own threads; the observation on a second thread,
    // with OpenCV single-threaded in each branch and, as the node runs it, with OpenCV's own.
    runs.push_back(run(p, grid, frames, 1, false));
    runs.push_back(run(p, grid, frames, default_threads, false));
    runs.push_back(run(p, grid, frames, 1, true));
    if (default_threads > 1) runs.push_back(run(p, grid, frames, default_threads, true));
  } catch (const std::exception& e) {
    kCli.fail(e.what(), 1);
  }

  std::printf("aerloc_bench: %d particles (fixed), %d timed steps after %d warm-up, %dx%d px frames "
              "covering %.1f m, %.1f m/s, OpenCV %s\n\n",
              p.particles, p.steps, p.warmup, p.image_px, p.image_px, p.footprint_m, p.speed_mps,
              CV_VERSION);
  std::printf("| stage (ms per step) |");
  for (const Run& r : runs) std::printf(" %s median | p90 |", r.label.c_str());
  std::printf("\n|---|");
  for (size_t n = 0; n < runs.size(); ++n) std::printf("---:|---:|");
  std::printf("\n");
  for (size_t k = 0; k < std::size(kRows); ++k) {
    std::printf("| %s |", kRows[k]);
    for (const Run& r : runs) {
      const Stats s = stats(r.stages[k]);
      std::printf(" %.2f | %.2f |", s.median, s.p90);
    }
    std::printf("\n");
  }
  std::printf("| resample, steps that resampled |");
  for (const Run& r : runs) {
    const Stats s = stats(r.resample_when_done);
    std::printf(" %.2f | %.2f |", s.median, s.p90);
  }
  std::printf("\n\nresampled in");
  for (const Run& r : runs)
    std::printf(" %zu/%d steps, odometry failed in %lld/%d (%s);", r.resample_when_done.size(),
                p.steps, static_cast<long long>(r.odometry_failures), p.warmup + p.steps - 1, r.label.c_str());
  std::printf("\n");

  std::printf("\nonce locked: the node's configuration (KLD sampling from %d particles, the network on a "
              "second thread, OpenCV's %d threads), started at the true pose, %zu frames; the steps after the "
              "first converged one, and those of them that follow a converged step (the flag drops now and "
              "then; thinning applies only while it is set):\n\n| measured frames once converged | first "
              "converged step | steps | deferred | particles | total step mean ms | median | p90 | steps after a "
              "converged one | their mean ms |\n|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n",
              aerloc::LocaliserParams{}.filter.initial_particles, default_threads, locked_frames.size());
  const int thinning_default = aerloc::MeasurementThinningParams{}.converged_every;
  std::vector<int> everies = {1};
  if (thinning_default != 1) everies.push_back(thinning_default);
  try {
    for (int every : everies) {
      const LockedRun r = run_locked(p, grid, locked_frames, flight_pose(aerial, p, 0), every);
      const Stats s = stats(r.total);
      std::printf("| one in %d%s | %d | %zu | %d | %d | %.2f | %.2f | %.2f | %zu | %.2f |\n", every,
                  every == thinning_default ? " (default)" : "", r.first_converged, r.total.size(), r.deferred,
                  r.particles, mean(r.total), s.median, s.p90, r.flagged.size(), mean(r.flagged));
    }
  } catch (const std::exception& e) {
    kCli.fail(e.what(), 1);
  }

  TempDir tmp(p.tmp_dir);
  std::printf("\nupdate stage with the demo grid (%dx%dx%d) stored as each dtype, 1 thread:\n\n",
              grid->width(), grid->height(), grid->orientations());
  std::printf("| grid dtype | in memory MB | update median ms | p90 |\n|---|---:|---:|---:|\n");
  try {
    for (aerloc::GridDtype dtype : kDtypes) {
      const auto g = as_dtype(*grid, dtype, tmp);
      const Stats s = stats(run(p, g, frames, 1, false).stages[3]);
      std::printf("| %s | %.2f | %.2f | %.2f |\n", aerloc::grid_dtype_name(dtype), g->data_bytes() / 1e6, s.median, s.p90);
    }
  } catch (const std::exception& e) {
    kCli.fail(e.what(), 1);
  }

  std::printf("\ngenerated %.0f km2 grids of random descriptors (D = 16); load = header checks + "
              "crc32 and non-finite check + mmap, best of %d; %d interpolations at random points, best of "
              "20:\n\n| grid | dtype | file MB | in memory MB | load ms, page cache warm | load ms, cold | "
              "%d interpolations ms |\n|---|---|---:|---:|---:|---:|---:|\n",
              p.large_km2, p.loads, p.particles, p.particles);
  try {
    for (const LargeGridLayout& layout : kLargeLayouts) {
      const aerloc::DescriptorGrid large = random_grid(p.large_km2, layout);
      for (aerloc::GridDtype dtype : kDtypes) {
        const LargeGridRow r = large_grid_row(large, dtype, p, tmp);
        std::printf("| %dx%dx%d, %.0f m | %s | %.1f | %.1f | %.2f | %.2f | %.2f |\n", large.width(),
                    large.height(), large.orientations(), layout.spacing_m,
                    aerloc::grid_dtype_name(dtype), r.file_mb, r.memory_mb, r.load_warm_ms,
                    r.load_cold_ms, r.interpolate_ms);
      }
    }
  } catch (const std::exception& e) {
    kCli.fail(e.what(), 1);
  }
  return 0;
}
