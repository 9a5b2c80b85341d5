// Copyright aerloc authors.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <string>

#include "aerloc/likelihood.hpp"

namespace {
std::string write(const std::string& name, const std::string& text) {
  const std::string path = std::string(AERLOC_TEST_TMP_DIR) + "/" + name;
  std::ofstream(path) << text;
  return path;
}
}  // namespace

TEST(LikelihoodTable, PiecewiseLinearAndConstantBeyondTheKnots) {
  aerloc::LikelihoodTable t;
  t.z = {2.0, 4.0, 8.0};
  t.log_ratio = {2.0, 0.0, -2.0};
  aerloc::check_likelihood_table(t);
  EXPECT_DOUBLE_EQ(t.log_ratio_at(0.0), 2.0);
  EXPECT_DOUBLE_EQ(t.log_ratio_at(3.0), 1.0);
  EXPECT_DOUBLE_EQ(t.log_ratio_at(4.0), 0.0);
  EXPECT_DOUBLE_EQ(t.log_ratio_at(7.0), -1.5);
  EXPECT_DOUBLE_EQ(t.log_ratio_at(100.0), -2.0);
  EXPECT_DOUBLE_EQ(t.log_ratio_at(std::nan("")), -2.0);  // unknown distance: the floor
  EXPECT_DOUBLE_EQ(t.log_ratio_at(INFINITY), -2.0);
  EXPECT_DOUBLE_EQ(t.floor(), -2.0);
  t.exponent = 0.25;  // the whole table scaled
  EXPECT_DOUBLE_EQ(t.log_ratio_at(3.0), 0.25);
  EXPECT_DOUBLE_EQ(t.log_ratio_at(0.0), 0.5);
  EXPECT_DOUBLE_EQ(t.log_ratio_at(100.0), -0.5);
  EXPECT_DOUBLE_EQ(t.floor(), -0.5);
}

TEST(LikelihoodTable, ChecksRefuseMalformedTables) {
  aerloc::LikelihoodTable t;
  t.z = {1.0};
  t.log_ratio = {0.0};
  EXPECT_THROW(aerloc::check_likelihood_table(t), std::invalid_argument);
  t.z = {1.0, 1.0};
  t.log_ratio = {0.0, -1.0};
  EXPECT_THROW(aerloc::check_likelihood_table(t), std::invalid_argument);
  t.z = {1.0, 2.0};
  t.log_ratio = {0.0, 1.0};
  EXPECT_THROW(aerloc::check_likelihood_table(t), std::invalid_argument);
  t.log_ratio = {0.0, std::nan("")};
  EXPECT_THROW(aerloc::check_likelihood_table(t), std::invalid_argument);
  t.log_ratio = {0.0, -1.0};
  t.exponent = 0.0;
  EXPECT_THROW(aerloc::check_likelihood_table(t), std::invalid_argument);
}

TEST(LikelihoodTable, ReadsTheCalibrationFile) {
  const std::string path = write("likelihood_ok.yaml",
                                 "# comment\nformat: aerloc-likelihood-1\nmap_model_sha256: abc\nfloor: -1.0\n"
                                 "exponent: 0.5\nz: [0.5, 1.5, 2.5]\nlog_likelihood_ratio: [1.0, 0.25, -1.0]  # trailing\n");
  const aerloc::LikelihoodTable t = aerloc::read_likelihood_table(path);
  ASSERT_EQ(t.z.size(), 3u);
  EXPECT_DOUBLE_EQ(t.z[1], 1.5);
  EXPECT_DOUBLE_EQ(t.log_ratio[1], 0.25);
  EXPECT_EQ(t.map_model_sha256, "abc");
  EXPECT_DOUBLE_EQ(t.exponent, 0.5);
}

TEST(LikelihoodTable, BadFilesGiveOneLineErrorsNamingTheFile) {
  auto message = [](const std::string& path) {
    try {
      aerloc::read_likelihood_table(path);
    } catch (const std::runtime_error& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_NE(message("/nonexistent/likelihood.yaml").find("cannot read"), std::string::npos);
  const std::string other = write("likelihood_other.yaml", "format: something-else\nz: [0, 1]\n");
  EXPECT_NE(message(other).find("not an aerloc likelihood table"), std::string::npos);
  const std::string word = write("likelihood_word.yaml", "format: aerloc-likelihood-1\nz: [0, x]\n");
  EXPECT_NE(message(word).find("'x' is not a number"), std::string::npos);
  const std::string rising = write("likelihood_rising.yaml",
                                   "format: aerloc-likelihood-1\nz: [0, 1]\nlog_likelihood_ratio: [0, 2]\n");
  EXPECT_NE(message(rising).find(rising), std::string::npos);
  EXPECT_NE(message(rising).find("must not increase"), std::string::npos);
  for (const std::string& m : {message(other), message(word), message(rising)})
    EXPECT_EQ(m.find('\n'), std::string::npos);
}
