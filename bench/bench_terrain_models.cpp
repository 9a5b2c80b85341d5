// Copyright aerloc authors.
//
// aerloc_bench_terrain: wall time of one measurement update of the second paper's models
// (issue 7) — BriefMeasurementModel and ClassCountMeasurementModel on terrain sums and on object
// counts — at a fixed particle count, particles spread uniformly over the map (global
// localisation) or concentrated around one pose (tracking). The map is a .tmap file (--tmap) or
// a synthetic patchwork of class rectangles with one building object per building rectangle.
// The camera observation is what a perfect classifier would see at the map's centre. Prints a
// Markdown table of median and p90.
//
// Then the paper's §V.A experiment, when the area (--area, default demo/) has a terrain.tmap and
// the shipped models exist: camera frames rendered from the area's aerial mosaic at random
// ground-truth poses go through the terrain classifier and the object detector, and each model's
// weight at the true pose is compared with its weights at random poses. See bench/README.md.
#include <time.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <fstream>
#include <functional>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "aerloc/brief_measurement_model.hpp"
#include "aerloc/camera_view.hpp"
#include "aerloc/class_count_measurement_model.hpp"
#include "aerloc/object_detector.hpp"
#include "aerloc/terrain_classifier.hpp"
#include "aerloc/terrain_map.hpp"
#include "bench_area.hpp"
#include "bench_cli.hpp"

