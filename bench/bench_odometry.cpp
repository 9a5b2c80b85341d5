// Copyright aerloc authors.
//
// aerloc_bench_odometry: accuracy and time per frame of the two visual odometries,
// HomographyOdometry (ORB descriptors + Hamming matching + RANSAC homography) and FlowOdometry
// (ORB keypoints + pyramidal Lucas–Kanade + RANSAC similarity), on the same simulated flights
// over the demo aerial mosaic, against the true motion. Prints a Markdown table. See
// docs/odometry.md; --sweep runs the resolution sweep of docs/camera.md instead (96 px to
// 1280 × 720 frames of one ground footprint).
#include <time.h>

#include <algorithm>
#include <chrono>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <random>
#include <string>
#include <vector>

#include "aerloc/camera_view.hpp"
#include "aerloc/flow_odometry.hpp"
#include "aerloc/odometry.hpp"
#include "bench_area.hpp"
#include "bench_cli.hpp"

namespace {

const aerloc_bench::Cli kCli{"aerloc_bench_odometry"};

constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180.0;

/// What is benchmarked; defaults as in docs/odometry.md.
struct BenchParams {
  std::string area_dir = AERLOC_SOURCE_DIR "/demo";  ///< area.yaml and its aerial mosaic
  int frames = 300;      ///< frames per flight (frames − 1 pairs)
  int image_px = 128;    ///< camera frame side, pixels (the node's)
  double gsd = 0.9;      ///< camera ground sample distance at the nominal height, m/px
  unsigned seed = 1;     ///< flights and photometric noise
  aerloc::FlowOdometryParams flow;  ///< --flow-* options override its defaults
  /// Both odometries' working size when given (--odo-min-side, --odo-max-side; 0 = unbounded);
  /// otherwise each keeps its params' default.
  aerloc::HomographyOdometryParams homography;
  /// --sweep: the resolution sweep (docs/camera.md) instead of the flight table.
  bool sweep = false;
};

/// The simulated camera: frame size and ground sample distance at the nominal height.
struct Camera {
  cv::Size size;
  double gsd;
};

/// A simulated flight: one frame per second.
struct Scenario {
  const char* name;
  double speed_min, speed_max;  ///< ground speed, m/s, uniform per frame
  double turn_deg;              ///< yaw change per frame: exactly this (circle) or uniform ±
  bool random_turn;
  double altitude_step;  ///< relative height change per frame, uniform ± (clamped to ×0.8–1.25)
  double noise_sigma;  ///< > 0: per-frame gain 0.9–1.1, offset ±10 and Gaussian noise of this σ
  double blur_sigma;   ///< > 0: Gaussian blur of this σ (px), as train.appearance's "blur"
  int jpeg_quality = 0;  ///< > 0: JPEG-compressed at this quality after the noise
};

const Scenario kScenarios[] = {
    {"circle, 5 m/s, 1.5°/frame (aerloc_bench's flight)", 5, 5, 1.5, false, 0, 0, 0},
    {"manoeuvring: 5–15 m/s, ±6°/frame, height ±3 %/frame", 5, 15, 6, true, 0.03, 0, 0},
    {"manoeuvring + photometric noise σ 3", 5, 15, 6, true, 0.03, 3, 0},
    {"manoeuvring + blur σ 2.5 px (docs/evaluation.md's blur)", 5, 15, 6, true, 0.03, 0, 2.5},
    {"fast: 15–30 m/s, ±10°/frame, height ±5 %/frame, noise σ 6", 15, 30, 10, true, 0.05, 6, 0},
};

// The resolution sweep (--sweep): the same ground footprint (the node's 115.2 m across the
// shorter side) seen by cameras of these sizes, on two flights: manoeuvring, and manoeuvring
// with the JPEG 70 and noise under which issue 19 measured 96-px odometry failing on 38% of
// frames.
const cv::Size kSweepSizes[] = {{96, 96}, {128, 128}, {256, 256}, {640, 480}, {1280, 720}};
const Scenario kSweepScenarios[] = {
    {"manoeuvring", 5, 15, 6, true, 0.03, 0, 0, 0},
    {"manoeuvring + noise σ 3 + JPEG 70", 5, 15, 6, true, 0.03, 3, 0, 70},
};

struct Pose {
  double x, y, yaw, gsd;
};

using Clock = std::chrono::steady_clock;

// CPU time of the calling thread, ms: with OpenCV on one thread this is the work itself, and it
// does not count the time other processes on a shared machine take the core away.
double thread_cpu_ms() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return ts.tv_sec * 1e3 + ts.tv_nsec * 1e-6;
}

