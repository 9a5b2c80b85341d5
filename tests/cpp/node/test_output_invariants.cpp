// Copyright aerloc authors.
//
// The node's output boundary (cpp/node/output_invariants.hpp): every rule on its own, then
// properties: random estimates, and random image_t messages through the node's whole path
// (decode, validation, scale band, Localiser::step with the tiny test model), always publish a
// pose that keeps the invariants.
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <limits>
#include <memory>
#include <random>
#include <string>
#include <utility>
#include <vector>

#include "aerloc/localiser.hpp"
#include "image_message.hpp"
#include "output_invariants.hpp"

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kPi = 3.14159265358979323846;

// A 400 m × 400 m grid in UTM 18N (New York), 21×21 nodes at 20 m.
const aerloc::Bounds kGrid{583000.0, 4506600.0, 583400.0, 4507000.0};

const aerloc::Georeference& geo() {
  static const aerloc::Georeference g("EPSG:32618");
  return g;
}

aerloc::Estimate converged_estimate() {
  aerloc::Estimate e;
  e.x = 583200.0;
  e.y = 4506800.0;
  e.yaw = 0.5;
  e.covariance = Eigen::Vector3d(25.0, 16.0, 0.01).asDiagonal();
  e.effective_particles = 800;
  e.particles = 1000;
  e.spread_m = 5.0;
  e.converged = true;
  return e;
}

// The invariants themselves, checked on what would be published.
void expect_invariants(const aerloc::pose_t& p, const std::string& context) {
  SCOPED_TRACE(context);
  for (const double v : {p.latitude, p.longitude, p.yaw, p.x, p.y, p.effective_particles}) ASSERT_TRUE(std::isfinite(v));
  ASSERT_LE(std::fabs(p.latitude), 90.0);
  ASSERT_LE(std::fabs(p.longitude), 180.0);
  ASSERT_GT(p.yaw, -kPi - 1e-12);
  ASSERT_LE(p.yaw, kPi + 1e-12);
  Eigen::Matrix3d c;
  for (int a = 0; a < 3; ++a)
    for (int b = 0; b < 3; ++b) c(a, b) = p.covariance[a][b];
  ASSERT_TRUE(c.allFinite());
  ASSERT_TRUE(c.isApprox(c.transpose()) || (c - c.transpose()).norm() < 1e-9);
  const Eigen::Vector3d values = Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(c).eigenvalues();
  ASSERT_GE(values.minCoeff(), -1e-9 * std::max(1.0, values.cwiseAbs().maxCoeff()));
  ASSERT_GE(p.effective_particles, 0.0);
  ASSERT_LE(p.effective_particles, p.particles);
  if (p.converged) {
    ASSERT_TRUE(p.x >= kGrid.min_x && p.x <= kGrid.max_x && p.y >= kGrid.min_y && p.y <= kGrid.max_y);
    ASSERT_LT(std::sqrt(std::max(c(0, 0), c(1, 1))), 200.0);
  }
}

aerloc::pose_t publish(const aerloc::Estimate& e, std::string* problem = nullptr) {
  const auto checked = aerloc_node::checked_pose(e, 7, kGrid, geo());
  if (problem != nullptr) *problem = checked.problem;
  expect_invariants(checked.message, "checked_pose");
  return checked.message;
}

TEST(CheckedPose, AGoodEstimateIsPublishedAsComputed) {
  std::string problem;
  const aerloc::Estimate e = converged_estimate();
  const aerloc::pose_t p = publish(e, &problem);
  EXPECT_EQ(problem, "");
  EXPECT_TRUE(p.converged);
  EXPECT_EQ(p.x, e.x);
  EXPECT_EQ(p.y, e.y);
  EXPECT_EQ(p.yaw, 0.5);
  EXPECT_EQ(p.covariance[0][0], 25.0);
  EXPECT_EQ(p.utime, 7);
  EXPECT_NEAR(p.latitude, 40.71, 0.02);
  EXPECT_NEAR(p.longitude, -74.02, 0.02);
}

