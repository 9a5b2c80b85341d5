// Copyright aerloc authors.
//
// The whole localiser: camera-side network + visual odometry + particle filter (paper 1,
// Fig. 1), with the second paper's measurement models and odometry as alternatives.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <functional>
#include <limits>
#include <memory>
#include <opencv2/core.hpp>
#include <optional>
#include <utility>
#include <variant>

#include "aerloc/brief_measurement_model.hpp"
#include "aerloc/class_count_measurement_model.hpp"
#include "aerloc/embedder.hpp"
#include "aerloc/flow_odometry.hpp"
#include "aerloc/grid.hpp"
#include "aerloc/heading_model.hpp"
#include "aerloc/measurement_model.hpp"
#include "aerloc/motion_model.hpp"
#include "aerloc/object_detector.hpp"
#include "aerloc/odometry.hpp"
#include "aerloc/particle_filter.hpp"
#include "aerloc/reachable_region.hpp"
#include "aerloc/retrieval.hpp"
#include "aerloc/terrain_classifier.hpp"
#include "aerloc/terrain_map.hpp"

namespace aerloc {

/// What weighs the particles: the camera-side network and the measurement model that compares
/// its output with the map at each particle.
enum class MeasurementKind {
  kEmbedding,      ///< paper 1: image embedding vs the descriptor grid (DescriptorMeasurementModel)
  kBrief,          ///< paper 2, eqs. 1–2: terrain classes, BRIEF vs the terrain map
  kTerrainCounts,  ///< paper 2, eqs. 3–6: terrain class sums vs the terrain map's
  kObjectCounts,   ///< paper 2, eqs. 3–6: detected objects vs the terrain map's objects
};

/// Which visual odometry measures u_t.
enum class OdometryKind {
  kHomography,  ///< paper 1: ORB matching + RANSAC homography (HomographyOdometry)
  kFlow,        ///< paper 2: ORB keypoints tracked by pyramidal Lucas–Kanade (FlowOdometry)
};

/// A second opinion on the filter's converged flag (issue 15): the likelihood monitor only
/// sees a drop of the average likelihood, and a tight cloud locked onto the wrong place under a
/// changed appearance keeps its average. These checks look at the estimate itself.
struct ConfidenceCheckParams {
  bool enabled = true;
  /// Calibrated likelihood only: the running mean of LLR(z) at the estimate's own pose
  /// (likelihood.hpp) must be at least this. 0: on average the camera matches the map there at
  /// least as well as it matches a true pose as often as a false one.
  double min_mean_log_ratio = 0.0;
  /// Rate of that running mean (0.1 ≈ the last 10 frames).
  double alpha = 0.1;
  /// Calibrated likelihood only: this frame's own LLR at the estimate must be above the table's
  /// floor, i.e. its distance below the 99.5th percentile of true matches (likelihood.yaml). A
  /// true pose fails it on about 0.5% of frames; the old place after a kidnap on most, at once,
  /// where the running mean and the likelihood monitor take a few frames.
  bool frame_above_floor = true;
  /// The estimate may move this much more than the odometry says between two steps (metres)
  /// before it counts as a jump to another hypothesis.
  double max_jump_m = 50.0;
  /// The flag needs this many steps of the current hypothesis with the filter's own flag set: a
  /// lock onto a wrong place under a changed appearance holds for tens of steps, a true one for
  /// hundreds (docs/reliability.md §1.4). The hypothesis ends where the estimate jumps (more
  /// than max_jump_m against the odometry) or the odometry breaks (hold_needs_odometry); a step
  /// with the filter's own flag off (the cloud briefly wider than its threshold, the monitor
  /// doubting) pauses the count instead of restarting it, so that a held track is not withheld
  /// for another hundred steps after each dip (docs/reliability.md §1.10).
  int hold_steps = 100;
  /// A step without odometry (matching failed, or no frame) restarts the hold: it breaks the
  /// chain of relative motion that the hold checks, and the aircraft may since be anywhere (a
  /// kidnapped aircraft's odometry sees two unrelated frames; the old place's frames can stay
  /// above the floor for tens of steps, docs/reliability.md §1.6).
  bool hold_needs_odometry = true;
};

/// Where the particles start when nothing is known (no initialise*() call before the first step).
enum class GlobalInitialisation {
  kUniform,    ///< paper 1 §VI: uniformly over the grid's node rectangle and over yaw
  kRetrieval,  ///< issue 18: most particles around the grid entries nearest to the first
               ///< frame's descriptor (retrieval.hpp), the rest uniform; embedding only
};

/// Where recovery (augmented MCL, recovery.hpp) draws the particles it injects while the filter
/// is lost.
enum class RecoveryInjection {
  kUniform,    ///< Thrun's augmented MCL: uniformly over the grid and yaw
  kRetrieval,  ///< issue 15/18: around the grid entries nearest to this frame's descriptor
               ///< (retrieval.hpp, as kRetrieval initialisation spreads them); embedding only
};

/// Sensor resetting while the filter searches (Lenser & Veloso 2000; the mixture proposal of
/// Thrun, Fox, Burgard & Dellaert 2001, "Robust Monte Carlo localization for mobile robots"):
/// as long as no hypothesis holds the weight, each frame also proposes where the aircraft may
/// be. A share of the particles is redrawn around the grid entries nearest to the frame's
/// descriptor (retrieval.hpp), so that a place the first frame's retrieval missed, or that
/// uniform particles are too thin to cover, still gets particles when a later frame finds it.
/// Embedding only. Once one cluster holds the weight nothing is injected, so tracking is the
/// plain filter's.
struct SearchInjectionParams {
  /// Share of the particles redrawn per step while searching; 0 = off.
  double share = 0.0;
  /// Searching: the heaviest cluster holds less than this share of the weight.
  double max_cluster_weight = 0.5;
};

/// When recovery (recovery.hpp) may inject: the likelihood monitor fires on every dip of the
/// average likelihood, also while the aircraft is tracked, and particles injected then around
/// the frame's best matches can outgrow a true lock at an aliased place (docs/reliability.md
/// §1.7). With the calibrated likelihood, the estimate's own match decides whether it is lost.
struct RecoveryGateParams {
  /// Inject only while the running mean of LLR(z) at the estimate (ConfidenceCheckParams::alpha)
  /// is below max_estimate_log_ratio, or there is none yet. Off, or with the paper's
  /// likelihood: whenever the monitor says so (Thrun's augmented MCL).
  bool enabled = true;
  /// Below the converged flag's min_mean_log_ratio (0): a stretch where the camera matches the
  /// true place a little worse than usual keeps its particles, which the injected ones at
  /// look-alike places would outgrow; a lost estimate's mean falls well below it. Chosen on train
  /// tiles (docs/reliability.md §1.9).
  double max_estimate_log_ratio = -0.15;
  /// Open too while this frame's LLR at the estimate is at the table's floor (the flag's
  /// ConfidenceCheckParams::frame_above_floor test). After a kidnap the monitor doubts at once
  /// while the running mean takes ~10 frames to fall below the bound above, and by then the monitor has often
  /// settled again. Off by default: it did not recover more kidnapped flights
  /// (docs/reliability.md §1.8).
  bool open_at_floor = false;
};

/// Once the filter is locked, the camera-side network and the measurement update run on one
/// frame in `converged_every`, weighted for all of them (reweight()'s `frames`): AMCL's and
/// Beluga's update_min_d, which update only after the robot has moved. Frames 5 m apart under a
/// 115 m footprint see mostly the same ground, so one measured frame carries about what the
/// frames in between would (the calibrated table is tempered per frame for that reason,
/// likelihood.yaml's exponent), and the network is most of a locked step's time
/// (docs/results/bench.txt). Locked: the previous step's converged flag, after the confidence
/// checks. While searching, or once the flag drops, every frame is measured. A deferred frame
/// is not compared with the map at all, so the confidence checks see one frame in N too.
struct MeasurementThinningParams {
  /// Measure one frame in this many while converged; 1 = every frame.
  int converged_every = 2;
};

/// Parameters of Localiser: the choice of measurement and odometry, then one struct per
/// component (only the chosen ones are used).
struct LocaliserParams {
  MeasurementKind measurement_kind = MeasurementKind::kEmbedding;
  /// Paper 2's flow rather than paper 1's homography: on the train-tile tuning area it locks
  /// within 200 steps more often, with half the odometry failures and a quarter of the drift
  /// (docs/results/tracking_2026-12-25).
  OdometryKind odometry_kind = OdometryKind::kFlow;
  GlobalInitialisation global_initialisation = GlobalInitialisation::kUniform;
  RecoveryInjection recovery_injection = RecoveryInjection::kUniform;
  RetrievalSeedingParams retrieval;  ///< GlobalInitialisation::kRetrieval, RecoveryInjection::kRetrieval, search
  SearchInjectionParams search;
  /// model_path is used; input_px and footprint_m are taken from the grid header when it
  /// declares them (> 0), so that the camera crop matches the map crops of the grid.
  ImageEmbedderParams embedder;
  HomographyOdometryParams odometry;
  FlowOdometryParams flow_odometry;
  OdometryMotionModelParams motion;
  DescriptorMeasurementModelParams measurement;
  TerrainClassifierParams terrain_classifier;  ///< kBrief, kTerrainCounts
  ObjectDetectorParams object_detector;        ///< kObjectCounts
  BriefMeasurementModelParams brief;
  ClassCountMeasurementModelParams class_counts;
  ParticleFilterParams filter;
  RecoveryGateParams recovery_gate;
  MeasurementThinningParams thinning;
  /// After initialise_in_disc(): recovery and search injection, and their retrieval, stay
  /// within the prior's disc grown by the distance flown.
  ReachableRegionParams reachable;
  ConfidenceCheckParams confidence;
  /// set_heading(): how the autopilot's heading weighs the particles.
  HeadingModelParams heading;
  /// Frames larger than this (longest side, pixels) are downscaled (INTER_AREA) before ORB:
  /// odometry needs only a few hundred features. 0 = never.
  int odometry_max_side = 640;
  /// A frame whose grey-level standard deviation (over the odometry-sized frame) is below this
  /// is textureless (water, fog, a lens cap): its embedding says nothing about the place, so
  /// the measurement update (and the embedding) is skipped and the filter only predicts, with
  /// the motion model's failure noise when odometry fails too. 0 = never skip.
  double min_texture_std = 2.0;
  /// Observe on a second thread while the odometry and the prediction run on the caller's: the
  /// two depend only on the frame, so a step's result is the same either way and its wall time
  /// falls from embed + odometry + predict to about the longer of the two branches. false: all
  /// stages on the caller's thread, one after the other (a single-core computer).
  bool concurrent_observation = true;
};

/// Wall time of each stage of one step, milliseconds. `embed` is the camera-side network,
/// whichever it is (embedding, terrain classifier or object detector).
struct StageTimings {
  double embed = 0, odometry = 0, predict = 0, update = 0, resample = 0, total = 0;
};

/// Everything one step produced.
struct LocaliserResult {
  int64_t utime = 0;
  Estimate estimate;          ///< after update + normalise (before resampling)
  OdometryResult odometry;    ///< as measured (invalid on the first frame)
  StageTimings timings;
  bool resampled = false;
  int off_grid = 0;           ///< particles outside the grid (or terrain map) at the update
  int64_t steps = 0;          ///< steps so far, including this one
  int64_t odometry_failures = 0;  ///< steps so far where the motion prior replaced odometry
  /// Odometry and predict, no measurement update: a textureless frame (min_texture_std), or one
  /// given to odometry_step().
  bool update_skipped = false;
  int64_t updates_skipped = 0;    ///< steps so far with update_skipped
  /// Locked, and left for the next measured frame (MeasurementThinningParams): odometry and
  /// predict only, like update_skipped, but not counted there.
  bool update_deferred = false;
  bool frame_missing = false;     ///< predict_only(): no usable frame at this step
  int64_t frames_missing = 0;     ///< steps so far with frame_missing
  int injected = 0;               ///< particles injected at this step (recovery and search)
  double texture_std = 0;         ///< grey-level standard deviation of the frame
  /// Running mean of the calibrated LLR(z) at the estimate's pose (NaN: none yet, or the paper's
  /// likelihood); estimate.converged is cleared while it is below the check's minimum.
  double estimate_log_ratio = 0;
  /// Steps of the current hypothesis (since the estimate last jumped or the odometry broke, this
  /// one included) with the filter's flag set (ConfidenceCheckParams::hold_steps).
  int steps_agreeing = 0;
  /// kRetrieval: the grid entries the particles were seeded around at this step (0: none).
  int seeded_candidates = 0;
  /// A heading (set_heading()) weighed the particles at this step.
  bool heading_used = false;
};

/// F(image) for a frame and its ground sample distance (metres per pixel, ≤ 0/NaN: unknown).
using EmbedFunction = std::function<Eigen::VectorXf(const cv::Mat&, double)>;

/// What the camera-side network made of one frame: the Observation of the chosen measurement's
/// model (F(Y_t), the prediction tensor Î, or the class sums s(Î) of eq. 3).
using Observation = std::variant<DescriptorMeasurementModel::Observation, BriefMeasurementModel::Observation,
                                 ClassCountMeasurementModel::Observation>;

/// Paper 1: the image embedding F(Y_t) against the descriptor grid.
struct EmbeddingMeasurement {
  EmbedFunction embed;
  DescriptorMeasurementModel model;
  double footprint_m = 0.0;
  Eigen::VectorXf observe(const cv::Mat& frame, double metres_per_pixel) { return embed(frame, metres_per_pixel); }
};
/// Paper 2, eqs. 1–2: the terrain classes Î against the terrain map by BRIEF.
struct BriefMeasurement {
  TerrainClassifier classifier;
  BriefMeasurementModel model;
  double footprint_m = 0.0;
  ClassProbabilities observe(const cv::Mat& frame, double metres_per_pixel) {
    return classifier.classify(frame, metres_per_pixel);
  }
};
/// Paper 2, eqs. 3–6: the terrain class sums s(Î) against the terrain map's.
struct TerrainCountsMeasurement {
  TerrainClassifier classifier;
  ClassCountMeasurementModel model;
  double footprint_m = 0.0;
  ClassCounts observe(const cv::Mat& frame, double metres_per_pixel) {
    return class_sums(classifier.classify(frame, metres_per_pixel));
  }
};
/// Paper 2, eqs. 3–6: the detected objects against the terrain map's objects.
struct ObjectCountsMeasurement {
  ObjectDetector detector;
  ClassCountMeasurementModel model;
  double footprint_m = 0.0;
  ClassCounts observe(const cv::Mat& frame, double metres_per_pixel) { return detector.detect(frame, metres_per_pixel); }
};
/// A measurement (MeasurementKind, one alternative per kind, in its order): the camera-side
/// network and the map-side model that weighs the particles by comparing the network's output
/// with the map (measurement_update.hpp). Each has `observe(frame, metres_per_pixel)`, which
/// gives its model's Observation, the `model`, and `footprint_m`, the ground side of the camera
/// square its network looks at. The Localiser holds the chosen one, as it holds the odometry.
using Measurement =
    std::variant<EmbeddingMeasurement, BriefMeasurement, TerrainCountsMeasurement, ObjectCountsMeasurement>;

class Localiser {
 public:
  /// Loads the camera-side model of params.measurement_kind (throws std::runtime_error on
  /// failure) and builds its measurement model (std::invalid_argument for a null grid, a
  /// missing terrain map or the model's refusals). The grid defines the area (particle bounds,
  /// camera footprint of the embedding); the terrain map is needed by, and only by, the second
  /// paper's measurement kinds.
  Localiser(const LocaliserParams& params, std::shared_ptr<const DescriptorGrid> grid,
            std::shared_ptr<const TerrainMap> terrain_map = nullptr);
  /// Embedding measurement with any embedding function (tests, alternative backends); an empty
  /// one loads the image model. std::invalid_argument for another measurement kind.
  Localiser(const LocaliserParams& params, std::shared_ptr<const DescriptorGrid> grid,
            EmbedFunction embed);

