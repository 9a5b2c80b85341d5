// Copyright aerloc authors.
//
// cpp/node/lcm_url.hpp: which URL the node opens and which multicast group it probes.
#include <gtest/gtest.h>

#include <cstdlib>
#include <string>

#include "lcm_url.hpp"
#include "options.hpp"

namespace {

TEST(LiveLcmUrl, OptionThenEnvironmentThenDefault) {
  ASSERT_EQ(setenv("LCM_DEFAULT_URL", "udpm://239.1.2.3:7000", 1), 0);
  EXPECT_EQ(aerloc_node::live_lcm_url("memq://"), "memq://");
  EXPECT_EQ(aerloc_node::live_lcm_url(""), "udpm://239.1.2.3:7000");
  ASSERT_EQ(setenv("LCM_DEFAULT_URL", "", 1), 0);
  EXPECT_EQ(aerloc_node::live_lcm_url(""), aerloc_node::kDefaultLcmUrl);
  ASSERT_EQ(unsetenv("LCM_DEFAULT_URL"), 0);
  EXPECT_EQ(aerloc_node::live_lcm_url(""), aerloc_node::kDefaultLcmUrl);
}

TEST(UdpmGroup, HostAndPortWithLcmsDefaults) {
  const auto g = aerloc_node::udpm_group("udpm://239.255.1.2:7700?ttl=1");
  ASSERT_TRUE(g);
  EXPECT_EQ(g->host, "239.255.1.2");
  EXPECT_EQ(g->port, 7700);
  const auto bare = aerloc_node::udpm_group("udpm://");
  ASSERT_TRUE(bare);
  EXPECT_EQ(bare->host, "239.255.76.67");
  EXPECT_EQ(bare->port, 7667);
  const auto no_port = aerloc_node::udpm_group("udpm://239.255.1.2?ttl=0");
  ASSERT_TRUE(no_port);
  EXPECT_EQ(no_port->port, 7667);
  EXPECT_EQ(aerloc_node::udpm_group("udpm://239.255.1.2:99999")->port, 7667);  // out of range: LCM's default
}

TEST(UdpmGroup, OtherProvidersAndHostNamesAreNotProbed) {
  EXPECT_FALSE(aerloc_node::udpm_group("memq://"));
  EXPECT_FALSE(aerloc_node::udpm_group("file:///tmp/x.lcmlog?mode=w"));
  EXPECT_FALSE(aerloc_node::udpm_group("udpm://localhost:7667"));
  EXPECT_EQ(aerloc_node::multicast_route_problem("memq://"), "");
}

TEST(LogUrl, FileProviderWithOptions) {
  EXPECT_EQ(aerloc_node::log_url("/tmp/a.lcmlog", "speed=0"), "file:///tmp/a.lcmlog?speed=0");
  EXPECT_EQ(aerloc_node::log_url("rel/a.lcmlog", "mode=w"), "file://rel/a.lcmlog?mode=w");
}

}  // namespace
