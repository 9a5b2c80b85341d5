// Copyright aerloc authors.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <limits>
#include <memory>
#include <stdexcept>
#include <thread>

#include "aerloc/localiser.hpp"
#include "aerloc/camera_view.hpp"
#include "test_util.hpp"

namespace {
constexpr double kPi = 3.14159265358979323846;
constexpr double kGsd = 0.9;

bool exists(const std::string& path) { return std::ifstream(path).good(); }

// A descriptor grid made with the tiny embedder from the aerial image itself (the test's
// "map" is the aerial tile), so the camera and the map agree where the aircraft is.
std::shared_ptr<const aerloc::DescriptorGrid> grid_from_aerial(const cv::Mat& aerial,
                                                               aerloc::ImageEmbedder& embedder) {
  const int w = 19, h = 19, th = 8, px = 64;
  const double x0 = 90.0, y0 = -90.0, spacing = 20.0;
  std::vector<float> data;
  for (int j = 0; j < h; ++j)
    for (int i = 0; i < w; ++i)
      for (int k = 0; k < th; ++k) {
        const cv::Mat crop = aerloc::render_camera_view({aerial, 0, 0, kGsd}, x0 + i * spacing,
                                                      y0 - j * spacing, k * 2 * kPi / th, px, kGsd);
        const Eigen::VectorXf d = embedder.embed(crop, kGsd);
        data.insert(data.end(), d.data(), d.data() + d.size());
      }
  return std::make_shared<const aerloc::DescriptorGrid>(
      w, h, th, 16, std::array<double, 6>{x0, spacing, 0.0, y0, 0.0, -spacing}, data,
      px * kGsd, 32.0, px, "EPSG:32618");
}
// grid_from_aerial() with the tiny model as the map branch, at 64 px over 64 px of the aerial.
std::shared_ptr<const aerloc::DescriptorGrid> tiny_model_grid(const cv::Mat& aerial) {
  aerloc::ImageEmbedderParams ep;
  ep.model_path = AERLOC_TINY_MODEL;
  ep.input_px = 64;
  ep.footprint_m = 64 * kGsd;
  aerloc::ImageEmbedder map_embedder(ep);
  return grid_from_aerial(aerial, map_embedder);
}
// A 40 m × 40 m grid (5 × 5 nodes, 8 orientations) whose every descriptor is 32·e₀: the
// measurement says nothing about the place, so the tests see the odometry and the filter alone.
std::shared_ptr<const aerloc::DescriptorGrid> constant_grid() {
  std::vector<float> data(5 * 5 * 8 * 16, 0.f);
  for (size_t n = 0; n < data.size(); n += 16) data[n] = 32.f;
  return std::make_shared<const aerloc::DescriptorGrid>(
      5, 5, 8, 16, std::array<double, 6>{0.0, 10.0, 0.0, 40.0, 0.0, -10.0}, data, 50.0, 32.0, 64,
      "EPSG:32618");
}

// The constant grid's descriptor for every frame, counting the frames it is asked for.
aerloc::EmbedFunction constant_embedding(int* calls) {
  return [calls](const cv::Mat&, double) {
    ++*calls;
    Eigen::VectorXf d = Eigen::VectorXf::Zero(16);
    d[0] = 32.f;
    return d;
  };
}

// A 2 km × 2 km grid (26 × 26 nodes at 80 m, 8 orientations) whose every descriptor is 32·e₀
// but one, 32·e₁ at node kDistinctNode and yaw 90° (bin 2): the only place a camera seeing e₁
// matches.
constexpr int kDistinctNode[2] = {20, 5};
std::shared_ptr<const aerloc::DescriptorGrid> distinct_entry_grid() {
  const int w = 26, h = 26, th = 8;
  std::vector<float> data(static_cast<size_t>(w) * h * th * 16, 0.f);
  for (size_t n = 0; n < data.size(); n += 16) data[n] = 32.f;
  const size_t at = ((static_cast<size_t>(kDistinctNode[1]) * w + kDistinctNode[0]) * th + 2) * 16;
  data[at] = 0.f;
  data[at + 1] = 32.f;
  return std::make_shared<const aerloc::DescriptorGrid>(
      w, h, th, 16, std::array<double, 6>{0.0, 80.0, 0.0, 2000.0, 0.0, -80.0}, data, 115.2, 32.0, 64, "EPSG:32618");
}

// Over constant_grid(): 500 particles, the calibrated table LLR(z) = 2 − z/16 and motion noise
// small enough that the cloud stays tight over the 40 m area; a camera descriptor 32·e₀ + z·e₁
// is z from every map entry.
aerloc::LocaliserParams tight_calibrated_params() {
  aerloc::LocaliserParams params;
  params.filter.initial_particles = 500;
  params.filter.kld.min_particles = 500;
  params.measurement.likelihood = aerloc::LikelihoodKind::kCalibrated;
  params.measurement.calibrated.z = {0.0, 64.0};
  params.measurement.calibrated.log_ratio = {2.0, -2.0};
  params.motion.sigma_xy_m = 0.2;
  params.motion.sigma_yaw_rad = 0.01;
  return params;
}

// A textured frame (the localiser skips the update of a blank one).
cv::Mat textured_frame() {
  cv::Mat textured(128, 128, CV_8UC1);
  cv::RNG(5).fill(textured, cv::RNG::UNIFORM, 0, 255);
  return textured;
}
// What a camera over distinct_entry_grid()'s distinct entry sees.
Eigen::VectorXf distinct_descriptor(const cv::Mat&, double) {
  Eigen::VectorXf d = Eigen::VectorXf::Zero(16);
  d[1] = 32.f;
  return d;
}
// Particles within 120 m and 45° of the distinct entry's pose (90°).
int particles_at_distinct_entry(const aerloc::Particles& p, const aerloc::DescriptorGrid& grid) {
  const double tx = grid.node_x(kDistinctNode[0]), ty = grid.node_y(kDistinctNode[1]);
  int near = 0;
  for (int n = 0; n < p.size(); ++n)
    near += std::hypot(p.x[n] - tx, p.y[n] - ty) < 120.0 && std::abs(aerloc::wrap_angle(p.yaw[n] - kPi / 2)) < kPi / 4;
  return near;
}
}  // namespace

TEST(Localiser, SyntheticFlightEndToEnd) {
  const cv::Mat aerial = aerloc_test::load_aerial("1.jpg");
  if (aerial.empty() || !exists(AERLOC_TINY_MODEL)) FAIL() << "dataset or tiny model missing";
  auto grid = tiny_model_grid(aerial);

  aerloc::LocaliserParams params;
  params.embedder.model_path = AERLOC_TINY_MODEL;
  params.filter.initial_particles = 5000;
  params.filter.min_particles = 2000;
  params.filter.seed = 4;
  aerloc::Localiser loc(params, grid);
  EXPECT_DOUBLE_EQ(loc.params().embedder.footprint_m, 64 * kGsd);  // from the grid header
  loc.initialise_at(250.0, -250.0, 0.5, 20.0, 0.3);                   // tracking start

  double x = 250.0, y = -250.0, yaw = 0.5;
  const double forward = 8.0, dyaw = 2.0 * kPi / 180.0;
  aerloc::LocaliserResult r;
  int valid_odometry = 0;
  for (int step = 0; step < 12; ++step) {
    if (step > 0) {
      x += std::cos(yaw) * forward;
      y += std::sin(yaw) * forward;
      yaw += dyaw;
    }
    const cv::Mat frame = aerloc::render_camera_view({aerial, 0, 0, kGsd}, x, y, yaw, 128, kGsd);
    r = loc.step(frame, kGsd, 1000000LL * step);
    EXPECT_EQ(r.utime, 1000000LL * step);
    EXPECT_EQ(r.steps, step + 1);
    if (step == 0) EXPECT_FALSE(r.odometry.valid);
    if (step > 0 && r.odometry.valid) {
      ++valid_odometry;
      EXPECT_NEAR(r.odometry.forward_m, forward, 1.5);
      EXPECT_NEAR(r.odometry.dyaw_rad, dyaw, 1.0 * kPi / 180.0);
    }
    EXPECT_TRUE(std::isfinite(r.estimate.x) && std::isfinite(r.estimate.y));
    EXPECT_GE(r.timings.total, r.timings.embed);
    EXPECT_GE(r.timings.embed, 0.0);
  }
  EXPECT_GE(valid_odometry, 9);
  EXPECT_EQ(r.odometry_failures, 11 - valid_odometry);
  EXPECT_LT(std::hypot(r.estimate.x - x, r.estimate.y - y), 30.0)
      << "estimate " << r.estimate.x << ", " << r.estimate.y << " truth " << x << ", " << y;
  EXPECT_LT(std::abs(aerloc::wrap_angle(r.estimate.yaw - yaw)), 15.0 * kPi / 180.0);
  EXPECT_GT(r.estimate.effective_particles, 1.0);
  EXPECT_LE(r.estimate.particles, 5000);
}

