// Copyright aerloc authors.
//
// aerloc_node: the LCM adapter around aerloc::Localiser. Subscribes to camera frames
// (aerloc.image_t), publishes one aerloc.pose_t, aerloc.odometry_t and aerloc.status_t per
// processed frame. With --camera, frames are rectified to nadir first (aerloc.attitude_t gives
// roll, pitch and height; docs/camera.md). All the localisation logic lives in aerloc_core; this file only parses
// options, validates and converts messages, and reports.
//
// Offline mode (--log-in/--log-out) runs the same handler on an LCM log instead of the
// network: the input is LCM's file provider in read mode at speed=0 (as fast as the handler
// returns), the output a second LCM instance on the file provider in write mode, so the logs
// are the standard format that lcm-logger writes and lcm-logplayer / lcm.EventLog read.
#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <unistd.h>

#include <lcm/lcm-cpp.hpp>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstdint>
#include <climits>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <deque>
#include <exception>
#include <iterator>
#include <limits>
#include <memory>
#include <opencv2/imgproc.hpp>
#include <optional>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "aerloc/attitude_t.hpp"
#include "aerloc/camera_model.hpp"
#include "aerloc/embedder.hpp"
#include "aerloc/georeference.hpp"
#include "aerloc/grid.hpp"
#include "aerloc/image_t.hpp"
#include "aerloc/lcm_log_check.hpp"
#include "aerloc/localiser.hpp"
#include "aerloc/nadir_rectifier.hpp"
#include "aerloc/odometry_t.hpp"
#include "aerloc/pose_t.hpp"
#include "aerloc/status_t.hpp"
#include "image_message.hpp"
#include "output_invariants.hpp"

