// Copyright aerloc authors.
//
// cpp/node/node.hpp: the handler end to end on LCM's in-process memq provider (no network), with
// a localiser on an in-memory grid and a constant embedding: what is published for each frame,
// in which order, and what is dropped.
#include <gtest/gtest.h>

#include <lcm/lcm-cpp.hpp>

#include <memory>
#include <random>
#include <string>
#include <vector>

#include "aerloc/attitude_t.hpp"
#include "aerloc/odometry_t.hpp"
#include "aerloc/particles_t.hpp"
#include "aerloc/pose_t.hpp"
#include "aerloc/prior_t.hpp"
#include "aerloc/status_t.hpp"
#include "node.hpp"
#include "test_util.hpp"

namespace {

constexpr int kDim = 8;

struct Received {
  std::string channel;
  std::vector<unsigned char> bytes;
};

struct Collector {
  std::vector<Received> messages;
  void on(const lcm::ReceiveBuffer* rbuf, const std::string& channel) {
    const auto* data = static_cast<const unsigned char*>(rbuf->data);
    messages.push_back({channel, std::vector<unsigned char>(data, data + rbuf->data_size)});
  }
  template <class Message>
  Message decoded(size_t k) const {
    Message m;
    EXPECT_EQ(m.decode(messages[k].bytes.data(), 0, static_cast<int>(messages[k].bytes.size())),
              static_cast<int>(messages[k].bytes.size()));
    return m;
  }
};

class NodeTest : public ::testing::Test {
 protected:
  NodeTest() : lcm_("memq://"), geo_("EPSG:32618") {
    // 12×10 nodes at 20 m in UTM 18N near its central meridian.
    const std::array<double, 6> gt{500000.0, 20.0, 0.0, 4500000.0, 0.0, -20.0};
    grid_ = std::make_shared<const aerloc::DescriptorGrid>(12, 10, 1, kDim, gt,
                                                           std::vector<float>(12 * 10 * kDim, 0.25f), 115.2, 32.0,
                                                           64, "EPSG:32618");
    params_.filter.initial_particles = params_.filter.kld.max_particles = 800;
    params_.filter.min_particles = params_.filter.kld.min_particles = 200;
    localiser_ = std::make_unique<aerloc::Localiser>(
        params_, grid_, [](const cv::Mat&, double) { return Eigen::VectorXf::Constant(kDim, 0.25f); });
    options_.process_all = true;
    options_.particles_channel = "CLOUD";
    options_.particles_max = 50;
    for (const char* c : {"AERLOC_POSE", "AERLOC_ODOMETRY", "AERLOC_STATUS", "CLOUD"})
      lcm_.subscribe(c, &Collector::on, &out_);
  }

  // Starts the node (with rectifier_ and visual_attitude_ when set, as --camera does); call after
  // changing options_.
  aerloc_node::Node& node() {
    if (!node_) {
      node_ = std::make_unique<aerloc_node::Node>(options_, lcm_, *localiser_, geo_, rectifier_.get(),
                                                  visual_attitude_.get());
      node_->subscribe(lcm_);
    }
    return *node_;
  }

  // A textured 64×64 grey frame at 1.8 m/px.
  aerloc::image_t frame(int64_t utime) {
    aerloc::image_t m;
    m.utime = utime;
    m.width = m.height = 64;
    m.encoding = aerloc::image_t::ENCODING_GRAY8;
    m.metres_per_pixel = 1.8;
    m.size = 64 * 64;
    m.data.resize(64 * 64);
    for (auto& b : m.data) b = static_cast<uint8_t>(rng_() & 0xff);
    return m;
  }

  // Publishes on the image channel and dispatches everything memq has queued.
  void send(const aerloc::image_t& m) {
    node();
    lcm_.publish(options_.image_channel, &m);
    drain();
  }
  void drain() {
    while (lcm_.handleTimeout(0) > 0) {
    }
  }

  std::vector<std::string> channels() const {
    std::vector<std::string> c;
    for (const Received& r : out_.messages) c.push_back(r.channel);
    return c;
  }