// The issue's reproduction: metres_per_pixel 1e300 drove the estimate to 1e300 m with a NaN
// covariance, and the NaN spread read as converged.
TEST(CheckedPose, TheIssuesAbsurdEstimateIsPublishedAsUnknown) {
  for (const double x : {1e300, -1e297, kNaN, kInf}) {
    aerloc::Estimate e = converged_estimate();
    e.x = x;
    e.covariance.setConstant(kNaN);
    e.spread_m = 0.0;  // sqrt(max(0, NaN)): what the core reported
    std::string problem;
    const aerloc::pose_t p = publish(e, &problem);
    EXPECT_FALSE(p.converged) << x;
    EXPECT_NE(problem.find("position"), std::string::npos) << problem;
    EXPECT_EQ(p.x, 583200.0);  // the grid's centre
    EXPECT_EQ(p.y, 4506800.0);
    EXPECT_NEAR(p.covariance[0][0], 400.0 * 400.0 / 12.0, 1e-6);  // uniform over the grid
    EXPECT_NEAR(p.covariance[2][2], kPi * kPi / 3.0, 1e-12);
  }
}

TEST(CheckedPose, ANonFiniteCovarianceClearsTheFlag) {
  for (const double bad : {kNaN, kInf, -kInf}) {
    aerloc::Estimate e = converged_estimate();
    e.covariance(0, 1) = e.covariance(1, 0) = bad;
    std::string problem;
    const aerloc::pose_t p = publish(e, &problem);
    EXPECT_FALSE(p.converged);
    EXPECT_EQ(problem, "covariance not finite");
    EXPECT_EQ(p.x, e.x);  // the position itself is still the estimate
  }
}

TEST(CheckedPose, ANonFiniteSpreadClearsTheFlag) {
  aerloc::Estimate e = converged_estimate();
  e.spread_m = kNaN;
  EXPECT_FALSE(publish(e).converged);
}

TEST(CheckedPose, AnIndefiniteCovarianceIsMadePsdAndClearsTheFlag) {
  aerloc::Estimate e = converged_estimate();
  e.covariance << 25.0, 30.0, 0.0, 30.0, 16.0, 0.0, 0.0, 0.0, 0.01;  // eigenvalues 50.7, −9.7, 0.01
  std::string problem;
  EXPECT_FALSE(publish(e, &problem).converged);
  EXPECT_EQ(problem, "covariance not positive semi-definite");
}

TEST(CheckedPose, RoundingBelowZeroIsClippedSilently) {
  aerloc::Estimate e = converged_estimate();
  e.covariance << 25.0, 20.0, 0.0, 20.0, 16.0 - 1e-13, 0.0, 0.0, 0.0, 0.01;  // singular, one eigenvalue ≈ −1e-14
  std::string problem;
  EXPECT_TRUE(publish(e, &problem).converged);
  EXPECT_EQ(problem, "");
}

TEST(CheckedPose, AnAsymmetricCovarianceIsSymmetrised) {
  aerloc::Estimate e = converged_estimate();
  e.covariance(0, 1) = 2.0;
  e.covariance(1, 0) = 4.0;
  const aerloc::pose_t p = publish(e);
  EXPECT_EQ(p.covariance[0][1], 3.0);
  EXPECT_EQ(p.covariance[1][0], 3.0);
}

TEST(CheckedPose, OutsideTheGridIsPublishedButNeverConverged) {
  aerloc::Estimate e = converged_estimate();
  e.x = kGrid.max_x + 150.0;  // the aircraft left the map: the estimate is still worth having
  std::string problem;
  const aerloc::pose_t p = publish(e, &problem);
  EXPECT_EQ(problem, "");
  EXPECT_EQ(p.x, e.x);
  EXPECT_FALSE(p.converged);
  e.x = kGrid.max_x + 401.0;  // more than one grid extent off: no support from the map
  EXPECT_EQ(publish(e, &problem).x, 583200.0);
  EXPECT_EQ(problem, "position far outside the grid");
}

TEST(CheckedPose, ASpreadAsWideAsTheGridIsNotConverged) {
  aerloc::Estimate e = converged_estimate();
  e.covariance(0, 0) = 250.0 * 250.0;  // 250 m > half the 400 m grid
  EXPECT_FALSE(publish(e).converged);
}

TEST(CheckedPose, ANonFiniteYawBecomesUniform) {
  aerloc::Estimate e = converged_estimate();
  e.yaw = kNaN;
  e.covariance(0, 2) = e.covariance(2, 0) = 0.3;
  std::string problem;
  const aerloc::pose_t p = publish(e, &problem);
  EXPECT_EQ(problem, "yaw not finite");
  EXPECT_FALSE(p.converged);
  EXPECT_EQ(p.yaw, 0.0);
  EXPECT_EQ(p.covariance[0][2], 0.0);
  EXPECT_NEAR(p.covariance[2][2], kPi * kPi / 3.0, 1e-12);
}

