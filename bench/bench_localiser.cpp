// Copyright aerloc authors.
//
// aerloc_bench: per-stage wall time of aerloc::Localiser::step on real inputs — the shipped
// image model, the demo grid and camera frames rendered from the demo aerial mosaic along a
// circular flight at 5 m/s — at a fixed particle count (min_particles = initial, so
// resampling never shrinks N). Prints a Markdown table of median and p90 per stage, with
// OpenCV single-threaded and at its default thread count. See bench/README.md.
#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <fstream>
#include <memory>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "aerloc/camera_view.hpp"
#include "aerloc/grid.hpp"
#include "aerloc/localiser.hpp"

namespace {

constexpr double kPi = 3.14159265358979323846;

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
};

[[noreturn]] void fail(const std::string& what, int code) {
  std::fprintf(stderr, "aerloc_bench: %s\n", what.c_str());
  std::exit(code);
}

int parse_count(const std::string& option, const char* text, int min) {
  errno = 0;
  char* end = nullptr;
  const long v = std::strtol(text, &end, 10);
  if (end == text || *end != '\0' || errno == ERANGE || v < min || v > 10000000)
    fail("bad value '" + std::string(text) + "' for " + option + " (need an integer >= " +
             std::to_string(min) + ")",
         2);
  return static_cast<int>(v);
}

BenchParams parse_options(int argc, char** argv) {
  BenchParams p;
  for (int a = 1; a < argc; ++a) {
    const std::string arg = argv[a];
    if (arg == "--help" || arg == "-h") {
      std::printf(
          "usage: aerloc_bench [--area DIR] [--model FILE] [--particles N] [--steps N] [--warmup N]\n"
          "defaults: --area %s --model %s --particles %d --steps %d --warmup %d\n",
          p.area_dir.c_str(), p.model.c_str(), p.particles, p.steps, p.warmup);
      std::exit(0);
    }
    if (a + 1 >= argc) fail("option " + arg + " needs a value (see aerloc_bench --help)", 2);
    const char* v = argv[++a];
    if (arg == "--area") p.area_dir = v;
    else if (arg == "--model") p.model = v;
    else if (arg == "--particles") p.particles = parse_count(arg, v, 1);
    else if (arg == "--steps") p.steps = parse_count(arg, v, 1);
    else if (arg == "--warmup") p.warmup = parse_count(arg, v, 0);
    else fail("unknown option '" + arg + "' (see aerloc_bench --help)", 2);
  }
  return p;
}

// Reads `geotransform` (a block list of six numbers) and `aerial` from area.yaml as
// python/train/area.py writes it; OpenCV's FileStorage rejects YAML without its own header.
aerloc::NorthUpRaster load_aerial(const std::string& area_dir) {
  const std::string yaml = area_dir + "/area.yaml";
  std::ifstream in(yaml);
  if (!in) fail("cannot read '" + yaml + "'", 1);
  std::vector<double> gt;
  std::string aerial, line;
  bool in_gt = false;
  while (std::getline(in, line)) {
    if (in_gt && line.rfind("- ", 0) == 0) {
      gt.push_back(std::strtod(line.c_str() + 2, nullptr));
      continue;
    }
    in_gt = line == "geotransform:";
    if (line.rfind("aerial:", 0) == 0) {
      std::istringstream value(line.substr(7));
      value >> aerial;
    }
  }
  if (gt.size() != 6 || !(gt[1] > 0) || gt[2] != 0 || gt[4] != 0 || gt[5] != -gt[1])
    fail("'" + yaml + "': no north-up geotransform (x0, gsd, 0, y0, 0, -gsd)", 1);
  if (aerial.empty()) fail("'" + yaml + "': no 'aerial' image", 1);
  aerloc::NorthUpRaster r;
  r.image = cv::imread(area_dir + "/" + aerial, cv::IMREAD_COLOR);
  if (r.image.empty()) fail("cannot read aerial mosaic '" + area_dir + "/" + aerial + "'", 1);
  r.x0 = gt[0];
  r.y0 = gt[3];
  r.gsd = gt[1];
  return r;
}