  /// One filter step for a camera frame (8-bit gray, BGR or BGRA). metres_per_pixel ≤ 0 or
  /// NaN means unknown: the frame is then assumed to cover the grid footprint across its
  /// shorter side. Unless initialise*() was called, the first step initialises the particles
  /// as params.global_initialisation says (kRetrieval: seeded at the first frame with a
  /// descriptor, before its update).
  LocaliserResult step(const cv::Mat& image, double metres_per_pixel, int64_t utime);

  /// One filter step for a frame that the measurement must not see but the odometry can use
  /// (e.g. one too tilted for the embedding, rectified for the odometry only: NadirRectifier's
  /// odometry view): odometry and predict as step() does, then neither the camera-side network,
  /// the measurement update nor resampling (update_skipped, as for a textureless frame). The
  /// odometry keeps this frame, so the next frame's odometry has one to match against.
  /// `valid_mask`: CV_8UC1 of the image's size, 0 where the image shows nothing (no features
  /// there); empty = all of it. std::invalid_argument for an empty or non-8-bit image or a
  /// mask of another size or type.
  LocaliserResult odometry_step(const cv::Mat& image, const cv::Mat& valid_mask, double metres_per_pixel,
                                int64_t utime);

  /// One filter step for a frame time without a usable frame (e.g. one too tilted to rectify,
  /// docs/camera.md): the particles move with the motion model's failure prior and inflated
  /// noise (counted as an odometry failure), there is no measurement update or resampling, and
  /// the odometry forgets its previous frame, so that the next frame's odometry does not span
  /// this interval a second time.
  LocaliserResult predict_only(int64_t utime);