BenchParams parse_options(int argc, char** argv) {
  BenchParams p;
  for (int a = 1; a < argc; ++a) {
    const std::string arg = argv[a];
    if (arg == "--help" || arg == "-h") {
      std::printf(
          "usage: aerloc_bench_odometry [--area DIR] [--frames N] [--size PX] [--gsd M] [--seed S]\n"
          "                             [--flow-features N] [--flow-orb-levels N] [--flow-window PX]\n"
          "                             [--flow-lk-levels N] [--flow-iterations N]\n"
          "                             [--odo-min-side PX] [--odo-max-side PX] [--sweep]\n"
          "defaults: --area %s --frames %d --size %d --gsd %g --seed %u\n"
          "          --flow-features %d --flow-orb-levels %d --flow-window %d --flow-lk-levels %d\n"
          "          --flow-iterations %d (FlowOdometryParams)\n"
          "          --odo-min-side %d / %d --odo-max-side %d / %d (OdometryResolution of homography /\n"
          "          flow; an option sets both; 0 = unbounded)\n"
          "--sweep: frames of 96x96 to 1280x720 px covering --size x --gsd metres across their\n"
          "         shorter side, instead of the flight table (docs/camera.md)\n",
          p.area_dir.c_str(), p.frames, p.image_px, p.gsd, p.seed, p.flow.orb_features,
          p.flow.orb_levels, p.flow.lk_window_px, p.flow.lk_levels, p.flow.lk_max_iterations,
          p.homography.resolution.min_side_px, p.flow.resolution.min_side_px,
          p.homography.resolution.max_side_px, p.flow.resolution.max_side_px);
      std::exit(0);
    }
    if (arg == "--sweep") {
      p.sweep = true;
      continue;
    }
    if (a + 1 >= argc) kCli.fail("option " + arg + " needs a value (see aerloc_bench_odometry --help)", 2);
    const char* v = argv[++a];
    if (arg == "--area") p.area_dir = v;
    else if (arg == "--frames") p.frames = kCli.count(arg, v, 2, 100000);
    else if (arg == "--size") p.image_px = kCli.count(arg, v, 16, 4096);
    else if (arg == "--gsd") p.gsd = kCli.number(arg, v, 0.01, 100);
    else if (arg == "--seed") p.seed = static_cast<unsigned>(kCli.number(arg, v, 0, 4e9, true));
    else if (arg == "--flow-features") p.flow.orb_features = kCli.count(arg, v, 1, 100000);
    else if (arg == "--flow-orb-levels") p.flow.orb_levels = kCli.count(arg, v, 1, 16);
    else if (arg == "--flow-window") p.flow.lk_window_px = kCli.count(arg, v, 3, 101);
    else if (arg == "--flow-lk-levels") p.flow.lk_levels = kCli.count(arg, v, 0, 8);
    else if (arg == "--flow-iterations") p.flow.lk_max_iterations = kCli.count(arg, v, 1, 1000);
    else if (arg == "--odo-min-side")
      p.homography.resolution.min_side_px = p.flow.resolution.min_side_px = kCli.count(arg, v, 0, 4096);
    else if (arg == "--odo-max-side")
      p.homography.resolution.max_side_px = p.flow.resolution.max_side_px = kCli.count(arg, v, 0, 4096);
    else kCli.fail("unknown option '" + arg + "' (see aerloc_bench_odometry --help)", 2);
  }
  return p;
}