TEST(Localiser, ConcurrentObservationGivesTheSameStepsAsSequential) {
  // The observation depends only on the frame, so running it beside the odometry and the
  // prediction must change nothing: the same estimates, odometry and particles, bit for bit.
  const cv::Mat aerial = aerloc_test::load_aerial("1.jpg");
  if (aerial.empty() || !exists(AERLOC_TINY_MODEL)) FAIL() << "dataset or tiny model missing";
  const auto grid = tiny_model_grid(aerial);
  aerloc::LocaliserParams params;
  params.embedder.model_path = AERLOC_TINY_MODEL;
  params.filter.initial_particles = 3000;
  params.filter.seed = 7;
  params.concurrent_observation = false;
  aerloc::Localiser sequential(params, grid);
  params.concurrent_observation = true;
  aerloc::Localiser concurrent(params, grid);
  double x = 220.0, y = -260.0, yaw = 0.3;
  for (int step = 0; step < 10; ++step) {
    x += std::cos(yaw) * 7.0;
    y += std::sin(yaw) * 7.0;
    yaw += 0.03;
    const cv::Mat frame = aerloc::render_camera_view({aerial, 0, 0, kGsd}, x, y, yaw, 128, kGsd);
    const aerloc::LocaliserResult a = sequential.step(frame, kGsd, step);
    const aerloc::LocaliserResult b = concurrent.step(frame, kGsd, step);
    EXPECT_FALSE(a.update_skipped);
    EXPECT_EQ(a.odometry.valid, b.odometry.valid);
    EXPECT_EQ(a.odometry.forward_m, b.odometry.forward_m);
    EXPECT_EQ(a.odometry.dyaw_rad, b.odometry.dyaw_rad);
    EXPECT_EQ(a.estimate.x, b.estimate.x) << "step " << step;
    EXPECT_EQ(a.estimate.y, b.estimate.y) << "step " << step;
    EXPECT_EQ(a.estimate.yaw, b.estimate.yaw) << "step " << step;
    EXPECT_EQ(a.estimate.cluster_weight, b.estimate.cluster_weight) << "step " << step;
    EXPECT_EQ(a.resampled, b.resampled);
    EXPECT_GT(b.timings.embed, 0.0);
  }
  const aerloc::Particles& pa = sequential.filter().particles();
  const aerloc::Particles& pb = concurrent.filter().particles();
  ASSERT_EQ(pa.size(), pb.size());
  EXPECT_TRUE((pa.x == pb.x).all() && (pa.y == pb.y).all() && (pa.yaw == pb.yaw).all());
  EXPECT_TRUE((pa.log_weight == pb.log_weight).all());
}

TEST(Localiser, ConcurrentObservationRunsOffTheCallersThreadAndPassesOnItsErrors) {
  const auto grid = constant_grid();
  for (const bool concurrent : {false, true}) {
    aerloc::LocaliserParams params;
    params.filter.initial_particles = 500;
    params.concurrent_observation = concurrent;
    std::thread::id observed_on;
    bool fail = false;
    aerloc::Localiser loc(params, grid, [&](const cv::Mat&, double) {
      observed_on = std::this_thread::get_id();
      if (fail) throw std::runtime_error("camera network failed");
      Eigen::VectorXf d = Eigen::VectorXf::Zero(16);
      d[0] = 32.f;
      return d;
    });
    loc.step(textured_frame(), 0.4, 0);
    EXPECT_EQ(observed_on == std::this_thread::get_id(), !concurrent) << "concurrent " << concurrent;
    fail = true;
    EXPECT_THROW(loc.step(textured_frame(), 0.4, 1), std::runtime_error) << "concurrent " << concurrent;
  }
}

TEST(Localiser, CustomEmbedFunctionAndUnknownScale) {
  // No model: a constant descriptor; frames with unknown scale; textureless frames make the
  // odometry fail, which the localiser must count and survive.
  const auto grid = constant_grid();
  aerloc::LocaliserParams params;
  params.filter.initial_particles = 1000;
  params.filter.min_particles = 500;
  params.filter.convergence_threshold_m = 5.0;  // the 40 m area: converged means a tight cloud
  int calls = 0;
  aerloc::Localiser loc(params, grid, [&](const cv::Mat&, double mpp) {
    ++calls;
    EXPECT_EQ(mpp, 0.0);  // passed through: the embedder decides what unknown means
    Eigen::VectorXf d = Eigen::VectorXf::Zero(16);
    d[0] = 32.f;
    return d;
  });
  const cv::Mat blank(100, 100, CV_8UC1, cv::Scalar(90));
  aerloc::LocaliserResult r;
  for (int s = 0; s < 4; ++s) r = loc.step(blank, 0.0, s);
  // Textureless (fog, water): no embedding, no update, the weights stay uniform; the filter
  // only predicts, with the odometry-failure noise.
  EXPECT_EQ(calls, 0);
  EXPECT_TRUE(r.update_skipped);
  EXPECT_EQ(r.updates_skipped, 4);
  EXPECT_LT(r.texture_std, 1e-9);
  EXPECT_NEAR(r.estimate.effective_particles, 1000.0, 1e-6);
  EXPECT_FALSE(r.resampled);
  EXPECT_EQ(r.odometry_failures, 3);
  EXPECT_FALSE(r.odometry.valid);
  EXPECT_FALSE(r.estimate.converged);
  cv::Mat textured(100, 100, CV_8UC1);
  cv::randu(textured, 0, 255);
  r = loc.step(textured, 0.0, 4);
  EXPECT_EQ(calls, 1);
  EXPECT_FALSE(r.update_skipped);
  EXPECT_EQ(r.updates_skipped, 4);
  EXPECT_TRUE(std::isfinite(r.estimate.x) && std::isfinite(r.estimate.y));
  const aerloc::Bounds b = grid->bounds();
  EXPECT_GT(r.estimate.x, b.min_x - 50);
  EXPECT_LT(r.estimate.x, b.max_x + 50);
  EXPECT_THROW(loc.step(cv::Mat(), 1.0, 9), std::invalid_argument);
}

TEST(Localiser, MissingModelThrows) {
  std::vector<float> data(2 * 2 * 8 * 16, 1.f);
  auto grid = std::make_shared<const aerloc::DescriptorGrid>(
      2, 2, 8, 16, std::array<double, 6>{0.0, 10.0, 0.0, 10.0, 0.0, -10.0}, data);
  aerloc::LocaliserParams params;
  params.embedder.model_path = "/nonexistent/image.onnx";
  EXPECT_THROW(aerloc::Localiser(params, grid), std::runtime_error);
}

