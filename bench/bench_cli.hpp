// Copyright aerloc authors.
//
// Command-line errors and numeric options of the benchmarks: one-line message naming the program
// and the option, exit 2 for bad usage.
#pragma once

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>

namespace aerloc_bench {

struct Cli {
  const char* program;

  [[noreturn]] void fail(const std::string& what, int code) const {
    std::fprintf(stderr, "%s: %s\n", program, what.c_str());
    std::exit(code);
  }

  /// A number in [min, max] (an integer if `integer`), or exit 2 naming the option.
  double number(const std::string& option, const char* text, double min, double max,
                bool integer = false) const {
    errno = 0;
    char* end = nullptr;
    const double v = std::strtod(text, &end);
    if (end == text || *end != '\0' || errno == ERANGE || !(v >= min && v <= max) ||
        (integer && v != std::floor(v))) {
      char range[96];
      std::snprintf(range, sizeof range, "%s in [%g, %g]", integer ? "an integer" : "a number", min, max);
      fail("bad value '" + std::string(text) + "' for " + option + " (need " + range + ")", 2);
    }
    return v;
  }

  int count(const std::string& option, const char* text, int min, int max) const {
    return static_cast<int>(number(option, text, min, max, true));
  }
};

}  // namespace aerloc_bench
