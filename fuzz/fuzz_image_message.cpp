// Copyright aerloc authors.
//
// libFuzzer target: the node's untrusted-input path for one LCM message on the image channel
// (cpp/node/image_message.hpp: decode + validation + conversion, exactly what aerloc_node
// runs), then a localiser step on what passes, with the tiny test ONNX model and a small
// random descriptor grid, then the node's output checks (docs/reliability.md).
//
// Inputs are whole LCM message bodies (fingerprint first). The corpus holds valid messages,
// so mutations explore the fields; the fuzzer also finds its way to the fingerprint.
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <memory>
#include <random>
#include <stdexcept>
#include <string>

#include "aerloc/georeference.hpp"
#include "aerloc/localiser.hpp"
#include "image_message.hpp"
#include "output_invariants.hpp"

namespace {

aerloc::Localiser& localiser() {
  static std::unique_ptr<aerloc::Localiser> loc = [] {
    std::mt19937 rng(1);
    std::normal_distribution<float> n(0.f, 8.f);
    std::vector<float> data(5 * 5 * 8 * 16);
    for (float& v : data) v = n(rng);
    auto grid = std::make_shared<const aerloc::DescriptorGrid>(
        5, 5, 8, 16, std::array<double, 6>{583000.0, 20.0, 0.0, 4507000.0, 0.0, -20.0}, data, 115.2,
        32.0, 64, "EPSG:32618");
    aerloc::LocaliserParams p;
    p.embedder.model_path = AERLOC_TINY_MODEL;
    p.filter.initial_particles = 300;
    p.filter.min_particles = 100;
    return std::make_unique<aerloc::Localiser>(p, grid);
  }();
  return *loc;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static aerloc::image_t msg;
  static cv::Mat frame;
  static int64_t utime = 0;
  aerloc_node::ImageLimits limits;
  limits.max_pixels = 256 * 256;  // keep each run fast; the limit itself is what is tested
#ifdef AERLOC_FUZZ_RAW_LCM_DECODE
  // Only to demonstrate the lcm-gen decoder finding (docs/reliability.md): no size pre-check.
  if (msg.decode(data, 0, static_cast<int>(size)) < 0) return 0;
#else
  if (!aerloc_node::decode_image(data, size, &msg).empty()) return 0;
#endif
  if (!aerloc_node::image_to_mat(msg, &frame, limits).empty()) return 0;
  // The localiser must take any frame that passed validation without throwing, and what the
  // node would publish must keep its invariants (output_invariants.hpp).
  aerloc::Localiser& loc = localiser();
  const double mpp = aerloc_node::stated_scale(msg.metres_per_pixel, msg.width, msg.height, loc.footprint_m())
                         .metres_per_pixel;
  const aerloc::LocaliserResult r = loc.step(frame, mpp, ++utime);
  static const aerloc::Georeference geo(loc.grid().crs());
  const aerloc::pose_t pose = aerloc_node::checked_pose(r.estimate, r.utime, loc.grid().bounds(), geo).message;
  const double fields[] = {pose.latitude, pose.longitude, pose.x, pose.y, pose.yaw, pose.effective_particles};
  for (const double v : fields)
    if (!std::isfinite(v)) std::abort();
  for (const auto& row : pose.covariance)
    for (const double v : row)
      if (!std::isfinite(v)) std::abort();
  if (std::fabs(pose.latitude) > 90.0 || std::fabs(pose.longitude) > 180.0) std::abort();
  return 0;
}
