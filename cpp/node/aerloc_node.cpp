// Copyright aerloc authors.
//
// aerloc_node: the LCM adapter around aerloc::Localiser. Subscribes to camera frames
// (aerloc.image_t), publishes one aerloc.pose_t, aerloc.odometry_t and aerloc.status_t per
// processed frame (and, with --particles-channel, an aerloc.particles_t). With --camera, frames
// are rectified to nadir first (aerloc.attitude_t gives roll, pitch and height; docs/camera.md).
// All the localisation logic lives in aerloc_core, the LCM side in the node library
// (aerloc_node_lib: options.hpp, startup.hpp, node.hpp); this file only wires them together.
#include <csignal>
#include <cstdio>
#include <string>

#include "node.hpp"
#include "options.hpp"
#include "startup.hpp"

int main(int argc, char** argv) {
  // A log line written to a pipe whose reader has gone must fail, not kill the node.
  std::signal(SIGPIPE, SIG_IGN);
  const aerloc_node::ParsedOptions parsed = aerloc_node::parse_options(argc, argv);
  if (parsed.help) {
    std::fputs(aerloc_node::help_text().c_str(), stdout);
    return 0;
  }
  if (!parsed.error.empty()) {
    std::fprintf(stderr, "aerloc_node: %s (see aerloc_node --help)\n", parsed.error.c_str());
    return 2;
  }
  aerloc_node::LoadedNode loaded;
  if (const std::string problem = aerloc_node::load_node(parsed.options, &loaded); !problem.empty()) {
    std::fprintf(stderr, "aerloc_node: %s\n", problem.c_str());
    return 1;
  }
  return aerloc_node::run(parsed.options, loaded);
}
