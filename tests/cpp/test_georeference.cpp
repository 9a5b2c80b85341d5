// Copyright aerloc authors.
#include <gtest/gtest.h>

#include <stdexcept>

#include "aerloc/georeference.hpp"

// At the central meridian of UTM zone 18N (−75°), easting 500000 m, the northing is
// k0·M(φ) with k0 = 0.9996 and M the WGS84 meridian arc. Solving M(φ) = 4500000 / 0.9996 by
// Newton iteration on a Simpson integration of a(1−e²)/(1−e² sin²φ)^1.5 (2·10⁵ intervals,
// independently of PROJ) gives φ = 40.65085651557162°.
TEST(Georeference, Utm18NCentralMeridian) {
  const aerloc::Georeference geo("EPSG:32618");
  const aerloc::LatLon ll = geo.to_latlon(500000.0, 4500000.0);
  EXPECT_NEAR(ll.longitude, -75.0, 1e-6);
  EXPECT_NEAR(ll.latitude, 40.65085651557162, 1e-6);
}

TEST(Georeference, AxisOrderIsLatLonAndRoundTrips) {
  const aerloc::Georeference geo("EPSG:32618");
  // A point in Manhattan: latitude ~40.7, longitude ~−74.0 (east of the central meridian).
  const aerloc::LatLon ll = geo.to_latlon(585000.0, 4511000.0);
  EXPECT_GT(ll.latitude, 40.0);
  EXPECT_LT(ll.latitude, 41.5);
  EXPECT_GT(ll.longitude, -74.5);
  EXPECT_LT(ll.longitude, -73.5);
  double x = 0, y = 0;
  geo.from_latlon(ll, &x, &y);
  EXPECT_NEAR(x, 585000.0, 1e-3);
  EXPECT_NEAR(y, 4511000.0, 1e-3);
  // Moving east increases longitude, moving north increases latitude.
  const aerloc::LatLon east = geo.to_latlon(586000.0, 4511000.0);
  const aerloc::LatLon north = geo.to_latlon(585000.0, 4512000.0);
  EXPECT_GT(east.longitude, ll.longitude);
  EXPECT_GT(north.latitude, ll.latitude);
  EXPECT_NEAR(north.latitude - ll.latitude, 1000.0 / 111000.0, 2e-4);
}

TEST(Georeference, MoveKeepsTheTransformation) {
  aerloc::Georeference a("EPSG:32618");
  aerloc::Georeference b(std::move(a));
  EXPECT_NEAR(b.to_latlon(500000.0, 4500000.0).longitude, -75.0, 1e-6);
}

TEST(Georeference, UnknownCrsThrowsNamingIt) {
  try {
    aerloc::Georeference geo("EPSG:999999");
    FAIL() << "expected an exception";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("EPSG:999999"), std::string::npos) << e.what();
  }
  EXPECT_THROW(aerloc::Georeference("not a crs"), std::runtime_error);
}

// A grid's spacing and the particles are metres: only projected CRSs in metres will do.
TEST(Georeference, MetricProblemNamesWhatIsNotMetres) {
  EXPECT_EQ(aerloc::Georeference("EPSG:32618").metric_problem(), "");
  EXPECT_EQ(aerloc::Georeference("+proj=utm +zone=33 +datum=WGS84 +units=m").metric_problem(), "");
  EXPECT_EQ(aerloc::Georeference("EPSG:4326").metric_problem(), "it is geographic (degrees), not projected in metres");
  // New York State Plane, Long Island, in US survey feet.
  const std::string feet = aerloc::Georeference("EPSG:2263").metric_problem();
  EXPECT_NE(feet.find("not metres"), std::string::npos) << feet;
  EXPECT_NE(feet.find("foot"), std::string::npos) << feet;
}