  lcm::LCM lcm_;
  aerloc::Georeference geo_;
  std::shared_ptr<const aerloc::DescriptorGrid> grid_;
  aerloc::LocaliserParams params_;
  std::unique_ptr<aerloc::Localiser> localiser_;
  aerloc_node::NodeOptions options_;
  std::unique_ptr<aerloc::NadirRectifier> rectifier_;
  std::unique_ptr<aerloc::VisualAttitude> visual_attitude_;
  std::unique_ptr<aerloc_node::Node> node_;
  Collector out_;
  std::mt19937 rng_{1};
};

TEST_F(NodeTest, EachFrameGivesPoseParticlesOdometryStatusWithItsUtime) {
  ASSERT_TRUE(lcm_.good());
  for (int64_t u : {1'000'000, 2'000'000}) send(frame(u));
  ASSERT_EQ(channels(), (std::vector<std::string>{"AERLOC_POSE", "CLOUD", "AERLOC_ODOMETRY", "AERLOC_STATUS",
                                                  "AERLOC_POSE", "CLOUD", "AERLOC_ODOMETRY", "AERLOC_STATUS"}));
  const aerloc::Bounds b = grid_->bounds();
  for (size_t k = 0; k < 8; k += 4) {
    const auto pose = out_.decoded<aerloc::pose_t>(k);
    const auto cloud = out_.decoded<aerloc::particles_t>(k + 1);
    EXPECT_EQ(cloud.utime, pose.utime);
    EXPECT_EQ(out_.decoded<aerloc::status_t>(k + 3).utime, pose.utime);
    EXPECT_EQ(cloud.total, pose.particles);
    EXPECT_GT(cloud.count, 0);
    EXPECT_LE(cloud.count, 50);
    // The first steps: the particles start uniform over the grid and move by one step's noise.
    for (int j = 0; j < cloud.count; ++j) {
      EXPECT_TRUE(cloud.x[j] > b.min_x - 100 && cloud.x[j] < b.max_x + 100) << cloud.x[j];
      EXPECT_TRUE(cloud.y[j] > b.min_y - 100 && cloud.y[j] < b.max_y + 100) << cloud.y[j];
    }
  }
  EXPECT_EQ(out_.decoded<aerloc::pose_t>(0).utime, 1'000'000);
  EXPECT_EQ(out_.decoded<aerloc::status_t>(7).images_processed, 2);
}

TEST_F(NodeTest, NoParticleCloudWithoutItsChannel) {
  options_.particles_channel.clear();
  send(frame(1));
  EXPECT_EQ(channels(), (std::vector<std::string>{"AERLOC_POSE", "AERLOC_ODOMETRY", "AERLOC_STATUS"}));
}

TEST_F(NodeTest, BadMessagesAreDroppedAndCounted) {
  node();
  const std::vector<uint8_t> junk{1, 2, 3};
  lcm_.publish(options_.image_channel, junk.data(), static_cast<unsigned>(junk.size()));
  aerloc::image_t lying = frame(5);
  lying.width = 65;  // size no longer width × height
  send(lying);
  send(frame(10));
  send(frame(10));  // a repeated utime
  EXPECT_EQ(node().counters().dropped, 3);
  EXPECT_EQ(node().queue().out_of_order(), 1);
  ASSERT_EQ(channels().size(), 4u);  // only frame 10: pose, cloud, odometry, status
  const auto status = out_.decoded<aerloc::status_t>(3);
  EXPECT_EQ(status.images_received, 3);  // the third and fourth had not come yet
  EXPECT_EQ(status.images_dropped, 2);
}

TEST_F(NodeTest, LiveOnlyTheNewestWaitingFrameIsProcessed) {
  options_.process_all = false;
  node();
  for (int64_t u : {1, 2, 3}) {
    const aerloc::image_t m = frame(u);
    lcm_.publish(options_.image_channel, &m);
  }
  drain();
  EXPECT_TRUE(out_.messages.empty());  // waits for process_pending
  node().process_pending();
  drain();
  ASSERT_EQ(channels().size(), 4u);
  EXPECT_EQ(out_.decoded<aerloc::pose_t>(0).utime, 3);
  EXPECT_EQ(out_.decoded<aerloc::status_t>(3).images_stale, 2);
}

TEST_F(NodeTest, MaxImagesEndsAfterTheLastFrame) {
  options_.max_images = 2;
  send(frame(1));
  EXPECT_FALSE(node().done());
  send(frame(2));
  EXPECT_TRUE(node().done());
  EXPECT_EQ(node().counters().processed, 2);
}

TEST_F(NodeTest, APriorReinitialisesTheParticlesBeforeTheNextFrame) {
  options_.particles_max = 800;
  send(frame(1));  // uniform over the grid (240 × 200 m)
  const aerloc::LatLon ll = geo_.to_latlon(500050.0, 4499950.0);
  aerloc::prior_t prior{};
  prior.utime = 1;
  prior.latitude = ll.latitude;
  prior.longitude = ll.longitude;
  prior.radius_m = 15.0;
  prior.has_yaw = false;
  lcm_.publish(options_.prior_channel, &prior);
  drain();
  EXPECT_EQ(node().counters().priors_applied, 0);  // waits for the next frame
  send(frame(2));
  EXPECT_EQ(node().counters().priors_applied, 1);
  ASSERT_EQ(channels().size(), 8u);
  const auto cloud = out_.decoded<aerloc::particles_t>(5);
  ASSERT_EQ(cloud.utime, 2);
  // Within the radius, moved by one step of motion (frame 2 has no odometry: the failure prior's noise).
  for (int j = 0; j < cloud.count; ++j)
    EXPECT_LT(std::hypot(cloud.x[j] - 500050.0, cloud.y[j] - 4499950.0), 15.0 + 60.0) << j;
  const auto pose = out_.decoded<aerloc::pose_t>(4);
  EXPECT_LT(std::hypot(pose.x - 500050.0, pose.y - 4499950.0), 30.0);
}

TEST_F(NodeTest, ARecentHeadingWeighsTheFrameAStaleOrBrokenOneDoesNot) {
  constexpr double kPi = 3.14159265358979323846;
  options_.particles_max = 800;
  node();
  const auto heading = [this](int64_t utime, double yaw, double sigma) {
    aerloc::heading_t h{};
    h.utime = utime;
    h.yaw = yaw;
    h.yaw_sigma = sigma;
    lcm_.publish(options_.heading_channel, &h);
  };
  heading(1'000'000, kPi / 2, 0.02);           // 1 s before frame 2: too old (200 ms)
  heading(2'100'000, kPi / 2, 0.02);           // after frame 2: not yet
  heading(1'900'000, kPi / 2, std::nan(""));  // broken
  heading(1'950'000, 40.0, 0.02);              // broken (degrees?)
  drain();
  send(frame(2'000'000));
  EXPECT_EQ(node().counters().headings_used, 0);
  EXPECT_EQ(node().counters().headings_dropped, 2);
  // Frame 3, 50 ms after a heading of 90° ± 1.1° (flat within ± 3.4°): the particles, uniform in
  // yaw, are weighed by it, and the cloud drawn from them is near 90°.
  heading(2'950'000, kPi / 2, 0.02);
  drain();
  send(frame(3'000'000));
  EXPECT_EQ(node().counters().headings_used, 1);
  const auto cloud = out_.decoded<aerloc::particles_t>(5);
  ASSERT_EQ(cloud.utime, 3'000'000);
  int near = 0;
  for (int j = 0; j < cloud.count; ++j) near += std::abs(aerloc::wrap_angle(cloud.yaw[j] - kPi / 2)) < 0.2;
  EXPECT_GT(near, 0.95 * cloud.count);
  EXPECT_NE(node().summary().find("frames weighed by a heading 1, headings dropped 2"), std::string::npos)
      << node().summary();
}

TEST_F(NodeTest, BrokenPriorsAreDroppedAndCounted) {
  node();
  aerloc::prior_t far{};
  const aerloc::LatLon ll = geo_.to_latlon(510000.0, 4499950.0);  // 10 km east of the grid
  far.latitude = ll.latitude;
  far.longitude = ll.longitude;
  far.radius_m = 100.0;
  aerloc::prior_t no_radius = far;
  no_radius.latitude = geo_.to_latlon(500050.0, 4499950.0).latitude;
  no_radius.radius_m = 0.0;
  lcm_.publish(options_.prior_channel, &far);
  lcm_.publish(options_.prior_channel, &no_radius);
  const std::vector<uint8_t> junk{9, 9};
  lcm_.publish(options_.prior_channel, junk.data(), static_cast<unsigned>(junk.size()));
  drain();
  send(frame(1));
  EXPECT_EQ(node().counters().priors_dropped, 3);
  EXPECT_EQ(node().counters().priors_applied, 0);
  EXPECT_NE(node().summary().find("priors applied 0, dropped 3"), std::string::npos);
}

// --camera: a 320 × 240 pinhole camera (90° across) 150 m above a photo taken as 0.9 m/px, flying
// 8 m per frame towards the image top; the rectifier's working frame is the grid's 115.2 m at
// 64 px. A raw frame is rendered by the homography from its pixels to the ground (camera ray →
// body → level frame → flat ground), independent of the rectifier's maps.
class NodeCameraTest : public NodeTest {
 protected:
  static constexpr double kHeight = 150.0, kPhotoGsd = 0.9, kStep = 8.0;

