// Copyright aerloc authors.
#include "startup.hpp"

#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <exception>

#include "aerloc/camera_model.hpp"
#include "aerloc/compatibility.hpp"
#include "aerloc/embedder.hpp"
#include "aerloc/lcm_log_check.hpp"
#include "aerloc/likelihood.hpp"
#include "aerloc/terrain_map.hpp"
#include "output_invariants.hpp"
#include "output_log.hpp"
#include "prior.hpp"

namespace aerloc_node {
namespace {

constexpr double kDegree = 3.14159265358979323846 / 180.0;

bool file_exists(const std::string& path) { return access(path.c_str(), R_OK) == 0; }

// The library's parameters with the model paths and the likelihood the options resolve to.
std::string resolve_params(const NodeOptions& o, aerloc::LocaliserParams* params) {
  *params = o.localiser;
  params->embedder.model_path = o.model.empty() ? default_model_path("image.onnx") : o.model;
  params->terrain_classifier.model_path = o.terrain_model.empty() ? default_model_path("terrain.onnx") : o.terrain_model;
  params->object_detector.model_path = o.detector_model.empty() ? default_model_path("detector.onnx") : o.detector_model;
  // The calibrated likelihood (python -m train.calibrate): by default when its table exists.
  const std::string likelihood_file =
      o.likelihood_file.empty() ? aerloc::likelihood_table_beside(params->embedder.model_path) : o.likelihood_file;
  if (params->measurement_kind == aerloc::MeasurementKind::kEmbedding &&
      (o.likelihood == "calibrated" || (o.likelihood == "auto" && file_exists(likelihood_file)))) {
    try {
      params->measurement.calibrated = aerloc::read_likelihood_table(likelihood_file);
      params->measurement.likelihood = aerloc::LikelihoodKind::kCalibrated;
    } catch (const std::exception& e) {
      return e.what();
    }
  }
  return {};
}

// Offline files first, before any work: an output that would destroy something, then every
// event header of the input log, so that liblcm never reads a log that lies about its sizes.
std::string offline_files_problem(const NodeOptions& o, const aerloc::LocaliserParams& params) {
  const std::string problem = log_out_problem(
      o.log_out, {{"--log-in", o.log_in}, {"--grid", o.grid}, {"--model", params.embedder.model_path},
                  {"--terrain-map", o.terrain_map}, {"--terrain-model", params.terrain_classifier.model_path},
                  {"--detector-model", params.object_detector.model_path}, {"--camera", o.camera}});
  return problem.empty() ? aerloc::check_lcm_log(o.log_in).problem : problem;
}

// The grid and its georeference: particles, spacing and odometry are metres, and every
// published pose needs a latitude and longitude, so a grid in degrees, or whose CRS does not
// describe its coordinates, is refused.
std::string load_grid(const std::string& path, LoadedNode* out, double* load_ms) {
  const auto start = std::chrono::steady_clock::now();
  try {
    out->grid = std::make_shared<const aerloc::DescriptorGrid>(aerloc::DescriptorGrid::load(path));
  } catch (const std::exception& e) {
    return e.what();
  }
  *load_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  const aerloc::DescriptorGrid& grid = *out->grid;
  const std::string g = "descriptor grid '" + path + "'";
  if (grid.crs().empty()) return g + ": no CRS in the header";
  try {
    out->geo = std::make_unique<aerloc::Georeference>(grid.crs());
  } catch (const std::exception& e) {
    return g + ": " + e.what();
  }
  if (const std::string why = out->geo->metric_problem(); !why.empty())
    return g + ": its CRS " + grid.crs() + " cannot be used: " + why +
           " (remake the grid with python -m train.grid, which reprojects)";
  if (const std::string why = grid_georeference_problem(grid, *out->geo); !why.empty()) return g + " " + why;
  return {};
}

// The localiser with the chosen measurement's model, refused when it does not fit the grid.
std::string load_localiser(const NodeOptions& o, const aerloc::LocaliserParams& params, LoadedNode* out,
                           std::string* model_used) {
  *model_used = params.embedder.model_path;
  try {
    std::shared_ptr<const aerloc::TerrainMap> terrain_map;
    std::string problem;
    if (params.measurement_kind == aerloc::MeasurementKind::kEmbedding) {
      problem = aerloc::grid_model_problem(*out->grid, o.grid, aerloc::read_embedder_info(params.embedder),
                                           params.embedder.model_path);
    } else {
      terrain_map = std::make_shared<const aerloc::TerrainMap>(aerloc::TerrainMap::load(o.terrain_map));
      problem = aerloc::terrain_map_grid_problem(*terrain_map, o.terrain_map, *out->grid, o.grid);
      *model_used = params.measurement_kind == aerloc::MeasurementKind::kObjectCounts
                        ? params.object_detector.model_path
                        : params.terrain_classifier.model_path;
    }
    if (!problem.empty()) return problem;
    out->localiser = std::make_unique<aerloc::Localiser>(params, out->grid, terrain_map);
  } catch (const std::exception& e) {
    return e.what();
  }
  return {};
}

// --camera: the working frame spans the model's footprint (what the embedding was trained on)
// at --working-px pixels, by default the simulator's 128-px camera frame that the odometry was
// tuned on (docs/camera.md). Returns the problem; `text` is the ready line's part.
std::string make_rectifier(const NodeOptions& o, const aerloc::CameraModel& camera, LoadedNode* out,
                           std::string* text) {
  try {
    aerloc::NadirRectifierParams rp;
    const int px = o.working_px > 0 ? o.working_px : aerloc::NadirRectifierParams{}.working_size.width;
    rp.working_size = cv::Size(px, px);
    rp.working_metres_per_pixel = out->localiser->footprint_m() / px;
    rp.max_tilt_rad = o.max_tilt_deg * kDegree;
    rp.odometry_max_tilt_rad = o.odometry_max_tilt_deg * kDegree;
    out->rectifier = std::make_unique<aerloc::NadirRectifier>(camera, rp);
    if (o.visual_attitude) {
      aerloc::VisualAttitudeParams vp;
      vp.body_from_camera = rp.body_from_camera;
      out->visual_attitude = std::make_unique<aerloc::VisualAttitude>(camera, vp);
    }
    char line[240];
    std::snprintf(line, sizeof line,
                  ", camera %s (%dx%d, working %d px at %.3g m/px, tilt <= %g deg, odometry <= %g deg, attitude "
                  "without attitude_t: %s)",
                  o.camera.c_str(), camera.image_size.width, camera.image_size.height, px,
                  rp.working_metres_per_pixel, o.max_tilt_deg, o.odometry_max_tilt_deg,
                  o.visual_attitude ? "from the frames" : "level");
    *text = line;
  } catch (const std::exception& e) {
    return "--camera " + o.camera + ": " + e.what();
  }
  return {};
}

}  // namespace

std::string default_model_path(const std::string& name) {
  char buf[4096];
  const ssize_t n = readlink("/proc/self/exe", buf, sizeof buf - 1);
  if (n > 0) {
    buf[n] = '\0';
    const std::string dir(buf);
    const auto slash = dir.rfind('/');
    if (slash != std::string::npos) {
      const std::string candidate = dir.substr(0, slash) + "/../models/" + name;
      if (file_exists(candidate)) return candidate;
    }
  }
  return "models/" + name;
}

std::string load_node(const NodeOptions& o, LoadedNode* out) {
  aerloc::LocaliserParams params;
  if (std::string problem = resolve_params(o, &params); !problem.empty()) return problem;
  if (o.offline())
    if (std::string problem = offline_files_problem(o, params); !problem.empty()) return problem;

  // The calibration before the grid and model: a bad file is a one-line error at once.
  aerloc::CameraModel camera;
  if (!o.camera.empty()) {
    // Checked here first: cv::FileStorage logs a second line of its own for a missing file.
    if (access(o.camera.c_str(), R_OK) != 0) return "--camera '" + o.camera + "': " + std::strerror(errno);
    try {
      camera = aerloc::CameraModel::load(o.camera);
    } catch (const std::exception& e) {
      return e.what();
    }
  }

  double load_ms = 0.0;
  if (std::string problem = load_grid(o.grid, out, &load_ms); !problem.empty()) return problem;
  std::string model_used;
  if (std::string problem = load_localiser(o, params, out, &model_used); !problem.empty()) return problem;
  if (o.prior)
    if (std::string problem = apply_prior(*o.prior, *out->geo, *out->localiser); !problem.empty())
      return "--prior: " + problem;
  std::string camera_text;
  if (!o.camera.empty())
    if (std::string problem = make_rectifier(o, camera, out, &camera_text); !problem.empty()) return problem;

  const aerloc::DescriptorGrid& grid = *out->grid;
  char numbers[96];
  std::snprintf(numbers, sizeof numbers, "%.1f m spacing, %s, loaded in %.1f ms", grid.spacing(),
                aerloc::grid_dtype_name(grid.file_dtype()), load_ms);
  out->ready = "aerloc_node: ready: grid " + o.grid + " (" + std::to_string(grid.width()) + "x" +
               std::to_string(grid.height()) + "x" + std::to_string(grid.orientations()) + ", " + numbers + ", " +
               grid.crs() + "), model " + model_used + (o.terrain_map.empty() ? "" : ", terrain map " + o.terrain_map) +
               camera_text + (o.prior ? ", prior " + describe(*o.prior) : "");
  return {};
}

}  // namespace aerloc_node