  /// The autopilot's heading for the next step (step(), odometry_step() or predict_only()): it
  /// weighs the particles after the camera's update (heading_model.hpp), once. Throws
  /// std::invalid_argument for a non-finite yaw or a sigma that is not a positive finite number.
  void set_heading(const Heading& heading);

  /// Global initialisation over the grid's node rectangle (kUniform's first step).
  void initialise_uniform();
  /// Tracking initialisation around a known pose.
  void initialise_at(double x, double y, double yaw, double sigma_xy, double sigma_yaw);
  /// Initialisation from a prior (e.g. the last good GNSS fix): positions uniform over the disc
  /// of radius_m around (x, y), yaw ~ N(yaw, yaw_sigma²), or uniform when yaw_sigma is not finite.
  /// Starts the reachable region (ReachableRegionParams); the other initialisations end it.
  /// With the region and GlobalInitialisation::kRetrieval, the first frame then seeds most
  /// particles around its retrieval candidates inside the disc (and within 3σ of the heading).
  void initialise_in_disc(double x, double y, double radius_m, double yaw, double yaw_sigma);
  /// Where the aircraft can be since the last prior; none without one (the whole grid).
  const std::optional<Disc>& reachable_region() const { return region_.disc(); }

  const ParticleFilter& filter() const { return filter_; }
  const DescriptorGrid& grid() const { return *grid_; }
  const LocaliserParams& params() const { return params_; }
  /// Ground side of the camera square the chosen camera-side model looks at, metres.
  double footprint_m() const;

