// Copyright aerloc authors.
//
// A calibrated descriptor likelihood (issue 14): the log-likelihood ratio LLR(z) = log p(z | true
// pose) − log p(z | other pose) of the descriptor distance z, measured on training tiles by
// python -m train.calibrate and shipped beside the model (models/likelihood.yaml). The filter
// adds LLR(z) to a particle's log-weight in place of the paper's log((64 − z)/64).
#pragma once

#include <string>
#include <vector>

namespace aerloc {

/// A piecewise-linear LLR(z): knots z (strictly increasing) and values (non-increasing: a
/// larger distance never makes the true pose likelier), constant beyond the end knots.
struct LikelihoodTable {
  std::vector<double> z;
  std::vector<double> log_ratio;
  /// Multiplies the table (0 < exponent ≤ 1). The table is one frame's ratio; consecutive frames
  /// share most of their footprint, so their ratios are far from independent and their product
  /// would count the same evidence many times (python -m train.calibrate writes the value).
  double exponent = 1.0;
  std::string map_model_sha256;  ///< the map model it was calibrated for ("" = unknown)

  bool empty() const { return z.empty(); }
  /// exponent · LLR(z); a NaN z (a distance that could not be computed) gets the lowest value,
  /// the floor.
  double log_ratio_at(double distance) const;
  /// The lowest value (the floor), times the exponent.
  double floor() const { return log_ratio.empty() ? 0.0 : exponent * log_ratio.back(); }
};

/// Checks a table (throws std::invalid_argument naming the problem): at least 2 knots, as many
/// values, all finite, z strictly increasing, values non-increasing, exponent in (0, 1].
void check_likelihood_table(const LikelihoodTable& table);

/// Reads the file train.calibrate writes (format aerloc-likelihood-1: `key: value` lines, lists
/// as [a, b, …]; `#` comments). Throws std::runtime_error with a one-line message naming the file
/// and the problem.
LikelihoodTable read_likelihood_table(const std::string& path);

/// Where a model's table lives: likelihood.yaml in the image model's directory.
std::string likelihood_table_beside(const std::string& model_path);

}  // namespace aerloc