namespace {

constexpr const char* kDefaultUrl = "udpm://239.255.76.67:7667";

// g_stop: stop at the next message (a signal, or --max-images reached); g_signal: which signal,
// 0 for none, so that an interrupted offline run can tell itself apart from a complete one.
volatile std::sig_atomic_t g_stop = 0;
volatile std::sig_atomic_t g_signal = 0;
void on_signal(int signal) {
  g_signal = signal;
  g_stop = 1;
}

struct Options {
  std::string grid;
  std::string model;  // empty: default search
  std::string terrain_map;     // --terrain-map: the second paper's measurement kinds
  std::string terrain_model;   // empty: default search
  std::string detector_model;  // empty: default search
  std::string likelihood = "auto";  // --likelihood: auto (calibrated when its table exists), paper, calibrated
  std::string likelihood_file;      // empty: likelihood.yaml beside the image model
  // Filter, motion and measurement parameters; their struct defaults are the node's defaults.
  aerloc::LocaliserParams localiser;
  std::string lcm_url;  // empty: $LCM_DEFAULT_URL or the LCM default
  std::string image_channel = "AERLOC_IMAGE";
  std::string pose_channel = "AERLOC_POSE";
  std::string odometry_channel = "AERLOC_ODOMETRY";
  std::string status_channel = "AERLOC_STATUS";
  long long max_images = 0;
  std::string log_in;   // offline mode when set: LCM log to read images from
  std::string log_out;  // offline mode: LCM log to write the output messages to
  bool offline() const { return !log_in.empty(); }
  aerloc_node::ImageLimits limits;
  bool process_all = false;  // live: process every image instead of only the newest
  // Real cameras (docs/camera.md): empty camera = frames used as they come (no rectification).
  std::string camera;
  std::string attitude_channel = "AERLOC_ATTITUDE";
  double attitude_max_age_ms = 50.0;
  double max_tilt_deg = aerloc::NadirRectifierParams{}.max_tilt_rad * 180.0 / 3.14159265358979323846;
  int working_px = 0;  // 0: NadirRectifierParams' 128 px
  bool camera_options = false;  // one of the options above but --camera was given
};

constexpr double kDegree = 3.14159265358979323846 / 180.0;

void print_help() {
  const aerloc::LocaliserParams d;  // the documented defaults of the library's structs
  const Options od;
  std::printf(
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
      "  --odometry KIND          homography (ORB matching + RANSAC homography, paper 1, default) or\n"
      "                           flow (ORB keypoints tracked by pyramidal Lucas-Kanade, paper 2)\n"
      "  --lcm-url URL            LCM provider (default $LCM_DEFAULT_URL or %s)\n"
      "  --image-channel NAME     camera frames in (default AERLOC_IMAGE)\n"
      "  --pose-channel NAME      pose estimates out (default AERLOC_POSE)\n"
      "  --odometry-channel NAME  visual odometry out (default AERLOC_ODOMETRY)\n"
      "  --status-channel NAME    node health out (default AERLOC_STATUS)\n"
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
      "  --sharpness K            measurement likelihood exponent, P(z|x)^K; 1 = the paper's\n"
      "                           (64 - z)/64 (default %g)\n"
      "  --likelihood paper|calibrated  the embedding's P(z|x): the paper's (64 - z)/64, or the table of\n"
      "                           python -m train.calibrate (default: calibrated when the table exists)\n"
      "  --likelihood-file FILE   the calibrated table (default: likelihood.yaml beside --model)\n"
      "  --confidence-min-ratio R  calibrated likelihood: converged also needs the running mean of the\n"
      "                           table's LLR at the estimate to be at least R (default %g)\n"
      "  --confidence-hold N      converged also needs N consecutive steps of the filter's flag with the\n"
      "                           estimate moving as the odometry says (default %d)\n"
      "  --particles-schedule kld|paper  particle count at each resampling: KLD sampling (Fox 2003,\n"
      "                           2000-20000, the default) or the paper's 10%% decay to --min-particles\n"
      "  --converged-spread M     report converged when the heaviest cluster's position spread (largest\n"
      "                           standard deviation) is below M metres, it holds most of the weight and\n"
      "                           the likelihood monitor does not say lost (docs/reliability.md) (default %g)\n"
      "  --seed S                 random seed; same seed and input, same output (default %llu)\n"
      "  --min-texture-std V      frames whose grey-level standard deviation is below V (fog, water,\n"
      "                           a blank frame) skip the measurement update: predict only (default %g;\n"
      "                           0 = never skip)\n"
      "\n"
      "lost-aircraft recovery (augmented MCL, docs/reliability.md):\n"
      "  --recovery on|off        inject particles uniformly over the grid when the short-term\n"
      "                           average likelihood w_fast falls below tolerance*w_slow; converged\n"
      "                           is reported false meanwhile (default %s)\n"
      "  --recovery-alpha-slow A  long-term average rate (default %g)\n"
      "  --recovery-alpha-fast A  short-term average rate, > alpha-slow (default %g)\n"
      "  --recovery-tolerance T   inject with probability max(0, 1 - w_fast/(T*w_slow)) (default %g)\n"
      "  --recovery-max-fraction F  at most this fraction of the particles per step (default %g)\n"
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
      "                           most MS older; none: rectified as nadir, counted in\n"
      "                           status_t.attitude_missing (default %g)\n"
      "  --max-tilt-deg DEG       frames whose optical axis is more than DEG from the vertical are not\n"
      "                           rectified: the filter predicts only, counted in\n"
      "                           status_t.images_unrectifiable (default %g)\n"
      "  --working-px N           side of the square working frame, pixels; it always spans the model's\n"
      "                           footprint, so its resolution is footprint/N m/px (default 128: 0.9 m/px\n"
      "                           for the shipped model's 115.2 m)\n"
      "\n"
      "exit status: 0 normal end, 1 missing/corrupt grid, model, camera calibration or input log (every event header is\n"
      "checked first), a grid made for another model (descriptor dimension, map model sha256,\n"
      "footprint) or not in a projected CRS in metres, an output log that is unwritable or would\n"
      "destroy a file, or no multicast route, 2 bad usage, 128+N offline run ended by signal N\n",
      kDefaultUrl, d.filter.initial_particles, d.filter.kld.min_particles, d.filter.min_particles, d.filter.resample_threshold,
      d.motion.sigma_xy_m, d.motion.sigma_yaw_rad / kDegree, d.measurement.sharpness, d.confidence.min_mean_log_ratio, d.confidence.hold_steps,
      d.filter.convergence_threshold_m, static_cast<unsigned long long>(d.filter.seed),
      d.min_texture_std, d.filter.recovery.enabled ? "on" : "off", d.filter.recovery.alpha_slow,
      d.filter.recovery.alpha_fast, d.filter.recovery.tolerance,
      d.filter.recovery.max_injection_fraction, aerloc_node::ImageLimits{}.max_pixels,
      od.attitude_channel.c_str(), od.attitude_max_age_ms, od.max_tilt_deg);
}

[[noreturn]] void usage_error(const std::string& what) {
  std::fprintf(stderr, "aerloc_node: %s (see aerloc_node --help)\n", what.c_str());
  std::exit(2);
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

Options parse_options(int argc, char** argv) {
  Options o;
  for (int a = 1; a < argc; ++a) {
    const std::string arg = argv[a];
    if (arg == "--help" || arg == "-h") {
      print_help();
      std::exit(0);
    }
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
    else if (arg == "--max-images") o.max_images = parse_int(arg, value(), 0, LLONG_MAX);
    else if (arg == "--sharpness") {
      // The likelihood exponent of whichever measurement model is chosen.
      const double k = parse_double(arg, value(), 0.01, 100.0);
      o.localiser.measurement.sharpness = o.localiser.brief.sharpness = o.localiser.class_counts.sharpness = k;
    }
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
    else if (arg == "--confidence-hold")
      o.localiser.confidence.hold_steps = static_cast<int>(parse_int(arg, value(), 0, 1000000));
    else if (arg == "--particles-schedule") {
      const std::string v = value();
      if (v == "kld") o.localiser.filter.schedule = aerloc::ParticleSchedule::kKld;
      else if (v == "paper") o.localiser.filter.schedule = aerloc::ParticleSchedule::kPaperDecay;
      else usage_error("bad value '" + v + "' for --particles-schedule (need kld or paper)");
    }
    else if (arg == "--min-texture-std") o.localiser.min_texture_std = parse_double(arg, value(), 0.0, 255.0);
    else if (arg == "--recovery") {
      const std::string v = value();
      if (v != "on" && v != "off") usage_error("bad value '" + v + "' for --recovery (need on or off)");
      o.localiser.filter.recovery.enabled = v == "on";
    } else if (arg == "--recovery-alpha-slow")
      o.localiser.filter.recovery.alpha_slow = parse_double(arg, value(), 1e-6, 1.0);
    else if (arg == "--recovery-alpha-fast")
      o.localiser.filter.recovery.alpha_fast = parse_double(arg, value(), 1e-6, 1.0);
    else if (arg == "--recovery-tolerance")
      o.localiser.filter.recovery.tolerance = parse_double(arg, value(), 1e-6, 1.0);
    else if (arg == "--recovery-max-fraction")
      o.localiser.filter.recovery.max_injection_fraction = parse_double(arg, value(), 0.0, 1.0);
    else if (arg == "--max-image-pixels") o.limits.max_pixels = parse_int(arg, value(), 1, 1LL << 40);
    else if (arg == "--process-all") o.process_all = true;
    else if (arg == "--log-in") o.log_in = value();
    else if (arg == "--log-out") o.log_out = value();
    else if (arg == "--camera") o.camera = value();
    else if (arg == "--attitude-channel") o.attitude_channel = value(), o.camera_options = true;
    else if (arg == "--attitude-max-age-ms")
      o.attitude_max_age_ms = parse_double(arg, value(), 0.0, 1e6), o.camera_options = true;
    else if (arg == "--max-tilt-deg") o.max_tilt_deg = parse_double(arg, value(), 0.1, 89.0), o.camera_options = true;
    else if (arg == "--working-px")
      o.working_px = static_cast<int>(parse_int(arg, value(), 16, 4096)), o.camera_options = true;
    else usage_error("unknown option '" + arg + "'");
  }
  if (o.grid.empty()) usage_error("missing required option --grid FILE");
  const bool terrain = o.localiser.measurement_kind != aerloc::MeasurementKind::kEmbedding;
  if (terrain && o.terrain_map.empty()) usage_error("this --measurement needs --terrain-map FILE");
  if (!terrain && !o.terrain_map.empty()) usage_error("--terrain-map is used only with --measurement brief, terrain-counts or object-counts");
  if (!(o.localiser.filter.recovery.alpha_slow < o.localiser.filter.recovery.alpha_fast))
    usage_error("--recovery-alpha-slow must be below --recovery-alpha-fast");
  if (o.log_in.empty() != o.log_out.empty()) usage_error("--log-in and --log-out go together");
  if (o.offline() && !o.lcm_url.empty()) usage_error("--lcm-url cannot be combined with --log-in");
  // The path becomes an LCM URL, where '?' starts the provider's options.
  for (const std::string* p : {&o.log_in, &o.log_out})
    if (p->find('?') != std::string::npos) usage_error("log path '" + *p + "' must not contain '?'");
  for (const std::string* c : {&o.image_channel, &o.pose_channel, &o.odometry_channel, &o.status_channel,
                               &o.attitude_channel})
    if (c->empty()) usage_error("channel names must not be empty");
  if (o.camera_options && o.camera.empty())
    usage_error("--attitude-channel, --attitude-max-age-ms, --max-tilt-deg and --working-px need --camera FILE");
  if (!o.camera.empty() && o.attitude_channel == o.image_channel)
    usage_error("--attitude-channel must differ from --image-channel");
  return o;
}

bool file_exists(const std::string& path) { return access(path.c_str(), R_OK) == 0; }

const char* sigabbrev(int signal) { return signal == SIGINT ? "SIGINT" : signal == SIGTERM ? "SIGTERM" : "a signal"; }

// --log-out must destroy nothing: not an input of this run (the same file by device and inode,
// whatever the paths say, so hard links and ../ spellings count), and not an existing file that
// is not a regular one (rename() would replace a symlink, FIFO or device node by a regular
// file). Returns the one-line problem, empty when there is none.
std::string log_out_problem(const std::string& out, const std::vector<std::pair<std::string, std::string>>& inputs) {
  struct stat o {};
  if (lstat(out.c_str(), &o) != 0) return {};  // does not exist (or is unreachable: said when written)
  if (!S_ISREG(o.st_mode)) {
    const char* kind = S_ISLNK(o.st_mode)    ? "a symbolic link"
                       : S_ISDIR(o.st_mode)  ? "a directory"
                       : S_ISFIFO(o.st_mode) ? "a FIFO"
                       : S_ISCHR(o.st_mode) || S_ISBLK(o.st_mode) ? "a device"
                                                                  : "not a regular file";
    return "--log-out '" + out + "' exists and is " + kind + ": refusing to replace it (give a new or regular file)";
  }
  for (const auto& [option, path] : inputs) {
    struct stat i {};
    if (!path.empty() && stat(path.c_str(), &i) == 0 && i.st_dev == o.st_dev && i.st_ino == o.st_ino)
      return "--log-out '" + out + "' is the same file as " + option + " '" + path +
             "': refusing to overwrite an input";
  }
  return {};
}

// The LCM URL of a log file: file:// followed by the path (absolute paths give file:///...).
std::string log_url(const std::string& path, const char* options) {
  return "file://" + path + "?" + options;
}

// models/NAME beside the executable's directory (an installed or built tree), else ./models/NAME.
std::string default_model_path(const std::string& name) {
  char buf[4096];
  const ssize_t n = readlink("/proc/self/exe", buf, sizeof buf - 1);
  if (n > 0) {
    buf[n] = '\0';
    std::string dir(buf);
    const auto slash = dir.rfind('/');
    if (slash != std::string::npos) {
      const std::string candidate = dir.substr(0, slash) + "/../models/" + name;
      if (file_exists(candidate)) return candidate;
    }
  }
  return "models/" + name;
}

// LCM's udpm provider silently delivers nothing without a multicast route: detect it early.
// Returns false (after printing the fix) when the group is unreachable.
bool check_multicast_route(const std::string& url) {
  const std::string prefix = "udpm://";
  if (url.rfind(prefix, 0) != 0) return true;  // other providers (memq, file, ...)
  std::string rest = url.substr(prefix.size());
  const auto q = rest.find('?');
  if (q != std::string::npos) rest = rest.substr(0, q);
  std::string host = rest;
  int port = 7667;
  const auto colon = rest.find(':');
  if (colon != std::string::npos) {
    host = rest.substr(0, colon);
    port = std::atoi(rest.substr(colon + 1).c_str());
  }
  if (host.empty()) host = "239.255.76.67";
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_port = htons(static_cast<uint16_t>(port > 0 && port < 65536 ? port : 7667));
  if (inet_pton(AF_INET, host.c_str(), &addr.sin_addr) != 1) return true;  // let LCM complain
  const int fd = socket(AF_INET, SOCK_DGRAM, 0);
  if (fd < 0) return true;
  const int rc = connect(fd, reinterpret_cast<const sockaddr*>(&addr), sizeof addr);
  const int err = errno;
  close(fd);
  if (rc != 0 && err == ENETUNREACH) {
    std::fprintf(stderr,
                 "aerloc_node: no route to multicast group %s (LCM would deliver nothing): add one "
                 "with 'sudo ip route add 224.0.0.0/4 dev lo' (single machine) or 'dev <your "
                 "interface>', see README\n",
                 host.c_str());
    return false;
  }
  return true;
}

struct Totals {
  long long received = 0, processed = 0, dropped = 0, odometry_failures = 0;
  long long stale = 0, out_of_order = 0, unknown_scale = 0, updates_skipped = 0;
  long long corrected = 0;  // published messages whose fields broke an invariant (output_invariants.hpp)
  // --camera: frames not rectified (by status), frames without a recent attitude, attitude_t
  // messages refused, and the rectification's wall time.
  long long unrectifiable = 0, too_tilted = 0, outside_frame = 0, bad_frame = 0;
  long long attitude_missing = 0, attitude_dropped = 0;
  double rectify_ms = 0.0;
  aerloc::StageTimings sum;
};

// One attitude_t as the rectifier takes it.
struct AttitudeSample {
  int64_t utime = 0;
  aerloc::Attitude attitude;
  double altitude_m = std::numeric_limits<double>::quiet_NaN();
};

// Why an attitude_t cannot be used (empty: it can). Angles beyond the Euler ranges and a height
// that is not a positive finite number (NaN is the message's "unknown") are a broken publisher.
std::string attitude_problem(const aerloc::attitude_t& m) {
  constexpr double kPi = 3.14159265358979323846;
  if (!std::isfinite(m.roll) || !std::isfinite(m.pitch) || std::fabs(m.roll) > kPi || std::fabs(m.pitch) > kPi / 2)
    return "roll " + std::to_string(m.roll) + " / pitch " + std::to_string(m.pitch) +
           " rad: not finite Euler angles (|roll| <= pi, |pitch| <= pi/2)";
  if (!std::isnan(m.altitude_agl) && !(std::isfinite(m.altitude_agl) && m.altitude_agl > 0.0))
    return "altitude_agl " + std::to_string(m.altitude_agl) + " m: not positive (NaN for unknown)";
  return {};
}

// Repeated log lines: the first 20 one each, then one in 1000, so that a flood of bad messages
// cannot flood the log too; every case is counted.
bool log_this(long long count) { return count <= 20 || count % 1000 == 0; }

class Node {
 public:
  /// Publishes on `out`: the live LCM instance itself, or the output log in offline mode.
  /// `rectifier`: --camera's, nullptr without one (frames go to the localiser as they come).
  Node(const Options& o, lcm::LCM& out, aerloc::Localiser& localiser, aerloc::Georeference& geo,
       aerloc::NadirRectifier* rectifier)
      : o_(o), lcm_(out), localiser_(localiser), geo_(geo), grid_bounds_(localiser.grid().bounds()),
        rectifier_(rectifier) {}

  /// Every message on the attitude channel (only subscribed with --camera): kept, in utime
  /// order, for the frames that follow.
  void on_attitude(const lcm::ReceiveBuffer* rbuf, const std::string& channel) {
    aerloc::attitude_t m{};
    std::string problem;
    if (m.decode(rbuf->data, 0, static_cast<int>(rbuf->data_size)) != static_cast<int>(rbuf->data_size))
      problem = "not an aerloc.attitude_t";
    else problem = attitude_problem(m);
    if (!problem.empty()) {
      if (log_this(++t_.attitude_dropped))
        std::fprintf(stderr, "aerloc_node: dropped attitude on %s (utime %lld): %s\n", channel.c_str(),
                     static_cast<long long>(problem == "not an aerloc.attitude_t" ? 0 : m.utime), problem.c_str());
      return;
    }
    const AttitudeSample a{m.utime, {m.roll, m.pitch}, m.altitude_agl};
    // Nearly always in order (push_back); a reordered one goes to its place, a repeated utime
    // replaces the earlier message.
    auto at = std::upper_bound(attitudes_.begin(), attitudes_.end(), a.utime,
                               [](int64_t u, const AttitudeSample& s) { return u < s.utime; });
    if (at != attitudes_.begin() && std::prev(at)->utime == a.utime) *std::prev(at) = a;
    else attitudes_.insert(at, a);
    // Bounded: a second of 50-Hz attitudes is more than any frame looks back (--attitude-max-age-ms).
    while (attitudes_.size() > kMaxAttitudes) attitudes_.pop_front();
  }

  long long processed() const { return t_.processed; }

  /// Every message on the image channel: decoded and validated at once (malformed ones are
  /// dropped here). Offline, or with --process-all, a valid image is processed at once; live,
  /// it waits as the pending image, replacing (and counting as stale) one that was waiting.
  void on_message(const lcm::ReceiveBuffer* rbuf, const std::string& channel) {
    ++t_.received;
    const std::string problem = aerloc_node::decode_image(rbuf->data, rbuf->data_size, &incoming_);
    if (!problem.empty()) {
      drop(channel, 0, problem);
    } else if (const std::string bad = validate(incoming_); !bad.empty()) {
      drop(channel, incoming_.utime, bad);
    } else {
      if (has_pending_) ++t_.stale;
      std::swap(pending_, incoming_);
      has_pending_ = true;
      cv::swap(pending_frame_, incoming_frame_);
      pending_mpp_ = incoming_mpp_;
      latest_utime_ = pending_.utime;
      has_latest_ = true;
      if (o_.offline() || o_.process_all) process_pending(channel);
    }
    if (o_.max_images > 0 && t_.received >= o_.max_images) stop_after_pending_ = true;
    if (stop_after_pending_ && !has_pending_) g_stop = 1;
  }

  /// Processes the image waiting, if any (live mode calls it once the LCM queue is drained).
  void process_pending(const std::string& channel) {
    if (!has_pending_) return;
    has_pending_ = false;
    const aerloc::image_t& msg = pending_;
    try {
      const aerloc::LocaliserResult r = rectifier_ != nullptr ? rectified_step(msg)
                                                              : localiser_.step(pending_frame_, pending_mpp_, msg.utime);
      ++t_.processed;
      t_.odometry_failures = r.odometry_failures;
      t_.updates_skipped = r.updates_skipped;
      t_.sum.embed += r.timings.embed;
      t_.sum.odometry += r.timings.odometry;
      t_.sum.predict += r.timings.predict;
      t_.sum.update += r.timings.update;
      t_.sum.resample += r.timings.resample;
      t_.sum.total += r.timings.total;
      publish(r);
    } catch (const std::exception& e) {
      drop(channel, msg.utime, e.what());
    }
    if (stop_after_pending_) g_stop = 1;
  }

  void print_summary() const {
    const double n = t_.processed > 0 ? static_cast<double>(t_.processed) : 1.0;
    std::fprintf(stderr,
                 "aerloc_node: images processed %lld, dropped %lld, odometry failures %lld; mean ms "
                 "embed %.2f odometry %.2f predict %.2f update %.2f resample %.2f total %.2f; stale "
                 "%lld, out of order %lld, unknown scale %lld, updates skipped %lld, outputs corrected %lld\n",
                 t_.processed, t_.dropped, t_.odometry_failures, t_.sum.embed / n,
                 t_.sum.odometry / n, t_.sum.predict / n, t_.sum.update / n, t_.sum.resample / n,
                 t_.sum.total / n, t_.stale, t_.out_of_order, t_.unknown_scale, t_.updates_skipped,
                 t_.corrected);
    if (rectifier_ != nullptr)
      std::fprintf(stderr,
                   "aerloc_node: camera: mean ms rectify %.2f; unrectifiable %lld (too tilted %lld, outside frame "
                   "%lld, bad frame %lld), attitude missing %lld, attitudes dropped %lld\n",
                   t_.rectify_ms / n, t_.unrectifiable, t_.too_tilted, t_.outside_frame, t_.bad_frame,
                   t_.attitude_missing, t_.attitude_dropped);
  }

 private:
  static constexpr size_t kMaxAttitudes = 256;

  // The newest attitude at most --attitude-max-age-ms before the frame: what the aircraft's
  // attitude was when the frame was taken, from what has been received (live and offline alike,
  // so that a log replays as it ran). None: the frame is taken as nadir.
  std::optional<AttitudeSample> attitude_for(int64_t utime) const {
    auto at = std::upper_bound(attitudes_.begin(), attitudes_.end(), utime,
                               [](int64_t u, const AttitudeSample& s) { return u < s.utime; });
    if (at == attitudes_.begin()) return std::nullopt;
    const AttitudeSample& a = *std::prev(at);
    if (static_cast<double>(utime - a.utime) > o_.attitude_max_age_ms * 1000.0) return std::nullopt;
    return a;
  }

  // The localiser's step on the rectified frame, or its predict-only step when the frame cannot
  // be rectified (too tilted, the working footprint outside it, a size the calibration does not
  // describe): a stretched or partial frame would weigh the particles with a wrong embedding.
  aerloc::LocaliserResult rectified_step(const aerloc::image_t& msg) {
    const std::optional<AttitudeSample> a = attitude_for(msg.utime);
    if (!a) ++t_.attitude_missing;
    aerloc::GroundScale scale;
    if (pending_mpp_ > 0.0) scale.metres_per_pixel = pending_mpp_;
    if (a) scale.altitude_m = a->altitude_m;
    const auto t0 = std::chrono::steady_clock::now();
    const aerloc::RectifiedFrame w =
        rectifier_->rectify(pending_frame_, a ? std::optional<aerloc::Attitude>(a->attitude) : std::nullopt, scale);
    t_.rectify_ms += std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    if (w.usable()) {
      // Neither a stated scale nor a height: the localiser's unknown-scale rule (counted as today).
      if (w.status == aerloc::RectifyStatus::kScaleUnknown) ++t_.unknown_scale;
      return localiser_.step(w.image, std::isfinite(w.metres_per_pixel) ? w.metres_per_pixel : 0.0, msg.utime);
    }
    ++t_.unrectifiable;
    ++(w.status == aerloc::RectifyStatus::kTooTilted     ? t_.too_tilted
       : w.status == aerloc::RectifyStatus::kOutsideFrame ? t_.outside_frame
                                                          : t_.bad_frame);
    if (log_this(t_.unrectifiable))
      std::fprintf(stderr, "aerloc_node: image utime %lld not rectified (%s, tilt %.1f deg): predicted only%s\n",
                   static_cast<long long>(msg.utime), aerloc::to_string(w.status), w.tilt_rad * 180.0 / 3.14159265358979323846,
                   t_.unrectifiable == 20 ? " (further ones: one line per 1000)" : "");
    return localiser_.predict_only(msg.utime);
  }

  // Logged on stderr (log_this) and counted in status_t.
  void drop(const std::string& channel, int64_t utime, const std::string& why) {
    ++t_.dropped;
    if (log_this(t_.dropped))
      std::fprintf(stderr, "aerloc_node: dropped image on %s (utime %lld): %s%s\n", channel.c_str(),
                   static_cast<long long>(utime), why.c_str(),
                   t_.dropped == 20 ? " (further drops: one line per 1000)" : "");
  }

  // Content checks of a decoded message; fills incoming_frame_. Empty string: usable.
  std::string validate(const aerloc::image_t& m) {
    std::string problem = aerloc_node::image_to_mat(m, &incoming_frame_, o_.limits);
    if (!problem.empty()) return problem;
    // Odometry and the motion model assume time moves forward: a repeated or older utime is a
    // duplicate or a reordered frame.
    if (has_latest_ && m.utime <= latest_utime_) {
      ++t_.out_of_order;
      return "utime " + std::to_string(m.utime) + " is not after the last accepted image's " +
             std::to_string(latest_utime_);
    }
    // What the localiser gets as the scale: only a plausible one (image_message.hpp).
    const aerloc_node::StatedScale scale =
        aerloc_node::stated_scale(m.metres_per_pixel, m.width, m.height, localiser_.footprint_m());
    incoming_mpp_ = scale.metres_per_pixel;
    if (incoming_mpp_ == 0.0) {
      if (!scale.problem.empty() && !logged_scale_)
        std::fprintf(stderr, "aerloc_node: image utime %lld: %s; treated as unknown (counted in "
                     "status_t.images_unknown_scale, logged once)\n",
                     static_cast<long long>(m.utime), scale.problem.c_str());
      logged_scale_ = logged_scale_ || !scale.problem.empty();
      // With --camera a height can still give the scale: counted once the frame is rectified.
      if (rectifier_ == nullptr) ++t_.unknown_scale;
    }
    return {};
  }

  // A message whose fields broke an invariant is published corrected (output_invariants.hpp);
  // the correction is logged (log_this) and counted in the summary.
  template <class Message>
  const Message& corrected(const aerloc_node::Checked<Message>& c, const char* what, int64_t utime) {
    if (!c.problem.empty() && log_this(++t_.corrected))
      std::fprintf(stderr, "aerloc_node: %s for utime %lld corrected before publishing: %s\n", what,
                   static_cast<long long>(utime), c.problem.c_str());
    return c.message;
  }

  void publish(const aerloc::LocaliserResult& r) {
    const aerloc::Estimate& e = r.estimate;
    const auto pose = aerloc_node::checked_pose(e, r.utime, grid_bounds_, geo_);
    lcm_.publish(o_.pose_channel, &corrected(pose, "pose (converged false)", r.utime));
    const auto odometry = aerloc_node::checked_odometry(r.odometry, r.utime);
    lcm_.publish(o_.odometry_channel, &corrected(odometry, "odometry (invalid)", r.utime));

    aerloc::status_t st;
    st.utime = r.utime;
    st.images_received = t_.received;
    st.images_processed = t_.processed;
    st.images_dropped = t_.dropped;
    st.odometry_failures = t_.odometry_failures;
    st.step_ms = r.timings.total;
    st.mean_step_ms = t_.sum.total / static_cast<double>(t_.processed);
    st.images_stale = t_.stale;
    st.images_out_of_order = t_.out_of_order;
    st.images_unknown_scale = t_.unknown_scale;
    st.updates_skipped = t_.updates_skipped;
    st.recovering = e.recovering;
    st.particles_injected = r.injected;
    st.lost_probability = e.lost_probability;
    st.average_likelihood = r.update_skipped || r.frame_missing ? 0.0 : localiser_.filter().average_likelihood();
    st.images_unrectifiable = t_.unrectifiable;
    st.attitude_missing = t_.attitude_missing;
    const auto status = aerloc_node::checked_status(st);
    lcm_.publish(o_.status_channel, &corrected(status, "status", r.utime));
  }

  const Options& o_;
  lcm::LCM& lcm_;
  aerloc::Localiser& localiser_;
  aerloc::Georeference& geo_;
  const aerloc::Bounds grid_bounds_;
  aerloc::NadirRectifier* rectifier_;
  std::deque<AttitudeSample> attitudes_;  // by utime
  Totals t_;
  // Decoded messages, swapped rather than copied so that steady state allocates nothing.
  aerloc::image_t incoming_, pending_;
  cv::Mat incoming_frame_, pending_frame_;
  double incoming_mpp_ = 0.0, pending_mpp_ = 0.0;  // as passed to the localiser (0: unknown)
  bool logged_scale_ = false;
  bool has_pending_ = false;
  bool has_latest_ = false;
  int64_t latest_utime_ = 0;
  bool stop_after_pending_ = false;
};

// The channels the node reads, for the ready line.
std::string inputs(const Options& o) {
  return o.camera.empty() ? o.image_channel : o.image_channel + " and " + o.attitude_channel;
}

int run_live(const Options& o, aerloc::Localiser& localiser, aerloc::Georeference& geo,
             aerloc::NadirRectifier* rectifier, const std::string& ready) {
  std::string url = o.lcm_url;
  if (url.empty()) {
    const char* env = std::getenv("LCM_DEFAULT_URL");
    url = env != nullptr && *env != '\0' ? env : kDefaultUrl;
  }
  if (!check_multicast_route(url)) return 1;
  lcm::LCM lcm(url);
  if (!lcm.good()) {
    std::fprintf(stderr, "aerloc_node: cannot open LCM provider '%s'\n", url.c_str());
    return 1;
  }
  Node node(o, lcm, localiser, geo, rectifier);
  lcm.subscribe(o.image_channel, &Node::on_message, &node);
  if (rectifier != nullptr) lcm.subscribe(o.attitude_channel, &Node::on_attitude, &node);
  std::fprintf(stderr, "%s, listening on %s\n", ready.c_str(), inputs(o).c_str());
  // Wait for a message, then drain what else has queued up (handleTimeout(0) dispatches one
  // waiting message or returns 0 at once) before stepping the filter on the newest image only:
  // a node that falls behind skips frames instead of falling further behind.
  while (!g_stop) {
    int rc = lcm.handleTimeout(100);
    // Bounded, so that a sender faster than decoding cannot keep the filter from ever running.
    for (int drained = 0; rc > 0 && !g_stop && drained < 10000; ++drained) rc = lcm.handleTimeout(0);
    if (rc < 0) {
      if (errno == EINTR) continue;
      std::fprintf(stderr, "aerloc_node: LCM error while waiting for messages\n");
      break;
    }
    node.process_pending(o.image_channel);
  }
  node.print_summary();
  return 0;
}

// Offline: no network, so no multicast route is needed or checked.
int run_offline(const Options& o, aerloc::Localiser& localiser, aerloc::Georeference& geo,
                aerloc::NadirRectifier* rectifier, const std::string& ready) {
  // Written beside the destination and renamed once complete, so that no reader ever sees a
  // half-written log. Created here first so that an unwritable place is a one-line error, and
  // exclusively, without following a link, so that nothing already there is written through.
  const std::string partial = o.log_out + ".partial." + std::to_string(getpid());
  const int probe = open(partial.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_NOFOLLOW | O_CLOEXEC, 0644);
  if (probe < 0) {
    std::fprintf(stderr, "aerloc_node: cannot write LCM log '%s': %s\n", o.log_out.c_str(),
                 std::strerror(errno));
    return 1;
  }
  close(probe);
  lcm::LCM in(log_url(o.log_in, "speed=0"));
  auto out = std::make_unique<lcm::LCM>(log_url(partial, "mode=w"));
  if (!in.good() || !out->good()) {
    std::fprintf(stderr, "aerloc_node: cannot open LCM log '%s'\n",
                 (in.good() ? o.log_out : o.log_in).c_str());
    std::remove(partial.c_str());
    return 1;
  }
  Node node(o, *out, localiser, geo, rectifier);
  in.subscribe(o.image_channel, &Node::on_message, &node);
  // Attitudes and frames are handled in the log's order, as they were received live.
  if (rectifier != nullptr) in.subscribe(o.attitude_channel, &Node::on_attitude, &node);
  std::fprintf(stderr, "%s, reading %s from log %s, writing log %s\n", ready.c_str(),
               inputs(o).c_str(), o.log_in.c_str(), o.log_out.c_str());
  // At speed=0 handle() dispatches the next event at once; it returns -1 after the last one.
  // Every event is whole: main walked the log before liblcm opened it (lcm_log_check.hpp).
  while (!g_stop && in.handle() == 0) {
  }
  out.reset();  // closes the log, flushing it, before it is renamed
  if (g_signal != 0) {
    // An incomplete output must not look complete: it keeps its temporary name.
    node.print_summary();
    std::fprintf(stderr, "aerloc_node: interrupted by %s after %lld images: the incomplete output is left in "
                 "'%s', '%s' was not written\n", sigabbrev(g_signal), node.processed(), partial.c_str(),
                 o.log_out.c_str());
    return 128 + g_signal;
  }
  if (std::rename(partial.c_str(), o.log_out.c_str()) != 0) {
    std::fprintf(stderr, "aerloc_node: cannot write LCM log '%s': %s\n", o.log_out.c_str(),
                 std::strerror(errno));
    std::remove(partial.c_str());
    return 1;
  }
  node.print_summary();
  return 0;
}

// A grid made for another model would give meaningless likelihoods (or none at all): refuse
// it at start-up. Checks only what the model declares in its metadata (docs/model_format.md);
// a model without metadata is checked by the embedder's first forward pass (its dimension).
// Returns an empty string when the grid fits the model, else the one-line problem.
std::string check_grid_fits_model(const aerloc::DescriptorGrid& grid, const std::string& grid_path,
                                  const aerloc::EmbedderInfo& model, const std::string& model_path) {
  const std::string g = "descriptor grid '" + grid_path + "'", m = "image model '" + model_path + "'";
  if (model.declares("aerloc.embedding_dim") && grid.dim() != model.embedding_dim)
    return g + " has " + std::to_string(grid.dim()) + "-D descriptors but " + m + " makes " +
           std::to_string(model.embedding_dim) + "-D ones";
  if (!model.map_model_sha256.empty() && !grid.model_sha256().empty() &&
      grid.model_sha256() != model.map_model_sha256)
    return g + " was made by another map model (sha256 " + grid.model_sha256() + ", " + m +
           " goes with " + model.map_model_sha256 +
           "): rerun python -m train.grid with this model's map.onnx";
  // Both are decimal metres written by the same export; allow for rounding in the text form.
  if (model.declares("aerloc.footprint_m") && grid.footprint_m() > 0 &&
      std::fabs(grid.footprint_m() - model.footprint_m) > 1e-6 * model.footprint_m) {
    std::ostringstream os;
    os << g << " describes " << grid.footprint_m() << " m crops but " << m << " was trained on "
       << model.footprint_m << " m ones: make the grid with this model's footprint";
    return os.str();
  }
  return {};
}

}  // namespace

// The terrain map must describe the grid's area in the grid's frame: the particles live in the
// grid's bounds, and a terrain map elsewhere would weigh them all as off the map.
std::string check_terrain_map_fits_grid(const aerloc::TerrainMap& map, const std::string& map_path,
                                        const aerloc::DescriptorGrid& grid, const std::string& grid_path) {
  const std::string t = "terrain map '" + map_path + "'", g = "descriptor grid '" + grid_path + "'";
  if (!map.crs().empty() && map.crs() != grid.crs())
    return t + " is in " + map.crs() + " but " + g + " in " + grid.crs();
  const aerloc::Bounds a = map.bounds(), b = grid.bounds();
  if (a.max_x <= b.min_x || b.max_x <= a.min_x || a.max_y <= b.min_y || b.max_y <= a.min_y)
    return t + " does not overlap the area of " + g;
  return {};
}

int main(int argc, char** argv) {
  // A log line written to a pipe whose reader has gone must fail, not kill the node.
  std::signal(SIGPIPE, SIG_IGN);
  const Options o = parse_options(argc, argv);
  aerloc::LocaliserParams params = o.localiser;
  params.embedder.model_path = o.model.empty() ? default_model_path("image.onnx") : o.model;
  params.terrain_classifier.model_path =
      o.terrain_model.empty() ? default_model_path("terrain.onnx") : o.terrain_model;
  params.object_detector.model_path =
      o.detector_model.empty() ? default_model_path("detector.onnx") : o.detector_model;
  // The calibrated likelihood (python -m train.calibrate): by default when its table exists.
  const std::string likelihood_file = o.likelihood_file.empty()
                                          ? aerloc::likelihood_table_beside(params.embedder.model_path)
                                          : o.likelihood_file;
  if (params.measurement_kind == aerloc::MeasurementKind::kEmbedding &&
      (o.likelihood == "calibrated" || (o.likelihood == "auto" && file_exists(likelihood_file)))) {
    try {
      params.measurement.calibrated = aerloc::read_likelihood_table(likelihood_file);
      params.measurement.likelihood = aerloc::LikelihoodKind::kCalibrated;
    } catch (const std::exception& e) {
      std::fprintf(stderr, "aerloc_node: %s\n", e.what());
      return 1;
    }
  }

  // Offline files first, before any work: an output that would destroy something, then every
  // event header of the input log, so that liblcm never reads a log that lies about its sizes.
  if (o.offline()) {
    std::string problem = log_out_problem(
        o.log_out, {{"--log-in", o.log_in}, {"--grid", o.grid}, {"--model", params.embedder.model_path},
                    {"--terrain-map", o.terrain_map}, {"--terrain-model", params.terrain_classifier.model_path},
                    {"--detector-model", params.object_detector.model_path}, {"--camera", o.camera}});
    if (problem.empty()) problem = aerloc::check_lcm_log(o.log_in).problem;
    if (!problem.empty()) {
      std::fprintf(stderr, "aerloc_node: %s\n", problem.c_str());
      return 1;
    }
  }

  // The calibration before the grid and model: a bad file is a one-line error at once.
  aerloc::CameraModel camera;
  if (!o.camera.empty()) {
    // Checked here first: cv::FileStorage logs a second line of its own for a missing file.
    if (access(o.camera.c_str(), R_OK) != 0) {
      std::fprintf(stderr, "aerloc_node: --camera '%s': %s\n", o.camera.c_str(), std::strerror(errno));
      return 1;
    }
    try {
      camera = aerloc::CameraModel::load(o.camera);
    } catch (const std::exception& e) {
      std::fprintf(stderr, "aerloc_node: %s\n", e.what());
      return 1;
    }
  }

  std::shared_ptr<const aerloc::DescriptorGrid> grid;
  const auto load_start = std::chrono::steady_clock::now();
  try {
    grid = std::make_shared<const aerloc::DescriptorGrid>(aerloc::DescriptorGrid::load(o.grid));
  } catch (const std::exception& e) {
    std::fprintf(stderr, "aerloc_node: %s\n", e.what());
    return 1;
  }
  const double load_ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - load_start).count();
  if (grid->crs().empty()) {
    std::fprintf(stderr, "aerloc_node: descriptor grid '%s': no CRS in the header\n", o.grid.c_str());
    return 1;
  }
  std::unique_ptr<aerloc::Georeference> geo;
  try {
    geo = std::make_unique<aerloc::Georeference>(grid->crs());
  } catch (const std::exception& e) {
    std::fprintf(stderr, "aerloc_node: descriptor grid '%s': %s\n", o.grid.c_str(), e.what());
    return 1;
  }
  // Particles, spacing and odometry are metres, and every published pose needs a latitude and
  // longitude: a grid in degrees, or whose CRS does not describe its coordinates, is refused.
  if (const std::string why = geo->metric_problem(); !why.empty()) {
    std::fprintf(stderr, "aerloc_node: descriptor grid '%s': its CRS %s cannot be used: %s (remake the grid with "
                 "python -m train.grid, which reprojects)\n", o.grid.c_str(), grid->crs().c_str(), why.c_str());
    return 1;
  }
  if (const std::string why = aerloc_node::grid_georeference_problem(*grid, *geo); !why.empty()) {
    std::fprintf(stderr, "aerloc_node: descriptor grid '%s' %s\n", o.grid.c_str(), why.c_str());
    return 1;
  }
  std::unique_ptr<aerloc::Localiser> localiser;
  std::string model_used = params.embedder.model_path;
  try {
    std::shared_ptr<const aerloc::TerrainMap> terrain_map;
    std::string problem;
    if (params.measurement_kind == aerloc::MeasurementKind::kEmbedding) {
      problem = check_grid_fits_model(*grid, o.grid, aerloc::read_embedder_info(params.embedder),
                                      params.embedder.model_path);
    } else {
      terrain_map = std::make_shared<const aerloc::TerrainMap>(aerloc::TerrainMap::load(o.terrain_map));
      problem = check_terrain_map_fits_grid(*terrain_map, o.terrain_map, *grid, o.grid);
      model_used = params.measurement_kind == aerloc::MeasurementKind::kObjectCounts
                       ? params.object_detector.model_path
                       : params.terrain_classifier.model_path;
    }
    if (!problem.empty()) {
      std::fprintf(stderr, "aerloc_node: %s\n", problem.c_str());
      return 1;
    }
    localiser = std::make_unique<aerloc::Localiser>(params, grid, terrain_map);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "aerloc_node: %s\n", e.what());
    return 1;
  }

  // --camera: the working frame spans the model's footprint (what the embedding was trained on)
  // at --working-px pixels, by default the simulator's 128-px camera frame that the odometry
  // was tuned on (docs/camera.md).
  std::unique_ptr<aerloc::NadirRectifier> rectifier;
  std::string camera_text;
  if (!o.camera.empty()) {
    try {
      aerloc::NadirRectifierParams rp;
      const int px = o.working_px > 0 ? o.working_px : aerloc::NadirRectifierParams{}.working_size.width;
      rp.working_size = cv::Size(px, px);
      rp.working_metres_per_pixel = localiser->footprint_m() / px;
      rp.max_tilt_rad = o.max_tilt_deg * kDegree;
      rectifier = std::make_unique<aerloc::NadirRectifier>(camera, rp);
      char text[160];
      std::snprintf(text, sizeof text, ", camera %s (%dx%d, working %d px at %.3g m/px, tilt <= %g deg)",
                    o.camera.c_str(), camera.image_size.width, camera.image_size.height, px,
                    rp.working_metres_per_pixel, o.max_tilt_deg);
      camera_text = text;
    } catch (const std::exception& e) {
      std::fprintf(stderr, "aerloc_node: --camera %s: %s\n", o.camera.c_str(), e.what());
      return 1;
    }
  }

  struct sigaction sa{};
  sa.sa_handler = on_signal;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);

  // "ready" tells a supervising process (the demo, the tests) that images will now be heard.
  char numbers[96];
  std::snprintf(numbers, sizeof numbers, "%.1f m spacing, %s, loaded in %.1f ms", grid->spacing(),
                aerloc::grid_dtype_name(grid->file_dtype()), load_ms);
  const std::string ready = "aerloc_node: ready: grid " + o.grid + " (" + std::to_string(grid->width()) +
                            "x" + std::to_string(grid->height()) + "x" +
                            std::to_string(grid->orientations()) + ", " + numbers + ", " +
                            grid->crs() + "), model " + model_used +
                            (o.terrain_map.empty() ? "" : ", terrain map " + o.terrain_map) + camera_text;
  return o.offline() ? run_offline(o, *localiser, *geo, rectifier.get(), ready)
                     : run_live(o, *localiser, *geo, rectifier.get(), ready);
}
