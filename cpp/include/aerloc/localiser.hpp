// Copyright aerloc authors.
//
// The whole localiser: embedder F(·) + visual odometry + particle filter (paper 1, Fig. 1).
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <functional>
#include <memory>
#include <opencv2/core.hpp>

#include "aerloc/embedder.hpp"
#include "aerloc/grid.hpp"
#include "aerloc/measurement_model.hpp"
#include "aerloc/motion_model.hpp"
#include "aerloc/odometry.hpp"
#include "aerloc/particle_filter.hpp"

namespace aerloc {

/// Parameters of Localiser: one struct per component.
struct LocaliserParams {
  /// model_path is used; input_px and footprint_m are taken from the grid header when it
  /// declares them (> 0), so that the camera crop matches the map crops of the grid.
  ImageEmbedderParams embedder;
  HomographyOdometryParams odometry;
  OdometryMotionModelParams motion;
  DescriptorMeasurementModelParams measurement;
  ParticleFilterParams filter;
  /// Frames larger than this (longest side, pixels) are downscaled (INTER_AREA) before ORB:
  /// odometry needs only a few hundred features. 0 = never.
  int odometry_max_side = 640;
  /// A frame whose grey-level standard deviation (over the odometry-sized frame) is below this
  /// is textureless (water, fog, a lens cap): its embedding says nothing about the place, so
  /// the measurement update (and the embedding) is skipped and the filter only predicts, with
  /// the motion model's failure noise when odometry fails too. 0 = never skip.
  double min_texture_std = 2.0;
};

/// Wall time of each stage of one step, milliseconds.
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
  int off_grid = 0;           ///< particles outside the grid at the update
  int64_t steps = 0;          ///< steps so far, including this one
  int64_t odometry_failures = 0;  ///< steps so far where the motion prior replaced odometry
  bool update_skipped = false;    ///< textureless frame: predict only (min_texture_std)
  int64_t updates_skipped = 0;    ///< steps so far with update_skipped
  int injected = 0;               ///< uniform particles injected by recovery at this step
  double texture_std = 0;         ///< grey-level standard deviation of the frame
};

/// F(image) for a frame and its ground sample distance (metres per pixel, ≤ 0/NaN: unknown).
using EmbedFunction = std::function<Eigen::VectorXf(const cv::Mat&, double)>;

class Localiser {
 public:
  /// Loads the image model named in params.embedder (throws std::runtime_error on failure).
  Localiser(const LocaliserParams& params, std::shared_ptr<const DescriptorGrid> grid);
  /// With any embedding function (tests, alternative backends).
  Localiser(const LocaliserParams& params, std::shared_ptr<const DescriptorGrid> grid,
            EmbedFunction embed);

  /// One filter step for a camera frame (8-bit gray, BGR or BGRA). metres_per_pixel ≤ 0 or
  /// NaN means unknown: the frame is then assumed to cover the grid footprint across its
  /// shorter side. The first step initialises the particles uniformly over the grid unless
  /// initialise*() was called.
  LocaliserResult step(const cv::Mat& image, double metres_per_pixel, int64_t utime);

  /// Global initialisation over the grid's node rectangle (the default on the first step).
  void initialise_uniform();
  /// Tracking initialisation around a known pose.
  void initialise_at(double x, double y, double yaw, double sigma_xy, double sigma_yaw);

  const ParticleFilter& filter() const { return filter_; }
  const DescriptorGrid& grid() const { return *grid_; }
  const LocaliserParams& params() const { return params_; }

 private:
  LocaliserParams params_;
  std::shared_ptr<const DescriptorGrid> grid_;
  std::unique_ptr<ImageEmbedder> embedder_;
  EmbedFunction embed_;
  HomographyOdometry odometry_;
  OdometryMotionModel motion_;
  DescriptorMeasurementModel measurement_;
  ParticleFilter filter_;
  bool initialised_ = false;
  bool has_previous_frame_ = false;
  int64_t steps_ = 0;
  int64_t odometry_failures_ = 0;
  int64_t updates_skipped_ = 0;
  cv::Mat small_, grey_;
};

}  // namespace aerloc
