// Copyright aerloc authors.
//
// aerloc_node's LCM side: the handler of the image and attitude channels, which steps the
// localiser and publishes what each step produced, and the two loops that feed it (live from an
// LCM provider, offline from an LCM log to another log).
#pragma once

#include <lcm/lcm-cpp.hpp>

#include <cstdint>
#include <optional>
#include <string>

#include "aerloc/georeference.hpp"
#include "aerloc/localiser.hpp"
#include "aerloc/nadir_rectifier.hpp"
#include "aerloc/visual_attitude.hpp"
#include "attitude_buffer.hpp"
#include "frame_queue.hpp"
#include "heading_input.hpp"
#include "node_counters.hpp"
#include "options.hpp"
#include "output_invariants.hpp"
#include "prior.hpp"
#include "startup.hpp"

namespace aerloc_node {

class Node {
 public:
  /// Publishes on `out`: the live LCM instance itself, or the output log in offline mode.
  /// `rectifier`: --camera's, nullptr without one (frames go to the localiser as they come).
  /// `visual_attitude`: the attitude of frames without an attitude_t that state their scale
  /// (with a rectifier only; nullptr: they are rectified as if level).
  Node(const NodeOptions& o, lcm::LCM& out, aerloc::Localiser& localiser, const aerloc::Georeference& geo,
       aerloc::NadirRectifier* rectifier, aerloc::VisualAttitude* visual_attitude);

  /// Subscribes on_image, on_prior and on_heading (and, with a rectifier, on_attitude) on `in`.
  void subscribe(lcm::LCM& in);

  /// Every message on the image channel: decoded and validated at once (malformed ones are
  /// dropped, logged and counted); a valid one goes to the frame queue, and is processed at once
  /// when the queue says so (offline, --process-all).
  void on_image(const lcm::ReceiveBuffer* rbuf, const std::string& channel);
  /// Every message on the attitude channel (only subscribed with --camera): kept for the frames
  /// that follow; broken ones are dropped, logged and counted.
  void on_attitude(const lcm::ReceiveBuffer* rbuf, const std::string& channel);
  /// Every message on the heading channel: kept for the frames that follow; broken ones are
  /// dropped, logged and counted.
  void on_heading(const lcm::ReceiveBuffer* rbuf, const std::string& channel);
  /// Every message on the prior channel: a valid prior waits for the next frame processed
  /// (a newer one replaces it); broken ones are dropped, logged and counted.
  void on_prior(const lcm::ReceiveBuffer* rbuf, const std::string& channel);
  /// Processes the frame waiting, if any (the live loop calls it once LCM's queue is drained):
  /// the waiting prior's re-initialisation first, so that it never falls inside a step; then
  /// one localiser step, then pose_t, particles_t (with --particles-channel), odometry_t and
  /// status_t, all with the frame's utime.
  void process_pending();
  /// --max-images reached and nothing left to process.
  bool done() const { return queue_.done(); }

  const NodeCounters& counters() const { return c_; }
  const FrameQueue& queue() const { return queue_; }
  std::string summary() const { return aerloc_node::summary(c_, queue_, rectifier_ != nullptr); }

 private:
  aerloc::LocaliserResult rectified_step(const Frame& frame);
  void drop(const std::string& channel, int64_t utime, const std::string& why);
  std::string validate(Frame& frame);
  template <class Message>
  const Message& corrected(const Checked<Message>& c, const char* what, int64_t utime);
  void publish(const aerloc::LocaliserResult& r);

  const NodeOptions& o_;
  lcm::LCM& lcm_;
  aerloc::Localiser& localiser_;
  const aerloc::Georeference& geo_;
  const aerloc::Bounds grid_bounds_;
  aerloc::NadirRectifier* rectifier_;
  aerloc::VisualAttitude* visual_attitude_;
  AttitudeBuffer attitudes_;
  HeadingBuffer headings_;
  FrameQueue queue_;
  NodeCounters c_;
  bool logged_scale_ = false;
  std::optional<Prior> pending_prior_;
  int64_t pending_prior_utime_ = 0;
};

/// Runs the node as the options say, live or offline, until the end (SIGINT/SIGTERM,
/// --max-images, the end of --log-in); logs the summary; returns the exit status: 0 at a normal
/// end, 1 when LCM or the output log cannot be opened or written, 128+N for an offline run
/// ended by signal N (its incomplete output is left under its temporary name).
int run(const NodeOptions& o, LoadedNode& loaded);

}  // namespace aerloc_node