namespace {

const aerloc_bench::Cli kCli{"aerloc_bench_terrain"};

constexpr double kPi = 3.14159265358979323846;

/// What is benchmarked; defaults as in bench/README.md.
struct BenchParams {
  std::string tmap;            ///< a terrain map file; empty: the synthetic map
  double km2 = 4.0;            ///< synthetic map area (square)
  double cell_m = 0.9;         ///< synthetic map cell (the map rasters' ground sample distance)
  int particles = 20000;       ///< N (the paper's initial count, the most expensive step)
  int repeats = 50;            ///< timed updates per row (after 3 untimed)
  int pairs = 256;             ///< BRIEF pairs (BriefMeasurementModelParams default)
  int lattice = 16;            ///< class-count lattice G (default: the camera's cells per side)
  int cells = 16;              ///< camera cells per side (128 px at stride 8)
  double footprint_m = 115.2;  ///< camera footprint
  std::string area_dir = AERLOC_SOURCE_DIR "/demo";  ///< area.yaml, aerial mosaic, terrain.tmap
  std::string terrain_model = AERLOC_SOURCE_DIR "/models/terrain.onnx";
  std::string detector_model = AERLOC_SOURCE_DIR "/models/detector.onnx";
  int poses = 40;              ///< ground-truth poses of the §V.A experiment
  int random_poses = 500;      ///< random poses each true pose is compared with
};

using Clock = std::chrono::steady_clock;

BenchParams parse_options(int argc, char** argv) {
  BenchParams p;
  for (int a = 1; a < argc; ++a) {
    const std::string arg = argv[a];
    if (arg == "--help" || arg == "-h") {
      std::printf(
          "usage: aerloc_bench_terrain [--tmap FILE] [--km2 A] [--cell-m M] [--particles N] [--repeats N]\n"
          "                            [--pairs N] [--lattice G] [--cells N] [--footprint-m M]\n"
          "                            [--area DIR] [--terrain-model FILE] [--detector-model FILE]\n"
          "                            [--poses N] [--random-poses N]\n"
          "defaults: synthetic map of --km2 %g at --cell-m %g, --particles %d --repeats %d --pairs %d\n"
          "          --lattice %d --cells %d --footprint-m %g\n"
          "          --area %s --terrain-model %s\n          --detector-model %s --poses %d --random-poses %d\n",
          p.km2, p.cell_m, p.particles, p.repeats, p.pairs, p.lattice, p.cells, p.footprint_m, p.area_dir.c_str(),
          p.terrain_model.c_str(), p.detector_model.c_str(), p.poses, p.random_poses);
      std::exit(0);
    }
    if (a + 1 >= argc) kCli.fail("option " + arg + " needs a value (see aerloc_bench_terrain --help)", 2);
    const char* v = argv[++a];
    if (arg == "--tmap") p.tmap = v;
    else if (arg == "--km2") p.km2 = kCli.number(arg, v, 0.01, 1000);
    else if (arg == "--cell-m") p.cell_m = kCli.number(arg, v, 0.1, 100);
    else if (arg == "--particles") p.particles = kCli.count(arg, v, 1, 10000000);
    else if (arg == "--repeats") p.repeats = kCli.count(arg, v, 1, 100000);
    else if (arg == "--pairs") p.pairs = kCli.count(arg, v, 1, 100000);
    else if (arg == "--lattice") p.lattice = kCli.count(arg, v, 1, 1000);
    else if (arg == "--cells") p.cells = kCli.count(arg, v, 1, 1000);
    else if (arg == "--footprint-m") p.footprint_m = kCli.number(arg, v, 1, 10000);
    else if (arg == "--area") p.area_dir = v;
    else if (arg == "--terrain-model") p.terrain_model = v;
    else if (arg == "--detector-model") p.detector_model = v;
    else if (arg == "--poses") p.poses = kCli.count(arg, v, 1, 100000);
    else if (arg == "--random-poses") p.random_poses = kCli.count(arg, v, 1, 10000000);
    else kCli.fail("unknown option '" + arg + "' (see aerloc_bench_terrain --help)", 2);
  }
  return p;
}

// Road everywhere, overlaid with rectangles 10–40 m across of the five classes (one per
// 800 m²), one building object at the centre of each building rectangle.
aerloc::TerrainMap synthetic_map(const BenchParams& p) {
  const int n = static_cast<int>(std::lround(std::sqrt(p.km2) * 1000.0 / p.cell_m));
  std::vector<uint8_t> cls(static_cast<size_t>(n) * n, 1);
  std::vector<aerloc::MapObject> objects;
  const std::array<double, 6> gt{500000.0, p.cell_m, 0.0, 4500000.0, 0.0, -p.cell_m};
  std::mt19937 rng(7);
  std::uniform_int_distribution<int> pos(0, n - 1), klass(0, 4);
  std::uniform_int_distribution<int> size(static_cast<int>(10 / p.cell_m) + 1, static_cast<int>(40 / p.cell_m) + 1);
  const long count = std::lround(p.km2 * 1e6 / 800.0);
  for (long r = 0; r < count; ++r) {
    const int c0 = pos(rng), r0 = pos(rng), w = size(rng), h = size(rng), k = klass(rng);
    for (int row = r0; row < std::min(n, r0 + h); ++row)
      std::fill_n(cls.begin() + static_cast<size_t>(row) * n + c0, std::min(n, c0 + w) - c0, static_cast<uint8_t>(k));
    if (k == 0) objects.push_back({gt[0] + (c0 + w / 2.0) * p.cell_m, gt[3] - (r0 + h / 2.0) * p.cell_m});
  }
  return aerloc::TerrainMap(n, n, 5, gt, std::move(cls), std::move(objects),
                            {"building", "road", "vegetation", "water", "other"}, "building", "EPSG:32618");
}

// A perfect classifier's output at (x, y, yaw): the map's one-hot class at each cell centre.
aerloc::ClassProbabilities camera_at(const aerloc::TerrainMap& m, double x, double y, double yaw,
                                     const BenchParams& p) {
  aerloc::ClassProbabilities c;
  c.classes = m.classes();
  c.rows = c.cols = p.cells;
  c.cell_m = p.footprint_m / p.cells;
  c.names = m.class_names();
  c.data.assign(static_cast<size_t>(c.classes) * p.cells * p.cells, 0.f);
  for (int a = 0; a < p.cells; ++a)
    for (int b = 0; b < p.cells; ++b) {
      const double u = (b + 0.5) / p.cells - 0.5, v = (a + 0.5) / p.cells - 0.5;
      const double xb = -v * p.footprint_m, yb = -u * p.footprint_m;  // docs/conventions.md
      const int k = m.class_at(x + std::cos(yaw) * xb - std::sin(yaw) * yb, y + std::sin(yaw) * xb + std::cos(yaw) * yb);
      if (k >= 0) c.data[(static_cast<size_t>(k) * p.cells + a) * p.cells + b] = 1.f;
    }
  return c;
}

aerloc::Particles spread(const aerloc::TerrainMap& m, int n, bool uniform, uint64_t seed) {
  const aerloc::Bounds b = m.bounds();
  const double cx = (b.min_x + b.max_x) / 2, cy = (b.min_y + b.max_y) / 2;
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> ux(b.min_x, b.max_x), uy(b.min_y, b.max_y), yaw(-kPi, kPi);
  std::normal_distribution<double> near(0.0, 30.0), near_yaw(0.0, 0.1);
  aerloc::Particles ps;
  ps.resize(n);
  for (int i = 0; i < n; ++i) {
    ps.x[i] = uniform ? ux(rng) : cx + near(rng);
    ps.y[i] = uniform ? uy(rng) : cy + near(rng);
    ps.yaw[i] = uniform ? yaw(rng) : 0.5 + near_yaw(rng);
  }
  ps.log_weight.setZero();
  return ps;
}

struct Row {
  double median = 0, p90 = 0, cpu_median = 0;
  int off_map = 0;
};

// This thread's CPU time, ms: on a shared machine wall time also counts other processes' turns.
double cpu_ms() {
  timespec t{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return t.tv_sec * 1e3 + t.tv_nsec / 1e6;
}

Row time_updates(const std::function<int(aerloc::Particles&)>& update, aerloc::Particles particles, int repeats) {
  Row row;
  for (int n = 0; n < 3; ++n) row.off_map = update(particles);
  std::vector<double> ms, cpu;
  for (int n = 0; n < repeats; ++n) {
    const auto t0 = Clock::now();
    const double c0 = cpu_ms();
    update(particles);
    cpu.push_back(cpu_ms() - c0);
    ms.push_back(std::chrono::duration<double, std::milli>(Clock::now() - t0).count());
  }
  std::sort(ms.begin(), ms.end());
  std::sort(cpu.begin(), cpu.end());
  row.median = ms[ms.size() / 2];
  row.p90 = ms[static_cast<size_t>(std::lround(0.9 * (ms.size() - 1)))];
  row.cpu_median = cpu[cpu.size() / 2];
  return row;
}

// The paper's §V.A experiment: particles at ground-truth poses against random ones.
struct GroundTruthRow {
  std::string model;
  double w_true = 0, w_random = 0, above = 0;  // means over the true poses
};

void ground_truth_experiment(const BenchParams& p) {
  const std::string tmap = p.area_dir + "/terrain.tmap";
  for (const std::string& f : {tmap, p.terrain_model, p.detector_model})
    if (!std::ifstream(f).good()) {
      std::printf("\n(ground-truth experiment skipped: '%s' not found)\n", f.c_str());
      return;
    }
  const auto map = std::make_shared<const aerloc::TerrainMap>(aerloc::TerrainMap::load(tmap));
  const aerloc::NorthUpRaster aerial = aerloc_bench::load_area_aerial(p.area_dir);
  aerloc::TerrainClassifierParams tp;
  tp.model_path = p.terrain_model;
  aerloc::TerrainClassifier classifier(tp);
  aerloc::ObjectDetectorParams dp;
  dp.model_path = p.detector_model;
  aerloc::ObjectDetector detector(dp);
  if (std::abs(classifier.info().metres_per_pixel - detector.info().metres_per_pixel) > 1e-9 ||
      std::abs(classifier.info().footprint_m - detector.info().footprint_m) > 1e-9)
    kCli.fail("the terrain classifier and the detector expect different frames", 1);
  // Frames at the models' own resolution and footprint (the crop then is the whole frame).
  const double mpp = classifier.info().metres_per_pixel;
  const int side = classifier.info().input_px;
  aerloc::BriefMeasurementModel brief(map);
  aerloc::ClassCountMeasurementModelParams paper_params;
  paper_params.form = aerloc::CountWeightForm::kPaper;
  aerloc::ClassCountMeasurementModel smoothed(map), paper(map, paper_params);
  std::vector<GroundTruthRow> rows{{"BRIEF (eqs. 1-2)"}, {"class counts, terrain, smoothed (default)"},
                                   {"class counts, terrain, eq. 6 as written"}, {"class counts, objects, smoothed (default)"},
                                   {"class counts, objects, eq. 6 as written"}};
  // True poses keep the whole footprint on the mosaic (half a diagonal from the edge).
  const aerloc::Bounds b = map->bounds();
  const double margin = classifier.info().footprint_m * 0.7072;
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> ux(b.min_x + margin, b.max_x - margin), uy(b.min_y + margin, b.max_y - margin),
      uyaw(-kPi, kPi);
  for (int t = 0; t < p.poses; ++t) {
    aerloc::Particles ps;
    ps.resize(p.random_poses + 1);
    for (int i = 0; i <= p.random_poses; ++i) ps.x[i] = ux(rng), ps.y[i] = uy(rng), ps.yaw[i] = uyaw(rng);
    const cv::Mat frame = aerloc::render_camera_view(aerial, ps.x[0], ps.y[0], ps.yaw[0], side, mpp);
    const aerloc::ClassProbabilities probabilities = classifier.classify(frame, mpp);
    const aerloc::ClassCounts sums = aerloc::class_sums(probabilities), objects = detector.detect(frame, mpp);
    const std::function<void(aerloc::Particles&)> updates[] = {
        [&](aerloc::Particles& q) { aerloc::reweight(q, brief, probabilities); },
        [&](aerloc::Particles& q) { aerloc::reweight(q, smoothed, sums); },
        [&](aerloc::Particles& q) { aerloc::reweight(q, paper, sums); },
        [&](aerloc::Particles& q) { aerloc::reweight(q, smoothed, objects); },
        [&](aerloc::Particles& q) { aerloc::reweight(q, paper, objects); }};
    for (size_t r = 0; r < rows.size(); ++r) {
      aerloc::Particles q = ps;
      q.log_weight.setZero();
      updates[r](q);
      double w_random = 0;
      double above = 0;  // ties count half: a model that weights every pose alike scores 50%
      for (int i = 1; i <= p.random_poses; ++i) {
        w_random += std::exp(q.log_weight[i]);
        above += q.log_weight[i] > q.log_weight[0] ? 1.0 : q.log_weight[i] == q.log_weight[0] ? 0.5 : 0.0;
      }
      rows[r].w_true += std::exp(q.log_weight[0]) / p.poses;
      rows[r].w_random += w_random / p.random_poses / p.poses;
      rows[r].above += above / p.random_poses / p.poses;
    }
  }
  std::printf("\nthe paper's §V.A experiment on %s: %d frames (%dx%d px, %.2f m/px) rendered at random true poses, "
              "through %s and %s; each model's weight (sharpness 1) at the true pose against %d random poses:\n\n"
              "| model | mean w, true pose | mean w, random poses | random poses weighted above the true one (ties: half) |\n"
              "|---|---:|---:|---:|\n",
              p.area_dir.c_str(), p.poses, side, side, mpp, p.terrain_model.c_str(), p.detector_model.c_str(),
              p.random_poses);
  for (const GroundTruthRow& r : rows)
    std::printf("| %s | %.3f | %.3f | %.1f%% |\n", r.model.c_str(), r.w_true, r.w_random, 100 * r.above);
}

}  // namespace

int main(int argc, char** argv) {
  const BenchParams p = parse_options(argc, argv);
  std::shared_ptr<const aerloc::TerrainMap> map;
  try {
    map = std::make_shared<const aerloc::TerrainMap>(p.tmap.empty() ? synthetic_map(p) : aerloc::TerrainMap::load(p.tmap));
  } catch (const std::exception& e) {
    kCli.fail(e.what(), 1);
  }
  const aerloc::Bounds b = map->bounds();
  const double cx = (b.min_x + b.max_x) / 2, cy = (b.min_y + b.max_y) / 2;
  const aerloc::ClassProbabilities camera = camera_at(*map, cx, cy, 0.5, p);
  const aerloc::ClassCounts sums = aerloc::class_sums(camera);
  aerloc::ClassCounts objects;
  objects.source = aerloc::CountSource::kObjects;
  objects.names = {map->object_class()};
  objects.footprint_m = p.footprint_m;
  objects.counts = {static_cast<double>(map->count_objects(cx, cy, 0.5, p.footprint_m))};

  aerloc::BriefMeasurementModelParams bp;
  bp.pairs = p.pairs;
  aerloc::ClassCountMeasurementModelParams cp;
  cp.lattice = p.lattice;
  std::printf("aerloc_bench_terrain: %s map %dx%d cells of %.2f m, C = %d, %zu objects; %d particles; camera "
              "%dx%d cells over %.1f m; %d timed updates per row\n\n",
              p.tmap.empty() ? "synthetic" : p.tmap.c_str(), map->width(), map->height(), map->cell_size(),
              map->classes(), map->objects().size(), p.particles, p.cells, p.cells, p.footprint_m, p.repeats);
  std::printf("| measurement update (ms) | particles | median | p90 | CPU median | off map |\n"
              "|---|---|---:|---:|---:|---:|\n");
  try {
    for (const bool uniform : {true, false}) {
      const aerloc::Particles ps = spread(*map, p.particles, uniform, 1);
      const char* where = uniform ? "uniform over the map" : "around one pose (σ 30 m)";
      aerloc::BriefMeasurementModel brief(map, bp);
      aerloc::ClassCountMeasurementModel counts(map, cp);
      const Row rows[] = {
          time_updates([&](aerloc::Particles& q) { return aerloc::reweight(q, brief, camera); }, ps, p.repeats),
          time_updates([&](aerloc::Particles& q) { return aerloc::reweight(q, counts, sums); }, ps, p.repeats),
          time_updates([&](aerloc::Particles& q) { return aerloc::reweight(q, counts, objects); }, ps, p.repeats)};
      const std::string names[] = {"BRIEF, " + std::to_string(p.pairs) + " pairs × C",
                                   "class counts, terrain, " + std::to_string(p.lattice) + "² lattice",
                                   "class counts, objects"};
      for (int r = 0; r < 3; ++r)
        std::printf("| %s | %s | %.2f | %.2f | %.2f | %d |\n", names[r].c_str(), where, rows[r].median,
                    rows[r].p90, rows[r].cpu_median, rows[r].off_map);
    }
    ground_truth_experiment(p);
  } catch (const std::exception& e) {
    kCli.fail(e.what(), 1);
  }
  return 0;
}