TEST(CheckedPose, YawIsWrapped) {
  aerloc::Estimate e = converged_estimate();
  e.yaw = 3 * kPi + 0.25;
  EXPECT_NEAR(publish(e).yaw, -kPi + 0.25, 1e-9);
}

TEST(CheckedPose, EffectiveParticlesStayInRange) {
  aerloc::Estimate e = converged_estimate();
  e.effective_particles = kNaN;
  EXPECT_EQ(publish(e).effective_particles, 0.0);
  e.effective_particles = 5000.0;
  EXPECT_EQ(publish(e).effective_particles, 1000.0);
}

TEST(CheckedPose, TheCoreNotConvergedStaysNotConverged) {
  aerloc::Estimate e = converged_estimate();
  e.converged = false;
  EXPECT_FALSE(publish(e).converged);
}

// A CRS that does not describe the coordinates: a position with no valid latitude/longitude.
TEST(CheckedPose, NoValidLatitudeIsAProblem) {
  const aerloc::Georeference degrees("EPSG:4326");
  const aerloc::Bounds small{10.0, 60.0, 10.5, 89.9};
  aerloc::Estimate e = converged_estimate();
  e.x = 10.2;
  e.y = 70.2;
  e.covariance = Eigen::Vector3d(1e-4, 1e-4, 0.01).asDiagonal();
  EXPECT_EQ(aerloc_node::checked_pose(e, 1, small, degrees).problem, "");
  e.y = 90.4;  // inside the expanded bounds, but latitude 90.4°
  const auto c = aerloc_node::checked_pose(e, 1, small, degrees);
  EXPECT_EQ(c.problem, "position has no valid latitude/longitude");
  EXPECT_FALSE(c.message.converged);
  EXPECT_NEAR(c.message.latitude, 74.95, 1e-9);  // the bounds' centre
}

double pick(std::mt19937_64& rng, double typical) {
  switch (rng() % 8) {
    case 0: return kNaN;
    case 1: return kInf;
    case 2: return -kInf;
    case 3: return 1e300 * (rng() % 2 ? 1 : -1);
    case 4: return -typical;
    default: return typical * std::uniform_real_distribution<double>(0.0, 2.0)(rng);
  }
}

// Property: whatever the core computes, what is published keeps the invariants.
TEST(CheckedPose, AnyEstimateIsPublishedWithinTheInvariants) {
  std::mt19937_64 rng(11);
  int converged = 0;
  for (int trial = 0; trial < 20000; ++trial) {
    aerloc::Estimate e = converged_estimate();
    if (rng() % 2) e.x = 583000.0 + pick(rng, 300.0);
    if (rng() % 2) e.y = 4506600.0 + pick(rng, 300.0);
    if (rng() % 3 == 0) e.yaw = pick(rng, 3.0);
    for (int a = 0; a < 3; ++a)
      for (int b = 0; b < 3; ++b)
        if (rng() % 4 == 0) e.covariance(a, b) = pick(rng, a == b ? 400.0 : 50.0);
    if (rng() % 4 == 0) e.spread_m = pick(rng, 20.0);
    if (rng() % 4 == 0) e.effective_particles = pick(rng, 1000.0);
    e.converged = rng() % 2;
    const auto checked = aerloc_node::checked_pose(e, trial, kGrid, geo());
    expect_invariants(checked.message, "trial " + std::to_string(trial));
    if (!checked.problem.empty()) ASSERT_FALSE(checked.message.converged);
    converged += checked.message.converged;
  }
  EXPECT_GT(converged, 100);  // the property is not met by never converging
}

TEST(CheckedOdometry, NonFiniteMotionIsPublishedInvalid) {
  aerloc::OdometryResult r;
  r.valid = true;
  r.forward_m = kInf;  // 5e300 m/px × pixels
  r.left_m = 1.0;
  r.matches = 40;
  const auto c = aerloc_node::checked_odometry(r, 3);
  EXPECT_EQ(c.problem, "odometry not finite");
  EXPECT_FALSE(c.message.valid);
  EXPECT_EQ(c.message.forward, 0.0);
  EXPECT_EQ(c.message.left, 0.0);
  EXPECT_EQ(c.message.matches, 40);
  r.forward_m = 12.0;
  const auto good = aerloc_node::checked_odometry(r, 3);
  EXPECT_EQ(good.problem, "");
  EXPECT_TRUE(good.message.valid);
  EXPECT_EQ(good.message.forward, 12.0);
}

