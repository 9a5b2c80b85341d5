// Copyright aerloc authors.
//
// The LCM log walker against logs written byte by byte from the format (lcm-logger's event
// log: big-endian sync word, event number, timestamp, channel length, data length, channel,
// data), and against liblcm's own reader: whatever the walker accepts, liblcm reads whole.
#include <gtest/gtest.h>
#include <lcm/eventlog.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cstdint>
#include <fstream>
#include <random>
#include <string>
#include <vector>

#include "aerloc/lcm_log_check.hpp"

namespace {

using Bytes = std::vector<unsigned char>;

void put_be(Bytes* b, uint64_t v, int bytes) {
  for (int n = bytes - 1; n >= 0; --n) b->push_back(static_cast<unsigned char>(v >> (8 * n)));
}

struct Event {
  int64_t number = 0, timestamp = 0;
  std::string channel = "AERLOC_IMAGE";
  Bytes data = {1, 2, 3};
  uint32_t sync = aerloc::kLcmLogSyncWord;
  int64_t channel_length = -1;  // -1: the true one
  int64_t data_length = -1;
};

void append(Bytes* log, const Event& e) {
  put_be(log, e.sync, 4);
  put_be(log, static_cast<uint64_t>(e.number), 8);
  put_be(log, static_cast<uint64_t>(e.timestamp), 8);
  put_be(log, static_cast<uint64_t>(e.channel_length >= 0 ? e.channel_length : e.channel.size()), 4);
  put_be(log, static_cast<uint64_t>(e.data_length != -1 ? e.data_length : static_cast<int64_t>(e.data.size())), 4);
  log->insert(log->end(), e.channel.begin(), e.channel.end());
  log->insert(log->end(), e.data.begin(), e.data.end());
}

std::string path_of(const std::string& name) { return std::string(AERLOC_TEST_TMP_DIR) + "/lcm_log_check_" + name; }

std::string write(const std::string& name, const Bytes& bytes) {
  const std::string path = path_of(name);
  std::ofstream(path, std::ios::binary).write(reinterpret_cast<const char*>(bytes.data()),
                                              static_cast<std::streamsize>(bytes.size()));
  return path;
}

Bytes good_log(int events, size_t data_bytes = 3) {
  Bytes log;
  for (int n = 0; n < events; ++n) {
    Event e;
    e.number = n;
    e.timestamp = 1000 + n;
    e.data.assign(data_bytes, static_cast<unsigned char>(n));
    append(&log, e);
  }
  return log;
}

// Events liblcm's reader returns before it returns none.
int64_t liblcm_events(const std::string& path) {
  lcm_eventlog_t* log = lcm_eventlog_create(path.c_str(), "r");
  if (log == nullptr) return -1;
  int64_t n = 0;
  while (lcm_eventlog_event_t* e = lcm_eventlog_read_next_event(log)) {
    lcm_eventlog_free_event(e);
    ++n;
  }
  lcm_eventlog_destroy(log);
  return n;
}

TEST(LcmLogCheck, AcceptsAWholeLogAndAgreesWithLiblcm) {
  const Bytes bytes = good_log(3, 100);
  const std::string path = write("good.lcmlog", bytes);
  const aerloc::LcmLogCheck c = aerloc::check_lcm_log(path);
  EXPECT_TRUE(c.ok()) << c.problem;
  EXPECT_EQ(c.events, 3);
  EXPECT_EQ(c.valid_bytes, bytes.size());
  EXPECT_EQ(liblcm_events(path), 3);
}

TEST(LcmLogCheck, AcceptsAnEmptyDataAndTheLongestChannel) {
  Bytes log;
  Event e;
  e.data.clear();
  append(&log, e);
  e.channel.assign(999, 'C');
  append(&log, e);
  const aerloc::LcmLogCheck c = aerloc::check_lcm_log(write("edges.lcmlog", log));
  EXPECT_TRUE(c.ok()) << c.problem;
  EXPECT_EQ(c.events, 2);
}

TEST(LcmLogCheck, FilesThatAreNoLogAreOneLineProblemsNamingThePath) {
  const std::string missing = path_of("missing.lcmlog");
  unlink(missing.c_str());
  EXPECT_NE(aerloc::check_lcm_log(missing).problem.find("cannot read LCM log '" + missing + "'"), std::string::npos);
  EXPECT_NE(aerloc::check_lcm_log(AERLOC_TEST_TMP_DIR).problem.find("Is a directory"), std::string::npos);
  EXPECT_NE(aerloc::check_lcm_log(write("empty.lcmlog", {})).problem.find("is empty"), std::string::npos);
  const std::string text = write("text.lcmlog", Bytes{'h', 'e', 'l', 'l', 'o', ',', ' ', 'n', 'o', 't', ' ', 'a',
                                                      ' ', 'l', 'o', 'g', ' ', 'a', 't', ' ', 'a', 'l', 'l', '.',
                                                      '.', '.', '.', '.', '.', '.'});
  const std::string problem = aerloc::check_lcm_log(text).problem;
  EXPECT_NE(problem.find("is not an LCM log (no event sync word"), std::string::npos) << problem;
  EXPECT_EQ(problem.find('\n'), std::string::npos);
  // Shorter than an event header: still judged by its first four bytes.
  const std::string short_text = write("short_text.lcmlog", Bytes{'h', 'e', 'l', 'l', 'o'});
  EXPECT_NE(aerloc::check_lcm_log(short_text).problem.find("is not an LCM log"), std::string::npos);
}

TEST(LcmLogCheck, AFifoIsRefusedWithoutWaitingForAWriter) {
  const std::string fifo = path_of("fifo.lcmlog");
  unlink(fifo.c_str());
  ASSERT_EQ(mkfifo(fifo.c_str(), 0600), 0);
  EXPECT_NE(aerloc::check_lcm_log(fifo).problem.find("not a regular file"), std::string::npos);
  unlink(fifo.c_str());
}

struct Lie {
  const char* name;
  Event event;
  const char* words;
};

class LcmLogLies : public ::testing::TestWithParam<Lie> {};

// The second event lies; the first is whole and its bytes are the valid prefix.
TEST_P(LcmLogLies, StopAtTheFirstLieAndSayHowToKeepThePrefix) {
  Bytes log = good_log(1);
  const size_t prefix = log.size();
  append(&log, GetParam().event);
  append(&log, Event{});  // a good event after the lie is not reached
  const std::string path = write(std::string(GetParam().name) + ".lcmlog", log);
  const aerloc::LcmLogCheck c = aerloc::check_lcm_log(path);
  ASSERT_FALSE(c.ok());
  EXPECT_EQ(c.events, 1);
  EXPECT_EQ(c.valid_bytes, prefix);
  for (const std::string words : {std::string(GetParam().words), "event 1 at byte " + std::to_string(prefix),
                                  "truncate -s " + std::to_string(prefix), path})
    EXPECT_NE(c.problem.find(words), std::string::npos) << c.problem << " lacks " << words;
  EXPECT_EQ(c.problem.find('\n'), std::string::npos);
}

Event with(void (*change)(Event*)) {
  Event e;
  change(&e);
  return e;
}

INSTANTIATE_TEST_SUITE_P(
    Lies, LcmLogLies,
    ::testing::Values(
        // The crash: a data length beyond the end of the file.
        Lie{"data_past_end", with([](Event* e) { e->data_length = 2147483647; }), "run past the end of the file"},
        Lie{"data_one_past_end", with([](Event* e) { e->data_length = 3 + 12 + 28 + 3 + 1; }), "run past the end"},
        Lie{"negative_data", with([](Event* e) { e->data_length = 0xFFFFFFFF; }), "negative data length -1"},
        Lie{"zero_channel", with([](Event* e) { e->channel_length = 0; }), "channel length 0 outside [1, 999]"},
        Lie{"long_channel", with([](Event* e) { e->channel_length = 1000; }), "channel length 1000 outside"},
        Lie{"negative_channel", with([](Event* e) { e->channel_length = 0x80000000; }), "channel length -2147483648"},
        Lie{"bad_sync", with([](Event* e) { e->sync = 0xEDA1DA02; }), "no event sync word (0xEDA1DA02)"},
        Lie{"negative_number", with([](Event* e) { e->number = -5; }), "negative event number -5"},
        Lie{"negative_time", with([](Event* e) { e->timestamp = -1; }), "negative timestamp -1"},
        Lie{"nul_channel", with([](Event* e) { e->channel = std::string("AER\0LOC", 7); }), "NUL byte"}),
    [](const ::testing::TestParamInfo<Lie>& info) { return std::string(info.param.name); });

TEST(LcmLogCheck, ALieInTheFirstEventHasNoPrefixToKeep) {
  Bytes log;
  Event e;
  e.data_length = 1000;
  append(&log, e);
  const std::string path = write("first_lies.lcmlog", log);
  const aerloc::LcmLogCheck c = aerloc::check_lcm_log(path);
  EXPECT_EQ(c.problem, "LCM log '" + path + "': event 0 at byte 0: channel length 12 + data length 1000 run past "
                       "the end of the file (15 bytes left)");
  EXPECT_EQ(c.events, 0);
}

TEST(LcmLogCheck, EveryTruncationStopsAtTheLastWholeEvent) {
  const Bytes log = good_log(3, 20);
  const size_t event_bytes = log.size() / 3;
  for (size_t n = 1; n <= log.size(); ++n) {
    const Bytes cut(log.begin(), log.begin() + static_cast<long>(n));
    const aerloc::LcmLogCheck c = aerloc::check_lcm_log(write("cut.lcmlog", cut));
    EXPECT_EQ(c.ok(), n % event_bytes == 0) << n << ": " << c.problem;
    EXPECT_EQ(c.valid_bytes, n / event_bytes * event_bytes) << n;
    EXPECT_EQ(c.events, static_cast<int64_t>(n / event_bytes)) << n;
  }
}

// Random corruption of a log: the walker never claims bytes the file does not have, and what it
// accepts liblcm reads as exactly as many whole events (liblcm 1.3 crashes on some of the rest).
TEST(LcmLogCheck, WhatItAcceptsLiblcmReadsWhole) {
  std::mt19937 rng(7);
  const Bytes log = good_log(4, 12);
  int accepted = 0;
  for (int trial = 0; trial < 600; ++trial) {
    Bytes bad = log;
    const int flips = 1 + static_cast<int>(rng() % 4);
    for (int f = 0; f < flips; ++f) bad[rng() % bad.size()] = static_cast<unsigned char>(rng());
    const std::string path = write("random.lcmlog", bad);
    const aerloc::LcmLogCheck c = aerloc::check_lcm_log(path);
    ASSERT_LE(c.valid_bytes, bad.size());
    if (c.ok()) {
      ++accepted;
      ASSERT_EQ(liblcm_events(path), c.events) << "trial " << trial;
    }
  }
  EXPECT_GT(accepted, 30);  // flips in channels and data are harmless and accepted
}

}  // namespace
