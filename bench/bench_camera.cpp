// Copyright aerloc authors.
//
// aerloc_bench_camera: time per frame of NadirRectifier::rectify (undistortion, rotation to
// nadir and resampling to the working resolution: an optional block average and one
// cv::remap) on raw 640 × 480 and 1280 × 720 frames of a calibrated camera with distortion,
// (a) at a steady attitude (maps cached) and (b) with roll and pitch changing every frame by
// more than the cache step (maps rebuilt each frame). Prints a Markdown table; issue 19's
// target is ≤ 2 ms per frame at 1280 × 720. Results: docs/camera.md.
#include <time.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "aerloc/nadir_rectifier.hpp"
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

}  // namespace

int main(int argc, char** argv) {
  int frames = 300;
  double altitude = 250;  // the 1280 × 720 frame then covers 216 m across its shorter side
  aerloc::NadirRectifierParams params;
  for (int a = 1; a < argc; ++a) {
    const std::string arg = argv[a];
    if (arg == "--help" || arg == "-h") {
      std::printf("usage: aerloc_bench_camera [--frames N] [--altitude M] [--working-px S] [--working-mpp M]\n"
                  "defaults: --frames %d --altitude %g --working-px %d --working-mpp %g\n",
                  frames, altitude, params.working_size.width, params.working_metres_per_pixel);
      return 0;
    }
    if (a + 1 >= argc) kCli.fail("option " + arg + " needs a value (see --help)", 2);
    const char* v = argv[++a];
    if (arg == "--frames") frames = kCli.count(arg, v, 10, 100000);
    else if (arg == "--altitude") altitude = kCli.number(arg, v, 1, 10000);
    else if (arg == "--working-px") params.working_size = cv::Size(kCli.count(arg, v, 16, 4096), 0);
    else if (arg == "--working-mpp") params.working_metres_per_pixel = kCli.number(arg, v, 0.01, 100);
    else kCli.fail("unknown option '" + arg + "' (see --help)", 2);
  }
  if (params.working_size.height == 0) params.working_size.height = params.working_size.width;
  cv::setNumThreads(1);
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