namespace {
// A 400 m square area of 16 m blocks of random terrain classes (the tiny terrain model's
// building, vegetation, water, other), as a terrain map and as the colour image the tiny model
// reads back as those classes (red, green, blue, grey): the camera and the map agree. The
// camera image (0.5 m/px) has a texture of random 1.5 m speckles for the odometry to track.
struct TerrainArea {
  std::shared_ptr<const aerloc::TerrainMap> map;
  aerloc::NorthUpRaster camera;  // BGR
  std::shared_ptr<const aerloc::DescriptorGrid> grid;  // the area's extent (particle bounds)
};

TerrainArea terrain_area() {
  const int cells = 200, block = 8;  // 2 m cells
  const double cell = 2.0, side = cells * cell;
  cv::RNG rng(7);
  std::vector<uint8_t> cls(cells * cells);
  cv::Mat image(cells, cells, CV_8UC3);
  const cv::Vec3b colour[4] = {{0, 0, 200}, {0, 200, 0}, {200, 0, 0}, {128, 128, 128}};
  for (int by = 0; by < cells / block; ++by)
    for (int bx = 0; bx < cells / block; ++bx) {
      const int c = rng.uniform(0, 4);
      for (int r = by * block; r < (by + 1) * block; ++r)
        for (int q = bx * block; q < (bx + 1) * block; ++q) {
          cls[r * cells + q] = static_cast<uint8_t>(c);
          image.at<cv::Vec3b>(r, q) = colour[c];
        }
    }
  TerrainArea a;
  a.map = std::make_shared<const aerloc::TerrainMap>(
      cells, cells, 4, std::array<double, 6>{0.0, cell, 0.0, side, 0.0, -cell}, cls,
      std::vector<aerloc::MapObject>{},
      std::vector<std::string>{"building", "vegetation", "water", "other"});
  const double gsd = 0.5;
  cv::Mat fine, speckle(static_cast<int>(side / 1.5), static_cast<int>(side / 1.5), CV_8UC3);
  cv::resize(image, fine, cv::Size(), cell / gsd, cell / gsd, cv::INTER_NEAREST);
  rng.fill(speckle, cv::RNG::UNIFORM, 0, 55);
  cv::resize(speckle, speckle, fine.size(), 0, 0, cv::INTER_NEAREST);
  a.camera = {fine + speckle, 0.0, side, gsd};
  std::vector<float> zeros(5 * 5 * 8 * 16, 0.f);
  a.grid = std::make_shared<const aerloc::DescriptorGrid>(
      5, 5, 8, 16, std::array<double, 6>{0.0, 100.0, 0.0, side, 0.0, -100.0}, zeros);
  return a;
}
}  // namespace

TEST(Localiser, TerrainMeasurementNeedsATerrainMap) {
  const TerrainArea area = terrain_area();
  aerloc::LocaliserParams params;
  params.measurement_kind = aerloc::MeasurementKind::kBrief;
  params.terrain_classifier.model_path = AERLOC_TINY_TERRAIN;
  EXPECT_THROW(aerloc::Localiser(params, area.grid), std::invalid_argument);
}

TEST(Localiser, BriefOnTerrainClassesTracksAndFlowOdometryMeasuresTheMotion) {
  if (!exists(AERLOC_TINY_TERRAIN)) FAIL() << "tiny terrain model missing";
  const TerrainArea area = terrain_area();
  aerloc::LocaliserParams params;
  params.measurement_kind = aerloc::MeasurementKind::kBrief;
  params.odometry_kind = aerloc::OdometryKind::kFlow;
  params.terrain_classifier.model_path = AERLOC_TINY_TERRAIN;
  params.filter.initial_particles = 3000;
  params.filter.min_particles = 2000;
  params.filter.recovery.enabled = false;
  params.filter.seed = 3;
  aerloc::Localiser loc(params, area.grid, area.map);
  EXPECT_DOUBLE_EQ(loc.footprint_m(), 64.0);  // the tiny model's 32 px × 2 m, not the grid's

  // Fly east-north-east across the area, 6 m per step, starting 25 m from the initial guess.
  double x = 100.0, y = 150.0, yaw = 0.3;
  loc.initialise_at(x + 25.0, y - 10.0, yaw + 0.1, 30.0, 0.15);
  const double mpp = 0.5, forward = 6.0;
  aerloc::LocaliserResult r;
  int valid_odometry = 0;
  for (int s = 0; s < 30; ++s) {
    if (s > 0) {
      x += forward * std::cos(yaw);
      y += forward * std::sin(yaw);
    }
    r = loc.step(aerloc::render_camera_view(area.camera, x, y, yaw, 128, mpp), mpp, s);
    if (s > 0 && r.odometry.valid) {
      ++valid_odometry;
      EXPECT_NEAR(r.odometry.forward_m, forward, 1.0);
      EXPECT_NEAR(r.odometry.left_m, 0.0, 1.0);
    }
  }
  EXPECT_GE(valid_odometry, 25);
  EXPECT_LT(std::hypot(r.estimate.x - x, r.estimate.y - y), 10.0);
  // The tiny model sees 8×8 cells of 8 m: heading within the motion noise (5° per step).
  EXPECT_LT(std::fabs(aerloc::wrap_angle(r.estimate.yaw - yaw)), 0.15);
}

namespace {
// The normalised log-weights of `before` after the model's update with `observation`: what
// one step of a Localiser that neither moves (first frame) nor resamples must leave.
template <class Model>
Eigen::ArrayXd expected_log_weights(aerloc::Particles before, Model& model, const typename Model::Observation& observation) {
  aerloc::reweight(before, model, observation);
  const double max = before.log_weight.maxCoeff();
  return before.log_weight - (max + std::log((before.log_weight - max).exp().sum()));
}
}  // namespace

TEST(Localiser, EachMeasurementKindWeighsWithItsOwnModelOnItsOwnObservation) {
  for (const char* path : {AERLOC_TINY_TERRAIN, AERLOC_TINY_DETECTOR})
    if (!exists(path)) FAIL() << path << " missing";
  const TerrainArea area = terrain_area();
  aerloc::LocaliserParams params;
  params.terrain_classifier.model_path = AERLOC_TINY_TERRAIN;
  params.object_detector.model_path = AERLOC_TINY_DETECTOR;
  params.filter.initial_particles = 500;
  params.filter.resample_threshold = 0.0;  // never resample: the weights stay comparable
  params.filter.recovery.enabled = false;
  params.brief.sharpness = 4.0;
  params.class_counts.sharpness = 2.0;
  const double x = 370.0, y = 200.0, yaw = 0.4, mpp = 0.5;  // 30 m from the east edge
  const cv::Mat frame = aerloc::render_camera_view(area.camera, x, y, yaw, 128, mpp);
  aerloc::TerrainClassifier classifier(params.terrain_classifier);
  aerloc::ObjectDetector detector(params.object_detector);
  for (const aerloc::MeasurementKind kind :
       {aerloc::MeasurementKind::kBrief, aerloc::MeasurementKind::kTerrainCounts, aerloc::MeasurementKind::kObjectCounts}) {
    params.measurement_kind = kind;
    aerloc::Localiser loc(params, area.grid, area.map);
    loc.initialise_at(x, y, yaw, 40.0, 0.3);  // a fifth of the particles beyond that edge
    const aerloc::Particles before = loc.filter().particles();
    const aerloc::LocaliserResult r = loc.step(frame, mpp, 0);
    Eigen::ArrayXd expected;
    int off_map = 0;
    for (int i = 0; i < before.size(); ++i) off_map += !area.map->contains(before.x[i], before.y[i]);
    if (kind == aerloc::MeasurementKind::kBrief) {
      aerloc::BriefMeasurementModel model(area.map, params.brief);
      expected = expected_log_weights(before, model, classifier.classify(frame, mpp));
    } else {
      aerloc::ClassCountMeasurementModel model(area.map, params.class_counts);
      expected = expected_log_weights(before, model, kind == aerloc::MeasurementKind::kTerrainCounts
                                                         ? aerloc::class_sums(classifier.classify(frame, mpp))
                                                         : detector.detect(frame, mpp));
    }
    const aerloc::Particles& after = loc.filter().particles();
    ASSERT_EQ(after.size(), before.size());
    EXPECT_FALSE(r.resampled);
    EXPECT_EQ(r.off_grid, off_map) << static_cast<int>(kind);
    EXPECT_GT(off_map, 0);
    // The same expressions in the same order: equal to the last bit.
    for (int i = 0; i < after.size(); ++i) ASSERT_EQ(after.log_weight[i], expected[i]) << static_cast<int>(kind) << " " << i;
    EXPECT_GT(expected.maxCoeff() - expected.minCoeff(), 0.1);  // the model did weigh the particles
  }
}

TEST(Localiser, RefusesANullGridAndAnEmbedFunctionForAnotherMeasurement) {
  const auto embed = [](const cv::Mat&, double) { return Eigen::VectorXf::Zero(16).eval(); };
  aerloc::LocaliserParams params;
  EXPECT_THROW(aerloc::Localiser(params, nullptr, embed), std::invalid_argument);
  EXPECT_THROW(aerloc::Localiser(params, nullptr), std::invalid_argument);
  params.measurement_kind = aerloc::MeasurementKind::kBrief;
  EXPECT_THROW(aerloc::Localiser(params, constant_grid(), embed), std::invalid_argument);
}

