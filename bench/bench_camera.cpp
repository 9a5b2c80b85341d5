// Copyright aerloc authors.
//
// aerloc_bench_camera: time per frame of NadirRectifier::rectify (undistortion, rotation to
// nadir and resampling to the working resolution: an optional block average and one
// cv::remap) on raw 640 × 480 and 1280 × 720 frames of a calibrated camera with distortion,
// (a) at a steady attitude (maps cached) and (b) with roll and pitch changing every frame by
// more than the cache step (maps rebuilt each frame). Prints a Markdown table; issue 19's
// target is ≤ 2 ms per frame at 1280 × 720. Results: docs/camera.md.
//
// --tilt-sweep instead: what the odometry still measures on frames refused for the embedding.
// The evaluation's tilt camera (800 × 600, 90° across, no distortion) flies straight over the
// demo mosaic at a fixed tilt (roll, pitch or both, with a ±0.5° sway), its raw frames rendered
// by the homography of the flat ground; each is rectified as the node does (the odometry view
// beyond max_tilt_rad) and given to HomographyOdometry at the node's defaults, against the true
// motion.
//
// --tilt-walk instead: the evaluation's tilt walk (roll and pitch random walks within ±LIMIT°,
// LIMIT/5 per frame per axis, as train.sim.pinhole.attitude_walk) on the same camera, with the
// frames rectified by the true attitude, by the attitude from the frames (aerloc::VisualAttitude,
// the node's --visual-attitude) and as if level: the odometry against the true motion, the
// attitude's error, and the estimator's CPU time per frame.
#include <time.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <opencv2/core.hpp>
#include <random>
#include <string>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "aerloc/nadir_rectifier.hpp"
#include "aerloc/odometry.hpp"
#include "aerloc/visual_attitude.hpp"
#include "bench_area.hpp"
#include "bench_cli.hpp"

namespace {

const aerloc_bench::Cli kCli{"aerloc_bench_camera"};
constexpr double kDeg = 3.14159265358979323846 / 180.0;

double thread_cpu_ms() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return ts.tv_sec * 1e3 + ts.tv_nsec * 1e-6;
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}
double p90(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[static_cast<size_t>(0.9 * (v.size() - 1))];
}

// A camera of `size` with a 65° horizontal field of view and the barrel distortion of a
// typical small wide lens (k1 = −0.12, k2 = 0.03, slight decentring).
aerloc::CameraModel camera_of(const cv::Size& size) {
  aerloc::CameraModel m;
  const double f = size.width / 2.0 / std::tan(32.5 * kDeg);
  m.camera_matrix = cv::Matx33d(f, 0, size.width / 2.0 - 0.5 + 2.3, 0, f, size.height / 2.0 - 0.5 - 1.7, 0, 0, 1);
  m.distortion = (cv::Mat_<double>(1, 5) << -0.12, 0.03, 0.0008, -0.0005, 0.0);
  m.image_size = size;
  return m;
}

// Ry(pitch)·Rx(roll): body (forward, right, down) to the level frame of the same heading.
cv::Matx33d level_from_body(double roll, double pitch) {
  const double cr = std::cos(roll), sr = std::sin(roll), cp = std::cos(pitch), sp = std::sin(pitch);
  return cv::Matx33d(cp, 0, sp, 0, 1, 0, -sp, 0, cp) * cv::Matx33d(1, 0, 0, 0, cr, -sr, 0, sr, cr);
}

struct SweepParams {
  int frames = 60;          ///< per tilt and direction
  double altitude = 300;    ///< the evaluation's tilt camera at altitude factor 1
  double speed = 12;        ///< m per frame
  double turn_deg = 0.5;    ///< yaw change per frame
  double fov_deg = 90;      ///< across the 800-px width
  bool mask = true;         ///< false: the odometry is not told which pixels are blank
  bool attitude_input = true;  ///< false: every frame rectified as if level (no attitude message)
  int mask_margin_px = aerloc::HomographyOdometryParams{}.mask_margin_px;
  std::string area_dir = AERLOC_SOURCE_DIR "/demo";
};

