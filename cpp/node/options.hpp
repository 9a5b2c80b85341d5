// Copyright aerloc authors.
//
// aerloc_node's command line: argv → NodeOptions (the library's parameter structs, whose
// defaults are the node's), the --help text built from those same defaults, and the usage
// refusals (exit status 2 in main).
#pragma once

#include <optional>
#include <string>

#include "aerloc/localiser.hpp"
#include "aerloc/nadir_rectifier.hpp"
#include "image_message.hpp"
#include "prior.hpp"

namespace aerloc_node {

/// The LCM URL the node uses when neither --lcm-url nor $LCM_DEFAULT_URL says otherwise.
inline constexpr const char* kDefaultLcmUrl = "udpm://239.255.76.67:7667";

struct NodeOptions {
  std::string grid;
  std::string model;           ///< empty: default search (default_model_path)
  std::string terrain_map;     ///< --terrain-map: the second paper's measurement kinds
  std::string terrain_model;   ///< empty: default search
  std::string detector_model;  ///< empty: default search
  std::string likelihood = "auto";  ///< auto (calibrated when its table exists), paper, calibrated
  std::string likelihood_file;      ///< empty: likelihood.yaml beside the image model
  /// Filter, motion and measurement parameters; their struct defaults are the node's defaults,
  /// but for where particles start and are injected: with the embedding, around the grid's
  /// retrieval matches (docs/results/initialisation); with the second paper's measurements,
  /// which have no descriptor to search the grid with, uniformly.
  aerloc::LocaliserParams localiser = retrieval_defaults();
  static aerloc::LocaliserParams retrieval_defaults() {
    aerloc::LocaliserParams p;
    p.global_initialisation = aerloc::GlobalInitialisation::kRetrieval;
    p.recovery_injection = aerloc::RecoveryInjection::kRetrieval;
    return p;
  }
  std::string lcm_url;  ///< empty: $LCM_DEFAULT_URL or kDefaultLcmUrl
  std::string image_channel = "AERLOC_IMAGE";
  std::string pose_channel = "AERLOC_POSE";
  std::string odometry_channel = "AERLOC_ODOMETRY";
  std::string status_channel = "AERLOC_STATUS";
  /// --particles-channel: where the downsampled particle cloud goes (particles_t); empty: not published.
  std::string particles_channel;
  int particles_max = 500;  ///< --particles-max: the most particles in one particles_t
  /// --prior: where the particles start (default: uniformly over the grid).
  std::optional<Prior> prior;
  /// aerloc.prior_t in: each one re-initialises the particles before the next frame processed.
  std::string prior_channel = "AERLOC_PRIOR";
  /// aerloc.heading_t in: a frame is weighed by the newest heading at most heading_max_age_ms
  /// older (docs/heading.md); none: by the camera alone.
  std::string heading_channel = "AERLOC_HEADING";
  double heading_max_age_ms = 200.0;
  long long max_images = 0;
  std::string log_in;   ///< offline mode when set: LCM log to read images from
  std::string log_out;  ///< offline mode: LCM log to write the output messages to
  bool offline() const { return !log_in.empty(); }
  ImageLimits limits;
  bool process_all = false;  ///< live: process every image instead of only the newest
  /// Real cameras (docs/camera.md): empty camera = frames used as they come (no rectification).
  std::string camera;
  std::string attitude_channel = "AERLOC_ATTITUDE";
  double attitude_max_age_ms = 50.0;
  double max_tilt_deg = aerloc::NadirRectifierParams{}.max_tilt_rad * 180.0 / 3.14159265358979323846;
  /// Frames refused for the embedding get an odometry view up to this tilt (0: none).
  double odometry_max_tilt_deg = aerloc::NadirRectifierParams{}.odometry_max_tilt_rad * 180.0 / 3.14159265358979323846;
  int working_px = 0;  ///< 0: NadirRectifierParams' 128 px
  /// Frames without a recent attitude_t (and with a stated scale) take the roll and pitch that
  /// aerloc::VisualAttitude estimates from the raw frames (docs/camera.md, "Attitude from the
  /// frames"); false: as if level.
  bool visual_attitude = true;
};

/// What the command line asked for: options to run with, the help, or a usage error.
struct ParsedOptions {
  NodeOptions options;
  bool help = false;  ///< --help or -h came before any error
  std::string error;  ///< the first problem, one line (empty: none)
};

/// Parses argv[1..argc) in order: the first of --help or a problem ends the parse.
ParsedOptions parse_options(int argc, const char* const* argv);

/// The --help text, with the defaults of NodeOptions and of the library's parameter structs.
std::string help_text();

}  // namespace aerloc_node
