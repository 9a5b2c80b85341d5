// Copyright aerloc authors.
//
// Which camera frames the node processes. Live, a node that falls behind skips frames instead of
// falling further behind: one frame waits, a newer one replaces it (the older counts as stale),
// and the newest is processed once LCM's queue is drained. Offline, or with --process-all, every
// frame is processed as it comes. Odometry and the motion model assume time moves forward, so a
// frame whose utime is not after the last accepted one is refused (a duplicate or a reordered
// frame). With --max-images the node stops once that many messages were received and the last
// accepted frame is processed.
#pragma once

#include <cstdint>
#include <string>

#include <opencv2/core.hpp>

#include "aerloc/image_t.hpp"

namespace aerloc_node {

/// A decoded, validated frame.
struct Frame {
  aerloc::image_t message;
  cv::Mat image;                  ///< the message's pixels
  double metres_per_pixel = 0.0;  ///< as passed to the localiser (0: unknown)
};

struct FrameQueuePolicy {
  bool process_every = false;  ///< offline or --process-all: each frame at once, none stale
  long long max_images = 0;    ///< stop after this many messages received (0: never)
};

class FrameQueue {
 public:
  explicit FrameQueue(FrameQueuePolicy policy) : policy_(policy) {}

  /// Counts a message on the image channel, whatever it holds (max_images counts them all).
  void count_received() { ++received_; }
  /// The slot the next message is decoded into. Frames are swapped rather than copied between
  /// it and the waiting one, so that steady state allocates nothing.
  Frame& incoming() { return incoming_; }
  /// Why a frame of this utime is refused (empty: it is after the last accepted one); counted.
  std::string order_problem(int64_t utime);
  /// The incoming frame becomes the waiting one, replacing (and counting as stale) any other.
  void accept();
  /// Whether the waiting frame is to be processed now, without waiting for the drain.
  bool process_now() const { return policy_.process_every && has_pending_; }
  /// The waiting frame, now no longer waiting (valid until the next accept()); nullptr if none.
  Frame* take();
  /// max_images messages were received and no accepted frame is left to process.
  bool done() const { return policy_.max_images > 0 && received_ >= policy_.max_images && !has_pending_; }

  long long received() const { return received_; }
  long long stale() const { return stale_; }
  long long out_of_order() const { return out_of_order_; }

 private:
  FrameQueuePolicy policy_;
  Frame incoming_, pending_;
  bool has_pending_ = false;
  bool has_latest_ = false;
  int64_t latest_utime_ = 0;
  long long received_ = 0, stale_ = 0, out_of_order_ = 0;
};

}  // namespace aerloc_node
