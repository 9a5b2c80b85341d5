// Copyright aerloc authors.
//
// Offline mode (--log-in/--log-out) runs the same handler on an LCM log instead of the
// network: the input is LCM's file provider in read mode at speed=0 (as fast as the handler
// returns), the output a second LCM instance on the file provider in write mode, so the logs
// are the standard format that lcm-logger writes and lcm-logplayer / lcm.EventLog read.
#include "node.hpp"

#include <cerrno>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <exception>
#include <memory>
#include <optional>

#include "aerloc/pose_t.hpp"
#include "aerloc/prior_t.hpp"
#include "image_message.hpp"
#include "lcm_url.hpp"
#include "output_log.hpp"
#include "particle_cloud.hpp"

namespace aerloc_node {
namespace {

// g_stop: stop at the next message; g_signal: which signal, 0 for none, so that an interrupted
// offline run can tell itself apart from a complete one.
volatile std::sig_atomic_t g_stop = 0;
volatile std::sig_atomic_t g_signal = 0;
void on_signal(int signal) {
  g_signal = signal;
  g_stop = 1;
}

void stop_on_signals() {
  struct sigaction sa {};
  sa.sa_handler = on_signal;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
}

const char* sigabbrev(int signal) { return signal == SIGINT ? "SIGINT" : signal == SIGTERM ? "SIGTERM" : "a signal"; }

// Repeated log lines: the first 20 one each, then one in 1000, so that a flood of bad messages
// cannot flood the log too; every case is counted.
bool log_this(long long count) { return count <= 20 || count % 1000 == 0; }

// Decodes a message from the autopilot's side (attitude_t, heading_t, prior_t: `what` names it)
// into `m`. One that does not decode, or whose `check(m)` names a problem, is counted in
// `dropped` and logged; returns whether `m` is usable.
template <class Message, class Check>
bool accept(const lcm::ReceiveBuffer* rbuf, const std::string& channel, const char* what, long long& dropped,
            Message& m, Check check) {
  const bool decoded =
      m.decode(rbuf->data, 0, static_cast<int>(rbuf->data_size)) == static_cast<int>(rbuf->data_size);
  const std::string problem = decoded ? check(m) : std::string("not an aerloc.") + what + "_t";
  if (problem.empty()) return true;
  if (log_this(++dropped))
    std::fprintf(stderr, "aerloc_node: dropped %s on %s (utime %lld): %s\n", what, channel.c_str(),
                 static_cast<long long>(decoded ? m.utime : 0), problem.c_str());
  return false;
}

constexpr double kDegreesPerRadian = 180.0 / 3.14159265358979323846;

// The channels the node reads, for the ready line.
std::string inputs(const NodeOptions& o) {
  return o.camera.empty() ? o.image_channel : o.image_channel + " and " + o.attitude_channel;
}

int run_live(const NodeOptions& o, LoadedNode& loaded) {
  const std::string url = live_lcm_url(o.lcm_url);
  if (const std::string problem = multicast_route_problem(url); !problem.empty()) {
    std::fprintf(stderr, "aerloc_node: %s\n", problem.c_str());
    return 1;
  }
  lcm::LCM lcm(url);
  if (!lcm.good()) {
    std::fprintf(stderr, "aerloc_node: cannot open LCM provider '%s'\n", url.c_str());
    return 1;
  }
  Node node(o, lcm, *loaded.localiser, *loaded.geo, loaded.rectifier.get(), loaded.visual_attitude.get());
  node.subscribe(lcm);
  std::fprintf(stderr, "%s, listening on %s\n", loaded.ready.c_str(), inputs(o).c_str());
  // Wait for a message, then drain what else has queued up (handleTimeout(0) dispatches one
  // waiting message or returns 0 at once) before stepping the filter on the newest image only
  // (frame_queue.hpp).
  while (!g_stop && !node.done()) {
    int rc = lcm.handleTimeout(100);
    // Bounded, so that a sender faster than decoding cannot keep the filter from ever running.
    for (int drained = 0; rc > 0 && !g_stop && !node.done() && drained < 10000; ++drained) rc = lcm.handleTimeout(0);
    if (rc < 0) {
      if (errno == EINTR) continue;
      std::fprintf(stderr, "aerloc_node: LCM error while waiting for messages\n");
      break;
    }
    node.process_pending();
  }
  std::fputs(node.summary().c_str(), stderr);
  return 0;
}

// Offline: no network, so no multicast route is needed or checked.
int run_offline(const NodeOptions& o, LoadedNode& loaded) {
  PartialFile partial(o.log_out);
  if (!partial.problem().empty()) {
    std::fprintf(stderr, "aerloc_node: %s\n", partial.problem().c_str());
    return 1;
  }
  lcm::LCM in(log_url(o.log_in, "speed=0"));
  auto out = std::make_unique<lcm::LCM>(log_url(partial.path(), "mode=w"));
  if (!in.good() || !out->good()) {
    std::fprintf(stderr, "aerloc_node: cannot open LCM log '%s'\n", (in.good() ? o.log_out : o.log_in).c_str());
    return 1;
  }
  Node node(o, *out, *loaded.localiser, *loaded.geo, loaded.rectifier.get(), loaded.visual_attitude.get());
  // Attitudes and frames are handled in the log's order, as they were received live.
  node.subscribe(in);
  std::fprintf(stderr, "%s, reading %s from log %s, writing log %s\n", loaded.ready.c_str(), inputs(o).c_str(),
               o.log_in.c_str(), o.log_out.c_str());
  // At speed=0 handle() dispatches the next event at once; it returns -1 after the last one.
  // Every event is whole: load_node walked the log before liblcm opened it (lcm_log_check.hpp).
  while (!g_stop && !node.done() && in.handle() == 0) {
  }
  out.reset();  // closes the log, flushing it, before it is renamed
  std::fputs(node.summary().c_str(), stderr);
  if (g_signal != 0) {
    // An incomplete output must not look complete: it keeps its temporary name.
    partial.keep();
    std::fprintf(stderr, "aerloc_node: interrupted by %s after %lld images: the incomplete output is left in "
                 "'%s', '%s' was not written\n", sigabbrev(g_signal), node.counters().processed,
                 partial.path().c_str(), o.log_out.c_str());
    return 128 + g_signal;
  }
  if (const std::string problem = partial.commit(); !problem.empty()) {
    std::fprintf(stderr, "aerloc_node: %s\n", problem.c_str());
    return 1;
  }
  return 0;
}

}  // namespace

Node::Node(const NodeOptions& o, lcm::LCM& out, aerloc::Localiser& localiser, const aerloc::Georeference& geo,
           aerloc::NadirRectifier* rectifier, aerloc::VisualAttitude* visual_attitude)
    : o_(o),
      lcm_(out),
      localiser_(localiser),
      geo_(geo),
      grid_bounds_(localiser.grid().bounds()),
      rectifier_(rectifier),
      visual_attitude_(visual_attitude),
      attitudes_(o.attitude_max_age_ms),
      headings_(o.heading_max_age_ms),
      queue_(FrameQueuePolicy{o.offline() || o.process_all, o.max_images}) {}

void Node::subscribe(lcm::LCM& in) {
  in.subscribe(o_.image_channel, &Node::on_image, this);
  in.subscribe(o_.prior_channel, &Node::on_prior, this);
  in.subscribe(o_.heading_channel, &Node::on_heading, this);
  if (rectifier_ != nullptr) in.subscribe(o_.attitude_channel, &Node::on_attitude, this);
}

void Node::on_attitude(const lcm::ReceiveBuffer* rbuf, const std::string& channel) {
  aerloc::attitude_t m{};
  if (accept(rbuf, channel, "attitude", c_.attitude_dropped, m, attitude_problem))
    attitudes_.insert(AttitudeSample{m.utime, {m.roll, m.pitch}, m.altitude_agl});
}

void Node::on_heading(const lcm::ReceiveBuffer* rbuf, const std::string& channel) {
  aerloc::heading_t m{};
  if (accept(rbuf, channel, "heading", c_.headings_dropped, m, heading_problem))
    headings_.insert(HeadingSample{m.utime, {m.yaw, m.yaw_sigma}});
}

void Node::on_prior(const lcm::ReceiveBuffer* rbuf, const std::string& channel) {
  aerloc::prior_t m{};
  Prior prior;
  const auto check = [&](const aerloc::prior_t& message) {
    prior = prior_from_message(message);
    double x = 0.0, y = 0.0;
    return prior_problem(prior, geo_, grid_bounds_, &x, &y);
  };
  if (!accept(rbuf, channel, "prior", c_.priors_dropped, m, check)) return;
  if (pending_prior_) ++c_.priors_replaced;
  pending_prior_ = prior;
  pending_prior_utime_ = m.utime;
}

void Node::on_image(const lcm::ReceiveBuffer* rbuf, const std::string& channel) {
  queue_.count_received();
  Frame& incoming = queue_.incoming();
  const std::string problem = decode_image(rbuf->data, rbuf->data_size, &incoming.message);
  if (!problem.empty()) {
    drop(channel, 0, problem);
  } else if (const std::string bad = validate(incoming); !bad.empty()) {
    drop(channel, incoming.message.utime, bad);
  } else {
    queue_.accept();
    if (queue_.process_now()) process_pending();
  }
}

void Node::process_pending() {
  const Frame* frame = queue_.take();
  if (frame == nullptr) return;
  if (pending_prior_) {
    // Checked when it came (prior_problem): the grid has not changed since.
    apply_prior(*pending_prior_, geo_, localiser_);
    ++c_.priors_applied;
    std::fprintf(stderr, "aerloc_node: prior of utime %lld applied before image utime %lld: particles %s\n",
                 static_cast<long long>(pending_prior_utime_), static_cast<long long>(frame->message.utime),
                 describe(*pending_prior_).c_str());
    pending_prior_.reset();
  }
  try {
    if (const std::optional<HeadingSample> h = headings_.at(frame->message.utime)) {
      localiser_.set_heading(h->heading);
      ++c_.headings_used;
    }
    const aerloc::LocaliserResult r = rectifier_ != nullptr
                                          ? rectified_step(*frame)
                                          : localiser_.step(frame->image, frame->metres_per_pixel, frame->message.utime);
    c_.add_step(r);
    publish(r);
  } catch (const std::exception& e) {
    drop(o_.image_channel, frame->message.utime, e.what());
  }
}

// The localiser's step on the rectified frame. A frame the rectifier refuses for the embedding
// (too tilted, the working footprint outside it, a size the calibration does not describe) must
// not weigh the particles: a stretched or partial frame would give a wrong embedding. Its
// odometry view, where the rectifier made one, still measures the motion (odometry_step), so
// that the next frame has a frame to match against; without one the filter predicts only.
aerloc::LocaliserResult Node::rectified_step(const Frame& frame) {
  const int64_t utime = frame.message.utime;
  const std::optional<AttitudeSample> a = attitudes_.at(utime);
  std::optional<aerloc::Attitude> attitude;
  if (a) {
    attitude = a->attitude;
    // The autopilot's attitude is the better one: the estimator restarts from it when it stops.
    if (visual_attitude_ != nullptr) visual_attitude_->reset(a->attitude);
  } else {
    ++c_.attitude_missing;
    // Only with a stated scale: without one the working view keeps the raw frame's whole field
    // of view across its shorter side, and any rotation would take it out of the frame.
    if (visual_attitude_ != nullptr && frame.metres_per_pixel > 0.0) {
      const auto t0 = std::chrono::steady_clock::now();
      const aerloc::VisualAttitudeResult v = visual_attitude_->update(frame.image);
      c_.visual_attitude_ms += std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
      ++c_.visual_attitudes;
      if (!v.measured) ++c_.visual_attitude_held;
      attitude = v.attitude;
    }
  }
  aerloc::GroundScale scale;
  if (frame.metres_per_pixel > 0.0) scale.metres_per_pixel = frame.metres_per_pixel;
  if (a) scale.altitude_m = a->altitude_m;
  const auto t0 = std::chrono::steady_clock::now();
  const aerloc::RectifiedFrame w = rectifier_->rectify(frame.image, attitude, scale);
  c_.rectify_ms += std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  const double mpp = std::isfinite(w.metres_per_pixel) ? w.metres_per_pixel : 0.0;
  if (w.usable()) {
    // Neither a stated scale nor a height: the localiser's unknown-scale rule (counted as today).
    if (w.status == aerloc::RectifyStatus::kScaleUnknown) ++c_.unknown_scale;
    return localiser_.step(w.image, mpp, utime);
  }
  ++c_.unrectifiable;
  ++(w.status == aerloc::RectifyStatus::kTooTilted      ? c_.too_tilted
     : w.status == aerloc::RectifyStatus::kOutsideFrame ? c_.outside_frame
                                                        : c_.bad_frame);
  const bool odometry = w.odometry_only();
  if (odometry) ++c_.odometry_views;
  if (log_this(c_.unrectifiable))
    std::fprintf(stderr, "aerloc_node: image utime %lld not rectified (%s, tilt %.1f deg): %s%s\n",
                 static_cast<long long>(utime), aerloc::to_string(w.status), w.tilt_rad * kDegreesPerRadian,
                 odometry ? "odometry only, no update" : "predicted only",
                 c_.unrectifiable == 20 ? " (further ones: one line per 1000)" : "");
  return odometry ? localiser_.odometry_step(w.image, w.valid_mask, mpp, utime) : localiser_.predict_only(utime);
}

// Logged on stderr (log_this) and counted in status_t.
void Node::drop(const std::string& channel, int64_t utime, const std::string& why) {
  ++c_.dropped;
  if (log_this(c_.dropped))
    std::fprintf(stderr, "aerloc_node: dropped image on %s (utime %lld): %s%s\n", channel.c_str(),
                 static_cast<long long>(utime), why.c_str(), c_.dropped == 20 ? " (further drops: one line per 1000)" : "");
}

// Content checks of a decoded message; fills the frame's image and scale. Empty string: usable.
std::string Node::validate(Frame& frame) {
  const aerloc::image_t& m = frame.message;
  std::string problem = image_to_mat(m, &frame.image, o_.limits);
  if (!problem.empty()) return problem;
  problem = queue_.order_problem(m.utime);
  if (!problem.empty()) return problem;
  // What the localiser gets as the scale: only a plausible one (image_message.hpp).
  const StatedScale scale = stated_scale(m.metres_per_pixel, m.width, m.height, localiser_.footprint_m());
  frame.metres_per_pixel = scale.metres_per_pixel;
  if (frame.metres_per_pixel == 0.0) {
    if (!scale.problem.empty() && !logged_scale_)
      std::fprintf(stderr, "aerloc_node: image utime %lld: %s; treated as unknown (counted in "
                   "status_t.images_unknown_scale, logged once)\n", static_cast<long long>(m.utime),
                   scale.problem.c_str());
    logged_scale_ = logged_scale_ || !scale.problem.empty();
    // With --camera a height can still give the scale: counted once the frame is rectified.
    if (rectifier_ == nullptr) ++c_.unknown_scale;
  }
  return {};
}

// A message whose fields broke an invariant is published corrected (output_invariants.hpp);
// the correction is logged (log_this) and counted in the summary.
template <class Message>
const Message& Node::corrected(const Checked<Message>& c, const char* what, int64_t utime) {
  if (!c.problem.empty() && log_this(++c_.corrected))
    std::fprintf(stderr, "aerloc_node: %s for utime %lld corrected before publishing: %s\n", what,
                 static_cast<long long>(utime), c.problem.c_str());
  return c.message;
}

void Node::publish(const aerloc::LocaliserResult& r) {
  const auto pose = checked_pose(r.estimate, r.utime, grid_bounds_, geo_);
  lcm_.publish(o_.pose_channel, &corrected(pose, "pose (converged false)", r.utime));
  if (!o_.particles_channel.empty()) {
    const aerloc::particles_t cloud = particle_cloud(localiser_.filter().particles(), r.utime, o_.particles_max,
                                                     localiser_.params().filter.seed);
    lcm_.publish(o_.particles_channel, &cloud);
  }
  const auto odometry = checked_odometry(r.odometry, r.utime);
  lcm_.publish(o_.odometry_channel, &corrected(odometry, "odometry (invalid)", r.utime));
  const auto status = checked_status(status_message(c_, queue_, r, localiser_.filter().average_likelihood()));
  lcm_.publish(o_.status_channel, &corrected(status, "status", r.utime));
}

int run(const NodeOptions& o, LoadedNode& loaded) {
  stop_on_signals();
  return o.offline() ? run_offline(o, loaded) : run_live(o, loaded);
}

}  // namespace aerloc_node