// The raw frame of a pinhole camera without distortion at (x, y, yaw) in the map frame,
// `height` above flat ground: the homography from raw pixels to mosaic pixels (ray → body →
// level frame → ground → map → mosaic). Rays above the horizon are never sampled by the
// rectifier's working view; they are whatever the border reflection gives.
cv::Mat render_tilted(const aerloc::NorthUpRaster& r, const aerloc::CameraModel& camera, double x, double y,
                      double yaw, double height, double roll, double pitch) {
  const cv::Matx33d body_from_camera(0, -1, 0, 1, 0, 0, 0, 0, 1);  // image top = nose
  // Level ray (f, r, d) → ground (h·f/d, h·r/d) → map x = x + f·cos ψ + r·sin ψ,
  // y = y + f·sin ψ − r·cos ψ → mosaic col = (x − x0)/g − ½, row = (y0 − y)/g − ½.
  const double c = std::cos(yaw), s = std::sin(yaw), k = height / r.gsd;
  const double col0 = (x - r.x0) / r.gsd - 0.5, row0 = (r.y0 - y) / r.gsd - 0.5;
  const cv::Matx33d to_mosaic(k * c, k * s, col0, -k * s, k * c, row0, 0, 0, 1);
  const cv::Matx33d M =
      to_mosaic * level_from_body(roll, pitch) * body_from_camera * camera.camera_matrix.inv();
  cv::Mat raw;
  cv::warpPerspective(r.image, raw, cv::Mat(M), camera.image_size, cv::INTER_LINEAR | cv::WARP_INVERSE_MAP,
                      cv::BORDER_REFLECT);
  return raw;
}

// The flight of --tilt-walk and --tilt-sweep: straight through the mosaic's centre, heading 30°
// north of east, turning slowly; the true motion between consecutive frames.
struct SweepFlight {
  double x, y, yaw, last_x, last_y, last_yaw;
  SweepFlight(const aerloc::NorthUpRaster& mosaic, const SweepParams& p) : yaw(30 * kDeg) {
    const double cx = mosaic.x0 + mosaic.image.cols * mosaic.gsd / 2, cy = mosaic.y0 - mosaic.image.rows * mosaic.gsd / 2;
    x = cx - 0.5 * p.frames * p.speed * std::cos(yaw);
    y = cy - 0.5 * p.frames * p.speed * std::sin(yaw);
    last_x = x, last_y = y, last_yaw = yaw;
  }
  void advance(const SweepParams& p) {
    last_x = x, last_y = y, last_yaw = yaw;
    x += p.speed * std::cos(yaw);
    y += p.speed * std::sin(yaw);
    yaw += p.turn_deg * kDeg;
  }
  // The true motion from the previous frame in the body frame there: forward, left.
  std::pair<double, double> motion() const {
    const double dx = x - last_x, dy = y - last_y, c = std::cos(last_yaw), s = std::sin(last_yaw);
    return {c * dx + s * dy, -s * dx + c * dy};
  }
};

// The odometry's motions against the true ones.
struct OdometryScore {
  int pairs = 0, valid = 0, close = 0;  // close: within 1 m
  std::vector<double> errors;
  void add(const aerloc::OdometryResult& r, const std::pair<double, double>& truth) {
    ++pairs;
    if (!r.valid) return;
    ++valid;
    errors.push_back(std::hypot(r.forward_m - truth.first, r.left_m - truth.second));
    close += errors.back() <= 1.0;
  }
  std::string median_error() const { return errors.empty() ? "-" : std::to_string(median(errors)).substr(0, 4); }
};