  NodeCameraTest() {
    camera_.camera_matrix = cv::Matx33d(160, 0, 159.5, 0, 160, 119.5, 0, 0, 1);
    camera_.distortion = cv::Mat::zeros(1, 5, CV_64F);
    camera_.image_size = cv::Size(320, 240);
    const cv::Mat aerial = aerloc_test::load_aerial("1.jpg");
    if (!aerial.empty()) cv::cvtColor(aerial, photo_, cv::COLOR_BGR2GRAY);
  }

  void use_rectifier(double odometry_max_tilt_deg) {
    aerloc::NadirRectifierParams p;
    p.working_size = cv::Size(64, 64);
    p.working_metres_per_pixel = 115.2 / 64;
    p.odometry_max_tilt_rad = odometry_max_tilt_deg * kPi / 180.0;
    rectifier_ = std::make_unique<aerloc::NadirRectifier>(camera_, p);
  }

  // Frame k (k·kStep metres along), its attitude_t 5 ms before it; without the attitude_t, the
  // frame states its nadir scale instead (as a camera driver without an autopilot link would).
  void send_camera_frame(int k, double roll, bool with_attitude = true) {
    node();
    const int64_t utime = 1'000'000 * (k + 1);
    aerloc::attitude_t a{};
    a.utime = utime - 5000;
    a.roll = roll;
    a.pitch = 0.0;
    a.altitude_agl = kHeight;
    if (with_attitude) lcm_.publish(options_.attitude_channel, &a);
    const cv::Mat raw = render(k * kStep - 16.0, roll);
    aerloc::image_t m;
    m.utime = utime;
    m.width = raw.cols;
    m.height = raw.rows;
    m.encoding = aerloc::image_t::ENCODING_GRAY8;
    m.metres_per_pixel = with_attitude ? 0.0 : kHeight / camera_.fx();  // else the scale comes from the height
    m.size = static_cast<int32_t>(raw.total());
    m.data.assign(raw.data, raw.data + raw.total());
    send(m);
  }