TEST(CheckedStatus, FloatingPointFieldsAreMadeFiniteAndInRange) {
  aerloc::status_t s{};
  s.step_ms = kInf;
  s.mean_step_ms = kNaN;
  s.lost_probability = kNaN;
  s.average_likelihood = -0.5;
  const auto c = aerloc_node::checked_status(s);
  EXPECT_FALSE(c.problem.empty());
  EXPECT_EQ(c.message.step_ms, 1e300);
  EXPECT_EQ(c.message.mean_step_ms, 0.0);
  EXPECT_EQ(c.message.lost_probability, 1.0);
  EXPECT_EQ(c.message.average_likelihood, 0.0);
  s = aerloc::status_t{};
  s.lost_probability = 0.25;
  s.average_likelihood = 0.6;
  s.estimate_log_ratio_known = true;
  s.estimate_log_ratio = -3.5;
  EXPECT_EQ(aerloc_node::checked_status(s).problem, "");
  EXPECT_EQ(aerloc_node::checked_status(s).message.estimate_log_ratio, -3.5);
}

TEST(CheckedStatus, ANonFiniteEstimateLogRatioIsZeroAndNotKnown) {
  aerloc::status_t s{};
  s.estimate_log_ratio_known = true;
  s.estimate_log_ratio = kNaN;
  const auto nan = aerloc_node::checked_status(s);
  EXPECT_NE(nan.problem.find("estimate_log_ratio"), std::string::npos);
  EXPECT_EQ(nan.message.estimate_log_ratio, 0.0);
  EXPECT_FALSE(nan.message.estimate_log_ratio_known);
  s.estimate_log_ratio = -kInf;
  const auto inf = aerloc_node::checked_status(s);
  EXPECT_EQ(inf.message.estimate_log_ratio, -1e300);
  EXPECT_TRUE(inf.message.estimate_log_ratio_known);
}

std::shared_ptr<const aerloc::DescriptorGrid> random_grid(int width, int height, const std::string& crs,
                                                          double x0 = 583000.0, double y0 = 4507000.0) {
  std::mt19937 rng(1);
  std::normal_distribution<float> n(0.f, 8.f);
  std::vector<float> data(static_cast<size_t>(width * height * 8 * 16));
  for (float& v : data) v = n(rng);
  return std::make_shared<const aerloc::DescriptorGrid>(width, height, 8, 16,
                                                        std::array<double, 6>{x0, 20.0, 0.0, y0, 0.0, -20.0},
                                                        data, 115.2, 32.0, 64, crs);
}

TEST(GridGeoreference, GoodGridsPass) {
  const auto grid = random_grid(21, 21, "EPSG:32618");
  EXPECT_EQ(aerloc_node::grid_georeference_problem(*grid, geo()), "");
}

TEST(GridGeoreference, FewerThanTwoByTwoNodesAreRefused) {
  EXPECT_NE(aerloc_node::grid_georeference_problem(*random_grid(1, 1, "EPSG:32618"), geo()).find("1x1 nodes"),
            std::string::npos);
  EXPECT_NE(aerloc_node::grid_georeference_problem(*random_grid(5, 1, "EPSG:32618"), geo()).find("at least 2x2"),
            std::string::npos);
}

// The issue's reproduction: a UTM grid labelled EPSG:4326 published latitude 4 506 560°.
TEST(GridGeoreference, ACrsThatDoesNotDescribeTheCoordinatesIsRefused) {
  const aerloc::Georeference degrees("EPSG:4326");
  const std::string problem = aerloc_node::grid_georeference_problem(*random_grid(5, 5, "EPSG:4326"), degrees);
  EXPECT_NE(problem.find("no valid latitude/longitude in its CRS EPSG:4326"), std::string::npos) << problem;
}

// PROJ answers for UTM coordinates 90 000 km north with an in-range latitude that does not map back.
TEST(GridGeoreference, CoordinatesThatDoNotRoundTripAreRefused) {
  const std::string problem =
      aerloc_node::grid_georeference_problem(*random_grid(5, 5, "EPSG:32618", 583000.0, 9e7), geo());
  EXPECT_NE(problem.find("no valid latitude/longitude in its CRS EPSG:32618"), std::string::npos) << problem;
}

// The tiny test model over a grid, 300 particles: cheap enough for hundreds of steps.
aerloc::Localiser tiny_localiser(std::shared_ptr<const aerloc::DescriptorGrid> grid) {
  aerloc::LocaliserParams params;
  params.embedder.model_path = AERLOC_TINY_MODEL;
  params.filter.initial_particles = 300;
  params.filter.min_particles = 100;
  return aerloc::Localiser(params, std::move(grid));
}