// The evaluation's tilt camera: 800 × 600 px, fov_deg across, no distortion.
aerloc::CameraModel tilt_camera(const SweepParams& p) {
  aerloc::CameraModel camera;
  camera.image_size = cv::Size(800, 600);
  const double f = 400 / std::tan(p.fov_deg / 2 * kDeg);
  camera.camera_matrix = cv::Matx33d(f, 0, 399.5, 0, f, 299.5, 0, 0, 1);
  camera.distortion = cv::Mat::zeros(1, 5, CV_64F);
  return camera;
}

// The aerial mosaic both runs fly over (exit 1 when it cannot be read).
aerloc::NorthUpRaster sweep_mosaic(const SweepParams& p) {
  try {
    return aerloc_bench::load_area_aerial(p.area_dir);
  } catch (const std::exception& e) {
    kCli.fail(e.what(), 1);
  }
  return {};
}

// --tilt-walk: one row per source of the attitude.
int tilt_walk(const SweepParams& p, const aerloc::NadirRectifierParams& rp, double limit_deg) {
  const aerloc::NorthUpRaster mosaic = sweep_mosaic(p);
  const aerloc::CameraModel camera = tilt_camera(p);
  aerloc::GroundScale scale;
  scale.altitude_m = p.altitude;
  // The walk: N(0, limit/5) per frame and axis, reflected at ±limit (seeded).
  std::mt19937_64 rng(1);
  std::normal_distribution<double> step(0.0, limit_deg / 5 * kDeg);
  const double limit = limit_deg * kDeg;
  std::vector<aerloc::Attitude> walk{{0.0, 0.0}};
  const auto reflect = [limit](double a) { return std::clamp(a > limit ? 2 * limit - a : a < -limit ? -2 * limit - a : a, -limit, limit); };
  for (int k = 1; k < p.frames; ++k)
    walk.push_back({reflect(walk.back().roll_rad + step(rng)), reflect(walk.back().pitch_rad + step(rng))});
  std::printf("aerloc_bench_camera --tilt-walk: 800x600 px, %.0f° across, %.0f m above the demo mosaic, %d frames, "
              "%.1f m and %.1f° per frame, roll and pitch within ±%.0f° (%.1f° per frame and axis), working %dx%d px "
              "at %.2f m/px, OpenCV %s on 1 thread\n\n",
              p.fov_deg, p.altitude, p.frames, p.speed, p.turn_deg, limit_deg, limit_deg / 5,
              rp.working_size.width, rp.working_size.height, rp.working_metres_per_pixel, CV_VERSION);
  std::printf("| attitude | odometry valid %% | within 1 m %% | median error m | attitude error median ° | p90 ° | "
              "estimator CPU ms median | p90 |\n|---|---:|---:|---:|---:|---:|---:|---:|\n");
  for (const char* source : {"true (attitude_t)", "from the frames", "level (none)"}) {
    aerloc::NadirRectifier rectifier(camera, rp);
    aerloc::HomographyOdometry odometry;
    aerloc::VisualAttitude visual(camera);
    SweepFlight f(mosaic, p);
    OdometryScore score;
    std::vector<double> attitude_errors, cpu;
    for (int k = 0; k < p.frames; ++k, f.advance(p)) {
      const cv::Mat raw = render_tilted(mosaic, camera, f.x, f.y, f.yaw, p.altitude, walk[k].roll_rad, walk[k].pitch_rad);
      aerloc::Attitude used = walk[k];
      if (source[0] == 'f') {
        const double c0 = thread_cpu_ms();
        used = visual.update(raw).attitude;
        cpu.push_back(thread_cpu_ms() - c0);
      } else if (source[0] == 'l') {
        used = {0.0, 0.0};
      }
      attitude_errors.push_back(std::max(std::abs(used.roll_rad - walk[k].roll_rad),
                                         std::abs(used.pitch_rad - walk[k].pitch_rad)) / kDeg);
      const aerloc::RectifiedFrame w = rectifier.rectify(raw, used, scale);
      aerloc::OdometryResult r;
      if (w.image.empty())
        odometry.reset();
      else
        r = odometry.update(w.image, w.metres_per_pixel, w.valid_mask);
      if (k > 0) score.add(r, f.motion());
    }
    std::printf("| %s | %.1f | %.1f | %s | %.2f | %.2f | %s | %s |\n", source, 100.0 * score.valid / score.pairs,
                100.0 * score.close / score.pairs, score.median_error().c_str(),
                median(attitude_errors), p90(attitude_errors),
                cpu.empty() ? "-" : std::to_string(median(cpu)).substr(0, 5).c_str(),
                cpu.empty() ? "-" : std::to_string(p90(cpu)).substr(0, 5).c_str());
  }
  return 0;
}

