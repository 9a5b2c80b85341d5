// Copyright aerloc authors.
#include "aerloc/georeference.hpp"

#include <proj.h>

#include <cmath>
#include <limits>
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

void Georeference::from_latlon(const LatLon& ll, double* x, double* y) const {
  PJ_COORD c = proj_coord(ll.longitude, ll.latitude, 0, 0);
  const PJ_COORD r = proj_trans(pj_, PJ_INV, c);
  *x = r.xy.x;
  *y = r.xy.y;
}

}  // namespace aerloc
