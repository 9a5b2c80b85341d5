// Copyright aerloc authors.
#include "frame_queue.hpp"

#include <utility>

namespace aerloc_node {

std::string FrameQueue::order_problem(int64_t utime) {
  if (!has_latest_ || utime > latest_utime_) return {};
  ++out_of_order_;
  return "utime " + std::to_string(utime) + " is not after the last accepted image's " + std::to_string(latest_utime_);
}

void FrameQueue::accept() {
  if (has_pending_) ++stale_;
  std::swap(pending_.message, incoming_.message);
  cv::swap(pending_.image, incoming_.image);
  pending_.metres_per_pixel = incoming_.metres_per_pixel;
  has_pending_ = true;
  latest_utime_ = pending_.message.utime;
  has_latest_ = true;
}

Frame* FrameQueue::take() {
  if (!has_pending_) return nullptr;
  has_pending_ = false;
  return &pending_;
}

}  // namespace aerloc_node