TEST(Localiser, RefusesATerrainMapWithOtherClassesThanTheClassifier) {
  if (!exists(AERLOC_TINY_TERRAIN)) FAIL() << "tiny terrain model missing";
  const TerrainArea area = terrain_area();
  auto renamed = std::make_shared<const aerloc::TerrainMap>(
      area.map->width(), area.map->height(), 4, area.map->geotransform(),
      std::vector<uint8_t>(area.map->class_data(),
                           area.map->class_data() + area.map->width() * area.map->height()),
      std::vector<aerloc::MapObject>{},
      std::vector<std::string>{"building", "water", "vegetation", "other"});  // two swapped
  aerloc::LocaliserParams params;
  params.measurement_kind = aerloc::MeasurementKind::kTerrainCounts;
  params.terrain_classifier.model_path = AERLOC_TINY_TERRAIN;
  try {
    aerloc::Localiser loc(params, area.grid, renamed);
    FAIL() << "accepted a terrain map with swapped classes";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("building,vegetation,water,other"), std::string::npos) << e.what();
  }
}

TEST(Localiser, ConfidenceCheckClearsTheFlagWhereTheCameraDoesNotMatchTheEstimate) {
  // Every node has the same descriptor, so every particle gets the same weight: a tight cloud
  // with a steady likelihood, which the filter alone calls converged. The camera's descriptor is
  // z away from the map's; the calibrated table says how likely a true pose is at that z.
  const auto grid = constant_grid();
  cv::Mat frame(120, 120, CV_8UC1);
  cv::randu(frame, 0, 255);
  auto flag_after = [&](double z, bool enabled) {
    aerloc::LocaliserParams params = tight_calibrated_params();
    params.confidence.enabled = enabled;
    params.confidence.hold_steps = 15;
    aerloc::Localiser loc(params, grid, [&](const cv::Mat&, double) {
      Eigen::VectorXf d = Eigen::VectorXf::Zero(16);
      d[0] = 32.f;
      d[1] = static_cast<float>(z);
      return d;
    });
    loc.initialise_at(20.0, 20.0, 0.0, 1.0, 0.01);
    aerloc::LocaliserResult r;
    bool early = false;
    for (int s = 0; s < 40; ++s) {
      r = loc.step(frame, 0.5, s);
      if (s < 20) early = early || r.estimate.converged;  // the monitor settles at 10, the hold needs 15 more
    }
    EXPECT_FALSE(early && enabled);
    EXPECT_NEAR(r.estimate_log_ratio, 2.0 - z / 16.0, 1e-4);
    EXPECT_GE(r.steps_agreeing, 15);
    return r.estimate.converged;
  };
  EXPECT_TRUE(flag_after(8.0, true));    // LLR +1.5: a good match at the estimate
  EXPECT_FALSE(flag_after(48.0, true));  // LLR −1: the camera does not look like the map there
  EXPECT_TRUE(flag_after(48.0, false));  // the filter alone would say converged
}

TEST(Localiser, AHeadingWeighsTheNextStepOnce) {
  // Particles at every yaw over a constant grid (the camera tells nothing apart): a heading of
  // 90° leaves the estimate's yaw there, for one step, whichever kind of step it is.
  const auto grid = constant_grid();
  aerloc::LocaliserParams params;
  params.filter.initial_particles = params.filter.kld.max_particles = 4000;
  params.filter.min_particles = params.filter.kld.min_particles = 1000;
  params.heading.flat_sigmas = 0.0;
  int calls = 0;
  aerloc::Localiser loc(params, grid, constant_embedding(&calls));
  loc.initialise_at(20.0, 20.0, 0.0, 0.5, 10.0);  // σ 10 rad: yaw all round the circle
  cv::Mat frame(100, 100, CV_8UC1);
  cv::RNG(3).fill(frame, cv::RNG::UNIFORM, 0, 255);
  aerloc::LocaliserResult r = loc.step(frame, 1.0, 0);
  EXPECT_FALSE(r.heading_used);
  loc.set_heading({kPi / 2, 5 * kPi / 180});
  r = loc.step(frame, 1.0, 1);
  EXPECT_TRUE(r.heading_used);
  EXPECT_NEAR(r.estimate.yaw, kPi / 2, 3 * kPi / 180);
  r = loc.step(frame, 1.0, 2);
  EXPECT_FALSE(r.heading_used);  // spent
  loc.set_heading({-kPi / 2, 5 * kPi / 180});
  r = loc.predict_only(3);
  EXPECT_TRUE(r.heading_used);
  EXPECT_THROW(loc.set_heading({std::nan(""), 0.1}), std::invalid_argument);
  EXPECT_THROW(loc.set_heading({0.0, 0.0}), std::invalid_argument);
  EXPECT_THROW(loc.set_heading({0.0, std::numeric_limits<double>::infinity()}), std::invalid_argument);
}

TEST(Localiser, PredictOnlyMovesWithTheFailurePriorAndRestartsTheOdometry) {
  // A frame that cannot be used (too tilted to rectify): the filter predicts with the last
  // valid motion, updates nothing, and the next frame's odometry does not reach across the gap.
  const auto grid = constant_grid();
  aerloc::LocaliserParams params;
  params.filter.initial_particles = 1000;
  params.filter.min_particles = 500;
  params.motion.sigma_xy_m = 0.3;
  params.motion.sigma_yaw_rad = 0.2 * kPi / 180.0;
  int calls = 0;
  aerloc::Localiser loc(params, grid, constant_embedding(&calls));
  loc.initialise_at(20.0, 20.0, 0.0, 0.5, 0.002);  // facing east: forward is +x
  cv::Mat ground(400, 200, CV_8UC1);
  cv::RNG texture(7);  // its own seed: cv::randu's global RNG depends on the tests run before
  texture.fill(ground, cv::RNG::UNIFORM, 0, 255);
  cv::GaussianBlur(ground, ground, cv::Size(0, 0), 2.0);
  // 1 m/px; flying forward moves the ground down the frame: 4 px per frame.
  const auto frame = [&](int k) { return ground(cv::Rect(50, 200 - 4 * k, 100, 100)).clone(); };
  loc.step(frame(0), 1.0, 0);
  aerloc::LocaliserResult r = loc.step(frame(1), 1.0, 1);
  ASSERT_TRUE(r.odometry.valid);
  ASSERT_NEAR(r.odometry.forward_m, 4.0, 0.5);
  const double x1 = r.estimate.x, spread1 = r.estimate.spread_m;
  const int64_t failures = r.odometry_failures;

  r = loc.predict_only(2);
  EXPECT_TRUE(r.frame_missing);
  EXPECT_EQ(r.frames_missing, 1);
  EXPECT_EQ(r.steps, 3);
  EXPECT_FALSE(r.odometry.valid);
  EXPECT_EQ(r.odometry_failures, failures + 1);
  EXPECT_EQ(calls, 2);  // no embedding
  EXPECT_FALSE(r.resampled);
  EXPECT_EQ(r.injected, 0);
  EXPECT_NEAR(r.estimate.x - x1, 4.0, 1.0);  // the last valid motion, repeated
  EXPECT_GT(r.estimate.spread_m, spread1);    // with the failure prior's inflated noise
  EXPECT_TRUE(std::isfinite(r.estimate.y));

  // The odometry forgot frame 1: frame 3 is 8 m on, which must not be measured as one step.
  r = loc.step(frame(3), 1.0, 3);
  EXPECT_FALSE(r.frame_missing);
  EXPECT_EQ(r.frames_missing, 1);
  EXPECT_FALSE(r.odometry.valid);
  EXPECT_EQ(r.odometry_failures, failures + 2);
  EXPECT_EQ(calls, 3);
  r = loc.step(frame(4), 1.0, 4);
  EXPECT_TRUE(r.odometry.valid);
  EXPECT_NEAR(r.odometry.forward_m, 4.0, 0.5);
}

