// Copyright aerloc authors.
//
// What the node counts while it runs, and the two places it reports it: the status_t published
// after every processed frame, and the summary logged at exit.
#pragma once

#include <string>

#include "aerloc/localiser.hpp"
#include "aerloc/status_t.hpp"
#include "frame_queue.hpp"

namespace aerloc_node {

struct NodeCounters {
  long long processed = 0, dropped = 0, odometry_failures = 0, unknown_scale = 0, updates_skipped = 0;
  long long corrected = 0;  ///< published messages whose fields broke an invariant (output_invariants.hpp)
  /// --camera: frames not rectified for the embedding (by status; odometry_views of them had a
  /// view for the odometry), frames without a recent attitude, attitude_t messages refused, and
  /// the rectification's wall time.
  long long unrectifiable = 0, too_tilted = 0, outside_frame = 0, bad_frame = 0, odometry_views = 0;
  long long attitude_missing = 0, attitude_dropped = 0;
  /// Frames without an attitude_t rectified with the attitude from the frames
  /// (--visual-attitude), those of them whose rotation was not measured (the estimate held),
  /// and the estimator's wall time.
  long long visual_attitudes = 0, visual_attitude_held = 0;
  double visual_attitude_ms = 0.0;
  /// prior_t messages: applied (re-initialised the particles), refused (prior.hpp), and
  /// replaced by a newer one before a frame came.
  long long priors_applied = 0, priors_dropped = 0, priors_replaced = 0;
  /// heading_t messages: frames weighed by one, and messages refused (heading_input.hpp).
  long long headings_used = 0, headings_dropped = 0;
  double rectify_ms = 0.0;
  aerloc::StageTimings sum;  ///< of every processed frame

  /// Counts a processed frame: its timings, and the localiser's running counts.
  void add_step(const aerloc::LocaliserResult& r);
};

/// The status_t after `r`, the latest step (not yet checked: output_invariants.hpp's
/// checked_status makes it publishable). `average_likelihood` is the filter's; it is reported
/// as 0 for a step without a measurement update.
aerloc::status_t status_message(const NodeCounters& c, const FrameQueue& queue, const aerloc::LocaliserResult& r,
                                double average_likelihood);

/// The exit summary: one line, a second about the camera when `camera` (--camera given), one
/// about the headings and one about the priors received when there were any.
std::string summary(const NodeCounters& c, const FrameQueue& queue, bool camera);

}  // namespace aerloc_node
