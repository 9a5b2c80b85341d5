// Copyright aerloc authors.
#include "aerloc/likelihood.hpp"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <limits>
#include <sstream>
#include <stdexcept>

namespace aerloc {

double LikelihoodTable::log_ratio_at(double distance) const {
  if (z.empty()) return 0.0;
  if (!(distance == distance)) return floor();  // NaN
  if (distance <= z.front()) return exponent * log_ratio.front();
  if (distance >= z.back()) return floor();
  const size_t hi = static_cast<size_t>(std::upper_bound(z.begin(), z.end(), distance) - z.begin());
  const size_t lo = hi - 1;
  const double t = (distance - z[lo]) / (z[hi] - z[lo]);
  return exponent * (log_ratio[lo] + t * (log_ratio[hi] - log_ratio[lo]));
}

void check_likelihood_table(const LikelihoodTable& t) {
  if (t.z.size() < 2 || t.z.size() != t.log_ratio.size())
    throw std::invalid_argument("likelihood table needs at least 2 knots and one value per knot");
  if (!(t.exponent > 0.0 && t.exponent <= 1.0))
    throw std::invalid_argument("likelihood table's exponent must be in (0, 1]");
  for (size_t i = 0; i < t.z.size(); ++i) {
    if (!std::isfinite(t.z[i]) || !std::isfinite(t.log_ratio[i]))
      throw std::invalid_argument("likelihood table has a non-finite entry");
    if (i > 0 && !(t.z[i] > t.z[i - 1])) throw std::invalid_argument("likelihood table's z must increase");
    if (i > 0 && t.log_ratio[i] > t.log_ratio[i - 1])
      throw std::invalid_argument("likelihood table's log_likelihood_ratio must not increase with z");
  }
}

namespace {

std::string trim(const std::string& s) {
  const size_t a = s.find_first_not_of(" \t\r");
  if (a == std::string::npos) return "";
  return s.substr(a, s.find_last_not_of(" \t\r") - a + 1);
}

std::vector<double> parse_list(const std::string& value, const std::string& where) {
  if (value.size() < 2 || value.front() != '[' || value.back() != ']')
    throw std::runtime_error(where + ": expected a list [a, b, ...]");
  std::vector<double> out;
  std::stringstream items(value.substr(1, value.size() - 2));
  std::string item;
  while (std::getline(items, item, ',')) {
    item = trim(item);
    char* end = nullptr;
    const double v = std::strtod(item.c_str(), &end);
    if (item.empty() || end != item.c_str() + item.size())
      throw std::runtime_error(where + ": '" + item + "' is not a number");
    out.push_back(v);
  }
  return out;
}

}  // namespace

LikelihoodTable read_likelihood_table(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error("cannot read likelihood table '" + path + "'");
  LikelihoodTable t;
  std::string line, format;
  int number = 0;
  while (std::getline(in, line)) {
    ++number;
    const std::string text = trim(line.substr(0, line.find('#')));
    if (text.empty()) continue;
    const size_t colon = text.find(':');
    if (colon == std::string::npos)
      throw std::runtime_error(path + ":" + std::to_string(number) + ": expected 'key: value'");
    const std::string key = trim(text.substr(0, colon)), value = trim(text.substr(colon + 1));
    const std::string where = path + ":" + std::to_string(number);
    if (key == "format") format = value;
    else if (key == "map_model_sha256") t.map_model_sha256 = value;
    else if (key == "exponent") t.exponent = parse_list("[" + value + "]", where).at(0);
    else if (key == "z") t.z = parse_list(value, where);
    else if (key == "log_likelihood_ratio") t.log_ratio = parse_list(value, where);
  }
  if (format != "aerloc-likelihood-1")
    throw std::runtime_error(path + ": not an aerloc likelihood table (format '" + format +
                             "', expected aerloc-likelihood-1)");
  try {
    check_likelihood_table(t);
  } catch (const std::invalid_argument& e) {
    throw std::runtime_error(path + ": " + e.what());
  }
  return t;
}

std::string likelihood_table_beside(const std::string& model_path) {
  const size_t slash = model_path.find_last_of('/');
  return (slash == std::string::npos ? std::string(".") : model_path.substr(0, slash)) + "/likelihood.yaml";
}

}  // namespace aerloc