  // The raw frame `forward` metres up the photo from its centre, rolled by `roll` (right wing
  // down), level in pitch. The camera looks down with image top = nose = up the photo.
  cv::Mat render(double forward, double roll) const {
    const cv::Matx33d body_from_camera(0, -1, 0, 1, 0, 0, 0, 0, 1);
    const double c = std::cos(roll), s = std::sin(roll);
    const cv::Matx33d level_from_body(1, 0, 0, 0, c, -s, 0, s, c);  // Rx(roll)
    // Level ray (forward, right, down) → photo pixel: right/gsd across, forward/gsd up.
    const double k = kHeight / kPhotoGsd;
    const cv::Matx33d to_photo(0, k, photo_.cols / 2.0 - 0.5,  //
                               -k, 0, photo_.rows / 2.0 - 0.5 - forward / kPhotoGsd,  //
                               0, 0, 1);
    const cv::Matx33d M = to_photo * level_from_body * body_from_camera * camera_.camera_matrix.inv();
    cv::Mat raw;
    cv::warpPerspective(photo_, raw, cv::Mat(M), camera_.image_size, cv::INTER_LINEAR | cv::WARP_INVERSE_MAP,
                        cv::BORDER_REFLECT);
    return raw;
  }

  // Six frames without attitude_t, rolled 2.5° more at each; the largest sideways motion the
  // odometry reports (each must be valid and about kStep forward).
  double max_sideways_while_rolling() {
    for (int k = 0; k < 6; ++k) send_camera_frame(k, 2.5 * k * kPi / 180.0, false);
    EXPECT_EQ(channels().size(), 24u);
    double worst = 0;
    for (int k = 1; k < 6; ++k) {
      const auto odometry = out_.decoded<aerloc::odometry_t>(4 * k + 2);
      EXPECT_TRUE(odometry.valid) << "frame " << k;
      EXPECT_NEAR(odometry.forward, kStep, 1.5) << "frame " << k;
      worst = std::max(worst, std::abs(odometry.left));
    }
    EXPECT_EQ(node().counters().attitude_missing, 6);
    return worst;
  }