// Property through the node's whole input path: random image_t fields, finite and not, each
// message decoded, validated, its scale judged, stepped, and its pose checked. Includes the
// issue's scales (1e300, NaN, inf, negative).
TEST(NodePath, RandomImageMessagesAlwaysPublishWithinTheInvariants) {
  auto grid = random_grid(21, 21, "EPSG:32618");
  aerloc::Localiser localiser = tiny_localiser(grid);
  const aerloc::Bounds bounds = grid->bounds();
  std::mt19937_64 rng(5);
  const double scales[] = {1e300, kNaN, kInf, -kInf, -1.0, 0.0, 1e-300, 0.9, 1.8, 3.6, 50.0};
  int stepped = 0;
  for (int trial = 0; trial < 300; ++trial) {
    aerloc::image_t m{};
    m.utime = trial;
    m.width = static_cast<int32_t>(rng() % 80) - 4;
    m.height = static_cast<int32_t>(rng() % 80) - 4;
    m.encoding = static_cast<int32_t>(rng() % 4);
    m.metres_per_pixel = scales[rng() % (sizeof scales / sizeof *scales)];
    const int channels = aerloc_node::encoding_channels(m.encoding);
    const long long pixels = m.width > 0 && m.height > 0 ? 1LL * m.width * m.height * std::max(channels, 1) : 0;
    m.size = static_cast<int32_t>(rng() % 8 == 0 ? pixels + 1 : pixels);
    m.data.resize(static_cast<size_t>(m.size));
    for (auto& b : m.data) b = static_cast<uint8_t>(rng());
    std::vector<unsigned char> bytes(static_cast<size_t>(m.getEncodedSize()));
    m.encode(bytes.data(), 0, static_cast<int>(bytes.size()));

    aerloc::image_t decoded;
    cv::Mat frame;
    if (!aerloc_node::decode_image(bytes.data(), bytes.size(), &decoded).empty()) continue;
    if (!aerloc_node::image_to_mat(decoded, &frame).empty()) continue;
    const double mpp = aerloc_node::stated_scale(decoded.metres_per_pixel, decoded.width, decoded.height,
                                                 localiser.footprint_m())
                           .metres_per_pixel;
    ASSERT_TRUE(std::isfinite(mpp) && mpp >= 0.0);
    const aerloc::LocaliserResult r = localiser.step(frame, mpp, decoded.utime);
    const auto pose = aerloc_node::checked_pose(r.estimate, r.utime, bounds, geo());
    expect_invariants(pose.message, "trial " + std::to_string(trial));
    const auto odometry = aerloc_node::checked_odometry(r.odometry, r.utime);
    ASSERT_TRUE(std::isfinite(odometry.message.forward) && std::isfinite(odometry.message.left) &&
                std::isfinite(odometry.message.dyaw));
    ++stepped;
  }
  EXPECT_GT(stepped, 50);
}

// The core on its own, fed the issue's scale with nothing in between: whatever it makes of it,
// the boundary publishes no NaN, no infinite covariance and no converged flag off the map.
TEST(NodePath, TheCoreFedAbsurdScalesIsStillPublishedWithinTheInvariants) {
  auto grid = random_grid(21, 21, "EPSG:32618");
  aerloc::Localiser localiser = tiny_localiser(grid);
  // A textured scene the camera moves over, 3 px per frame: odometry matches, and scales its
  // pixels by 1e300.
  cv::Mat scene(160, 160, CV_8UC3);
  cv::randu(scene, 0, 255);
  cv::GaussianBlur(scene, scene, cv::Size(5, 5), 1.5);
  int corrected = 0, valid_odometry = 0;
  for (int step = 0; step < 20; ++step) {
    const cv::Mat frame = scene(cv::Rect(3 * step, 10, 96, 96)).clone();
    const aerloc::LocaliserResult r = localiser.step(frame, 1e300, step);
    valid_odometry += r.odometry.valid;
    const auto pose = aerloc_node::checked_pose(r.estimate, r.utime, grid->bounds(), geo());
    expect_invariants(pose.message, "step " + std::to_string(step));
    corrected += !pose.problem.empty();
  }
  // The reproduction holds: the core's estimate was absurd and the boundary corrected it.
  EXPECT_GT(valid_odometry, 5);
  EXPECT_GT(corrected, 5);
}

}  // namespace