TEST(Localiser, OdometryStepMeasuresTheMotionWithoutAnUpdateAndKeepsTheFrame) {
  // A frame the embedding must not see (too tilted) whose partial nadir view the odometry can
  // use: the filter moves with the measured motion, updates nothing, and the next frame's
  // odometry matches against it (predict_only() would have broken the chain for two frames).
  const auto grid = constant_grid();
  aerloc::LocaliserParams params;
  params.filter.initial_particles = 1000;
  params.filter.min_particles = 500;
  int calls = 0;
  aerloc::Localiser loc(params, grid, constant_embedding(&calls));
  loc.initialise_at(20.0, 20.0, 0.0, 0.5, 0.002);  // facing east: forward is +x
  const cv::Mat aerial = aerloc_test::load_aerial("1.jpg");
  if (aerial.empty()) FAIL() << "dataset not found under " << aerloc_test::dataset_dir();
  cv::Mat ground;  // 200 × 400 px of a photo, taken as 1 m/px
  cv::cvtColor(aerial(cv::Rect(200, 100, 200, 400)), ground, cv::COLOR_BGR2GRAY);
  const auto frame = [&](int k) { return ground(cv::Rect(50, 200 - 4 * k, 100, 100)).clone(); };
  loc.step(frame(0), 1.0, 0);
  aerloc::LocaliserResult r = loc.step(frame(1), 1.0, 1);
  ASSERT_TRUE(r.odometry.valid);
  const int64_t failures = r.odometry_failures, skipped = r.updates_skipped;

  // Frame 2 shows nothing in its left quarter (black, as a rectified view where the raw frame
  // ends).
  cv::Mat partial = frame(2);
  cv::Mat seen(partial.size(), CV_8UC1, cv::Scalar(255));
  partial(cv::Rect(0, 0, 25, 100)).setTo(0);
  seen(cv::Rect(0, 0, 25, 100)).setTo(0);
  r = loc.odometry_step(partial, seen, 1.0, 2);
  EXPECT_TRUE(r.update_skipped);
  EXPECT_FALSE(r.frame_missing);
  EXPECT_EQ(r.updates_skipped, skipped + 1);
  EXPECT_EQ(calls, 2);  // no embedding
  EXPECT_FALSE(r.resampled);
  EXPECT_EQ(r.injected, 0);
  ASSERT_TRUE(r.odometry.valid);
  EXPECT_NEAR(r.odometry.forward_m, 4.0, 0.5);
  EXPECT_EQ(r.odometry_failures, failures);
  EXPECT_EQ(r.steps, 3);
  // The next frame's odometry spans one frame interval from the partial frame.
  r = loc.step(frame(3), 1.0, 3);
  ASSERT_TRUE(r.odometry.valid);
  EXPECT_NEAR(r.odometry.forward_m, 4.0, 0.5);
  EXPECT_EQ(r.odometry_failures, failures);
  EXPECT_EQ(calls, 3);
  EXPECT_THROW(loc.odometry_step(partial, cv::Mat(10, 10, CV_8UC1), 1.0, 4), std::invalid_argument);
  EXPECT_THROW(loc.odometry_step(cv::Mat(), cv::Mat(), 1.0, 4), std::invalid_argument);
}

