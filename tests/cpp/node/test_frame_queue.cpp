// Copyright aerloc authors.
//
// cpp/node/frame_queue.hpp: live, only the newest waiting frame is processed; offline, every
// one; frames out of time order are refused; --max-images stops after the last accepted frame.
#include <gtest/gtest.h>

#include "frame_queue.hpp"

namespace {

using aerloc_node::Frame;
using aerloc_node::FrameQueue;
using aerloc_node::FrameQueuePolicy;

// Offers a frame of `utime` the way the node does; returns whether it was accepted.
bool offer(FrameQueue& q, int64_t utime, int marker = 0) {
  q.count_received();
  Frame& f = q.incoming();
  f.message.utime = utime;
  f.image = cv::Mat(2, 2, CV_8UC1, cv::Scalar(marker));
  f.metres_per_pixel = 0.5 * marker;
  if (!q.order_problem(utime).empty()) return false;
  q.accept();
  return true;
}

TEST(FrameQueue, LiveTheNewestWaitingFrameWinsAndTheOthersAreStale) {
  FrameQueue q(FrameQueuePolicy{});
  EXPECT_EQ(q.take(), nullptr);
  ASSERT_TRUE(offer(q, 10, 1));
  EXPECT_FALSE(q.process_now());  // live: waits for the drain
  ASSERT_TRUE(offer(q, 20, 2));
  ASSERT_TRUE(offer(q, 30, 3));
  EXPECT_EQ(q.stale(), 2);
  const Frame* f = q.take();
  ASSERT_NE(f, nullptr);
  EXPECT_EQ(f->message.utime, 30);
  EXPECT_EQ(f->image.at<uint8_t>(0, 0), 3);
  EXPECT_EQ(f->metres_per_pixel, 1.5);
  EXPECT_EQ(q.take(), nullptr);  // taken once
  EXPECT_EQ(q.received(), 3);
}

TEST(FrameQueue, EveryFrameWhenProcessingEvery) {
  FrameQueue q(FrameQueuePolicy{true, 0});
  for (int64_t u = 1; u <= 3; ++u) {
    ASSERT_TRUE(offer(q, u, static_cast<int>(u)));
    EXPECT_TRUE(q.process_now());
    ASSERT_NE(q.take(), nullptr);
    EXPECT_FALSE(q.process_now());
  }
  EXPECT_EQ(q.stale(), 0);
}

TEST(FrameQueue, AFrameNotAfterTheLastAcceptedIsRefusedAndCounted) {
  FrameQueue q(FrameQueuePolicy{true, 0});
  ASSERT_TRUE(offer(q, 100));
  q.take();
  EXPECT_FALSE(offer(q, 100));  // repeated
  EXPECT_FALSE(offer(q, 50));   // older
  EXPECT_EQ(q.out_of_order(), 2);
  const std::string why = q.order_problem(99);
  EXPECT_NE(why.find("utime 99 is not after the last accepted image's 100"), std::string::npos) << why;
  EXPECT_TRUE(offer(q, 101));
  // The refused one did not replace the accepted one.
  EXPECT_EQ(q.take()->message.utime, 101);
}

TEST(FrameQueue, MaxImagesStopsOnceTheLastAcceptedFrameIsProcessed) {
  FrameQueue q(FrameQueuePolicy{false, 2});
  ASSERT_TRUE(offer(q, 1));
  EXPECT_FALSE(q.done());
  ASSERT_TRUE(offer(q, 2));
  EXPECT_FALSE(q.done());  // frame 2 still waits
  q.take();
  EXPECT_TRUE(q.done());
}

TEST(FrameQueue, MaxImagesCountsRefusedMessagesToo) {
  FrameQueue q(FrameQueuePolicy{true, 2});
  ASSERT_TRUE(offer(q, 5));
  q.take();
  EXPECT_FALSE(offer(q, 4));  // received, refused
  EXPECT_TRUE(q.done());
  EXPECT_FALSE(FrameQueue(FrameQueuePolicy{}).done());  // 0: never
}

}  // namespace
