// Copyright aerloc authors.
#include "options.hpp"

#include <cerrno>
#include <climits>
#include <cstdarg>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

namespace aerloc_node {
namespace {

constexpr double kDegree = 3.14159265358979323846 / 180.0;

// Thrown by the parse: the first usage problem, or --help; parse_options turns both into its result.
struct UsageError {
  std::string what;
};
struct HelpRequested {};

[[noreturn]] void usage_error(const std::string& what) { throw UsageError{what}; }

// printf into a string: the help text is one format with the defaults as arguments.
std::string format(const char* fmt, ...) {
  std::vector<char> text(16384);
  va_list args, again;
  va_start(args, fmt);
  va_copy(again, args);
  const int n = std::vsnprintf(text.data(), text.size(), fmt, args);
  va_end(args);
  if (n >= 0 && static_cast<size_t>(n) >= text.size()) {
    text.resize(static_cast<size_t>(n) + 1);
    std::vsnprintf(text.data(), text.size(), fmt, again);
  }
  va_end(again);
  return std::string(text.data(), n > 0 ? static_cast<size_t>(n) : 0);
}

long long parse_int(const std::string& option, const char* text, long long min, long long max) {
  errno = 0;
  char* end = nullptr;
  const long long v = std::strtoll(text, &end, 10);
  if (end == text || *end != '\0' || errno == ERANGE || v < min || v > max)
    usage_error("bad value '" + std::string(text) + "' for " + option + " (need an integer in [" +
                std::to_string(min) + ", " + std::to_string(max) + "])");
  return v;
}

double parse_double(const std::string& option, const char* text, double min, double max) {
  errno = 0;
  char* end = nullptr;
  const double v = std::strtod(text, &end);
  if (end == text || *end != '\0' || errno == ERANGE || !(v >= min && v <= max))
    usage_error("bad value '" + std::string(text) + "' for " + option + " (need a number in [" +
                std::to_string(min) + ", " + std::to_string(max) + "])");
  return v;
}

bool parse_on_off(const std::string& option, const std::string& text) {
  if (text != "on" && text != "off") usage_error("bad value '" + text + "' for " + option + " (need on or off)");
  return text == "on";
}

NodeOptions parse_or_throw(int argc, const char* const* argv) {
  NodeOptions o;
  bool init_given = false, injection_given = false;  // --init, --recovery-injection
  bool camera_options = false;  // one of --camera's options was given
  bool particles_options = false;  // --particles-max was given
  for (int a = 1; a < argc; ++a) {
    const std::string arg = argv[a];
    if (arg == "--help" || arg == "-h") throw HelpRequested{};
    auto value = [&]() -> const char* {
      if (a + 1 >= argc) usage_error("option " + arg + " needs a value");
      return argv[++a];
    };
    if (arg == "--grid") o.grid = value();
    else if (arg == "--model") o.model = value();
    else if (arg == "--terrain-map") o.terrain_map = value();
    else if (arg == "--terrain-model") o.terrain_model = value();
    else if (arg == "--detector-model") o.detector_model = value();
    else if (arg == "--measurement") {
      const std::string v = value();
      using K = aerloc::MeasurementKind;
      if (v == "embedding") o.localiser.measurement_kind = K::kEmbedding;
      else if (v == "brief") o.localiser.measurement_kind = K::kBrief;
      else if (v == "terrain-counts") o.localiser.measurement_kind = K::kTerrainCounts;
      else if (v == "object-counts") o.localiser.measurement_kind = K::kObjectCounts;
      else usage_error("bad value '" + v + "' for --measurement (need embedding, brief, terrain-counts or object-counts)");
    } else if (arg == "--odometry") {
      const std::string v = value();
      if (v == "homography") o.localiser.odometry_kind = aerloc::OdometryKind::kHomography;
      else if (v == "flow") o.localiser.odometry_kind = aerloc::OdometryKind::kFlow;
      else usage_error("bad value '" + v + "' for --odometry (need homography or flow)");
    }
    else if (arg == "--init") {
      const std::string v = value();
      init_given = true;
      if (v == "uniform") o.localiser.global_initialisation = aerloc::GlobalInitialisation::kUniform;
      else if (v == "retrieval") o.localiser.global_initialisation = aerloc::GlobalInitialisation::kRetrieval;
      else usage_error("bad value '" + v + "' for --init (need uniform or retrieval)");
    } else if (arg == "--recovery-injection") {
      const std::string v = value();
      injection_given = true;
      if (v == "uniform") o.localiser.recovery_injection = aerloc::RecoveryInjection::kUniform;
      else if (v == "retrieval") o.localiser.recovery_injection = aerloc::RecoveryInjection::kRetrieval;
      else usage_error("bad value '" + v + "' for --recovery-injection (need uniform or retrieval)");
    } else if (arg == "--retrieval-share")
      o.localiser.retrieval.share_of_entries = parse_double(arg, value(), 1e-9, 1.0);
    else if (arg == "--retrieval-uniform")
      o.localiser.retrieval.uniform_share = parse_double(arg, value(), 0.0, 1.0);
    else if (arg == "--retrieval-search")
      o.localiser.search.share = parse_double(arg, value(), 0.0, 1.0);
    else if (arg == "--particles")  // the initial count, and KLD's maximum
      o.localiser.filter.initial_particles = o.localiser.filter.kld.max_particles =
          static_cast<int>(parse_int(arg, value(), 1, 10000000));
    else if (arg == "--min-particles")  // the floor of either schedule
      o.localiser.filter.min_particles = o.localiser.filter.kld.min_particles =
          static_cast<int>(parse_int(arg, value(), 1, 10000000));
    else if (arg == "--resample-threshold")
      o.localiser.filter.resample_threshold = parse_double(arg, value(), 0.0, 1.0);
    else if (arg == "--sigma-xy") o.localiser.motion.sigma_xy_m = parse_double(arg, value(), 0.0, 1e4);
    else if (arg == "--sigma-yaw")
      o.localiser.motion.sigma_yaw_rad = parse_double(arg, value(), 0.0, 180.0) * kDegree;
    else if (arg == "--converged-spread")
      o.localiser.filter.convergence_threshold_m = parse_double(arg, value(), 0.0, 1e6);
    else if (arg == "--follow-ratio")
      o.localiser.filter.follow_switch_ratio = parse_double(arg, value(), 1.0, 1e6);
    else if (arg == "--seed") {
      const char* v = value();
      errno = 0;
      char* end = nullptr;
      o.localiser.filter.seed = std::strtoull(v, &end, 10);
      if (end == v || *end != '\0' || errno == ERANGE || v[0] == '-')
        usage_error("bad value '" + std::string(v) + "' for --seed (need a non-negative integer)");
    } else if (arg == "--lcm-url") o.lcm_url = value();
    else if (arg == "--image-channel") o.image_channel = value();
    else if (arg == "--pose-channel") o.pose_channel = value();
    else if (arg == "--odometry-channel") o.odometry_channel = value();
    else if (arg == "--status-channel") o.status_channel = value();
    else if (arg == "--particles-channel") {
      o.particles_channel = value();
      if (o.particles_channel.empty()) usage_error("channel names must not be empty");
    } else if (arg == "--prior") {
      const std::string text = value();
      Prior prior;
      std::string problem = parse_prior(text, &prior);
      if (problem.empty() && !(problem = prior_value_problem(prior)).empty())
        problem = "bad value '" + text + "' for --prior: " + problem;
      if (!problem.empty()) usage_error(problem);
      o.prior = prior;
    } else if (arg == "--prior-channel") o.prior_channel = value();
    else if (arg == "--heading-channel") o.heading_channel = value();
    else if (arg == "--heading-max-age-ms") o.heading_max_age_ms = parse_double(arg, value(), 0.0, 1e6);
    else if (arg == "--heading-flat-sigmas") o.localiser.heading.flat_sigmas = parse_double(arg, value(), 0.0, 10.0);
    else if (arg == "--particles-max")
      o.particles_max = static_cast<int>(parse_int(arg, value(), 1, 10000000)), particles_options = true;
    else if (arg == "--max-images") o.max_images = parse_int(arg, value(), 0, LLONG_MAX);
    else if (arg == "--sharpness") {
      // The likelihood exponent of whichever measurement model is chosen.
      const double k = parse_double(arg, value(), 0.01, 100.0);
      o.localiser.measurement.sharpness = o.localiser.brief.sharpness = o.localiser.class_counts.sharpness = k;
    }
    else if (arg == "--odometry-failure-window")
      o.localiser.motion.failure_window = static_cast<int>(parse_int(arg, value(), 1, 1000));
    else if (arg == "--odometry-failure-turn") {
      const std::string v = value();
      if (v == "mean") o.localiser.motion.failure_prior = aerloc::MotionPrior::kRecentMean;
      else if (v == "shrunk") o.localiser.motion.failure_prior = aerloc::MotionPrior::kRecentMeanShrunkTurn;
      else usage_error("bad value '" + v + "' for --odometry-failure-turn (need mean or shrunk)");
    }
    else if (arg == "--recovery-gate")
      o.localiser.recovery_gate.enabled = parse_on_off(arg, value());
    else if (arg == "--recovery-gate-ratio")
      o.localiser.recovery_gate.max_estimate_log_ratio = parse_double(arg, value(), -100.0, 100.0);
    else if (arg == "--recovery-gate-floor")
      o.localiser.recovery_gate.open_at_floor = parse_on_off(arg, value());
    else if (arg == "--motion-noise") {
      const std::string v = value();
      if (v == "fixed") o.localiser.motion.noise = aerloc::MotionNoise::kFixed;
      else if (v == "odometry") o.localiser.motion.noise = aerloc::MotionNoise::kOdometry;
      else usage_error("bad value '" + v + "' for --motion-noise (need fixed or odometry)");
    } else if (arg == "--likelihood") {
      o.likelihood = value();
      if (o.likelihood != "paper" && o.likelihood != "calibrated")
        usage_error("bad value '" + o.likelihood + "' for --likelihood (need paper or calibrated)");
    } else if (arg == "--likelihood-file") o.likelihood_file = value();
    else if (arg == "--confidence-min-ratio")
      o.localiser.confidence.min_mean_log_ratio = parse_double(arg, value(), -100.0, 100.0);
    else if (arg == "--confidence-frame-floor")
      o.localiser.confidence.frame_above_floor = parse_on_off(arg, value());
    else if (arg == "--confidence-alpha")
      o.localiser.confidence.alpha = parse_double(arg, value(), 1e-6, 1.0);
    else if (arg == "--confidence-hold")
      o.localiser.confidence.hold_steps = static_cast<int>(parse_int(arg, value(), 0, 1000000));
    else if (arg == "--confidence-hold-odometry")
      o.localiser.confidence.hold_needs_odometry = parse_on_off(arg, value());
    else if (arg == "--particles-schedule") {
      const std::string v = value();
      if (v == "kld") o.localiser.filter.schedule = aerloc::ParticleSchedule::kKld;
      else if (v == "paper") o.localiser.filter.schedule = aerloc::ParticleSchedule::kPaperDecay;
      else usage_error("bad value '" + v + "' for --particles-schedule (need kld or paper)");
    }
    else if (arg == "--min-texture-std") o.localiser.min_texture_std = parse_double(arg, value(), 0.0, 255.0);
    else if (arg == "--prior-region")
      o.localiser.reachable.enabled = parse_on_off(arg, value());
    else if (arg == "--concurrent-observation")
      o.localiser.concurrent_observation = parse_on_off(arg, value());
    else if (arg == "--converged-measure-every")
      o.localiser.thinning.converged_every = static_cast<int>(parse_int(arg, value(), 1, 1000));
    else if (arg == "--recovery")
      o.localiser.filter.recovery.enabled = parse_on_off(arg, value());
    else if (arg == "--recovery-alpha-slow")
      o.localiser.filter.recovery.alpha_slow = parse_double(arg, value(), 1e-6, 1.0);
    else if (arg == "--recovery-alpha-fast")
      o.localiser.filter.recovery.alpha_fast = parse_double(arg, value(), 1e-6, 1.0);
    else if (arg == "--recovery-tolerance")
      o.localiser.filter.recovery.tolerance = parse_double(arg, value(), 1e-6, 1.0);
    else if (arg == "--recovery-doubt-tolerance")
      o.localiser.filter.recovery.doubt_tolerance = parse_double(arg, value(), 1e-6, 1.0);
    else if (arg == "--recovery-max-fraction")
      o.localiser.filter.recovery.max_injection_fraction = parse_double(arg, value(), 0.0, 1.0);
    else if (arg == "--max-image-pixels") o.limits.max_pixels = parse_int(arg, value(), 1, 1LL << 40);
    else if (arg == "--process-all") o.process_all = true;
    else if (arg == "--log-in") o.log_in = value();
    else if (arg == "--log-out") o.log_out = value();
    else if (arg == "--camera") o.camera = value();
    else if (arg == "--attitude-channel") o.attitude_channel = value(), camera_options = true;
    else if (arg == "--attitude-max-age-ms")
      o.attitude_max_age_ms = parse_double(arg, value(), 0.0, 1e6), camera_options = true;
    else if (arg == "--max-tilt-deg") o.max_tilt_deg = parse_double(arg, value(), 0.1, 89.0), camera_options = true;
    else if (arg == "--odometry-max-tilt-deg")
      o.odometry_max_tilt_deg = parse_double(arg, value(), 0.0, 89.0), camera_options = true;
    else if (arg == "--working-px")
      o.working_px = static_cast<int>(parse_int(arg, value(), 16, 4096)), camera_options = true;
    else if (arg == "--visual-attitude") o.visual_attitude = parse_on_off(arg, value()), camera_options = true;
    else usage_error("unknown option '" + arg + "'");
  }
  if (o.grid.empty()) usage_error("missing required option --grid FILE");
  const bool terrain = o.localiser.measurement_kind != aerloc::MeasurementKind::kEmbedding;
  if (terrain && o.terrain_map.empty()) usage_error("this --measurement needs --terrain-map FILE");
  if (!terrain && !o.terrain_map.empty()) usage_error("--terrain-map is used only with --measurement brief, terrain-counts or object-counts");
  if (terrain && !init_given) o.localiser.global_initialisation = aerloc::GlobalInitialisation::kUniform;
  if (terrain && !injection_given) o.localiser.recovery_injection = aerloc::RecoveryInjection::kUniform;
  if (terrain && o.localiser.global_initialisation == aerloc::GlobalInitialisation::kRetrieval)
    usage_error("--init retrieval needs --measurement embedding (it searches the descriptor grid)");
  if (terrain && o.localiser.recovery_injection == aerloc::RecoveryInjection::kRetrieval)
    usage_error("--recovery-injection retrieval needs --measurement embedding (it searches the descriptor grid)");
  if (terrain && o.localiser.search.share > 0.0)
    usage_error("--retrieval-search needs --measurement embedding (it searches the descriptor grid)");
  if (!(o.localiser.filter.recovery.alpha_slow < o.localiser.filter.recovery.alpha_fast))
    usage_error("--recovery-alpha-slow must be below --recovery-alpha-fast");
  if (o.log_in.empty() != o.log_out.empty()) usage_error("--log-in and --log-out go together");
  if (o.offline() && !o.lcm_url.empty()) usage_error("--lcm-url cannot be combined with --log-in");
  // The path becomes an LCM URL, where '?' starts the provider's options.
  for (const std::string* p : {&o.log_in, &o.log_out})
    if (p->find('?') != std::string::npos) usage_error("log path '" + *p + "' must not contain '?'");
  for (const std::string* c : {&o.image_channel, &o.pose_channel, &o.odometry_channel, &o.status_channel,
                               &o.attitude_channel, &o.prior_channel, &o.heading_channel})
    if (c->empty()) usage_error("channel names must not be empty");
  if (camera_options && o.camera.empty())
    usage_error("--attitude-channel, --attitude-max-age-ms, --max-tilt-deg, --odometry-max-tilt-deg, --working-px "
                "and --visual-attitude need --camera FILE");
  if (particles_options && o.particles_channel.empty()) usage_error("--particles-max needs --particles-channel NAME");
  if (o.prior_channel == o.image_channel || (!o.camera.empty() && o.prior_channel == o.attitude_channel))
    usage_error("--prior-channel must differ from the other input channels");
  if (!o.camera.empty() && o.attitude_channel == o.image_channel)
    usage_error("--attitude-channel must differ from --image-channel");
  if (o.heading_channel == o.image_channel || o.heading_channel == o.prior_channel ||
      (!o.camera.empty() && o.heading_channel == o.attitude_channel))
    usage_error("--heading-channel must differ from the other input channels");
  return o;
}

}  // namespace

ParsedOptions parse_options(int argc, const char* const* argv) {
  ParsedOptions parsed;
  try {
    parsed.options = parse_or_throw(argc, argv);
  } catch (const HelpRequested&) {
    parsed.help = true;
  } catch (const UsageError& e) {
    parsed.error = e.what;
  }
  return parsed;
}

std::string help_text() {
  const aerloc::LocaliserParams d;  // the documented defaults of the library's structs
  const NodeOptions od;
  return format(
      "usage: aerloc_node --grid FILE [options]\n"
      "\n"
      "GPS-free localisation from a downward camera: subscribes to aerloc.image_t frames and\n"
      "publishes aerloc.pose_t, aerloc.odometry_t and aerloc.status_t for every frame.\n"
      "\n"
      "options:\n"
      "  --grid FILE              descriptor grid (.bin, docs/grid_format.md); required\n"
      "  --model FILE             image ONNX model (default: <executable dir>/../models/image.onnx\n"
      "                           if it exists, else ./models/image.onnx)\n"
      "  --measurement KIND       what weighs the particles (docs/second_paper.md): embedding (paper 1,\n"
      "                           default), brief (terrain classes, paper 2 eqs. 1-2), terrain-counts\n"
      "                           or object-counts (class sums / detected buildings, paper 2 eqs. 3-6)\n"
      "  --terrain-map FILE       terrain map (.tmap, docs/terrain_map_format.md); required by every\n"
      "                           --measurement but embedding\n"
      "  --terrain-model FILE     terrain classifier ONNX (default: models/terrain.onnx, searched as\n"
      "                           --model)\n"
      "  --detector-model FILE    object detector ONNX (default: models/detector.onnx, searched as --model)\n"
      "  --odometry KIND          flow (ORB keypoints tracked by pyramidal Lucas-Kanade, paper 2,\n"
      "                           default) or homography (ORB matching + RANSAC homography, paper 1)\n"
      "  --lcm-url URL            LCM provider (default $LCM_DEFAULT_URL or %s)\n"
      "  --image-channel NAME     camera frames in (default AERLOC_IMAGE)\n"
      "  --pose-channel NAME      pose estimates out (default AERLOC_POSE)\n"
      "  --odometry-channel NAME  visual odometry out (default AERLOC_ODOMETRY)\n"
      "  --status-channel NAME    node health out (default AERLOC_STATUS)\n"
      "  --particles-channel NAME  the particle cloud out (aerloc.particles_t, after each pose, same\n"
      "                           utime): a systematic draw of at most --particles-max particles from\n"
      "                           the weighted cloud (default: not published)\n"
      "  --particles-max N        the most particles in one particles_t, >= 1 (default %d)\n"
      "  --init uniform|retrieval  without a prior, where the particles start: uniformly over the grid\n"
      "                           (paper 1), or mostly around the grid entries nearest to the first\n"
      "                           frame's descriptor (--measurement embedding only; its default)\n"
      "  --recovery-injection uniform|retrieval  where recovery injects particles while the filter is\n"
      "                           lost: uniformly (augmented MCL) or around the grid entries nearest to\n"
      "                           the frame's descriptor (--measurement embedding only; its default)\n"
      "  --retrieval-share S      retrieval: seed around this share of the grid's entries, at least 50\n"
      "                           (default %g)\n"
      "  --retrieval-uniform S    retrieval: share of the particles still uniform (default %g)\n"
      "  --retrieval-search S     while no cluster holds half the weight, redraw this share of the\n"
      "                           particles per step around the frame's retrieval matches (sensor\n"
      "                           resetting; --measurement embedding only; default %g, 0 = off)\n"
      "  --prior LAT,LON,RADIUS_M[,YAW_DEG,YAW_SIGMA_DEG]  start the particles uniformly within RADIUS_M\n"
      "                           of (LAT, LON) (WGS84 degrees), yaw ~ N(YAW, SIGMA^2) (ENU, as pose_t)\n"
      "                           or uniform without one (default: no prior; --init applies without one)\n"
      "  --prior-channel NAME     aerloc.prior_t in: each re-initialises the particles the same way,\n"
      "                           between two frames, before the next one processed (default %s)\n"
      "  --heading-channel NAME   aerloc.heading_t in (the autopilot's heading, ENU yaw and sigma): each\n"
      "                           frame's particles are also weighed by the newest one at most\n"
      "                           --heading-max-age-ms older (default %s)\n"
      "  --heading-max-age-ms MS  (default %g)\n"
      "  --heading-flat-sigmas K  every yaw within K sigma of the heading is as likely (a compass's\n"
      "                           error is mostly a bias); beyond, a Gaussian tail (default %g)\n"
      "  --prior-region on|off    after a prior, seed the first frame from the retrieval candidates in\n"
      "                           its disc, and keep recovery and search injection within the disc\n"
      "                           grown by the distance flown (default %s)\n"
      "  --max-images N           exit after N images received, 0 = run until SIGINT/SIGTERM or the\n"
      "                           end of --log-in (default 0)\n"
      "  --log-in FILE            offline mode: read the images from this LCM log (lcm-logger's\n"
      "                           format) as fast as they are processed, instead of from --lcm-url;\n"
      "                           needs --log-out; no network is used\n"
      "  --log-out FILE           offline mode: write the pose, odometry and status messages to this\n"
      "                           LCM log (replaced; it appears only once complete); exit 0 at the\n"
      "                           end of --log-in. Refused when it is one of the inputs or exists and\n"
      "                           is not a regular file; on SIGINT/SIGTERM the incomplete log is left\n"
      "                           as FILE.partial.PID and the exit status is 130/143\n"
      "\n"
      "filter (defaults: paper 1, section V):\n"
      "  --particles N            initial particle count, and the most KLD sampling draws (default %d)\n"
      "  --min-particles N        floor of the particle count: KLD's minimum (default %d), or the floor\n"
      "                           of the paper's 10%% decay (default %d)\n"
      "  --resample-threshold F   resample when Neff < F*N (default %.4g)\n"
      "  --sigma-xy M             position noise per step and axis, metres (default %g)\n"
      "  --sigma-yaw DEG          yaw noise per step, degrees (default %g)\n"
      "  --motion-noise fixed|odometry  fixed: --sigma-xy/--sigma-yaw at every step; odometry: those as\n"
      "                           floors, grown with the step's motion and with few RANSAC inliers\n"
      "  --odometry-failure-window N  where odometry fails, predict with the mean motion of the last N\n"
      "                           valid steps, noise inflated (default %d; 1 = repeat the last step)\n"
      "  --odometry-failure-turn mean|shrunk  the turn of that motion: the window's mean, or the mean\n"
      "                           shrunk towards 0 by its standard error, so that a sustained turn is\n"
      "                           kept and a mean of noisy turns is not flown on (default %s; shrunk\n"
      "                           needs a window of 2 or more to keep any turn)\n"
      "  --sharpness K            measurement likelihood exponent, P(z|x)^K; 1 = the paper's\n"
      "                           (64 - z)/64 (default %g)\n"
      "  --likelihood paper|calibrated  the embedding's P(z|x): the paper's (64 - z)/64, or the table of\n"
      "                           python -m train.calibrate (default: calibrated when the table exists)\n"
      "  --likelihood-file FILE   the calibrated table (default: likelihood.yaml beside --model)\n"
      "  --confidence-min-ratio R  calibrated likelihood: converged also needs the running mean of the\n"
      "                           table's LLR at the estimate to be at least R (default %g)\n"
      "  --confidence-alpha A     rate of that running mean, in (0, 1] (default %g: about the last %.0f frames)\n"
      "  --confidence-frame-floor on|off  calibrated likelihood: converged also needs this frame's LLR at\n"
      "                           the estimate above the table's floor (beyond 99.5%% of true matches) (default %s)\n"
      "  --confidence-hold N      converged also needs N steps of the filter's flag since the estimate\n"
      "                           last jumped against the odometry or the odometry broke; a step with\n"
      "                           the filter's flag off pauses the count (default %d)\n"
      "  --confidence-hold-odometry on|off  a step without odometry (matching failed, no frame) restarts\n"
      "                           that hold (default %s)\n"
      "  --particles-schedule kld|paper  particle count at each resampling: KLD sampling (Fox 2003,\n"
      "                           2000-20000, the default) or the paper's 10%% decay to --min-particles\n"
      "  --converged-spread M     report converged when the estimate's cluster's position spread (largest\n"
      "                           standard deviation) is below M metres, it holds most of the weight and\n"
      "                           the likelihood monitor does not say lost (docs/reliability.md) (default %g)\n"
      "  --follow-ratio R         the estimate stays with the cluster where the last estimate moved to\n"
      "                           until another holds more than R times its weight (default %g; 1 = always\n"
      "                           the heaviest cluster)\n"
      "  --seed S                 random seed; same seed and input, same output (default %llu)\n"
      "  --min-texture-std V      frames whose grey-level standard deviation is below V (fog, water,\n"
      "                           a blank frame) skip the measurement update: predict only (default %g;\n"
      "                           0 = never skip)\n"
      "  --concurrent-observation on|off  run the camera-side network on a second thread while the\n"
      "                           odometry and the prediction run: the same result, a shorter step\n"
      "                           on two or more cores (default %s; off for a single core)\n"
      "  --converged-measure-every N  while converged, run the camera-side network and the update on\n"
      "                           one frame in N, weighted for all N (AMCL's update_min_d) (default %d;\n"
      "                           1 = every frame)\n"
      "\n"
      "lost-aircraft recovery (augmented MCL, docs/reliability.md):\n"
      "  --recovery on|off        inject particles uniformly over the grid when the short-term\n"
      "                           average likelihood w_fast falls below tolerance*w_slow (default %s)\n"
      "  --recovery-alpha-slow A  long-term average rate (default %g)\n"
      "  --recovery-alpha-fast A  short-term average rate, > alpha-slow (default %g)\n"
      "  --recovery-tolerance T   inject with probability max(0, 1 - w_fast/(T*w_slow)) (default %g)\n"
      "  --recovery-doubt-tolerance T  the monitor doubts, and converged is reported false, while\n"
      "                           w_fast < T*w_slow (status_t.lost_probability; default %g)\n"
      "  --recovery-max-fraction F  at most this fraction of the particles per step (default %g)\n"
      "  --recovery-gate on|off   calibrated likelihood: inject only while the running mean of the\n"
      "                           LLR at the estimate is below --recovery-gate-ratio, i.e. the\n"
      "                           estimate itself looks lost (default %s)\n"
      "  --recovery-gate-ratio R  the gate's bound on that running mean (tempered LLR, as\n"
      "                           status_t.estimate_log_ratio; default %g)\n"
      "  --recovery-gate-floor on|off  the gate opens too on a frame whose LLR at the estimate is at\n"
      "                           the table's floor, as after a kidnap (default %s)\n"
      "\n"
      "input:\n"
      "  --max-image-pixels N     drop frames with more than N pixels (default %lld)\n"
      "  --process-all            live mode: process every frame, even when newer ones wait (default:\n"
      "                           only the newest waiting frame is processed, older ones are counted\n"
      "                           as stale in status_t); offline mode always processes every frame\n"
      "  --help                   show this help and exit\n"
      "\n"
      "real cameras (docs/camera.md; without --camera frames are used as they come):\n"
      "  --camera FILE            OpenCV calibration YAML (camera_matrix, distortion_coefficients,\n"
      "                           image_width, image_height): every frame is undistorted, rotated to\n"
      "                           nadir with the attitude and resampled to the working frame first\n"
      "  --attitude-channel NAME  aerloc.attitude_t in (roll, pitch, altitude above ground; default %s)\n"
      "  --attitude-max-age-ms MS  a frame uses the newest attitude_t with utime at most its own and at\n"
      "                           most MS older; none: counted in status_t.attitude_missing, and\n"
      "                           rectified with the attitude from the frames (--visual-attitude)\n"
      "                           (default %g)\n"
      "  --visual-attitude on|off  frames without an attitude_t whose image_t states the scale: roll and\n"
      "                           pitch estimated from the raw frames (full-frame homography between\n"
      "                           consecutive frames); off: as if level (default %s)\n"
      "  --max-tilt-deg DEG       frames whose optical axis is more than DEG from the vertical are not\n"
      "                           rectified for the embedding (no update), counted in\n"
      "                           status_t.images_unrectifiable (default %g)\n"
      "  --odometry-max-tilt-deg DEG  such frames, and those whose working footprint leaves the raw\n"
      "                           frame, still give odometry from the part of the nadir view the raw\n"
      "                           frame covers, up to DEG of tilt (also in status_t.updates_skipped);\n"
      "                           beyond, or with 0, the filter predicts only (default %g)\n"
      "  --working-px N           side of the square working frame, pixels; it always spans the model's\n"
      "                           footprint, so its resolution is footprint/N m/px (default 128: 0.9 m/px\n"
      "                           for the shipped model's 115.2 m)\n"
      "\n"
      "exit status: 0 normal end, 1 missing/corrupt grid, model, camera calibration or input log (every event header is\n"
      "checked first), a grid made for another model (descriptor dimension, input size, map model sha256,\n"
      "footprint) or not in a projected CRS in metres, an output log that is unwritable or would\n"
      "destroy a file, a --prior whose disc misses the grid, or no multicast route, 2 bad usage, 128+N\n"
      "offline run ended by signal N\n",
      kDefaultLcmUrl, od.particles_max, d.retrieval.share_of_entries, d.retrieval.uniform_share, d.search.share, od.prior_channel.c_str(), od.heading_channel.c_str(), od.heading_max_age_ms, d.heading.flat_sigmas, d.reachable.enabled ? "on" : "off", d.filter.initial_particles, d.filter.kld.min_particles, d.filter.min_particles, d.filter.resample_threshold,
      d.motion.sigma_xy_m, d.motion.sigma_yaw_rad / kDegree, d.motion.failure_window,
      d.motion.failure_prior == aerloc::MotionPrior::kRecentMean ? "mean" : "shrunk", d.measurement.sharpness, d.confidence.min_mean_log_ratio, d.confidence.alpha, 1.0 / d.confidence.alpha, d.confidence.frame_above_floor ? "on" : "off", d.confidence.hold_steps,
      d.confidence.hold_needs_odometry ? "on" : "off",
      d.filter.convergence_threshold_m, d.filter.follow_switch_ratio, static_cast<unsigned long long>(d.filter.seed),
      d.min_texture_std, d.concurrent_observation ? "on" : "off", d.thinning.converged_every, d.filter.recovery.enabled ? "on" : "off", d.filter.recovery.alpha_slow,
      d.filter.recovery.alpha_fast, d.filter.recovery.tolerance, d.filter.recovery.doubt_tolerance,
      d.filter.recovery.max_injection_fraction, d.recovery_gate.enabled ? "on" : "off",
      d.recovery_gate.max_estimate_log_ratio, d.recovery_gate.open_at_floor ? "on" : "off", ImageLimits{}.max_pixels,
      od.attitude_channel.c_str(), od.attitude_max_age_ms, od.visual_attitude ? "on" : "off", od.max_tilt_deg,
      od.odometry_max_tilt_deg);
}

}  // namespace aerloc_node
