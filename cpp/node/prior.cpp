// Copyright aerloc authors.
#include "prior.hpp"

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <vector>

namespace aerloc_node {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDegree = kPi / 180.0;

}  // namespace

std::string parse_prior(const std::string& text, Prior* out) {
  std::vector<double> values;
  size_t start = 0;
  while (true) {
    const size_t comma = text.find(',', start);
    const std::string field = text.substr(start, comma == std::string::npos ? std::string::npos : comma - start);
    errno = 0;
    char* end = nullptr;
    const double v = std::strtod(field.c_str(), &end);
    if (field.empty() || *end != '\0' || errno == ERANGE)
      return "bad value '" + text + "' for --prior (need LAT,LON,RADIUS_M[,YAW_DEG,YAW_SIGMA_DEG] numbers)";
    values.push_back(v);
    if (comma == std::string::npos) break;
    start = comma + 1;
  }
  if (values.size() != 3 && values.size() != 5)
    return "bad value '" + text + "' for --prior (need 3 or 5 numbers: LAT,LON,RADIUS_M[,YAW_DEG,YAW_SIGMA_DEG])";
  Prior p;
  p.latitude = values[0];
  p.longitude = values[1];
  p.radius_m = values[2];
  if (values.size() == 5) {
    p.has_yaw = true;
    p.yaw_rad = values[3] * kDegree;
    p.yaw_sigma_rad = values[4] * kDegree;
  }
  *out = p;
  return {};
}

Prior prior_from_message(const aerloc::prior_t& m) {
  return Prior{m.latitude, m.longitude, m.radius_m, m.has_yaw != 0, m.yaw, m.yaw_sigma};
}

std::string prior_value_problem(const Prior& p) {
  if (!(std::isfinite(p.latitude) && std::fabs(p.latitude) <= 90.0 && std::isfinite(p.longitude) &&
        std::fabs(p.longitude) <= 180.0))
    return "latitude/longitude " + std::to_string(p.latitude) + ", " + std::to_string(p.longitude) +
           " not a valid position";
  if (!(std::isfinite(p.radius_m) && p.radius_m > 0.0))
    return "radius " + std::to_string(p.radius_m) + " m not a positive number";
  if (p.has_yaw && !(std::isfinite(p.yaw_rad) && std::fabs(p.yaw_rad) <= 4 * kPi))
    return "yaw " + std::to_string(p.yaw_rad) + " rad not a finite angle";
  if (p.has_yaw && !(std::isfinite(p.yaw_sigma_rad) && p.yaw_sigma_rad > 0.0))
    return "yaw sigma " + std::to_string(p.yaw_sigma_rad) + " rad not a positive number";
  return {};
}

std::string prior_problem(const Prior& p, const aerloc::Georeference& geo, const aerloc::Bounds& grid, double* x,
                          double* y) {
  if (std::string problem = prior_value_problem(p); !problem.empty()) return problem;
  double px = 0.0, py = 0.0;
  geo.from_latlon(aerloc::LatLon{p.latitude, p.longitude}, &px, &py);
  // The nearest point of the grid's rectangle must lie inside the disc: particles elsewhere are
  // all off the map.
  const double dx = std::max({grid.min_x - px, 0.0, px - grid.max_x});
  const double dy = std::max({grid.min_y - py, 0.0, py - grid.max_y});
  if (!std::isfinite(px) || !std::isfinite(py) || std::hypot(dx, dy) > p.radius_m)
    return describe(p) + " does not reach the grid's area";
  *x = px;
  *y = py;
  return {};
}

std::string apply_prior(const Prior& p, const aerloc::Georeference& geo, aerloc::Localiser& localiser) {
  double x = 0.0, y = 0.0;
  if (std::string problem = prior_problem(p, geo, localiser.grid().bounds(), &x, &y); !problem.empty()) return problem;
  localiser.initialise_in_disc(x, y, p.radius_m, p.has_yaw ? p.yaw_rad : 0.0,
                               p.has_yaw ? p.yaw_sigma_rad : std::numeric_limits<double>::infinity());
  return {};
}

std::string describe(const Prior& p) {
  char text[160];
  if (p.has_yaw)
    std::snprintf(text, sizeof text, "within %g m of (%.7f, %.7f), yaw %g deg +- %g deg", p.radius_m, p.latitude,
                  p.longitude, p.yaw_rad / kDegree, p.yaw_sigma_rad / kDegree);
  else
    std::snprintf(text, sizeof text, "within %g m of (%.7f, %.7f)", p.radius_m, p.latitude, p.longitude);
  return text;
}

}  // namespace aerloc_node
