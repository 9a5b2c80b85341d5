// Copyright aerloc authors.
#include "node_counters.hpp"

#include <cmath>
#include <cstdio>

namespace aerloc_node {

void NodeCounters::add_step(const aerloc::LocaliserResult& r) {
  ++processed;
  odometry_failures = r.odometry_failures;
  updates_skipped = r.updates_skipped;
  sum.embed += r.timings.embed;
  sum.odometry += r.timings.odometry;
  sum.predict += r.timings.predict;
  sum.update += r.timings.update;
  sum.resample += r.timings.resample;
  sum.total += r.timings.total;
}

aerloc::status_t status_message(const NodeCounters& c, const FrameQueue& queue, const aerloc::LocaliserResult& r,
                                double average_likelihood) {
  aerloc::status_t st;
  st.utime = r.utime;
  st.images_received = queue.received();
  st.images_processed = c.processed;
  st.images_dropped = c.dropped;
  st.odometry_failures = c.odometry_failures;
  st.step_ms = r.timings.total;
  st.mean_step_ms = c.processed > 0 ? c.sum.total / static_cast<double>(c.processed) : 0.0;
  st.images_stale = queue.stale();
  st.images_out_of_order = queue.out_of_order();
  st.images_unknown_scale = c.unknown_scale;
  st.updates_skipped = c.updates_skipped;
  st.recovering = r.estimate.recovering;
  st.particles_injected = r.injected;
  st.lost_probability = r.estimate.lost_probability;
  st.average_likelihood = r.update_skipped || r.update_deferred || r.frame_missing ? 0.0 : average_likelihood;
  st.images_unrectifiable = c.unrectifiable;
  st.attitude_missing = c.attitude_missing;
  st.estimate_log_ratio_known = std::isfinite(r.estimate_log_ratio);
  st.estimate_log_ratio = st.estimate_log_ratio_known ? r.estimate_log_ratio : 0.0;
  return st;
}

std::string summary(const NodeCounters& c, const FrameQueue& queue, bool camera) {
  const double n = c.processed > 0 ? static_cast<double>(c.processed) : 1.0;
  char text[1024];
  std::snprintf(text, sizeof text,
                "aerloc_node: images processed %lld, dropped %lld, odometry failures %lld; mean ms "
                "embed %.2f odometry %.2f predict %.2f update %.2f resample %.2f total %.2f; stale "
                "%lld, out of order %lld, unknown scale %lld, updates skipped %lld, outputs corrected %lld\n",
                c.processed, c.dropped, c.odometry_failures, c.sum.embed / n, c.sum.odometry / n, c.sum.predict / n,
                c.sum.update / n, c.sum.resample / n, c.sum.total / n, queue.stale(), queue.out_of_order(),
                c.unknown_scale, c.updates_skipped, c.corrected);
  std::string out = text;
  if (camera) {
    std::snprintf(text, sizeof text,
                  "aerloc_node: camera: mean ms rectify %.2f; unrectifiable %lld (too tilted %lld, outside frame "
                  "%lld, bad frame %lld; odometry only %lld, predicted only %lld), attitude missing %lld, attitudes "
                  "dropped %lld; attitude from the frames %lld (held %lld, mean ms %.2f)\n",
                  c.rectify_ms / n, c.unrectifiable, c.too_tilted, c.outside_frame, c.bad_frame, c.odometry_views,
                  c.unrectifiable - c.odometry_views, c.attitude_missing, c.attitude_dropped, c.visual_attitudes,
                  c.visual_attitude_held, c.visual_attitudes > 0 ? c.visual_attitude_ms / c.visual_attitudes : 0.0);
    out += text;
  }
  if (c.headings_used + c.headings_dropped > 0) {
    std::snprintf(text, sizeof text, "aerloc_node: frames weighed by a heading %lld, headings dropped %lld\n",
                  c.headings_used, c.headings_dropped);
    out += text;
  }
  if (c.priors_applied + c.priors_dropped + c.priors_replaced > 0) {
    std::snprintf(text, sizeof text, "aerloc_node: priors applied %lld, dropped %lld, replaced %lld\n", c.priors_applied,
                  c.priors_dropped, c.priors_replaced);
    out += text;
  }
  return out;
}

}  // namespace aerloc_node