// --tilt-sweep: one row per tilt and direction.
int tilt_sweep(const SweepParams& p, aerloc::NadirRectifierParams rp) {
  const aerloc::NorthUpRaster mosaic = sweep_mosaic(p);
  const aerloc::CameraModel camera = tilt_camera(p);
  aerloc::GroundScale scale;
  scale.altitude_m = p.altitude;
  aerloc::HomographyOdometryParams op;
  op.mask_margin_px = p.mask_margin_px;
  std::printf("aerloc_bench_camera --tilt-sweep: 800x600 px, %.0f° across, %.0f m above the demo mosaic, %d frames "
              "per row, %.0f m and %.1f° per frame, working %dx%d px at %.2f m/px, embedding limit %.0f°, odometry "
              "views up to %.0f° with coverage >= %.2f, odometry mask %s (margin %d px), %s\n\n",
              p.fov_deg, p.altitude, p.frames, p.speed, p.turn_deg, rp.working_size.width, rp.working_size.height,
              rp.working_metres_per_pixel, rp.max_tilt_rad / kDeg, rp.odometry_max_tilt_rad / kDeg,
              rp.odometry_min_coverage, p.mask ? "on" : "off", p.mask_margin_px,
              p.attitude_input ? "rectified with the true attitude" : "no attitude input: rectified as if level");
  std::printf("| tilt | direction | frames: embedding / odometry only / none | coverage mean | odometry valid %% | within 1 m %% | median error m | "
              "rectify CPU ms median |\n|---:|---|---|---:|---:|---:|---:|---:|\n");
  for (const double tilt_deg : {0.0, 10.0, 20.0, 25.0, 28.0, 30.0, 35.0, 40.0, 45.0, 50.0, 55.0, 60.0}) {
    for (const char* direction : {"roll", "pitch", "both"}) {
      const double t = tilt_deg * kDeg;
      // Both: equal roll and pitch giving this tilt (cos t = cos φ·cos θ).
      const double both = std::acos(std::sqrt(std::cos(t)));
      const double roll0 = direction[0] == 'r' ? t : direction[0] == 'p' ? 0.0 : both;
      const double pitch0 = direction[0] == 'p' ? t : direction[0] == 'r' ? 0.0 : both;
      aerloc::NadirRectifier rectifier(camera, rp);
      aerloc::HomographyOdometry odometry(op);
      SweepFlight f(mosaic, p);
      OdometryScore score;
      double coverage = 0;
      std::vector<double> cpu;
      int views[3] = {0, 0, 0};  // frames rectified for the embedding, for the odometry only, not at all
      for (int k = 0; k < p.frames; ++k, f.advance(p)) {
        const double sway = 0.5 * kDeg * std::sin(0.9 * k);
        const aerloc::Attitude attitude{roll0 + sway, pitch0 - sway};
        const cv::Mat raw = render_tilted(mosaic, camera, f.x, f.y, f.yaw, p.altitude, attitude.roll_rad, attitude.pitch_rad);
        const double c0 = thread_cpu_ms();
        const aerloc::RectifiedFrame w =
            rectifier.rectify(raw, p.attitude_input ? attitude : aerloc::Attitude{0.0, 0.0}, scale);
        cpu.push_back(thread_cpu_ms() - c0);
        coverage += w.coverage;
        ++views[w.usable() ? 0 : w.odometry_only() ? 1 : 2];
        aerloc::OdometryResult r;
        if (w.image.empty())
          odometry.reset();  // as Localiser::predict_only
        else
          r = odometry.update(w.image, w.metres_per_pixel, p.mask ? w.valid_mask : cv::Mat());
        if (k > 0) score.add(r, f.motion());
      }
      std::printf("| %.0f° | %s | %d / %d / %d | %.2f | %.1f | %.1f | %s | %.2f |\n", tilt_deg, direction, views[0],
                  views[1], views[2],
                  coverage / p.frames, 100.0 * score.valid / score.pairs, 100.0 * score.close / score.pairs,
                  score.median_error().c_str(), median(cpu));
    }
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  int frames = 300;
  double altitude = 250;  // the 1280 × 720 frame then covers 216 m across its shorter side
  aerloc::NadirRectifierParams params;
  bool sweep = false, walk = false;
  double walk_limit_deg = 20;
  bool frames_given = false, speed_given = false;
  SweepParams sp;
  for (int a = 1; a < argc; ++a) {
    const std::string arg = argv[a];
    if (arg == "--help" || arg == "-h") {
      std::printf("usage: aerloc_bench_camera [--frames N] [--altitude M] [--working-px S] [--working-mpp M]\n"
                  "       aerloc_bench_camera --tilt-sweep [--sweep-frames N] [--sweep-altitude M] [--sweep-fov-deg D] [--no-mask]\n"
                  "       aerloc_bench_camera --tilt-walk [--walk-limit-deg DEG] [--sweep-frames N] [--sweep-altitude M]\n"
                  "                           [--sweep-speed M] [--sweep-fov-deg D]\n"
                  "                           [--no-attitude]\n"
                  "                           [--mask-margin PX] [--odometry-max-tilt-deg DEG] [--odometry-min-coverage C]\n"
                  "defaults: --frames %d --altitude %g --working-px %d --working-mpp %g --sweep-frames %d\n"
                  "          --sweep-altitude %g --sweep-fov-deg %g --mask-margin %d --odometry-max-tilt-deg %g --odometry-min-coverage %g\n"
                  "--tilt-sweep: odometry on the rectified views of a tilted camera (see the source's head)\n"
                  "--tilt-walk: the odometry and the attitude with the attitude true, from the frames or level (default\n"
                  "             --walk-limit-deg %g --sweep-frames 300 --sweep-speed 4.5)\n",
                  frames, altitude, params.working_size.width, params.working_metres_per_pixel, sp.frames,
                  sp.altitude, sp.fov_deg, sp.mask_margin_px, params.odometry_max_tilt_rad / kDeg, params.odometry_min_coverage,
                  walk_limit_deg);
      return 0;
    }
    if (arg == "--tilt-sweep") {
      sweep = true;
      continue;
    }
    if (arg == "--tilt-walk") {
      walk = true;
      continue;
    }
    if (arg == "--no-mask") {
      sp.mask = false;
      continue;
    }
    if (arg == "--no-attitude") {
      sp.attitude_input = false;
      continue;
    }
    if (a + 1 >= argc) kCli.fail("option " + arg + " needs a value (see --help)", 2);
    const char* v = argv[++a];
    if (arg == "--frames") frames = kCli.count(arg, v, 10, 100000);
    else if (arg == "--altitude") altitude = kCli.number(arg, v, 1, 10000);
    else if (arg == "--working-px") params.working_size = cv::Size(kCli.count(arg, v, 16, 4096), 0);
    else if (arg == "--working-mpp") params.working_metres_per_pixel = kCli.number(arg, v, 0.01, 100);
    else if (arg == "--sweep-frames") sp.frames = kCli.count(arg, v, 2, 100000), frames_given = true;
    else if (arg == "--sweep-speed") sp.speed = kCli.number(arg, v, 0, 100), speed_given = true;
    else if (arg == "--walk-limit-deg") walk_limit_deg = kCli.number(arg, v, 0, 40);
    else if (arg == "--sweep-altitude") sp.altitude = kCli.number(arg, v, 1, 10000);
    else if (arg == "--sweep-fov-deg") sp.fov_deg = kCli.number(arg, v, 10, 170);
    else if (arg == "--mask-margin") sp.mask_margin_px = kCli.count(arg, v, 0, 200);
    else if (arg == "--odometry-max-tilt-deg") params.odometry_max_tilt_rad = kCli.number(arg, v, 0, 89) * kDeg;
    else if (arg == "--odometry-min-coverage") params.odometry_min_coverage = kCli.number(arg, v, 0.001, 1);
    else kCli.fail("unknown option '" + arg + "' (see --help)", 2);
  }
  if (params.working_size.height == 0) params.working_size.height = params.working_size.width;
  cv::setNumThreads(1);
  if (sweep && walk) kCli.fail("--tilt-sweep and --tilt-walk are two different runs", 2);
  if (sweep) return tilt_sweep(sp, params);
  if (walk) {
    // The evaluation's flights: 3.5–5 m per frame over a few hundred frames.
    if (!frames_given) sp.frames = 300;
    if (!speed_given) sp.speed = 4.5;
    return tilt_walk(sp, params, walk_limit_deg);
  }
  std::printf("aerloc_bench_camera: %d frames, BGR, 65° horizontal field of view, k1 = -0.12, "
              "altitude %.0f m, working frame %dx%d px at %.2f m/px, OpenCV %s on 1 thread\n\n",
              frames, altitude, params.working_size.width, params.working_size.height,
              params.working_metres_per_pixel, CV_VERSION);
  std::printf("| raw frame | attitude | status | raw m/px | block | wall ms/frame median | p90 | "
              "CPU ms/frame median |\n|---|---|---|---:|---:|---:|---:|---:|\n");
  for (const cv::Size size : {cv::Size(640, 480), cv::Size(1280, 720)}) {
    const aerloc::CameraModel camera = camera_of(size);
    cv::Mat raw(size, CV_8UC3);
    cv::randu(raw, cv::Scalar::all(0), cv::Scalar::all(255));
    aerloc::GroundScale scale;
    scale.altitude_m = altitude;
    for (const bool steady : {true, false}) {
      aerloc::NadirRectifier rectifier(camera, params);
      std::vector<double> wall, cpu;
      aerloc::RectifyStatus status = aerloc::RectifyStatus::kOk;
      for (int t = 0; t < frames + 5; ++t) {
        // Changing: a ±5° sway, > 0.3° per frame (6× the cache step): every frame rebuilds.
        const aerloc::Attitude attitude =
            steady ? aerloc::Attitude{2 * kDeg, -3 * kDeg}
                   : aerloc::Attitude{5 * kDeg * std::sin(0.07 * t), 5 * kDeg * std::cos(0.05 * t)};
        const auto t0 = std::chrono::steady_clock::now();
        const double c0 = thread_cpu_ms();
        const aerloc::RectifiedFrame w = rectifier.rectify(raw, attitude, scale);
        const double c = thread_cpu_ms() - c0;
        const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
        if (w.status != aerloc::RectifyStatus::kOk) status = w.status;
        if (t < 5) continue;  // warm-up
        wall.push_back(ms);
        cpu.push_back(c);
      }
      const double raw_mpp = altitude / camera.fx();
      const int block = std::max(1, static_cast<int>(std::floor(params.working_metres_per_pixel / raw_mpp)));
      std::printf("| %dx%d | %s | %s | %.3f | %d | %.3f | %.3f | %.3f |\n", size.width, size.height,
                  steady ? "steady (maps cached)" : "changing every frame (maps rebuilt)",
                  aerloc::to_string(status), raw_mpp, block, median(wall), p90(wall), median(cpu));
    }
  }
  double load[3] = {0, 0, 0};
  getloadavg(load, 3);
  std::printf("\nload average at the end %.1f (1 min)\n", load[0]);
  return 0;
}