 private:
  Observation observe(const cv::Mat& image, double metres_per_pixel);
  /// step() and odometry_step(): `measure` false skips the update whatever the texture.
  LocaliserResult step(const cv::Mat& image, const cv::Mat& valid_mask, double metres_per_pixel, int64_t utime,
                       bool measure);
  /// The first step's initialisation: uniform, and for kRetrieval seeding pending.
  void initialise_global();
  /// kRetrieval: seeds most particles around the grid entries nearest to the observation's
  /// descriptor; returns how many entries.
  int seed_from_retrieval(const Observation& observation);
  /// The reachable region's disc, or nullptr for the whole grid.
  const Disc* region_disc() const { return region_.disc() ? &*region_.disc() : nullptr; }
  /// The grid entries nearest to the observation's descriptor (RetrievalSeedingParams' count),
  /// inside the reachable region if there is one.
  std::vector<GridMatch> retrieval_matches(const Observation& observation) const;
  /// The pending heading, if any, weighs the particles (then it is spent).
  void weigh_pending_heading(LocaliserResult& r);
  /// Forgets the confidence check's state (a new initialisation).
  void reset_confidence();
  /// ConfidenceCheckParams applied to r.estimate (after the filter's own flag).
  void check_confidence(LocaliserResult& r, const Observation& observation);
  /// Where the last estimate is now if it moved by `motion` (none before the first estimate
  /// of an initialisation).
  std::optional<Eigen::Vector2d> last_estimate_moved(const OdometryResult& motion) const;
  /// Recovery may inject at this step (RecoveryGateParams), after check_confidence().
  bool recovery_gate_open() const;
  /// The update for `frames` frames (1 + those deferred, MeasurementThinningParams).
  int update(const Observation& observation, int frames);