// Retrieval-seeded initialisation (issue 18): on a 2 km grid where one node and orientation hold
// a descriptor of their own, the first frame that shows it puts most particles there; uniform
// initialisation puts about the node's share of the area there.
TEST(Localiser, RetrievalSeedsMostParticlesAtTheEntriesNearestTheFirstDescriptor) {
  const auto grid = distinct_entry_grid();
  const cv::Mat textured = textured_frame();
  const auto share_near_truth = [&](aerloc::GlobalInitialisation init, aerloc::LocaliserResult* result) {
    aerloc::LocaliserParams params;
    params.filter.initial_particles = 5000;
    params.global_initialisation = init;
    params.retrieval.min_candidates = 1;
    params.retrieval.share_of_entries = 1e-6;  // the one nearest entry
    aerloc::Localiser loc(params, grid, distinct_descriptor);
    *result = loc.step(textured, 0.9, 0);
    return static_cast<double>(particles_at_distinct_entry(loc.filter().particles(), *grid)) /
           loc.filter().particles().size();
  };
  aerloc::LocaliserResult seeded, uniform;
  // Seeded: 80% of the particles around the entry (σ = 40 m, 22.5°), nearly all within 120 m and
  // 45°; uniform: the disc and the quarter of yaw hold < 1% of the 2 km square's particles.
  EXPECT_GT(share_near_truth(aerloc::GlobalInitialisation::kRetrieval, &seeded), 0.7);
  EXPECT_EQ(seeded.seeded_candidates, 1);
  EXPECT_LT(share_near_truth(aerloc::GlobalInitialisation::kUniform, &uniform), 0.02);
  EXPECT_EQ(uniform.seeded_candidates, 0);

  aerloc::LocaliserParams params;
  params.global_initialisation = aerloc::GlobalInitialisation::kRetrieval;
  const auto refusal = [&](const aerloc::LocaliserParams& p) {
    try {
      aerloc::Localiser loc(p, grid, std::shared_ptr<const aerloc::TerrainMap>());
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("accepted");
  };
  params.measurement_kind = aerloc::MeasurementKind::kBrief;
  EXPECT_NE(refusal(params).find("retrieval-seeded initialisation needs the embedding"), std::string::npos);
  params.measurement_kind = aerloc::MeasurementKind::kEmbedding;
  params.retrieval.uniform_share = 1.5;
  EXPECT_NE(refusal(params).find("uniform_share in [0, 1]"), std::string::npos);
}

TEST(Localiser, InitialiseInDiscFillsTheDiscUniformly) {
  aerloc::LocaliserParams params;
  params.filter.initial_particles = 20000;
  aerloc::Localiser loc(params, constant_grid(), [](const cv::Mat&, double) { return Eigen::VectorXf::Zero(16); });
  const double kPi = 3.14159265358979323846;
  loc.initialise_in_disc(20.0, 15.0, 10.0, 1.0, 0.1);
  const aerloc::Particles& p = loc.filter().particles();
  ASSERT_EQ(p.size(), 20000);
  const Eigen::ArrayXd r = ((p.x - 20.0).square() + (p.y - 15.0).square()).sqrt();
  EXPECT_LE(r.maxCoeff(), 10.0);
  // Uniform over the area: half of the particles within R/√2, a quarter within R/2.
  EXPECT_NEAR((r < 10.0 / std::sqrt(2.0)).cast<double>().mean(), 0.5, 0.02);
  EXPECT_NEAR((r < 5.0).cast<double>().mean(), 0.25, 0.02);
  EXPECT_NEAR(p.yaw.mean(), 1.0, 0.01);
  EXPECT_NEAR(std::sqrt((p.yaw - 1.0).square().mean()), 0.1, 0.01);
  EXPECT_NEAR(p.log_weight.exp().sum(), 1.0, 1e-9);
  // Without a yaw: uniform over (−π, π].
  loc.initialise_in_disc(20.0, 15.0, 10.0, 0.0, std::numeric_limits<double>::infinity());
  EXPECT_NEAR((loc.filter().particles().yaw > kPi / 2).cast<double>().mean(), 0.25, 0.02);
  EXPECT_LE(loc.filter().particles().yaw.abs().maxCoeff(), kPi);
}

// Retrieval-guided recovery (RecoveryInjection::kRetrieval): a filter tracking far from the only
// place that matches the camera gets lost, and the particles recovery injects land at that place
// instead of uniformly over the area.
TEST(Localiser, RetrievalInjectionDrawsLostParticlesWhereTheFrameMatchesTheMap) {
  const auto grid = distinct_entry_grid();
  const cv::Mat textured = textured_frame();
  const auto near_truth_after_injection = [&](aerloc::RecoveryInjection injection) {
    aerloc::LocaliserParams params;
    params.filter.initial_particles = 5000;
    params.recovery_injection = injection;
    params.retrieval.min_candidates = 1;  // every other entry ties with the common descriptor:
    params.retrieval.share_of_entries = 1e-6;  // only the distinct one is a candidate
    int step = 0;
    aerloc::Localiser loc(params, grid, [&](const cv::Mat&, double) {
      Eigen::VectorXf d = Eigen::VectorXf::Zero(16);
      d[step < 15 ? 0 : 1] = 32.f;  // the map's common descriptor, then only the distinct entry's
      return d;
    });
    loc.initialise_at(300.0, 300.0, 0.0, 20.0, 0.1);  // tracking 1.9 km from (tx, ty)
    int injected = 0;
    for (; step < 60 && injected < 300; ++step) injected += loc.step(textured, 0.9, step).injected;
    EXPECT_GE(injected, 300) << "recovery injected too little";
    return particles_at_distinct_entry(loc.filter().particles(), *grid);
  };
  const int uniform = near_truth_after_injection(aerloc::RecoveryInjection::kUniform);
  const int retrieval = near_truth_after_injection(aerloc::RecoveryInjection::kRetrieval);
  // Uniform injection puts < 1% of what it injects within 120 m and 45° of the place; retrieval
  // about 80% of it (the rest uniform).
  EXPECT_GT(retrieval, 10 * std::max(uniform, 5)) << retrieval << " vs " << uniform;
}

// Sensor resetting while searching (SearchInjectionParams): while no cluster holds the weight,
// each step redraws a share of the particles where the frame matches the map; once one
// hypothesis holds it, nothing is injected.
TEST(Localiser, SearchInjectionRedrawsParticlesWhereTheFrameMatchesOnlyWhileSearching) {
  const auto grid = distinct_entry_grid();
  const cv::Mat textured = textured_frame();
  const auto embed = distinct_descriptor;
  aerloc::LocaliserParams params;
  params.filter.initial_particles = 5000;
  params.filter.kld.max_particles = 5000;
  params.retrieval.min_candidates = 1;
  params.retrieval.share_of_entries = 1e-6;
  params.recovery_injection = aerloc::RecoveryInjection::kUniform;
  params.filter.recovery.enabled = false;  // only the search injects
  const auto near_truth = [&](const aerloc::Localiser& loc) {
    return static_cast<double>(particles_at_distinct_entry(loc.filter().particles(), *grid)) /
           loc.filter().particles().size();
  };
  {
    params.search.share = 0.1;
    aerloc::Localiser loc(params, grid, embed);
    const aerloc::LocaliserResult r = loc.step(textured, 0.9, 0);
    // A uniform cloud has no heavy cluster: 10% redrawn, 80% of those around the one match.
    EXPECT_NEAR(r.injected, 500, 80);
    EXPECT_GT(near_truth(loc), 0.06);
  }
  {
    params.search.share = 0.0;
    aerloc::Localiser loc(params, grid, embed);
    EXPECT_EQ(loc.step(textured, 0.9, 0).injected, 0);
    EXPECT_LT(near_truth(loc), 0.02);
  }
  {
    params.search.share = 0.1;
    aerloc::Localiser loc(params, grid, embed);
    loc.initialise_at(300.0, 300.0, 0.0, 5.0, 0.05);  // one tight hypothesis, far from the match
    const aerloc::LocaliserResult r = loc.step(textured, 0.9, 0);
    EXPECT_GE(r.estimate.cluster_weight, 0.5);
    EXPECT_EQ(r.injected, 0);
    EXPECT_EQ(near_truth(loc), 0.0);
  }
  params.search.share = 1.5;
  EXPECT_THROW(aerloc::Localiser(params, grid, embed), std::invalid_argument);
}

// ConfidenceCheckParams::frame_above_floor: one frame that the table puts at its floor (farther
// from the map at the estimate than true matches ever are) clears the flag at once, though the
// running mean still passes; the filter's own flag and the hold are not touched by it.
TEST(Localiser, APriorKeepsSearchAndRecoveryInjectionInsideTheReachableRegion) {
  // The camera matches only the distinct entry, 1.3 km from the prior. Search injection (a
  // uniform cloud has no heavy cluster) and recovery would draw particles there; with a prior they
  // stay within its disc grown by the distance flown, and without the region they do not.
  const auto grid = distinct_entry_grid();
  const cv::Mat textured = textured_frame();
  aerloc::LocaliserParams params;
  params.filter.initial_particles = 3000;
  params.filter.kld.max_particles = 3000;
  params.retrieval.min_candidates = 1;
  params.retrieval.share_of_entries = 1e-6;
  params.search.share = 0.2;
  params.recovery_injection = aerloc::RecoveryInjection::kRetrieval;
  const double px = grid->node_x(5), py = grid->node_y(20);  // the distinct node is (20, 5)
  for (const bool bounded : {true, false}) {
    params.reachable.enabled = bounded;
    aerloc::Localiser loc(params, grid, distinct_descriptor);
    loc.initialise_in_disc(px, py, 300.0, 0.0, std::numeric_limits<double>::infinity());
    ASSERT_EQ(loc.reachable_region().has_value(), bounded);
    int injected = 0;
    for (int t = 0; t < 5; ++t) injected += loc.step(textured, 0.9, t).injected;
    EXPECT_GT(injected, 0) << "bounded " << bounded;
    const aerloc::Particles& p = loc.filter().particles();
    int outside = 0;
    // Beyond the region's 308 m by more than the motion noise of the steps since a draw.
    for (int n = 0; n < p.size(); ++n) outside += std::hypot(p.x[n] - px, p.y[n] - py) > 308.0 + 40.0;
    if (bounded) {
      // The random texture gives no odometry: 4 failed steps of the margin's 2 m each.
      ASSERT_TRUE(loc.reachable_region());
      EXPECT_DOUBLE_EQ(loc.reachable_region()->radius_m, 300.0 + 4 * 2.0);
      EXPECT_EQ(outside, 0);
      EXPECT_EQ(particles_at_distinct_entry(p, *grid), 0);
    } else {
      EXPECT_GT(particles_at_distinct_entry(p, *grid), 0);
    }
  }
  // A global start ends the region.
  params.reachable.enabled = true;
  aerloc::Localiser loc(params, grid, distinct_descriptor);
  loc.initialise_in_disc(px, py, 300.0, 0.0, std::numeric_limits<double>::infinity());
  loc.initialise_uniform();
  EXPECT_FALSE(loc.reachable_region());
}

TEST(Localiser, APriorSeedsTheFirstFrameFromTheCandidatesInsideItsDiscAndNearItsHeading) {
  // The distinct entry (node (20, 5), yaw 90°) lies inside a 700 m prior, 500 m from its centre.
  const auto grid = distinct_entry_grid();
  aerloc::LocaliserParams params;
  params.filter.initial_particles = 3000;
  params.filter.kld.max_particles = 3000;
  params.filter.recovery.enabled = false;
  params.retrieval.min_candidates = 1;
  params.retrieval.share_of_entries = 1e-6;  // one candidate: the distinct entry
  params.global_initialisation = aerloc::GlobalInitialisation::kRetrieval;  // the node's default
  const double cx = grid->node_x(20) - 500.0, cy = grid->node_y(5);
  const double inf = std::numeric_limits<double>::infinity();
  const auto seeded_near_entry = [&](bool region, double yaw, double yaw_sigma) {
    params.reachable.enabled = region;
    aerloc::Localiser loc(params, grid, distinct_descriptor);
    loc.initialise_in_disc(cx, cy, 700.0, yaw, yaw_sigma);
    const aerloc::LocaliserResult r = loc.step(textured_frame(), 0.9, 0);
    return std::make_pair(r.seeded_candidates, particles_at_distinct_entry(loc.filter().particles(), *grid));
  };
  // Uniform over the 1.54 km² disc, the 120 m × 90° window around the entry holds ~0.7% of them.
  const auto [candidates, near] = seeded_near_entry(true, 0.0, inf);
  EXPECT_EQ(candidates, 1);
  EXPECT_GT(near, 3000 * 0.6);  // 80% are seeded around the one candidate
  EXPECT_EQ(seeded_near_entry(false, 0.0, inf).first, 0);
  EXPECT_LT(seeded_near_entry(false, 0.0, inf).second, 3000 * 0.05);
  // A heading of 90° ± 5° keeps the candidate; 0° ± 5° rules it out.
  EXPECT_GT(seeded_near_entry(true, kPi / 2, 5 * kPi / 180).second, 3000 * 0.6);
  const auto [ruled_out, left] = seeded_near_entry(true, 0.0, 5 * kPi / 180);
  EXPECT_EQ(ruled_out, 0);
  EXPECT_EQ(left, 0);
  // A prior finer than the grid (one node, 8 entries, within 60 m; at least 50 candidates asked
  // for): no retrieval to select with, the particles stay uniform within the disc.
  params.retrieval.min_candidates = 50;
  params.reachable.enabled = true;
  aerloc::Localiser fine(params, grid, distinct_descriptor);
  fine.initialise_in_disc(grid->node_x(20) + 10.0, grid->node_y(5), 60.0, 0.0, inf);
  EXPECT_EQ(fine.step(textured_frame(), 0.9, 0).seeded_candidates, 0);
  const aerloc::Particles& p = fine.filter().particles();
  for (int n = 0; n < p.size(); ++n)
    ASSERT_LT(std::hypot(p.x[n] - grid->node_x(20) - 10.0, p.y[n] - grid->node_y(5)), 60.0 + 20.0);
}

TEST(Localiser, ConfidenceCheckClearsTheFlagOnAFrameAtTheTablesFloor) {
  const auto grid = constant_grid();
  cv::Mat frame(120, 120, CV_8UC1);
  cv::randu(frame, 0, 255);
  auto flags = [&](bool frame_above_floor) {
    aerloc::LocaliserParams params;
    params.filter.initial_particles = 500;
    params.filter.kld.min_particles = 500;
    params.measurement.likelihood = aerloc::LikelihoodKind::kCalibrated;
    params.measurement.calibrated.z = {0.0, 32.0, 64.0};
    params.measurement.calibrated.log_ratio = {2.0, -1.0, -1.0};  // the floor −1 from z = 32
    params.measurement.calibrated.exponent = 0.1;  // as shipped: one bad frame leaves the monitor quiet
    params.confidence.hold_steps = 15;
    params.confidence.frame_above_floor = frame_above_floor;
    params.thinning.converged_every = 1;  // every frame measured: step 40's is checked
    params.motion.sigma_xy_m = 0.2;
    params.motion.sigma_yaw_rad = 0.01;
    int step = 0;
    aerloc::Localiser loc(params, grid, [&](const cv::Mat&, double) {
      Eigen::VectorXf d = Eigen::VectorXf::Zero(16);
      d[0] = 32.f;
      d[1] = step == 40 ? 48.f : 8.f;  // a good match at the estimate, then one frame at the floor
      return d;
    });
    loc.initialise_at(20.0, 20.0, 0.0, 1.0, 0.01);
    std::vector<aerloc::LocaliserResult> r;
    for (; step < 42; ++step) r.push_back(loc.step(frame, 0.5, step));
    EXPECT_GT(r[40].estimate_log_ratio, 0.0);  // the running mean alone would keep the flag
    return std::vector<bool>{r[39].estimate.converged, r[40].estimate.converged, r[41].estimate.converged};
  };
  EXPECT_EQ(flags(true), (std::vector<bool>{true, false, true}));
  EXPECT_EQ(flags(false), (std::vector<bool>{true, true, true}));
}

// ConfidenceCheckParams::hold_needs_odometry: a frame that the odometry cannot match to the last
// one (a kidnapped aircraft's camera jumps to unrelated ground) restarts the hold, though the
// camera still matches the map at the estimate; without it the flag stays set across the break.
TEST(Localiser, ConfidenceCheckRestartsTheHoldWhereTheOdometryBreaks) {
  const auto grid = constant_grid();
  cv::Mat frame(120, 120, CV_8UC1), unrelated(120, 120, CV_8UC1);
  cv::theRNG().state = 7;
  cv::randu(frame, 0, 255);
  cv::randu(unrelated, 0, 255);
  constexpr int kBreak = 40, kHold = 15;
  auto run = [&](bool hold_needs_odometry) {
    aerloc::LocaliserParams params = tight_calibrated_params();
    params.confidence.hold_steps = kHold;
    params.confidence.hold_needs_odometry = hold_needs_odometry;
    aerloc::Localiser loc(params, grid, [&](const cv::Mat&, double) {
      Eigen::VectorXf d = Eigen::VectorXf::Zero(16);
      d[0] = 32.f;
      d[1] = 8.f;  // LLR +1.5 at every pose: the camera matches the map at the estimate throughout
      return d;
    });
    loc.initialise_at(20.0, 20.0, 0.0, 1.0, 0.01);
    std::vector<aerloc::LocaliserResult> r;
    for (int step = 0; step < 80; ++step) r.push_back(loc.step(step == kBreak ? unrelated : frame, 0.5, step));
    return r;
  };
  const auto on = run(true), off = run(false);
  // The unrelated frame breaks the odometry into it and out of it.
  ASSERT_FALSE(on[kBreak].odometry.valid);
  ASSERT_FALSE(on[kBreak + 1].odometry.valid);
  ASSERT_TRUE(on[kBreak + 2].odometry.valid);
  EXPECT_TRUE(on[kBreak - 1].estimate.converged);
  for (int s = kBreak; s < kBreak + 2 + kHold - 1; ++s) EXPECT_FALSE(on[s].estimate.converged) << "step " << s;
  EXPECT_EQ(on[kBreak + 1].steps_agreeing, 0);
  EXPECT_TRUE(on[kBreak + 2 + kHold].estimate.converged);
  for (int s = kBreak - 1; s < 80; ++s) EXPECT_TRUE(off[s].estimate.converged) << "step " << s;
}

// RecoveryGateParams: a dip of the likelihood while the camera still matches the map at the
// estimate makes the monitor fire, but the gate keeps recovery from injecting; once the camera
// stops matching there (a kidnapped aircraft), injection starts.
TEST(Localiser, RecoveryGateInjectsOnlyWhileTheEstimateLooksLost) {
  const auto grid = constant_grid();  // every node 32·e₀: all particles weigh the same
  const cv::Mat frame = textured_frame();
  struct Counts { int dip_injected = 0, dip_steps_firing = 0, dip_steps_recovering = 0, lost_injected = 0; };
  const auto run = [&](bool gate) {
    aerloc::LocaliserParams params = tight_calibrated_params();
    params.recovery_gate.enabled = gate;
    int step = 0;
    // The camera's descriptor z from the map's: a good match (LLR 1.5), a dip that still
    // matches (LLR 0.5: the monitor's short-term average falls to e^−1 of its long-term one),
    // then no match (LLR −1).
    const auto distance = [&] { return step < 30 ? 8.0 : step < 45 ? 24.0 : 48.0; };
    aerloc::Localiser loc(params, grid, [&](const cv::Mat&, double) {
      Eigen::VectorXf d = Eigen::VectorXf::Zero(16);
      d[0] = 32.f;
      d[1] = static_cast<float>(distance());
      return d;
    });
    loc.initialise_at(20.0, 20.0, 0.0, 1.0, 0.01);
    Counts c;
    for (; step < 80; ++step) {
      const aerloc::LocaliserResult r = loc.step(frame, 0.5, step);
      if (step >= 30 && step < 45) {
        c.dip_injected += r.injected;
        c.dip_steps_firing += loc.filter().monitor().lost_probability() > 0.0;
        c.dip_steps_recovering += r.estimate.recovering;
        EXPECT_GT(r.estimate_log_ratio, 0.0) << "step " << step;
      } else if (step >= 45) {
        c.lost_injected += r.injected;
      }
    }
    return c;
  };
  const Counts gated = run(true), ungated = run(false);
  EXPECT_GT(gated.dip_steps_firing, 0);   // the monitor fires during the dip either way
  EXPECT_GT(ungated.dip_injected, 0);     // Thrun's rule injects then
  EXPECT_EQ(gated.dip_injected, 0);       // the gate does not: the estimate still matches
  EXPECT_EQ(gated.dip_steps_recovering, 0);  // and status_t does not say it is recovering
  EXPECT_GT(ungated.dip_steps_recovering, 0);
  EXPECT_GT(gated.lost_injected, 0);      // and it does once the estimate no longer matches
}

// RecoveryGateParams::max_estimate_log_ratio (−0.15): a long stretch where the camera matches
// the estimate a little worse than a false pose (LLR −0.05) keeps the gate shut, where a gate at
// 0 would inject (docs/reliability.md §1.9); no match at all (LLR −1) opens it.
TEST(Localiser, RecoveryGateStaysShutOverAStretchThatMatchesSlightlyWorseThanUsual) {
  const auto grid = constant_grid();
  const cv::Mat frame = textured_frame();
  struct Injected { int stretch = 0, lost = 0; double stretch_mean_log_ratio = 0.0; };
  const auto run = [&](double max_estimate_log_ratio) {
    aerloc::LocaliserParams params = tight_calibrated_params();  // LLR = 2 − z/16
    EXPECT_EQ(params.recovery_gate.max_estimate_log_ratio, -0.15);  // the default
    params.recovery_gate.max_estimate_log_ratio = max_estimate_log_ratio;
    int step = 0;
    aerloc::Localiser loc(params, grid, [&](const cv::Mat&, double) {
      Eigen::VectorXf d = Eigen::VectorXf::Zero(16);
      d[0] = 32.f;
      d[1] = step < 30 ? 8.f : step < 90 ? 32.8f : 48.f;  // LLR 1.5, then −0.05, then −1
      return d;
    });
    loc.initialise_at(20.0, 20.0, 0.0, 1.0, 0.01);
    Injected n;
    for (; step < 130; ++step) {
      const aerloc::LocaliserResult r = loc.step(frame, 0.5, step);
      if (step >= 30 && step < 90) n.stretch += r.injected;
      if (step == 89) n.stretch_mean_log_ratio = r.estimate_log_ratio;
      if (step >= 90) n.lost += r.injected;
    }
    return n;
  };
  const Injected shipped = run(-0.15), at_zero = run(0.0);
  EXPECT_LT(shipped.stretch_mean_log_ratio, 0.0);  // the mean has settled below 0 …
  EXPECT_GT(shipped.stretch_mean_log_ratio, -0.15);  // … but not below the gate
  EXPECT_EQ(shipped.stretch, 0);
  EXPECT_GT(at_zero.stretch, 0);
  EXPECT_GT(shipped.lost, 0);
}

// RecoveryGateParams::open_at_floor: after a kidnap the old place's frames fall to the table's
// floor at once, and the monitor doubts at once; the gate opens then, where the running mean of
// the LLR would keep it shut for about ten frames more.
TEST(Localiser, RecoveryGateOpensAtOnceOnAFrameAtTheFloor) {
  const auto grid = constant_grid();
  const cv::Mat frame = textured_frame();
  constexpr int kJump = 30;
  struct First { int step = -1; double mean_log_ratio = 0.0; };
  const auto first_injection = [&](bool open_at_floor) {
    aerloc::LocaliserParams params = tight_calibrated_params();
    params.measurement.calibrated.z = {0.0, 32.0, 64.0};
    params.measurement.calibrated.log_ratio = {2.0, -1.0, -1.0};  // the floor −1 from z = 32
    params.recovery_gate.open_at_floor = open_at_floor;
    int step = 0;
    aerloc::Localiser loc(params, grid, [&](const cv::Mat&, double) {
      Eigen::VectorXf d = Eigen::VectorXf::Zero(16);
      d[0] = 32.f;
      d[1] = step < kJump ? 8.f : 48.f;  // LLR 1.25 at the estimate, then the floor on every frame
      return d;
    });
    loc.initialise_at(20.0, 20.0, 0.0, 1.0, 0.01);
    First first;
    for (; step < 80 && first.step < 0; ++step) {
      const aerloc::LocaliserResult r = loc.step(frame, 0.5, step);
      if (step < kJump) EXPECT_EQ(r.injected, 0) << "step " << step;
      if (r.injected > 0) first = {step, r.estimate_log_ratio};
    }
    return first;
  };
  const First at_floor = first_injection(true), by_mean = first_injection(false);
  ASSERT_GE(at_floor.step, kJump);
  EXPECT_LE(at_floor.step, kJump + 1);
  EXPECT_GT(at_floor.mean_log_ratio, 0.0);  // the running mean alone would not have opened it
  ASSERT_GT(by_mean.step, at_floor.step + 4);
  EXPECT_LT(by_mean.mean_log_ratio, 0.0);
}

// MeasurementThinningParams: once the flag is set, the network runs on one frame in
// converged_every and the update after deferred frames weighs for all of them; before the flag,
// and with converged_every 1, on every frame.
TEST(Localiser, OnceConvergedTheNetworkRunsOnOneFrameInNAndItsUpdateStandsForAllOfThem) {
  const auto grid = constant_grid();
  const cv::Mat frame = textured_frame();
  struct Run { std::vector<aerloc::LocaliserResult> steps; int calls = 0; };
  const auto run = [&](int every) {
    aerloc::LocaliserParams params = tight_calibrated_params();  // LLR = 2 − z/16
    params.confidence.hold_steps = 10;
    params.thinning.converged_every = every;
    Run out;
    aerloc::Localiser loc(params, grid, [&](const cv::Mat&, double) {
      ++out.calls;
      Eigen::VectorXf d = Eigen::VectorXf::Zero(16);
      d[0] = 32.f;
      d[1] = 8.f;  // LLR 1.5 at every pose
      return d;
    });
    loc.initialise_at(20.0, 20.0, 0.0, 1.0, 0.01);
    for (int step = 0; step < 60; ++step) out.steps.push_back(loc.step(frame, 0.5, step));
    return out;
  };
  const Run every = run(1), thinned = run(3);
  EXPECT_EQ(every.calls, 60);
  int first = -1;
  for (int s = 0; s < 60 && first < 0; ++s)
    if (thinned.steps[s].estimate.converged) first = s;
  ASSERT_GE(first, 10);
  ASSERT_LT(first, 40);
  for (int s = 0; s <= first; ++s) EXPECT_FALSE(thinned.steps[s].update_deferred) << "step " << s;
  // After the first converged step: two frames deferred, one measured, and so on.
  for (int s = first + 1; s < 60; ++s) {
    ASSERT_TRUE(thinned.steps[s].estimate.converged) << "step " << s;
    EXPECT_EQ(thinned.steps[s].update_deferred, (s - first) % 3 != 0) << "step " << s;
    EXPECT_FALSE(thinned.steps[s].update_skipped) << "step " << s;
  }
  const int deferred = 2 * ((60 - 1 - first) / 3) + (60 - 1 - first) % 3;
  EXPECT_EQ(thinned.calls, 60 - deferred);
  EXPECT_EQ(thinned.steps.back().updates_skipped, 0);  // deferred frames are not skipped ones
  // A deferred frame neither resamples nor feeds the running mean at the estimate.
  for (int s = first + 1; s < 60; ++s)
    if (thinned.steps[s].update_deferred) {
      EXPECT_FALSE(thinned.steps[s].resampled) << "step " << s;
      EXPECT_EQ(thinned.steps[s].estimate_log_ratio, thinned.steps[s - 1].estimate_log_ratio) << "step " << s;
    }
}


// ConfidenceCheckParams::hold_steps counts the hypothesis's flagged steps: a few frames that
// match worse (the monitor doubts, so the filter's own flag drops) pause the count, and the flag
// is back as soon as the filter's is, not a whole hold later.
TEST(Localiser, ConfidenceHoldPausesWhileTheFiltersOwnFlagDipsAndResumesAfter) {
  const auto grid = constant_grid();
  const cv::Mat frame = textured_frame();
  constexpr int kHold = 30, kDip = 50, kDipFrames = 5;
  aerloc::LocaliserParams params = tight_calibrated_params();  // LLR = 2 − z/16
  params.confidence.hold_steps = kHold;
  params.thinning.converged_every = 1;  // the dip's frames are all measured
  int step = 0;
  aerloc::Localiser loc(params, grid, [&](const cv::Mat&, double) {
    Eigen::VectorXf d = Eigen::VectorXf::Zero(16);
    d[0] = 32.f;
    d[1] = step >= kDip && step < kDip + kDipFrames ? 28.f : 8.f;  // LLR 1.5, a dip to 0.25
    return d;
  });
  loc.initialise_at(20.0, 20.0, 0.0, 1.0, 0.01);
  std::vector<aerloc::LocaliserResult> r;
  for (; step < 120; ++step) r.push_back(loc.step(frame, 0.5, step));
  ASSERT_TRUE(r[kDip - 1].estimate.converged);
  const int before = r[kDip - 1].steps_agreeing;
  int off = 0, back = -1;
  for (int s = kDip; s < 120; ++s) {
    off += !r[s].estimate.converged;
    EXPECT_GE(r[s].steps_agreeing, before) << "step " << s;  // never restarted
    if (s > kDip && back < 0 && r[s].estimate.converged && !r[s - 1].estimate.converged) back = s;
  }
  ASSERT_GT(off, 0);          // the dip did clear the flag …
  ASSERT_GT(back, 0);
  EXPECT_EQ(off, back - kDip);  // … only until the filter's own flag was back, in one stretch
  EXPECT_LT(back, kDip + kDipFrames + kHold);  // well before a restarted hold would end
  for (int s = back; s < 120; ++s) EXPECT_TRUE(r[s].estimate.converged) << "step " << s;
}