// The poses of a flight over the mosaic, starting at its centre heading east; when it gets
// close to the edge it turns towards the centre at the scenario's full turn rate, so that the
// frames never leave the mosaic.
std::vector<Pose> fly(const aerloc::NorthUpRaster& r, const Scenario& s, const BenchParams& p,
                      const Camera& camera, std::mt19937& rng) {
  const double cx = r.x0 + r.image.cols * r.gsd / 2, cy = r.y0 - r.image.rows * r.gsd / 2;
  const double half = std::min(r.image.cols, r.image.rows) * r.gsd / 2;
  // Frame half-diagonal at the highest altitude, plus one step.
  const double margin =
      1.25 * std::hypot(camera.size.width, camera.size.height) / 2 * camera.gsd + s.speed_max;
  if (half - margin < s.speed_max) kCli.fail("the mosaic is too small for these frames", 1);
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  std::vector<Pose> poses;
  // The circle is aerloc_bench's: around the centre, radius = speed / turn.
  Pose q{cx, cy, 0, camera.gsd};
  if (!s.random_turn) q = {cx + s.speed_min / (s.turn_deg * kDeg), cy, kPi / 2, camera.gsd};
  double height = 1.0;
  for (int t = 0; t < p.frames; ++t) {
    poses.push_back(q);
    const double speed = s.speed_min + (s.speed_max - s.speed_min) * 0.5 * (unit(rng) + 1.0);
    double turn = s.turn_deg * kDeg;
    if (s.random_turn) {
      turn *= unit(rng);
      const double ex = q.x - cx, ey = q.y - cy;
      if (std::hypot(ex, ey) > half - margin) {
        // Steer towards the centre.
        const double to_centre = std::atan2(-ey, -ex);
        const double off = std::remainder(to_centre - q.yaw, 2 * kPi);
        turn = std::copysign(std::min(std::abs(off), s.turn_deg * kDeg), off);
      }
    }
    q.x += speed * std::cos(q.yaw);
    q.y += speed * std::sin(q.yaw);
    q.yaw = std::remainder(q.yaw + turn, 2 * kPi);
    height = std::clamp(height * (1.0 + s.altitude_step * unit(rng)), 0.8, 1.25);
    q.gsd = camera.gsd * height;
  }
  return poses;
}

std::vector<cv::Mat> render(const aerloc::NorthUpRaster& r, const std::vector<Pose>& poses,
                            const Scenario& s, const Camera& camera, unsigned seed) {
  cv::RNG rng(seed);
  std::vector<cv::Mat> frames;
  std::vector<uchar> jpeg;
  for (const Pose& q : poses) {
    cv::Mat f = aerloc::render_camera_view(r, q.x, q.y, q.yaw, camera.size, q.gsd);
    if (s.blur_sigma > 0) cv::GaussianBlur(f, f, cv::Size(), s.blur_sigma);
    if (s.noise_sigma > 0) {
      cv::Mat noisy;
      f.convertTo(noisy, CV_32F, rng.uniform(0.9, 1.1), rng.uniform(-10.0, 10.0));
      cv::Mat noise(noisy.size(), noisy.type());
      rng.fill(noise, cv::RNG::NORMAL, 0.0, s.noise_sigma);
      noisy += noise;
      noisy.convertTo(f, CV_8U);  // saturating
    }
    if (s.jpeg_quality > 0) {
      cv::imencode(".jpg", f, jpeg, {cv::IMWRITE_JPEG_QUALITY, s.jpeg_quality});
      f = cv::imdecode(jpeg, cv::IMREAD_COLOR);
    }
    frames.push_back(f);
  }
  return frames;
}

struct Quantiles {
  double median = 0, p90 = 0, p95 = 0;
};

Quantiles quantiles(std::vector<double> v) {
  if (v.empty()) return {};
  std::sort(v.begin(), v.end());
  auto at = [&](double q) { return v[static_cast<size_t>(std::lround(q * (v.size() - 1)))]; };
  return {at(0.5), at(0.9), at(0.95)};
}

struct Row {
  int pairs = 0, valid = 0, gross = 0;
  std::vector<double> translation_error, yaw_error_deg, ms_one_thread, ms_default_threads;
  std::vector<double> cpu_ms_one_thread;  // CPU time of the calling thread
};

// Valid estimates further than this from the truth are counted as gross errors: the filter
// would take them as good (its odometry noise is a few metres and degrees).
constexpr double kGrossMetres = 3.0, kGrossDeg = 2.0;