  // Five frames, the third rolled 30° (the others within ±1.2°); 4 messages each.
  void fly_with_frame_2_rolled() {
    const double roll[] = {0.0, 0.02, 30.0 * kPi / 180.0, -0.02, 0.0};
    for (int k = 0; k < 5; ++k) send_camera_frame(k, roll[k]);
    ASSERT_EQ(channels().size(), 20u);  // pose, cloud, odometry, status per frame
  }

  static constexpr double kPi = 3.14159265358979323846;
  aerloc::CameraModel camera_;
  cv::Mat photo_;
};

TEST_F(NodeCameraTest, ATooTiltedFrameBetweenGoodOnesKeepsTheOdometryGoing) {
  // Frame 2 is rolled 30°, past the embedding's 25°: it is not weighed, but its partial nadir
  // view measures the motion, and frame 3 matches against it.
  if (photo_.empty()) FAIL() << "dataset not found under " << aerloc_test::dataset_dir();
  use_rectifier(45.0);
  fly_with_frame_2_rolled();
  for (int k = 1; k < 5; ++k) {
    const auto odometry = out_.decoded<aerloc::odometry_t>(4 * k + 2);
    const auto status = out_.decoded<aerloc::status_t>(4 * k + 3);
    ASSERT_TRUE(odometry.valid) << "frame " << k;
    EXPECT_NEAR(odometry.forward, kStep, 1.0) << "frame " << k;
    EXPECT_EQ(status.odometry_failures, 0) << "frame " << k;
    EXPECT_EQ(status.images_unrectifiable, k >= 2 ? 1 : 0) << "frame " << k;
    EXPECT_EQ(status.updates_skipped, k >= 2 ? 1 : 0) << "frame " << k;
  }
  EXPECT_EQ(out_.decoded<aerloc::status_t>(4 * 2 + 3).average_likelihood, 0.0);  // no update
  EXPECT_EQ(node().counters().too_tilted, 1);
  EXPECT_NE(node().summary().find("too tilted 1, outside frame 0, bad frame 0; odometry only 1, predicted only 0"),
            std::string::npos)
      << node().summary();
}

TEST_F(NodeCameraTest, WithoutOdometryViewsATooTiltedFrameCostsTwoOdometrySteps) {
  // As before odometry views: frame 2 is predicted only, and frame 3 has nothing to match.
  if (photo_.empty()) FAIL() << "dataset not found under " << aerloc_test::dataset_dir();
  use_rectifier(0.0);
  fly_with_frame_2_rolled();
  const bool valid[] = {false, true, false, false, true};
  for (int k = 1; k < 5; ++k)
    EXPECT_EQ(out_.decoded<aerloc::odometry_t>(4 * k + 2).valid, valid[k]) << "frame " << k;
  const auto status = out_.decoded<aerloc::status_t>(4 * 4 + 3);
  EXPECT_EQ(status.odometry_failures, 2);
  EXPECT_EQ(status.images_unrectifiable, 1);
  EXPECT_EQ(status.updates_skipped, 0);
  EXPECT_NE(node().summary().find("odometry only 0, predicted only 1"), std::string::npos) << node().summary();
}

// The camera rolls 2.5° more at every frame and no attitude_t comes. Taken as level, each roll
// step reads as h·tan(2.5°) ≈ 6.5 m of sideways motion; with the attitude from the frames the
// odometry sees the straight flight it is.
TEST_F(NodeCameraTest, FramesWithoutAttitudeTakenAsLevelReadTheRollAsSidewaysMotion) {
  if (photo_.empty()) FAIL() << "dataset not found under " << aerloc_test::dataset_dir();
  use_rectifier(45.0);
  EXPECT_GT(max_sideways_while_rolling(), 4.0);
  EXPECT_NE(node().summary().find("attitude from the frames 0 (held 0"), std::string::npos) << node().summary();
}

TEST_F(NodeCameraTest, FramesWithoutAttitudeAreRectifiedWithTheAttitudeFromTheFrames) {
  if (photo_.empty()) FAIL() << "dataset not found under " << aerloc_test::dataset_dir();
  use_rectifier(45.0);
  visual_attitude_ = std::make_unique<aerloc::VisualAttitude>(camera_);
  EXPECT_LT(max_sideways_while_rolling(), 2.5);
  // The first frame has nothing to be matched against: its attitude is held (level).
  EXPECT_NE(node().summary().find("attitude from the frames 6 (held 1"), std::string::npos) << node().summary();
}

}  // namespace
