// Copyright aerloc authors.
//
// aerloc_grid_query GRID X Y YAW [X Y YAW ...]
// Prints, one line per query, the trilinearly interpolated descriptor (space-separated, %.9g)
// or the word `outside` when (X, Y) is off the grid. Used by the Python cross-language test.
// Errors: one line on stderr, exit 1.
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <string>
#include <vector>

#include "aerloc/grid.hpp"

namespace {
bool parse_double(const char* s, double* out) {
  errno = 0;
  char* end = nullptr;
  const double v = std::strtod(s, &end);
  if (end == s || *end != '\0' || errno == ERANGE) return false;
  *out = v;
  return true;
}
}  // namespace

int main(int argc, char** argv) {
  if (argc < 2 || (argc - 2) % 3 != 0 || std::string(argv[1]) == "--help") {
    std::fprintf(stderr, "usage: aerloc_grid_query GRID X Y YAW [X Y YAW ...]\n");
    return 1;
  }
  // Parse every query first, so that a bad number prints nothing but the error.
  std::vector<double> q;
  for (int a = 2; a < argc; ++a) {
    double v;
    if (!parse_double(argv[a], &v)) {
      std::fprintf(stderr, "aerloc_grid_query: bad number '%s' (argument %d)\n", argv[a], a);
      return 1;
    }
    q.push_back(v);
  }
  try {
    const aerloc::DescriptorGrid grid = aerloc::DescriptorGrid::load(argv[1]);
    std::vector<float> d(static_cast<size_t>(grid.dim()));
    for (size_t n = 0; n + 2 < q.size(); n += 3) {
      if (!grid.interpolate(q[n], q[n + 1], q[n + 2], d.data())) {
        std::printf("outside\n");
        continue;
      }
      for (int c = 0; c < grid.dim(); ++c) std::printf(c ? " %.9g" : "%.9g", d[c]);
      std::printf("\n");
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "aerloc_grid_query: %s\n", e.what());
    return 1;
  }
  return 0;
}