// The true motion from pose a to pose b in the body frame at a (docs/conventions.md), and the
// estimate's errors: translation (m) and |yaw| (degrees).
void add_errors(const aerloc::OdometryResult& r, const Pose& a, const Pose& b, Row* row) {
  ++row->pairs;
  if (!r.valid) return;
  ++row->valid;
  const double dx = b.x - a.x, dy = b.y - a.y;
  const double forward = std::cos(a.yaw) * dx + std::sin(a.yaw) * dy;
  const double left = -std::sin(a.yaw) * dx + std::cos(a.yaw) * dy;
  const double dyaw = std::remainder(b.yaw - a.yaw, 2 * kPi);
  const double e = std::hypot(r.forward_m - forward, r.left_m - left);
  const double ey = std::abs(std::remainder(r.dyaw_rad - dyaw, 2 * kPi)) / kDeg;
  row->translation_error.push_back(e);
  row->yaw_error_deg.push_back(ey);
  if (e > kGrossMetres || ey > kGrossDeg) ++row->gross;
}

// Both odometries on the same frames, one after the other on each frame, so that both see
// the same machine load (this machine is shared); once with OpenCV on one thread, once at its
// default thread count. The estimates do not depend on the thread count: errors are taken
// from the one-thread pass.
void measure(const BenchParams& p, const std::vector<cv::Mat>& frames, const std::vector<Pose>& poses,
             const std::vector<int>& thread_counts, Row* homography_row, Row* flow_row) {
  for (int threads : thread_counts) {
    cv::setNumThreads(threads);
    aerloc::HomographyOdometry homography(p.homography);
    aerloc::FlowOdometry flow(p.flow);
    for (size_t t = 0; t < frames.size(); ++t) {
      auto t0 = Clock::now();
      double c0 = thread_cpu_ms();
      const aerloc::OdometryResult h = homography.update(frames[t], poses[t].gsd);
      const double h_cpu = thread_cpu_ms() - c0;
      const double h_ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
      t0 = Clock::now();
      c0 = thread_cpu_ms();
      const aerloc::OdometryResult f = flow.update(frames[t], poses[t].gsd);
      const double f_cpu = thread_cpu_ms() - c0;
      const double f_ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
      if (t == 0) continue;  // nothing to compare with; not timed either
      if (threads == 1) {
        homography_row->cpu_ms_one_thread.push_back(h_cpu);
        flow_row->cpu_ms_one_thread.push_back(f_cpu);
      }
      (threads == 1 ? homography_row->ms_one_thread : homography_row->ms_default_threads).push_back(h_ms);
      (threads == 1 ? flow_row->ms_one_thread : flow_row->ms_default_threads).push_back(f_ms);
      if (threads != 1) continue;
      add_errors(h, poses[t - 1], poses[t], homography_row);
      add_errors(f, poses[t - 1], poses[t], flow_row);
    }
  }
}

}  // namespace

// --sweep: one row per frame size, flight and odometry; OpenCV on one thread.
void sweep(const aerloc::NorthUpRaster& mosaic, const BenchParams& p) {
  const double footprint = p.image_px * p.gsd;
  std::printf("resolution sweep: %d frames per flight, frames covering %.1f m across their shorter "
              "side, seed %u, odometry working size: shorter side in [%d, %d] px (homography), "
              "[%d, %d] px (flow) (0 = unbounded), OpenCV on 1 thread\n\n",
              p.frames, footprint, p.seed, p.homography.resolution.min_side_px,
              p.homography.resolution.max_side_px, p.flow.resolution.min_side_px,
              p.flow.resolution.max_side_px);
  std::printf("| frame px | m/px | flight | odometry | valid %% | translation error median m | p95 | "
              "yaw error median ° | p95 | gross errors %% | CPU ms/frame median | p90 |\n"
              "|---|---:|---|---|---:|---:|---:|---:|---:|---:|---:|---:|\n");
  for (const cv::Size& size : kSweepSizes) {
    const Camera camera{size, footprint / std::min(size.width, size.height)};
    unsigned scenario_seed = 1000 * p.seed + 100;
    for (const Scenario& s : kSweepScenarios) {
      // The same flight (poses) at every size: the seed depends on the scenario only.
      std::mt19937 rng(++scenario_seed);
      const std::vector<Pose> poses = fly(mosaic, s, p, camera, rng);
      const std::vector<cv::Mat> frames = render(mosaic, poses, s, camera, scenario_seed);
      Row rows[2];
      measure(p, frames, poses, {1}, &rows[0], &rows[1]);
      const char* names[] = {"homography", "flow"};
      for (int k = 0; k < 2; ++k) {
        const Row& r = rows[k];
        const Quantiles te = quantiles(r.translation_error), ye = quantiles(r.yaw_error_deg);
        const Quantiles c1 = quantiles(r.cpu_ms_one_thread);
        std::printf("| %dx%d | %.3f | %s | %s | %.1f | %.2f | %.2f | %.2f | %.2f | %.1f | %.2f | %.2f |\n",
                    size.width, size.height, camera.gsd, s.name, names[k], 100.0 * r.valid / r.pairs,
                    te.median, te.p95, ye.median, ye.p95, 100.0 * r.gross / r.pairs, c1.median, c1.p90);
        std::fflush(stdout);
      }
    }
  }
}

