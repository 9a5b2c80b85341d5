// Copyright aerloc authors.
//
// cpp/node/node_counters.hpp: what status_t and the exit summary report.
#include <gtest/gtest.h>

#include <limits>

#include "node_counters.hpp"

namespace {

aerloc::LocaliserResult step(int64_t utime, double total_ms) {
  aerloc::LocaliserResult r;
  r.utime = utime;
  r.timings.total = total_ms;
  r.timings.embed = total_ms / 2;
  r.odometry_failures = 1;
  r.updates_skipped = 0;
  r.injected = 3;
  r.estimate.lost_probability = 0.25;
  return r;
}

TEST(NodeCounters, StatusReportsTheCountsTheQueueAndTheStep) {
  aerloc_node::FrameQueue queue(aerloc_node::FrameQueuePolicy{});
  for (int64_t u : {1, 2}) {
    queue.count_received();
    queue.incoming().message.utime = u;
    queue.accept();  // the first becomes stale
  }
  aerloc_node::NodeCounters c;
  c.dropped = 4;
  c.add_step(step(2, 10.0));
  c.add_step(step(3, 20.0));
  const aerloc::status_t s = aerloc_node::status_message(c, queue, step(3, 20.0), 0.7);
  EXPECT_EQ(s.utime, 3);
  EXPECT_EQ(s.images_received, 2);
  EXPECT_EQ(s.images_stale, 1);
  EXPECT_EQ(s.images_processed, 2);
  EXPECT_EQ(s.images_dropped, 4);
  EXPECT_EQ(s.odometry_failures, 1);
  EXPECT_EQ(s.step_ms, 20.0);
  EXPECT_EQ(s.mean_step_ms, 15.0);
  EXPECT_EQ(s.particles_injected, 3);
  EXPECT_EQ(s.lost_probability, 0.25);
  EXPECT_EQ(s.average_likelihood, 0.7);
}

TEST(NodeCounters, NoMeasurementNoAverageLikelihood) {
  aerloc_node::FrameQueue queue(aerloc_node::FrameQueuePolicy{});
  aerloc_node::NodeCounters c;
  aerloc::LocaliserResult r = step(1, 1.0);
  r.update_skipped = true;
  EXPECT_EQ(aerloc_node::status_message(c, queue, r, 0.7).average_likelihood, 0.0);
  r.update_skipped = false;
  r.frame_missing = true;
  EXPECT_EQ(aerloc_node::status_message(c, queue, r, 0.7).average_likelihood, 0.0);
  EXPECT_EQ(aerloc_node::status_message(c, queue, r, 0.7).mean_step_ms, 0.0);  // none processed
}

TEST(NodeCounters, TheEstimateLogRatioIsReportedOnceThereIsOne) {
  aerloc_node::FrameQueue queue(aerloc_node::FrameQueuePolicy{});
  aerloc_node::NodeCounters c;
  aerloc::LocaliserResult r = step(1, 1.0);
  r.estimate_log_ratio = std::numeric_limits<double>::quiet_NaN();  // none yet, or the paper's likelihood
  const aerloc::status_t before = aerloc_node::status_message(c, queue, r, 0.7);
  EXPECT_FALSE(before.estimate_log_ratio_known);
  EXPECT_EQ(before.estimate_log_ratio, 0.0);
  r.estimate_log_ratio = -1.25;
  const aerloc::status_t after = aerloc_node::status_message(c, queue, r, 0.7);
  EXPECT_TRUE(after.estimate_log_ratio_known);
  EXPECT_EQ(after.estimate_log_ratio, -1.25);
}

TEST(NodeCounters, SummaryMeansPerProcessedFrameAndTheCameraLineOnlyWithACamera) {
  aerloc_node::FrameQueue queue(aerloc_node::FrameQueuePolicy{});
  aerloc_node::NodeCounters c;
  c.add_step(step(1, 10.0));
  c.add_step(step(2, 30.0));
  c.rectify_ms = 5.0;
  const std::string plain = aerloc_node::summary(c, queue, false);
  EXPECT_NE(plain.find("images processed 2, dropped 0"), std::string::npos) << plain;
  EXPECT_NE(plain.find("embed 10.00"), std::string::npos) << plain;
  EXPECT_NE(plain.find("total 20.00"), std::string::npos) << plain;
  EXPECT_EQ(plain.find("camera:"), std::string::npos);
  c.unrectifiable = 3;
  c.too_tilted = 2;
  c.outside_frame = 1;
  c.odometry_views = 2;
  const std::string camera = aerloc_node::summary(c, queue, true);
  EXPECT_NE(camera.find("camera: mean ms rectify 2.50"), std::string::npos) << camera;
  // Frames refused for the embedding, by reason and by what the filter still had of them.
  EXPECT_NE(camera.find("unrectifiable 3 (too tilted 2, outside frame 1, bad frame 0; odometry only 2, predicted only 1)"),
            std::string::npos)
      << camera;
}

}  // namespace
