// Copyright aerloc authors.
#include "aerloc/localiser.hpp"

#include "aerloc/compatibility.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <future>
#include <memory>
#include <opencv2/imgproc.hpp>
#include <stdexcept>
#include <string>
#include <utility>
#include <variant>

namespace aerloc {
namespace {

constexpr double kPi = 3.14159265358979323846;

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

const LocaliserParams& checked_initialisation(const LocaliserParams& p) {
  if (p.global_initialisation == GlobalInitialisation::kRetrieval &&
      p.measurement_kind != MeasurementKind::kEmbedding)
    throw std::invalid_argument("Localiser: retrieval-seeded initialisation needs the embedding measurement");
  if (p.recovery_injection == RecoveryInjection::kRetrieval && p.measurement_kind != MeasurementKind::kEmbedding)
    throw std::invalid_argument("Localiser: retrieval-guided injection needs the embedding measurement");
  if (!(p.search.share >= 0.0 && p.search.share <= 1.0) || !(p.search.max_cluster_weight >= 0.0 && p.search.max_cluster_weight <= 1.0))
    throw std::invalid_argument("Localiser: search injection needs share and max_cluster_weight in [0, 1]");
  if (p.search.share > 0.0 && p.measurement_kind != MeasurementKind::kEmbedding)
    throw std::invalid_argument("Localiser: search injection needs the embedding measurement");
  if (p.thinning.converged_every < 1)
    throw std::invalid_argument("Localiser: thinning.converged_every must be at least 1 (1 = every frame)");
  const RetrievalSeedingParams& r = p.retrieval;
  if (!(r.share_of_entries > 0.0) || r.min_candidates < 1 || !(r.uniform_share >= 0.0 && r.uniform_share <= 1.0) ||
      !(r.sigma_spacings > 0.0) || !(r.sigma_bins > 0.0) || !std::isfinite(r.share_of_entries + r.sigma_spacings + r.sigma_bins))
    throw std::invalid_argument("Localiser: retrieval seeding needs share_of_entries > 0, min_candidates >= 1, "
                                "uniform_share in [0, 1] and finite sigmas > 0");
  return p;
}

const std::shared_ptr<const DescriptorGrid>& checked(const std::shared_ptr<const DescriptorGrid>& grid) {
  if (!grid) throw std::invalid_argument("Localiser: null grid");
  return grid;
}

EmbeddingMeasurement embedding_measurement(const LocaliserParams& p, const std::shared_ptr<const DescriptorGrid>& grid,
                                           EmbedFunction embed) {
  if (p.measurement_kind != MeasurementKind::kEmbedding)
    throw std::invalid_argument("Localiser: an embedding function serves only the embedding measurement");
  DescriptorMeasurementModel model(grid, p.measurement);  // its checks before the network loads
  if (!embed) {
    const auto embedder = std::make_shared<ImageEmbedder>(p.embedder);
    embed = [embedder](const cv::Mat& image, double mpp) { return embedder->embed(image, mpp); };
  }
  return {std::move(embed), std::move(model), p.embedder.footprint_m};
}

Measurement make_measurement(const LocaliserParams& p, const std::shared_ptr<const DescriptorGrid>& grid,
                             const std::shared_ptr<const TerrainMap>& map) {
  const MeasurementKind kind = p.measurement_kind;
  if (kind == MeasurementKind::kEmbedding) return embedding_measurement(p, grid, nullptr);
  if (!map) throw std::invalid_argument("Localiser: this measurement model needs a terrain map");
  if (kind == MeasurementKind::kObjectCounts) {
    ObjectDetector detector(p.object_detector);
    if (const std::string problem = terrain_model_problem(true, detector.info(), p.object_detector.model_path, *map);
        !problem.empty())
      throw std::runtime_error(problem);
    const double footprint_m = detector.info().footprint_m;
    return ObjectCountsMeasurement{std::move(detector), ClassCountMeasurementModel(map, p.class_counts), footprint_m};
  }
  TerrainClassifier classifier(p.terrain_classifier);
  if (const std::string problem = terrain_model_problem(false, classifier.info(), p.terrain_classifier.model_path, *map);
      !problem.empty())
    throw std::runtime_error(problem);
  const double footprint_m = classifier.info().footprint_m;
  if (kind == MeasurementKind::kBrief)
    return BriefMeasurement{std::move(classifier), BriefMeasurementModel(map, p.brief), footprint_m};
  return TerrainCountsMeasurement{std::move(classifier), ClassCountMeasurementModel(map, p.class_counts), footprint_m};
}

}  // namespace

Localiser::Localiser(const LocaliserParams& params, std::shared_ptr<const DescriptorGrid> grid,
                     std::shared_ptr<const TerrainMap> terrain_map)
    : params_(with_grid_geometry(checked_initialisation(params), *checked(grid))),
      grid_(std::move(grid)),
      measurement_(make_measurement(params_, grid_, terrain_map)),
      odometry_(make_odometry(params_)),
      motion_(params_.motion),
      filter_(params_.filter),
      region_(params_.reachable) {
  filter_.set_injection_bounds(grid_->bounds());
}

Localiser::Localiser(const LocaliserParams& params, std::shared_ptr<const DescriptorGrid> grid,
                     EmbedFunction embed)
    : params_(with_grid_geometry(checked_initialisation(params), *checked(grid))),
      grid_(std::move(grid)),
      measurement_(embedding_measurement(params_, grid_, std::move(embed))),
      odometry_(make_odometry(params_)),
      motion_(params_.motion),
      filter_(params_.filter),
      region_(params_.reachable) {
  filter_.set_injection_bounds(grid_->bounds());
}

double Localiser::footprint_m() const {
  return std::visit([](const auto& measurement) { return measurement.footprint_m; }, measurement_);
}

Observation Localiser::observe(const cv::Mat& image, double metres_per_pixel) {
  return std::visit([&](auto& measurement) { return Observation(measurement.observe(image, metres_per_pixel)); },
                    measurement_);
}

int Localiser::update(const Observation& z, int frames) {
  // The observation came from the same measurement, so it holds the Observation of its model.
  return std::visit(
      [&](auto& measurement) {
        using Model = decltype(measurement.model);
        return filter_.update(measurement.model, std::get<typename Model::Observation>(z), frames);
      },
      measurement_);
}

void Localiser::initialise_uniform() {
  filter_.init_uniform(grid_->bounds());
  initialised_ = true;
  retrieval_pending_ = false;
  region_.clear();
  reset_confidence();
}

void Localiser::initialise_at(double x, double y, double yaw, double sigma_xy, double sigma_yaw) {
  filter_.init_gaussian(x, y, yaw, sigma_xy, sigma_yaw);
  initialised_ = true;
  retrieval_pending_ = false;
  region_.clear();
  reset_confidence();
}

void Localiser::initialise_global() {
  initialise_uniform();
  retrieval_pending_ = params_.global_initialisation == GlobalInitialisation::kRetrieval;
}

std::vector<GridMatch> Localiser::retrieval_matches(const Observation& observation) const {
  const auto& descriptor = std::get<DescriptorMeasurementModel::Observation>(observation);
  const Disc* within = region_disc();
  return nearest_grid_entries(*grid_, descriptor, retrieval_candidates(*grid_, params_.retrieval, within), within);
}

int Localiser::seed_from_retrieval(const Observation& observation) {
  retrieval_pending_ = false;
  // A disc that holds no more entries than the retrieval asks for (a prior finer than a few
  // grid spacings): the candidates would be all of them, spread by σ beyond what the prior says.
  const Disc* within = region_disc();
  if (within && entries_within(*grid_, within) <= retrieval_candidates(*grid_, params_.retrieval, within)) return 0;
  std::vector<GridMatch> matches = retrieval_matches(observation);
  if (prior_heading_) {
    // Candidates whose orientation the prior's heading rules out (beyond 3σ and half a bin).
    const double tolerance = 3.0 * prior_heading_->second + kPi / grid_->orientations();
    matches.erase(std::remove_if(matches.begin(), matches.end(),
                                 [&](const GridMatch& m) {
                                   return std::abs(wrap_angle(m.yaw - prior_heading_->first)) > tolerance;
                                 }),
                  matches.end());
  }
  seed_around_matches(filter_.particles(), matches, *grid_, params_.retrieval, filter_.rng(), within);
  return static_cast<int>(matches.size());
}

void Localiser::initialise_in_disc(double x, double y, double radius_m, double yaw, double yaw_sigma) {
  filter_.init_gaussian(x, y, yaw, 0.0, 0.0);  // N particles, uniform weights, a fresh monitor
  Particles& p = filter_.particles();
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
  region_.start(x, y, radius_m);
  // With the region, retrieval seeds the first frame's particles as for a global start, but
  // from the candidates inside the disc and, given a heading, near it.
  retrieval_pending_ = params_.global_initialisation == GlobalInitialisation::kRetrieval && region_.disc();
  prior_heading_.reset();
  if (std::isfinite(yaw_sigma)) prior_heading_ = {yaw, yaw_sigma};
  reset_confidence();
}

void Localiser::reset_confidence() {
  // A new initialisation is a new hypothesis: nothing the check learnt about the old one holds.
  estimate_log_ratio_ = std::numeric_limits<double>::quiet_NaN();
  has_last_estimate_ = false;
  steps_agreeing_ = 0;
  frame_at_floor_ = false;
  deferred_frames_ = 0;
}

void Localiser::check_confidence(LocaliserResult& r, const Observation& observation) {
  const ConfidenceCheckParams& c = params_.confidence;
  Estimate& e = r.estimate;
  // Motion consistency: where the last estimate would be now by the odometry, against where
  // the estimate is. A switch to another hypothesis moves it by hundreds of metres.
  bool jumped = false;
  if (const auto predicted = last_estimate_moved(r.odometry); predicted && r.odometry.valid) {
    const double jump = std::hypot(e.x - predicted->x(), e.y - predicted->y());
    jumped = jump > c.max_jump_m || !std::isfinite(jump);
  }
  const bool odometry_break = has_last_estimate_ && !r.odometry.valid && c.hold_needs_odometry;
  // The hold counts the current hypothesis's steps with the filter's flag set. A jump or an
  // odometry break starts a new hypothesis; a step where the filter's own flag is off (the cloud
  // a little wider, the monitor doubting) is the same hypothesis, and only pauses the count.
  if (jumped || odometry_break)
    steps_agreeing_ = 0;
  else if (e.converged)
    ++steps_agreeing_;
  // The camera against the map at the estimate, on the calibrated scale.
  EmbeddingMeasurement* embedding = std::get_if<EmbeddingMeasurement>(&measurement_);
  const bool calibrated = embedding && params_.measurement.likelihood == LikelihoodKind::kCalibrated;
  bool frame_at_floor = false;
  if (calibrated && !r.update_skipped && !r.update_deferred && !r.frame_missing) {
    const Eigen::VectorXf& descriptor = std::get<Eigen::VectorXf>(observation);
    const LikelihoodTable& table = params_.measurement.calibrated;
    const double llr = table.log_ratio_at(embedding->model.distance(e.x, e.y, e.yaw, descriptor));
    estimate_log_ratio_ = std::isnan(estimate_log_ratio_) ? llr : estimate_log_ratio_ + c.alpha * (llr - estimate_log_ratio_);
    frame_at_floor = !(llr > table.floor());
  }
  frame_at_floor_ = frame_at_floor;
  r.estimate_log_ratio = estimate_log_ratio_;
  r.steps_agreeing = steps_agreeing_;
  if (c.enabled) {
    if (steps_agreeing_ < c.hold_steps) e.converged = false;
    if (calibrated && !(estimate_log_ratio_ >= c.min_mean_log_ratio)) e.converged = false;
    if (c.frame_above_floor && frame_at_floor) e.converged = false;
  }
  // With the flag as published: the next step's thinning follows it (MeasurementThinningParams).
  last_estimate_ = e;
  has_last_estimate_ = true;
}

bool Localiser::recovery_gate_open() const {
  const RecoveryGateParams& g = params_.recovery_gate;
  return !g.enabled || std::isnan(estimate_log_ratio_) || estimate_log_ratio_ < g.max_estimate_log_ratio ||
         (g.open_at_floor && frame_at_floor_);
}

std::optional<Eigen::Vector2d> Localiser::last_estimate_moved(const OdometryResult& u) const {
  if (!has_last_estimate_) return std::nullopt;
  const double cy = std::cos(last_estimate_.yaw), sy = std::sin(last_estimate_.yaw);
  return Eigen::Vector2d(last_estimate_.x + cy * u.forward_m - sy * u.left_m,
                         last_estimate_.y + sy * u.forward_m + cy * u.left_m);
}

LocaliserResult Localiser::step(const cv::Mat& image, double metres_per_pixel, int64_t utime) {
  if (image.empty() || image.depth() != CV_8U)
    throw std::invalid_argument("Localiser::step: need a non-empty 8-bit image");
  return step(image, cv::Mat(), metres_per_pixel, utime, true);
}

LocaliserResult Localiser::odometry_step(const cv::Mat& image, const cv::Mat& valid_mask, double metres_per_pixel,
                                         int64_t utime) {
  if (image.empty() || image.depth() != CV_8U)
    throw std::invalid_argument("Localiser::odometry_step: need a non-empty 8-bit image");
  if (!valid_mask.empty() && (valid_mask.type() != CV_8UC1 || valid_mask.size() != image.size()))
    throw std::invalid_argument("Localiser::odometry_step: the mask must be 8-bit, one channel, of the image's size");
  return step(image, valid_mask, metres_per_pixel, utime, false);
}

LocaliserResult Localiser::step(const cv::Mat& image, const cv::Mat& valid_mask, double metres_per_pixel,
                                int64_t utime, bool measure) {
  const auto t_start = Clock::now();
  LocaliserResult r;
  r.utime = utime;
  if (!initialised_) initialise_global();

  // Unknown scale: the frame is assumed to frame the grid footprint across its shorter side
  // (the embedder then uses the largest centre square), which fixes the scale for odometry too.
  double mpp = metres_per_pixel;
  if (!(mpp > 0.0) || !std::isfinite(mpp))
    mpp = footprint_m() / std::min(image.cols, image.rows);

  // 0. Odometry-sized frame (very large frames are downscaled first; the odometry converts to
  // grey itself) and its texture: a blank frame (water, fog) carries no place information.
  const cv::Mat* frame = &image;
  const cv::Mat* mask = &valid_mask;
  double odo_mpp = mpp;
  const int longest = std::max(image.cols, image.rows);
  if (params_.odometry_max_side > 0 && longest > params_.odometry_max_side) {
    const double f = static_cast<double>(params_.odometry_max_side) / longest;
    cv::resize(image, small_, cv::Size(), f, f, cv::INTER_AREA);
    odo_mpp = mpp * image.cols / small_.cols;
    frame = &small_;
    if (!valid_mask.empty()) {
      cv::resize(valid_mask, small_mask_, small_.size(), 0, 0, cv::INTER_NEAREST);
      mask = &small_mask_;
    }
  }
  {
    cv::Scalar mean, stddev;
    cv::meanStdDev(*frame, mean, stddev, *mask);  // of what the frame shows
    r.texture_std = std::max({stddev[0], stddev[1], stddev[2]});
  }
  r.update_skipped = !measure || (params_.min_texture_std > 0.0 && r.texture_std < params_.min_texture_std);
  // Locked: this frame is left for a later one (MeasurementThinningParams).
  r.update_deferred =
      !r.update_skipped && has_last_estimate_ && last_estimate_.converged &&
      deferred_frames_ + 1 < params_.thinning.converged_every;
  const bool measured = !r.update_skipped && !r.update_deferred;

  // 1. Observe: the camera-side network on the frame, F(Y_t) (paper 1, §V.A) or the terrain
  // classes / object detections Î (paper 2, §IV); on its own thread where concurrent.
  Observation observation;
  const auto observe_frame = [&] {
    const auto t = Clock::now();
    if (measured) observation = observe(image, metres_per_pixel);
    r.timings.embed = ms_since(t);
  };
  std::future<void> observing;
  if (params_.concurrent_observation)
    observing = std::async(std::launch::async, observe_frame);
  else
    observe_frame();

  // 2. Visual odometry u_t between t−1 and t (paper 1 §V.B, or paper 2's Lucas–Kanade flow).
  auto t0 = Clock::now();
  r.odometry = std::visit([&](auto& odometry) { return odometry.update(*frame, odo_mpp, *mask); }, odometry_);
  r.timings.odometry = ms_since(t0);

  // 3. Predict with the motion model (eq. 3). The first frame has no motion to apply.
  t0 = Clock::now();
  if (has_previous_frame_) {
    if (!r.odometry.valid) ++odometry_failures_;
    filter_.predict(motion_, r.odometry);
    region_.grow(motion_.last_applied(), r.odometry.valid, params_.motion.failure_inflation, grid_->bounds());
  }
  has_previous_frame_ = true;
  r.timings.predict = ms_since(t0);
  if (observing.valid()) observing.get();  // rethrows what observe threw

  // 4. Update: ω_t = ω_{t−1} P(z_t | x_t), then normalise (§V.A); estimate from the weighted set.
  // A textureless or deferred frame leaves the (normalised) weights as they are; the measured
  // frame after deferred ones stands for them too.
  t0 = Clock::now();
  if (measured && retrieval_pending_) r.seeded_candidates = seed_from_retrieval(observation);
  if (measured) {
    r.off_grid = update(observation, 1 + deferred_frames_);
    deferred_frames_ = 0;
    filter_.normalise();
  } else if (r.update_deferred) {
    ++deferred_frames_;
  } else {
    ++updates_skipped_;
  }
  weigh_pending_heading(r);
  r.estimate = filter_.estimate(last_estimate_moved(motion_.last_applied()));
  check_confidence(r, observation);
  r.timings.update = ms_since(t0);

  // 5. Low-variance resampling when Neff < 2N/3 (§V), to the KLD count or the paper's 10 % decay;
  // while the likelihood monitor says the filter is lost, resampling with uniform injection;
  // while no hypothesis holds the weight, sensor resetting (SearchInjectionParams).
  t0 = Clock::now();
  if (measured) {
    // The scan is one pass over the grid: only on a step that draws around this frame's matches.
    const bool injecting = filter_.monitor().injection_probability() > 0.0 && recovery_gate_open();
    r.estimate.recovering = injecting;  // status_t: recovery is injecting (the monitor alone may doubt)
    const bool retrieval_recovery = injecting && params_.recovery_injection == RecoveryInjection::kRetrieval;
    const bool searching = params_.search.share > 0.0 && r.estimate.cluster_weight < params_.search.max_cluster_weight;
    std::vector<GridMatch> matches;
    if (retrieval_recovery || searching) matches = retrieval_matches(observation);
    // Within the reachable region when a prior set one (none: the whole grid).
    const Disc* within = region_disc();
    const ParticleFilter::InjectionSampler uniform_in_region = [&](std::mt19937_64& rng, double& x, double& y,
                                                                   double& yaw) {
      draw_uniform(*grid_, rng, x, y, yaw, within);
    };
    const ParticleFilter::InjectionSampler around_matches = [&](std::mt19937_64& rng, double& x, double& y, double& yaw) {
      if (matches.empty())  // a region without a node in it
        uniform_in_region(rng, x, y, yaw);
      else
        draw_around_matches(matches, *grid_, params_.retrieval, rng, x, y, yaw, within);
    };
    const ResampleResult resampling = filter_.resample_or_inject(
        retrieval_recovery ? around_matches : within ? uniform_in_region : nullptr, injecting);
    r.resampled = resampling.resampled;
    r.injected = resampling.injected;
    if (searching) r.injected += filter_.inject(params_.search.share, around_matches);
  }
  r.timings.resample = ms_since(t0);

  r.steps = ++steps_;
  r.odometry_failures = odometry_failures_;
  r.updates_skipped = updates_skipped_;
  r.frames_missing = frames_missing_;
  r.timings.total = ms_since(t_start);
  return r;
}

void Localiser::set_heading(const Heading& heading) {
  if (!std::isfinite(heading.yaw) || !(heading.sigma > 0.0) || !std::isfinite(heading.sigma))
    throw std::invalid_argument("Localiser::set_heading: need a finite yaw and a positive finite sigma");
  pending_heading_ = heading;
}

void Localiser::weigh_pending_heading(LocaliserResult& r) {
  if (!pending_heading_) return;
  filter_.weigh_heading(*pending_heading_, params_.heading);
  pending_heading_.reset();
  r.heading_used = true;
}

LocaliserResult Localiser::predict_only(int64_t utime) {
  const auto t_start = Clock::now();
  LocaliserResult r;
  r.utime = utime;
  r.frame_missing = true;
  if (!initialised_) initialise_global();
  std::visit([](auto& odometry) { odometry.reset(); }, odometry_);
  // Before the first frame there is no motion to apply (as in step()).
  if (has_previous_frame_) {
    ++odometry_failures_;
    filter_.predict(motion_, r.odometry);  // invalid: the failure prior
    region_.grow(motion_.last_applied(), false, params_.motion.failure_inflation, grid_->bounds());
  }
  r.timings.predict = ms_since(t_start);
  weigh_pending_heading(r);
  r.estimate = filter_.estimate(last_estimate_moved(motion_.last_applied()));
  check_confidence(r, Observation{});
  r.steps = ++steps_;
  r.odometry_failures = odometry_failures_;
  r.updates_skipped = updates_skipped_;
  r.frames_missing = ++frames_missing_;
  r.timings.total = ms_since(t_start);
  return r;
}

}  // namespace aerloc
