// Copyright aerloc authors.
#include "lcm_url.hpp"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <cstdint>
#include <cstdlib>

#include "options.hpp"

namespace aerloc_node {

std::string live_lcm_url(const std::string& option) {
  if (!option.empty()) return option;
  const char* env = std::getenv("LCM_DEFAULT_URL");
  return env != nullptr && *env != '\0' ? env : kDefaultLcmUrl;
}

std::optional<MulticastGroup> udpm_group(const std::string& url) {
  const std::string prefix = "udpm://";
  if (url.rfind(prefix, 0) != 0) return std::nullopt;  // other providers (memq, file, ...)
  std::string rest = url.substr(prefix.size());
  const auto q = rest.find('?');
  if (q != std::string::npos) rest = rest.substr(0, q);
  MulticastGroup group;
  group.host = rest;
  const auto colon = rest.find(':');
  if (colon != std::string::npos) {
    group.host = rest.substr(0, colon);
    const int port = std::atoi(rest.substr(colon + 1).c_str());
    if (port > 0 && port < 65536) group.port = port;
  }
  if (group.host.empty()) group.host = "239.255.76.67";
  in_addr address{};
  if (inet_pton(AF_INET, group.host.c_str(), &address) != 1) return std::nullopt;
  return group;
}

std::string multicast_route_problem(const std::string& url) {
  const std::optional<MulticastGroup> group = udpm_group(url);
  if (!group) return {};
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_port = htons(static_cast<uint16_t>(group->port));
  inet_pton(AF_INET, group->host.c_str(), &addr.sin_addr);
  const int fd = socket(AF_INET, SOCK_DGRAM, 0);
  if (fd < 0) return {};
  // A UDP connect sends nothing: it only looks the route up.
  const int rc = connect(fd, reinterpret_cast<const sockaddr*>(&addr), sizeof addr);
  const int err = errno;
  close(fd);
  if (rc != 0 && err == ENETUNREACH)
    return "no route to multicast group " + group->host +
           " (LCM would deliver nothing): add one with 'sudo ip route add 224.0.0.0/4 dev lo' (single machine) "
           "or 'dev <your interface>', see README";
  return {};
}

std::string log_url(const std::string& path, const char* provider_options) {
  return "file://" + path + "?" + provider_options;
}

}  // namespace aerloc_node