int main(int argc, char** argv) {
  const BenchParams p = parse_options(argc, argv);
  aerloc::NorthUpRaster mosaic;
  try {
    mosaic = aerloc_bench::load_area_aerial(p.area_dir);
  } catch (const std::exception& e) {
    kCli.fail(e.what(), 1);
  }
  if (p.sweep) {
    sweep(mosaic, p);
    return 0;
  }
  const int default_threads = cv::getNumThreads();
  const Camera camera{cv::Size(p.image_px, p.image_px), p.gsd};
  std::printf("aerloc_bench_odometry: %d frames per flight, %dx%d px BGR frames at %.2f m/px over %s, "
              "one frame per second, seed %u, OpenCV %s (default %d threads); flow: %d ORB features, "
              "%d ORB levels, %d px LK window, %d LK levels, %d iterations\n\n",
              p.frames, p.image_px, p.image_px, p.gsd, p.area_dir.c_str(), p.seed, CV_VERSION,
              default_threads, p.flow.orb_features, p.flow.orb_levels, p.flow.lk_window_px,
              p.flow.lk_levels, p.flow.lk_max_iterations);
  std::printf("| flight | odometry | valid %% | translation error median m | p95 | yaw error median ° | "
              "p95 | gross errors %% | CPU ms/frame 1 thread median | p90 | wall ms/frame 1 thread median | "
              "wall ms/frame %d threads median |\n"
              "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n",
              default_threads);
  unsigned scenario_seed = 1000 * p.seed;
  for (const Scenario& s : kScenarios) {
    // Each flight its own seed: adding a scenario leaves the others' frames as they were.
    std::mt19937 rng(++scenario_seed);
    const std::vector<Pose> poses = fly(mosaic, s, p, camera, rng);
    const std::vector<cv::Mat> frames = render(mosaic, poses, s, camera, scenario_seed);
    Row rows[2];
    measure(p, frames, poses, {1, default_threads}, &rows[0], &rows[1]);
    const char* names[] = {"homography", "flow"};
    for (int k = 0; k < 2; ++k) {
      const Row& r = rows[k];
      const Quantiles te = quantiles(r.translation_error), ye = quantiles(r.yaw_error_deg);
      const Quantiles c1 = quantiles(r.cpu_ms_one_thread), t1 = quantiles(r.ms_one_thread);
      const Quantiles tn = quantiles(r.ms_default_threads);
      std::printf("| %s | %s | %.1f | %.2f | %.2f | %.2f | %.2f | %.1f | %.2f | %.2f | %.2f | %.2f |\n",
                  s.name, names[k], 100.0 * r.valid / r.pairs, te.median, te.p95, ye.median, ye.p95,
                  100.0 * r.gross / r.pairs, c1.median, c1.p90, t1.median, tn.median);
    }
  }
  double load[3] = {0, 0, 0};
  getloadavg(load, 3);
  std::printf("\nerrors over the valid estimates; gross errors: valid but > %.0f m or > %.0f° off, "
              "as %% of all pairs; load average at the end %.1f (1 min), %.1f (5 min)\n",
              kGrossMetres, kGrossDeg, load[0], load[1]);
  return 0;
}