// A circle around the mosaic's centre, flown counter-clockwise at constant speed.
std::vector<cv::Mat> render_flight(const aerloc::NorthUpRaster& r, const BenchParams& p, int frames) {
  const double turn = p.turn_deg * kPi / 180.0;
  const double radius = p.speed_mps / turn;  // 1 s per frame
  const double cx = r.x0 + r.image.cols * r.gsd / 2, cy = r.y0 - r.image.rows * r.gsd / 2;
  std::vector<cv::Mat> out;
  for (int t = 0; t < frames; ++t) {
    const double angle = t * turn;  // position angle around the centre; heading = angle + 90°
    out.push_back(aerloc::render_camera_view(r, cx + radius * std::cos(angle), cy + radius * std::sin(angle),
                         angle + kPi / 2, p.image_px, p.footprint_m / p.image_px));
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
  int threads = 0;
};

const char* const kRows[] = {"embedding", "odometry", "predict", "update (+ normalise, estimate)",
                             "resample", "odometry + filter", "total step"};

Run run(const BenchParams& p, std::shared_ptr<const aerloc::DescriptorGrid> grid,
        const std::vector<cv::Mat>& frames, int threads) {
  cv::setNumThreads(threads);
  Run out;
  out.threads = cv::getNumThreads();
  aerloc::LocaliserParams lp;
  lp.embedder.model_path = p.model;
  lp.filter.initial_particles = p.particles;
  lp.filter.min_particles = p.particles;
  aerloc::Localiser localiser(lp, std::move(grid));
  out.stages.resize(std::size(kRows));
  const double mpp = p.footprint_m / p.image_px;
  for (size_t t = 0; t < frames.size(); ++t) {
    const aerloc::LocaliserResult r = localiser.step(frames[t], mpp, static_cast<int64_t>(t) * 1000000);
    if (r.estimate.particles != p.particles) fail("particle count changed: not a fixed-N benchmark", 1);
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

}  // namespace

int main(int argc, char** argv) {
  const BenchParams p = parse_options(argc, argv);
  std::shared_ptr<const aerloc::DescriptorGrid> grid;
  try {
    grid = std::make_shared<const aerloc::DescriptorGrid>(
        aerloc::DescriptorGrid::load(p.area_dir + "/grid.bin"));
  } catch (const std::exception& e) {
    fail(e.what(), 1);
  }
  const aerloc::NorthUpRaster aerial = load_aerial(p.area_dir);
  const std::vector<cv::Mat> frames = render_flight(aerial, p, p.warmup + p.steps);

  const int default_threads = cv::getNumThreads();
  std::vector<Run> runs;
  try {
    runs.push_back(run(p, grid, frames, 1));
    runs.push_back(run(p, grid, frames, default_threads));
  } catch (const std::exception& e) {
    fail(e.what(), 1);
  }

  std::printf("aerloc_bench: %d particles (fixed), %d timed steps after %d warm-up, %dx%d px frames "
              "covering %.1f m, %.1f m/s, OpenCV %s\n\n",
              p.particles, p.steps, p.warmup, p.image_px, p.image_px, p.footprint_m, p.speed_mps,
              CV_VERSION);
  std::printf("| stage (ms per step) |");
  for (const Run& r : runs) std::printf(" %d thread%s median | p90 |", r.threads, r.threads == 1 ? "" : "s");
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
    std::printf(" %zu/%d steps, odometry failed in %lld/%d (%d thread%s);", r.resample_when_done.size(),
                p.steps, static_cast<long long>(r.odometry_failures), p.warmup + p.steps - 1, r.threads,
                r.threads == 1 ? "" : "s");
  std::printf("\n");
  return 0;
}
