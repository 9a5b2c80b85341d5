// Copyright aerloc authors.
//
// cpp/node/output_log.hpp: offline mode's output log destroys nothing and appears only whole.
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cstdio>
#include <fstream>
#include <string>

#include "output_log.hpp"
#include "test_util.hpp"

namespace {

using aerloc_test::tmp_path;

bool exists(const std::string& path) {
  struct stat s {};
  return lstat(path.c_str(), &s) == 0;
}

std::string contents(const std::string& path) {
  std::ifstream in(path);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

TEST(LogOutProblem, NewAndRegularFilesAreFine) {
  const std::string out = tmp_path("output_log_regular.lcmlog");
  std::remove(out.c_str());
  EXPECT_EQ(aerloc_node::log_out_problem(out, {}), "");
  std::ofstream(out) << "old";
  EXPECT_EQ(aerloc_node::log_out_problem(out, {{"--log-in", tmp_path("output_log_other")}}), "");
}

TEST(LogOutProblem, AnInputByAnyNameIsRefused) {
  const std::string in = tmp_path("output_log_in.lcmlog"), link = tmp_path("output_log_hardlink.lcmlog");
  std::ofstream(in) << "input";
  std::remove(link.c_str());
  ASSERT_EQ(::link(in.c_str(), link.c_str()), 0);
  const std::string p = aerloc_node::log_out_problem(link, {{"--grid", ""}, {"--log-in", in}});
  EXPECT_NE(p.find("is the same file as --log-in"), std::string::npos) << p;
}

TEST(LogOutProblem, WhatIsNotARegularFileIsRefused) {
  EXPECT_NE(aerloc_node::log_out_problem(AERLOC_TEST_TMP_DIR, {}).find("exists and is a directory"), std::string::npos);
  EXPECT_NE(aerloc_node::log_out_problem("/dev/null", {}).find("exists and is a device"), std::string::npos);
  const std::string link = tmp_path("output_log_symlink");
  std::remove(link.c_str());
  ASSERT_EQ(symlink("/nonexistent", link.c_str()), 0);
  EXPECT_NE(aerloc_node::log_out_problem(link, {}).find("a symbolic link"), std::string::npos);
}

TEST(PartialFile, CommitRenamesOverTheDestination) {
  const std::string out = tmp_path("output_log_commit.lcmlog");
  std::ofstream(out) << "old";
  std::string partial_path;
  {
    aerloc_node::PartialFile partial(out);
    ASSERT_EQ(partial.problem(), "");
    partial_path = partial.path();
    EXPECT_EQ(partial_path, out + ".partial." + std::to_string(getpid()));
    std::ofstream(partial_path) << "new";
    EXPECT_EQ(contents(out), "old");  // untouched until committed
    EXPECT_EQ(partial.commit(), "");
  }
  EXPECT_EQ(contents(out), "new");
  EXPECT_FALSE(exists(partial_path));
}

TEST(PartialFile, AbandonedIsRemovedKeptIsLeft) {
  const std::string out = tmp_path("output_log_abandoned.lcmlog");
  std::remove(out.c_str());
  std::string abandoned;
  {
    aerloc_node::PartialFile partial(out);
    abandoned = partial.path();
    EXPECT_TRUE(exists(abandoned));
  }
  EXPECT_FALSE(exists(abandoned));
  EXPECT_FALSE(exists(out));
  std::string kept;
  {
    aerloc_node::PartialFile partial(out);
    kept = partial.path();
    partial.keep();
  }
  EXPECT_TRUE(exists(kept));
  EXPECT_FALSE(exists(out));
  std::remove(kept.c_str());
}

TEST(PartialFile, AnUnwritablePlaceIsAOneLineProblem) {
  aerloc_node::PartialFile partial("/nonexistent/dir/out.lcmlog");
  EXPECT_NE(partial.problem().find("cannot write LCM log '/nonexistent/dir/out.lcmlog'"), std::string::npos);
  EXPECT_EQ(partial.problem().find('\n'), std::string::npos);
}

TEST(PartialFile, ALinkAtTheTemporaryNameIsNotWrittenThrough) {
  const std::string out = tmp_path("output_log_linked.lcmlog");
  const std::string temporary = out + ".partial." + std::to_string(getpid());
  const std::string target = tmp_path("output_log_link_target");
  std::ofstream(target) << "precious";
  std::remove(temporary.c_str());
  ASSERT_EQ(symlink(target.c_str(), temporary.c_str()), 0);
  {
    aerloc_node::PartialFile partial(out);
    EXPECT_NE(partial.problem(), "");
  }
  EXPECT_EQ(contents(target), "precious");
  std::remove(temporary.c_str());
}

}  // namespace
