// Copyright aerloc authors.
//
// Test helper for the cross-language LCM tests:
//   aerloc_lcm_echo [--lcm-url URL] [--count N] [--timeout SECONDS] IN:OUT [IN:OUT ...]
// Subscribes to each IN channel, decodes every message with the generated C++ types
// (aerloc.image_t, pose_t, odometry_t or status_t, recognised by their fingerprint),
// re-encodes it and republishes it on OUT. Exits 0 after N messages in total (default 1),
// 1 after --timeout seconds (default 10) or on error, 2 on bad usage.
#include <lcm/lcm-cpp.hpp>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <string>
#include <vector>

#include "aerloc/image_t.hpp"
#include "aerloc/odometry_t.hpp"
#include "aerloc/pose_t.hpp"
#include "aerloc/status_t.hpp"

namespace {

struct Echo {
  lcm::LCM* lcm = nullptr;
  std::map<std::string, std::string> routes;
  long received = 0;
  bool failed = false;

  template <typename T>
  bool try_echo(const lcm::ReceiveBuffer* rbuf, const std::string& out) {
    T msg;
    const int n = msg.decode(rbuf->data, 0, static_cast<int>(rbuf->data_size));
    if (n < 0 || static_cast<uint32_t>(n) != rbuf->data_size) return false;
    std::vector<uint8_t> buf(static_cast<size_t>(msg.getEncodedSize()));
    if (msg.encode(buf.data(), 0, static_cast<int>(buf.size())) != static_cast<int>(buf.size()))
      return false;
    return lcm->publish(out, buf.data(), static_cast<unsigned>(buf.size())) == 0;
  }

  void handle(const lcm::ReceiveBuffer* rbuf, const std::string& channel) {
    const auto it = routes.find(channel);
    if (it == routes.end()) return;
    const std::string& out = it->second;
    if (try_echo<aerloc::image_t>(rbuf, out) || try_echo<aerloc::pose_t>(rbuf, out) ||
        try_echo<aerloc::odometry_t>(rbuf, out) || try_echo<aerloc::status_t>(rbuf, out)) {
      ++received;
    } else {
      std::fprintf(stderr, "aerloc_lcm_echo: message on %s is not a known aerloc type\n",
                   channel.c_str());
      failed = true;
    }
  }
};

int usage_error(const std::string& what) {
  std::fprintf(stderr, "aerloc_lcm_echo: %s (usage: aerloc_lcm_echo [--lcm-url URL] [--count N] "
                       "[--timeout S] IN:OUT [IN:OUT ...])\n", what.c_str());
  return 2;
}

}  // namespace

int main(int argc, char** argv) {
  std::string url;
  long count = 1;
  double timeout_s = 10.0;
  Echo echo;
  for (int a = 1; a < argc; ++a) {
    const std::string arg = argv[a];
    auto value = [&](const char* name) -> const char* {
      if (a + 1 >= argc) return nullptr;
      (void)name;
      return argv[++a];
    };
    if (arg == "--lcm-url") {
      const char* v = value("--lcm-url");
      if (!v) return usage_error("--lcm-url needs a value");
      url = v;
    } else if (arg == "--count") {
      const char* v = value("--count");
      char* end = nullptr;
      if (!v || (count = std::strtol(v, &end, 10), *end != '\0') || count <= 0)
        return usage_error("--count needs a positive integer");
    } else if (arg == "--timeout") {
      const char* v = value("--timeout");
      char* end = nullptr;
      if (!v || (timeout_s = std::strtod(v, &end), *end != '\0') || !(timeout_s > 0))
        return usage_error("--timeout needs a positive number of seconds");
    } else if (arg.rfind("--", 0) == 0) {
      return usage_error("unknown option " + arg);
    } else {
      const auto colon = arg.find(':');
      if (colon == std::string::npos || colon == 0 || colon + 1 == arg.size())
        return usage_error("expected IN:OUT, got '" + arg + "'");
      echo.routes[arg.substr(0, colon)] = arg.substr(colon + 1);
    }
  }
  if (echo.routes.empty()) return usage_error("no IN:OUT channel pair given");

  lcm::LCM lcm(url);
  if (!lcm.good()) {
    std::fprintf(stderr, "aerloc_lcm_echo: cannot open LCM '%s'\n", url.c_str());
    return 1;
  }
  echo.lcm = &lcm;
  for (const auto& route : echo.routes) lcm.subscribe(route.first, &Echo::handle, &echo);

  const auto deadline = std::chrono::steady_clock::now() +
                        std::chrono::duration<double>(timeout_s);
  while (echo.received < count && !echo.failed) {
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(
        deadline - std::chrono::steady_clock::now()).count();
    if (left <= 0) {
      std::fprintf(stderr, "aerloc_lcm_echo: timeout after %g s (%ld of %ld messages)\n",
                   timeout_s, echo.received, count);
      return 1;
    }
    if (lcm.handleTimeout(static_cast<int>(std::min<long long>(left, 100))) < 0) {
      std::fprintf(stderr, "aerloc_lcm_echo: LCM error\n");
      return 1;
    }
  }
  return echo.failed ? 1 : 0;
}
