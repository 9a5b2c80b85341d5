// Copyright aerloc authors.
//
// cpp/node/prior.hpp: --prior's syntax, which priors are refused, and the re-initialisation.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <memory>

#include "prior.hpp"

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// 11×11 nodes at 20 m in UTM 18N near its central meridian: x 500000..500200, y 4499800..4500000.
std::shared_ptr<const aerloc::DescriptorGrid> grid() {
  const std::array<double, 6> gt{500000.0, 20.0, 0.0, 4500000.0, 0.0, -20.0};
  return std::make_shared<const aerloc::DescriptorGrid>(11, 11, 1, 4, gt, std::vector<float>(11 * 11 * 4, 0.f), 115.2,
                                                        32.0, 64, "EPSG:32618");
}

aerloc_node::Prior at(const aerloc::Georeference& geo, double x, double y, double radius_m) {
  const aerloc::LatLon ll = geo.to_latlon(x, y);
  aerloc_node::Prior p;
  p.latitude = ll.latitude;
  p.longitude = ll.longitude;
  p.radius_m = radius_m;
  return p;
}

TEST(ParsePrior, ThreeOrFiveNumbersYawInDegrees) {
  aerloc_node::Prior p;
  ASSERT_EQ(aerloc_node::parse_prior("40.5,-74.25,150", &p), "");
  EXPECT_EQ(p.latitude, 40.5);
  EXPECT_EQ(p.longitude, -74.25);
  EXPECT_EQ(p.radius_m, 150.0);
  EXPECT_FALSE(p.has_yaw);
  ASSERT_EQ(aerloc_node::parse_prior("40.5,-74.25,150,90,10", &p), "");
  EXPECT_TRUE(p.has_yaw);
  EXPECT_NEAR(p.yaw_rad, kPi / 2, 1e-12);
  EXPECT_NEAR(p.yaw_sigma_rad, kPi / 18, 1e-12);
}

TEST(ParsePrior, OtherShapesAreRefused) {
  aerloc_node::Prior p;
  for (const char* text : {"", "40.5", "40.5,-74.25", "40.5,-74.25,150,90", "40.5,-74.25,150,90,10,1", "40.5,,150",
                           "40.5,-74.25,150m", "a,b,c", "40.5,-74.25,150,"}) {
    const std::string problem = aerloc_node::parse_prior(text, &p);
    EXPECT_NE(problem.find("--prior"), std::string::npos) << "'" << text << "': " << problem;
  }
}

TEST(PriorValueProblem, RangesAndFiniteness) {
  const aerloc_node::Prior ok{40.0, -74.0, 100.0, true, 1.0, 0.1};
  EXPECT_EQ(aerloc_node::prior_value_problem(ok), "");
  auto with = [&](auto change) {
    aerloc_node::Prior p = ok;
    change(p);
    return aerloc_node::prior_value_problem(p);
  };
  EXPECT_NE(with([](auto& p) { p.latitude = 91.0; }).find("latitude"), std::string::npos);
  EXPECT_NE(with([](auto& p) { p.longitude = kNaN; }).find("longitude"), std::string::npos);
  EXPECT_NE(with([](auto& p) { p.radius_m = 0.0; }).find("radius"), std::string::npos);
  EXPECT_NE(with([](auto& p) { p.radius_m = std::numeric_limits<double>::infinity(); }).find("radius"),
            std::string::npos);
  EXPECT_NE(with([](auto& p) { p.yaw_rad = kNaN; }).find("yaw"), std::string::npos);
  EXPECT_NE(with([](auto& p) { p.yaw_sigma_rad = 0.0; }).find("yaw sigma"), std::string::npos);
  // Without a yaw, its fields are not looked at (prior_t leaves them as they come).
  EXPECT_EQ(with([](auto& p) { p.has_yaw = false, p.yaw_rad = kNaN, p.yaw_sigma_rad = -1.0; }), "");
}

TEST(PriorProblem, TheDiscMustReachTheGrid) {
  const aerloc::Georeference geo("EPSG:32618");
  const aerloc::Bounds b = grid()->bounds();
  double x = 0.0, y = 0.0;
  EXPECT_EQ(aerloc_node::prior_problem(at(geo, 500100.0, 4499900.0, 10.0), geo, b, &x, &y), "");
  EXPECT_NEAR(x, 500100.0, 1e-3);
  EXPECT_NEAR(y, 4499900.0, 1e-3);
  // 100 m east of the grid's edge: a 120 m disc reaches it, a 90 m one does not.
  EXPECT_EQ(aerloc_node::prior_problem(at(geo, 500300.0, 4499900.0, 120.0), geo, b, &x, &y), "");
  const std::string p = aerloc_node::prior_problem(at(geo, 500300.0, 4499900.0, 90.0), geo, b, &x, &y);
  EXPECT_NE(p.find("does not reach the grid's area"), std::string::npos) << p;
}

TEST(ApplyPrior, ParticlesStartInTheDiscWithTheYaw) {
  const aerloc::Georeference geo("EPSG:32618");
  aerloc::LocaliserParams params;
  params.filter.initial_particles = 4000;
  aerloc::Localiser localiser(params, grid(), [](const cv::Mat&, double) { return Eigen::VectorXf::Zero(4); });
  aerloc_node::Prior p = at(geo, 500050.0, 4499950.0, 30.0);
  p.has_yaw = true;
  p.yaw_rad = -2.0;
  p.yaw_sigma_rad = 0.05;
  ASSERT_EQ(aerloc_node::apply_prior(p, geo, localiser), "");
  const aerloc::Particles& s = localiser.filter().particles();
  ASSERT_EQ(s.size(), 4000);
  EXPECT_LE((((s.x - 500050.0).square() + (s.y - 4499950.0).square()).sqrt()).maxCoeff(), 30.0 + 1e-6);
  EXPECT_NEAR(s.yaw.mean(), -2.0, 0.01);
  // A refused prior leaves the particles as they were.
  const Eigen::ArrayXd before = s.x;
  EXPECT_NE(aerloc_node::apply_prior(at(geo, 600000.0, 4499950.0, 30.0), geo, localiser), "");
  EXPECT_TRUE((localiser.filter().particles().x == before).all());
}

TEST(Describe, SaysRadiusPositionAndYaw) {
  EXPECT_EQ(aerloc_node::describe(aerloc_node::Prior{40.5, -74.25, 150.0, false, 0.0, 0.0}),
            "within 150 m of (40.5000000, -74.2500000)");
  EXPECT_EQ(aerloc_node::describe(aerloc_node::Prior{40.5, -74.25, 150.0, true, kPi / 2, kPi / 18}),
            "within 150 m of (40.5000000, -74.2500000), yaw 90 deg +- 10 deg");
}

}  // namespace
