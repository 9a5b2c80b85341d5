// Copyright aerloc authors.
#include "aerloc/georeference.hpp"

#include <proj.h>

#include <cmath>
#include <limits>
#include <string>
#include <stdexcept>
#include <utility>

namespace aerloc {

Georeference::Georeference(const std::string& crs) : crs_(crs) {
  ctx_ = proj_context_create();
  if (ctx_ == nullptr) throw std::runtime_error("PROJ: cannot create a context");
  // PROJ would otherwise print its own diagnostics on stderr; we report one line ourselves.
  proj_log_level(ctx_, PJ_LOG_NONE);
  PJ* raw = proj_create_crs_to_crs(ctx_, crs.c_str(), "EPSG:4326", nullptr);
  if (raw == nullptr) {
    const int err = proj_context_errno(ctx_);
    const std::string why = err != 0 ? proj_context_errno_string(ctx_, err) : "unknown error";
    proj_context_destroy(ctx_);
    ctx_ = nullptr;
    throw std::runtime_error("unknown or unusable CRS '" + crs + "' (PROJ: " + why + ")");
  }
  // EPSG:4326 is latitude-first by authority; normalise so proj_trans always yields (lon, lat).
  pj_ = proj_normalize_for_visualization(ctx_, raw);
  proj_destroy(raw);
  if (pj_ == nullptr) {
    proj_context_destroy(ctx_);
    ctx_ = nullptr;
    throw std::runtime_error("PROJ: cannot normalise the transformation from '" + crs + "'");
  }
}

Georeference::~Georeference() {
  if (pj_ != nullptr) proj_destroy(pj_);
  if (ctx_ != nullptr) proj_context_destroy(ctx_);
}

Georeference::Georeference(Georeference&& other) noexcept
    : crs_(std::move(other.crs_)), ctx_(other.ctx_), pj_(other.pj_) {
  other.ctx_ = nullptr;
  other.pj_ = nullptr;
}

Georeference& Georeference::operator=(Georeference&& other) noexcept {
  if (this != &other) {
    if (pj_ != nullptr) proj_destroy(pj_);
    if (ctx_ != nullptr) proj_context_destroy(ctx_);
    crs_ = std::move(other.crs_);
    ctx_ = other.ctx_;
    pj_ = other.pj_;
    other.ctx_ = nullptr;
    other.pj_ = nullptr;
  }
  return *this;
}

LatLon Georeference::to_latlon(double x, double y) const {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  if (!std::isfinite(x) || !std::isfinite(y)) return {nan, nan};
  PJ_COORD c = proj_coord(x, y, 0, 0);
  const PJ_COORD r = proj_trans(pj_, PJ_FWD, c);
  if (!std::isfinite(r.lp.lam) || !std::isfinite(r.lp.phi) || r.xy.x == HUGE_VAL)
    return {nan, nan};
  // Normalised for visualisation: first = longitude, second = latitude, both in degrees.
  return {r.xy.y, r.xy.x};
}

std::string Georeference::metric_problem() const {
  // A bare PROJ string ("+proj=utm ...") is an operation to proj_create unless it says it is a CRS.
  const bool proj_string = crs_.find("+proj=") != std::string::npos && crs_.find("+type=crs") == std::string::npos;
  PJ* crs = proj_create(ctx_, (proj_string ? crs_ + " +type=crs" : crs_).c_str());
  if (crs == nullptr) return "PROJ cannot read it as a CRS";
  // A compound (horizontal + vertical) or bound (with a datum shift) CRS: judge its horizontal part.
  const auto take = [&](PJ* inner) {
    if (inner == nullptr) return;
    proj_destroy(crs);
    crs = inner;
  };
  if (proj_get_type(crs) == PJ_TYPE_BOUND_CRS) take(proj_get_source_crs(ctx_, crs));
  if (proj_get_type(crs) == PJ_TYPE_COMPOUND_CRS) take(proj_crs_get_sub_crs(ctx_, crs, 0));
  std::string problem;
  const PJ_TYPE type = proj_get_type(crs);
  if (type == PJ_TYPE_GEOGRAPHIC_2D_CRS || type == PJ_TYPE_GEOGRAPHIC_3D_CRS || type == PJ_TYPE_GEODETIC_CRS ||
      type == PJ_TYPE_GEOCENTRIC_CRS) {
    problem = "it is geographic (degrees), not projected in metres";
  } else if (type != PJ_TYPE_PROJECTED_CRS) {
    problem = "it is not a projected CRS";
  } else if (PJ* cs = proj_crs_get_coordinate_system(ctx_, crs); cs == nullptr) {
    problem = "PROJ cannot read its coordinate system";
  } else {
    for (int axis = 0; axis < 2 && problem.empty(); ++axis) {
      const char* unit = nullptr;
      double to_metres = 0.0;
      if (!proj_cs_get_axis_info(ctx_, cs, axis, nullptr, nullptr, nullptr, &to_metres, &unit, nullptr, nullptr) ||
          to_metres != 1.0)
        problem = std::string("its axes are in ") + (unit != nullptr ? unit : "an unknown unit") + ", not metres";
    }
    proj_destroy(cs);
  }
  proj_destroy(crs);
  return problem;
}

void Georeference::from_latlon(const LatLon& ll, double* x, double* y) const {
  PJ_COORD c = proj_coord(ll.longitude, ll.latitude, 0, 0);
  const PJ_COORD r = proj_trans(pj_, PJ_INV, c);
  *x = r.xy.x;
  *y = r.xy.y;
}

}  // namespace aerloc
