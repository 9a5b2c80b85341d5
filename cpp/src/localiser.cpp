// Copyright aerloc authors.
#include "aerloc/localiser.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

namespace aerloc {
namespace {

using Clock = std::chrono::steady_clock;
double ms_since(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

LocaliserParams with_grid_geometry(LocaliserParams p, const DescriptorGrid& grid) {
  if (grid.input_px() > 0) p.embedder.input_px = grid.input_px();
  if (grid.footprint_m() > 0) p.embedder.footprint_m = grid.footprint_m();
  p.embedder.descriptor_dim = grid.dim();
  return p;
}

std::variant<HomographyOdometry, FlowOdometry> make_odometry(const LocaliserParams& p) {
  if (p.odometry_kind == OdometryKind::kFlow) return FlowOdometry(p.flow_odometry);
  return HomographyOdometry(p.odometry);
}

std::string joined(const std::vector<std::string>& names) {
  std::string text;
  for (const std::string& n : names) text += (text.empty() ? "" : ",") + n;
  return text;
}

// The camera model's classes must be the terrain map's (in the same order for the terrain
// classifier, the map's object class among the detector's) and come from the same colour
// decoding: the models compare them class by class. Refused at start-up, not at the first frame.
void check_model_fits_terrain_map(MeasurementKind kind, const DenseModelInfo& model,
                                  const std::string& path, const TerrainMap& map) {
  if (kind == MeasurementKind::kObjectCounts) {
    if (std::find(model.classes.begin(), model.classes.end(), map.object_class()) == model.classes.end())
      throw std::runtime_error("object detector '" + path + "' detects " + joined(model.classes) +
                               " but the terrain map's objects are " + map.object_class());
  } else if (model.classes != map.class_names()) {
    throw std::runtime_error("terrain classifier '" + path + "' predicts " + joined(model.classes) +
                             " but the terrain map has " + joined(map.class_names()));
  }
  if (!model.decoding_sha256.empty() && !map.decoding_sha256().empty() &&
      model.decoding_sha256 != map.decoding_sha256())
    throw std::runtime_error("model '" + path + "' was trained on another map colour decoding " +
                             "than the terrain map's (rerun python -m train.terrain_map)");
}

}  // namespace

Localiser::Localiser(const LocaliserParams& params, std::shared_ptr<const DescriptorGrid> grid,
                     std::shared_ptr<const TerrainMap> terrain_map)
    : Localiser(params, std::move(grid), EmbedFunction{}) {
  const MeasurementKind kind = params_.measurement_kind;
  if (kind == MeasurementKind::kEmbedding) return;
  if (!terrain_map)
    throw std::invalid_argument("Localiser: this measurement model needs a terrain map");
  terrain_map_ = std::move(terrain_map);
  if (kind == MeasurementKind::kObjectCounts) {
    object_detector_ = std::make_unique<ObjectDetector>(params_.object_detector);
    check_model_fits_terrain_map(kind, object_detector_->info(), params_.object_detector.model_path,
                                 *terrain_map_);
  } else {
    terrain_classifier_ = std::make_unique<TerrainClassifier>(params_.terrain_classifier);
    check_model_fits_terrain_map(kind, terrain_classifier_->info(),
                                 params_.terrain_classifier.model_path, *terrain_map_);
  }
  if (kind == MeasurementKind::kBrief)
    brief_ = std::make_unique<BriefMeasurementModel>(terrain_map_, params_.brief);
  else
    class_counts_ = std::make_unique<ClassCountMeasurementModel>(terrain_map_, params_.class_counts);
}

Localiser::Localiser(const LocaliserParams& params, std::shared_ptr<const DescriptorGrid> grid,
                     EmbedFunction embed)
    : params_(grid ? with_grid_geometry(params, *grid) : params),
      grid_(std::move(grid)),
      embed_(std::move(embed)),
      odometry_(make_odometry(params_)),
      motion_(params_.motion),
      measurement_(grid_, params_.measurement),
      filter_(params_.filter) {
  if (grid_) filter_.set_injection_bounds(grid_->bounds());
  if (!embed_ && params_.measurement_kind == MeasurementKind::kEmbedding) {
    embedder_ = std::make_unique<ImageEmbedder>(params_.embedder);
    ImageEmbedder* e = embedder_.get();
    embed_ = [e](const cv::Mat& image, double mpp) { return e->embed(image, mpp); };
  }
}

double Localiser::footprint_m() const {
  if (terrain_classifier_) return terrain_classifier_->info().footprint_m;
  if (object_detector_) return object_detector_->info().footprint_m;
  return params_.embedder.footprint_m;
}

Observation Localiser::observe(const cv::Mat& image, double metres_per_pixel) {
  Observation z;
  switch (params_.measurement_kind) {
    case MeasurementKind::kEmbedding: z.descriptor = embed_(image, metres_per_pixel); break;
    case MeasurementKind::kBrief:
      z.terrain = terrain_classifier_->classify(image, metres_per_pixel);
      break;
    case MeasurementKind::kTerrainCounts:
      z.counts = class_sums(terrain_classifier_->classify(image, metres_per_pixel));
      break;
    case MeasurementKind::kObjectCounts:
      z.counts = object_detector_->detect(image, metres_per_pixel);
      break;
  }
  return z;
}

int Localiser::update(const Observation& z) {
  switch (params_.measurement_kind) {
    case MeasurementKind::kEmbedding: return filter_.update(measurement_, z.descriptor);
    case MeasurementKind::kBrief: return filter_.update(*brief_, z.terrain);
    case MeasurementKind::kTerrainCounts:
    case MeasurementKind::kObjectCounts: return filter_.update(*class_counts_, z.counts);
  }
  return 0;
}

void Localiser::initialise_uniform() {
  filter_.init_uniform(grid_->bounds());
  initialised_ = true;
  reset_confidence();
}

void Localiser::initialise_at(double x, double y, double yaw, double sigma_xy, double sigma_yaw) {
  filter_.init_gaussian(x, y, yaw, sigma_xy, sigma_yaw);
  initialised_ = true;
  reset_confidence();
}

void Localiser::initialise_in_disc(double x, double y, double radius_m, double yaw, double yaw_sigma) {
  filter_.init_gaussian(x, y, yaw, 0.0, 0.0);  // N particles, uniform weights, a fresh monitor
  Particles& p = filter_.particles();
  constexpr double kPi = 3.14159265358979323846;
  std::uniform_real_distribution<double> unit(0.0, 1.0), angle(-kPi, kPi);
  std::normal_distribution<double> normal(0.0, 1.0);
  for (int i = 0; i < p.size(); ++i) {
    // Uniform over the disc: the radius's density grows with r, so r = R·√u.
    const double r = radius_m * std::sqrt(unit(filter_.rng())), theta = angle(filter_.rng());
    p.x[i] = x + r * std::cos(theta);
    p.y[i] = y + r * std::sin(theta);
    p.yaw[i] = wrap_angle(std::isfinite(yaw_sigma) ? yaw + yaw_sigma * normal(filter_.rng()) : angle(filter_.rng()));
  }
  initialised_ = true;
  reset_confidence();
}

void Localiser::reset_confidence() {
  // A new initialisation is a new hypothesis: nothing the check learnt about the old one holds.
  estimate_log_ratio_ = std::numeric_limits<double>::quiet_NaN();
  has_last_estimate_ = false;
  steps_agreeing_ = 0;
}

void Localiser::check_confidence(LocaliserResult& r, const Observation& observation) {
  const ConfidenceCheckParams& c = params_.confidence;
  Estimate& e = r.estimate;
  // Motion consistency: where the last estimate would be now by the odometry, against where
  // the estimate is. A switch to another hypothesis moves it by hundreds of metres.
  bool jumped = false;
  if (has_last_estimate_ && r.odometry.valid) {
    const OdometryResult& u = r.odometry;
    const double cy = std::cos(last_estimate_.yaw), sy = std::sin(last_estimate_.yaw);
    const double px = last_estimate_.x + cy * u.forward_m - sy * u.left_m;
    const double py = last_estimate_.y + sy * u.forward_m + cy * u.left_m;
    const double jump = std::hypot(e.x - px, e.y - py);
    jumped = jump > c.max_jump_m || !std::isfinite(jump);
  }
  steps_agreeing_ = e.converged && !jumped ? steps_agreeing_ + 1 : 0;
  last_estimate_ = e;
  has_last_estimate_ = true;
  // The camera against the map at the estimate, on the calibrated scale.
  const bool calibrated = params_.measurement_kind == MeasurementKind::kEmbedding &&
                          params_.measurement.likelihood == LikelihoodKind::kCalibrated;
  if (calibrated && !r.update_skipped && !r.frame_missing) {
    const double llr =
        params_.measurement.calibrated.log_ratio_at(measurement_.distance(e.x, e.y, e.yaw, observation.descriptor));
    estimate_log_ratio_ = std::isnan(estimate_log_ratio_) ? llr : estimate_log_ratio_ + c.alpha * (llr - estimate_log_ratio_);
  }
  r.estimate_log_ratio = estimate_log_ratio_;
  r.steps_agreeing = steps_agreeing_;
  if (!c.enabled) return;
  if (steps_agreeing_ < c.hold_steps) e.converged = false;
  if (calibrated && !(estimate_log_ratio_ >= c.min_mean_log_ratio)) e.converged = false;
}

LocaliserResult Localiser::step(const cv::Mat& image, double metres_per_pixel, int64_t utime) {
  if (image.empty() || image.depth() != CV_8U)
    throw std::invalid_argument("Localiser::step: need a non-empty 8-bit image");
  const auto t_start = Clock::now();
  LocaliserResult r;
  r.utime = utime;
  if (!initialised_) initialise_uniform();

  // Unknown scale: the frame is assumed to frame the grid footprint across its shorter side
  // (the embedder then uses the largest centre square), which fixes the scale for odometry too.
  double mpp = metres_per_pixel;
  if (!(mpp > 0.0) || !std::isfinite(mpp))
    mpp = footprint_m() / std::min(image.cols, image.rows);

  // 0. Odometry-sized frame (very large frames are downscaled first; the odometry converts to
  // grey itself) and its texture: a blank frame (water, fog) carries no place information.
  const cv::Mat* frame = &image;
  double odo_mpp = mpp;
  const int longest = std::max(image.cols, image.rows);
  if (params_.odometry_max_side > 0 && longest > params_.odometry_max_side) {
    const double f = static_cast<double>(params_.odometry_max_side) / longest;
    cv::resize(image, small_, cv::Size(), f, f, cv::INTER_AREA);
    odo_mpp = mpp * image.cols / small_.cols;
    frame = &small_;
  }
  {
    cv::Scalar mean, stddev;
    cv::meanStdDev(*frame, mean, stddev);
    r.texture_std = std::max({stddev[0], stddev[1], stddev[2]});
  }
  r.update_skipped = params_.min_texture_std > 0.0 && r.texture_std < params_.min_texture_std;

  // 1. Observe: the camera-side network on the frame, F(Y_t) (paper 1, §V.A) or the terrain
  // classes / object detections Î (paper 2, §IV).
  auto t0 = Clock::now();
  Observation observation;
  if (!r.update_skipped) observation = observe(image, metres_per_pixel);
  r.timings.embed = ms_since(t0);

  // 2. Visual odometry u_t between t−1 and t (paper 1 §V.B, or paper 2's Lucas–Kanade flow).
  t0 = Clock::now();
  r.odometry = std::visit([&](auto& odometry) { return odometry.update(*frame, odo_mpp); }, odometry_);
  r.timings.odometry = ms_since(t0);

  // 3. Predict with the motion model (eq. 3). The first frame has no motion to apply.
  t0 = Clock::now();
  if (has_previous_frame_) {
    if (!r.odometry.valid) ++odometry_failures_;
    filter_.predict(motion_, r.odometry);
  }
  has_previous_frame_ = true;
  r.timings.predict = ms_since(t0);

  // 4. Update: ω_t = ω_{t−1} P(z_t | x_t), then normalise (§V.A); estimate from the weighted set.
  // A textureless frame leaves the (normalised) weights as they are.
  t0 = Clock::now();
  if (!r.update_skipped) {
    r.off_grid = update(observation);
    filter_.normalise();
  } else {
    ++updates_skipped_;
  }
  r.estimate = filter_.estimate();
  check_confidence(r, observation);
  r.timings.update = ms_since(t0);

  // 5. Low-variance resampling when Neff < 2N/3 (§V), to the KLD count or the paper's 10 % decay;
  // while the likelihood monitor says the filter is lost, resampling with uniform injection.
  t0 = Clock::now();
  if (!r.update_skipped) {
    const ResampleResult resampling = filter_.resample_or_inject();
    r.resampled = resampling.resampled;
    r.injected = resampling.injected;
  }
  r.timings.resample = ms_since(t0);

  r.steps = ++steps_;
  r.odometry_failures = odometry_failures_;
  r.updates_skipped = updates_skipped_;
  r.frames_missing = frames_missing_;
  r.timings.total = ms_since(t_start);
  return r;
}

LocaliserResult Localiser::predict_only(int64_t utime) {
  const auto t_start = Clock::now();
  LocaliserResult r;
  r.utime = utime;
  r.frame_missing = true;
  if (!initialised_) initialise_uniform();
  std::visit([](auto& odometry) { odometry.reset(); }, odometry_);
  // Before the first frame there is no motion to apply (as in step()).
  if (has_previous_frame_) {
    ++odometry_failures_;
    filter_.predict(motion_, r.odometry);  // invalid: the failure prior
  }
  r.timings.predict = ms_since(t_start);
  r.estimate = filter_.estimate();
  check_confidence(r, Observation{});
  r.steps = ++steps_;
  r.odometry_failures = odometry_failures_;
  r.updates_skipped = updates_skipped_;
  r.frames_missing = ++frames_missing_;
  r.timings.total = ms_since(t_start);
  return r;
}

}  // namespace aerloc