  LocaliserParams params_;
  std::shared_ptr<const DescriptorGrid> grid_;
  Measurement measurement_;  // the one of params_.measurement_kind
  std::variant<HomographyOdometry, FlowOdometry> odometry_;
  OdometryMotionModel motion_;
  ParticleFilter filter_;
  ReachableRegion region_;
  std::optional<std::pair<double, double>> prior_heading_;  // the last prior's (yaw, σ), if it had one
  std::optional<Heading> pending_heading_;  // set_heading()'s, for the next step
  bool initialised_ = false;
  bool retrieval_pending_ = false;  // kRetrieval: uniform now, seeded at the first descriptor
  bool has_previous_frame_ = false;
  int64_t steps_ = 0;
  int64_t odometry_failures_ = 0;
  int64_t updates_skipped_ = 0;
  int64_t frames_missing_ = 0;
  // ConfidenceCheckParams' state: the running mean at the estimate, the last estimate (its flag
  // as published), the steps agreeing.
  double estimate_log_ratio_ = std::numeric_limits<double>::quiet_NaN();
  Estimate last_estimate_;
  bool has_last_estimate_ = false;
  bool frame_at_floor_ = false;  ///< this step's frame: LLR at the estimate at the table's floor
  int steps_agreeing_ = 0;
  int deferred_frames_ = 0;  ///< MeasurementThinningParams: frames deferred since the last update
  cv::Mat small_, small_mask_, grey_;
};

}  // namespace aerloc
