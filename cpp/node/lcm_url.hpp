// Copyright aerloc authors.
//
// The LCM URLs the node opens: the live provider (and whether its multicast group is reachable,
// since LCM's udpm provider silently delivers nothing without a route) and the file provider of
// offline mode.
#pragma once

#include <optional>
#include <string>

namespace aerloc_node {

/// --lcm-url when given, else $LCM_DEFAULT_URL when set and not empty, else kDefaultLcmUrl.
std::string live_lcm_url(const std::string& option);

/// The IPv4 multicast group and port of a udpm:// URL (LCM's defaults for the parts it leaves
/// out: 239.255.76.67, 7667); nullopt for another provider or a host that is not an IPv4 address
/// (LCM itself then says what is wrong).
struct MulticastGroup {
  std::string host;
  int port = 7667;
};
std::optional<MulticastGroup> udpm_group(const std::string& url);

/// Why LCM would deliver nothing on `url` (no route to its multicast group), with the fix;
/// empty when there is a route or the URL is not udpm://.
std::string multicast_route_problem(const std::string& url);

/// The file provider's URL of an LCM log: file:// followed by the path (absolute paths give
/// file:///...), then '?' and the provider's options. The path must not contain '?' (options refuses it).
std::string log_url(const std::string& path, const char* provider_options);

}  // namespace aerloc_node
