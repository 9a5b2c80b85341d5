// Copyright aerloc authors.
//
// cpp/node/options.hpp: argv → NodeOptions, the refusals, and the help text's defaults.
#include <gtest/gtest.h>

#include <initializer_list>
#include <string>
#include <vector>

#include "options.hpp"

namespace {

using aerloc_node::ParsedOptions;
constexpr double kDegree = 3.14159265358979323846 / 180.0;

ParsedOptions parse(std::initializer_list<const char*> arguments) {
  std::vector<const char*> argv{"aerloc_node"};
  argv.insert(argv.end(), arguments);
  return aerloc_node::parse_options(static_cast<int>(argv.size()), argv.data());
}

// The refusal of `arguments`, which must say every one of `words`.
void expect_refused(std::initializer_list<const char*> arguments, std::initializer_list<const char*> words) {
  const ParsedOptions p = parse(arguments);
  ASSERT_FALSE(p.error.empty());
  EXPECT_FALSE(p.help);
  EXPECT_EQ(p.error.find('\n'), std::string::npos) << p.error;
  for (const char* w : words) EXPECT_NE(p.error.find(w), std::string::npos) << p.error << " lacks " << w;
}

TEST(ParseOptions, GridAloneGivesTheLibraryDefaults) {
  const ParsedOptions p = parse({"--grid", "g.bin"});
  ASSERT_EQ(p.error, "");
  const aerloc_node::NodeOptions& o = p.options;
  EXPECT_EQ(o.grid, "g.bin");
  EXPECT_FALSE(o.offline());
  EXPECT_EQ(o.image_channel, "AERLOC_IMAGE");
  EXPECT_EQ(o.particles_channel, "");
  EXPECT_EQ(o.particles_max, 500);
  const aerloc::LocaliserParams d;
  EXPECT_EQ(o.localiser.filter.initial_particles, d.filter.initial_particles);
  EXPECT_EQ(o.localiser.filter.seed, d.filter.seed);
  EXPECT_EQ(o.localiser.measurement_kind, aerloc::MeasurementKind::kEmbedding);
}

TEST(ParseOptions, ValuesReachTheirParameters) {
  const ParsedOptions p = parse({"--grid", "g.bin", "--particles", "3000", "--min-particles", "300", "--sigma-yaw",
                                 "90", "--sharpness", "2.5", "--seed", "18446744073709551615", "--odometry", "flow",
                                 "--measurement", "brief", "--terrain-map", "t.tmap", "--recovery", "off",
                                 "--particles-channel", "CLOUD", "--particles-max", "7", "--process-all"});
  ASSERT_EQ(p.error, "");
  const aerloc::LocaliserParams& l = p.options.localiser;
  EXPECT_EQ(l.filter.initial_particles, 3000);
  EXPECT_EQ(l.filter.kld.max_particles, 3000);  // --particles is also KLD's maximum
  EXPECT_EQ(l.filter.min_particles, 300);
  EXPECT_EQ(l.filter.kld.min_particles, 300);
  EXPECT_NEAR(l.motion.sigma_yaw_rad, 3.14159265358979323846 / 2, 1e-12);
  // The exponent of whichever measurement model is chosen.
  EXPECT_EQ(l.measurement.sharpness, 2.5);
  EXPECT_EQ(l.brief.sharpness, 2.5);
  EXPECT_EQ(l.class_counts.sharpness, 2.5);
  EXPECT_EQ(l.filter.seed, 18446744073709551615ULL);
  EXPECT_EQ(l.odometry_kind, aerloc::OdometryKind::kFlow);
  EXPECT_EQ(l.measurement_kind, aerloc::MeasurementKind::kBrief);
  EXPECT_FALSE(l.filter.recovery.enabled);
  EXPECT_EQ(p.options.terrain_map, "t.tmap");
  EXPECT_EQ(p.options.particles_channel, "CLOUD");
  EXPECT_EQ(p.options.particles_max, 7);
  EXPECT_TRUE(p.options.process_all);
}

TEST(ParseOptions, HelpEndsTheParseUnlessAnErrorCameFirst) {
  EXPECT_TRUE(parse({"--help", "--bogus"}).help);
  EXPECT_TRUE(parse({"-h"}).help);
  const ParsedOptions p = parse({"--bogus", "--help"});
  EXPECT_FALSE(p.help);
  EXPECT_NE(p.error.find("unknown option '--bogus'"), std::string::npos);
}

TEST(ParseOptions, BadValuesAreRefusedNamingTheOptionAndRange) {
  expect_refused({"--grid", "g", "--particles", "12a"}, {"'12a'", "--particles", "[1, 10000000]"});
  expect_refused({"--grid", "g", "--max-images", "-1"}, {"--max-images"});
  expect_refused({"--grid", "g", "--resample-threshold", "nan"}, {"--resample-threshold"});
  expect_refused({"--grid", "g", "--seed", "-3"}, {"--seed", "non-negative"});
  expect_refused({"--grid", "g", "--measurement", "sonar"}, {"--measurement", "sonar"});
  expect_refused({"--grid", "g", "--odometry", "gps"}, {"--odometry"});
  expect_refused({"--grid", "g", "--likelihood", "auto"}, {"--likelihood"});
  expect_refused({"--grid"}, {"--grid needs a value"});
  expect_refused({}, {"missing required option --grid"});
}

TEST(ParseOptions, OdometryViewsOfRefusedFramesCanBeTurnedOff) {
  ParsedOptions p = parse({"--grid", "g", "--camera", "c.yaml"});
  ASSERT_EQ(p.error, "");
  EXPECT_DOUBLE_EQ(p.options.odometry_max_tilt_deg * kDegree, aerloc::NadirRectifierParams{}.odometry_max_tilt_rad);
  p = parse({"--grid", "g", "--camera", "c.yaml", "--odometry-max-tilt-deg", "0"});
  ASSERT_EQ(p.error, "");
  EXPECT_EQ(p.options.odometry_max_tilt_deg, 0.0);
}

TEST(ParseOptions, AttitudeFromTheFramesIsOnUnlessTurnedOff) {
  ParsedOptions p = parse({"--grid", "g", "--camera", "c.yaml"});
  ASSERT_EQ(p.error, "");
  EXPECT_TRUE(p.options.visual_attitude);
  p = parse({"--grid", "g", "--camera", "c.yaml", "--visual-attitude", "off"});
  ASSERT_EQ(p.error, "");
  EXPECT_FALSE(p.options.visual_attitude);
  expect_refused({"--grid", "g", "--visual-attitude", "on"}, {"need --camera"});
  expect_refused({"--grid", "g", "--camera", "c.yaml", "--visual-attitude", "yes"}, {"--visual-attitude"});
  EXPECT_NE(aerloc_node::help_text().find("if level (default on)"), std::string::npos);
}

TEST(ParseOptions, HeadingInputOptions) {
  ParsedOptions p = parse({"--grid", "g"});
  ASSERT_EQ(p.error, "");
  EXPECT_EQ(p.options.heading_channel, "AERLOC_HEADING");
  EXPECT_EQ(p.options.heading_max_age_ms, 200.0);
  EXPECT_EQ(p.options.localiser.heading.flat_sigmas, aerloc::HeadingModelParams{}.flat_sigmas);
  p = parse({"--grid", "g", "--heading-channel", "H", "--heading-max-age-ms", "80", "--heading-flat-sigmas", "0"});
  ASSERT_EQ(p.error, "");
  EXPECT_EQ(p.options.heading_channel, "H");
  EXPECT_EQ(p.options.heading_max_age_ms, 80.0);
  EXPECT_EQ(p.options.localiser.heading.flat_sigmas, 0.0);
  expect_refused({"--grid", "g", "--heading-channel", "AERLOC_IMAGE"}, {"--heading-channel must differ"});
  expect_refused({"--grid", "g", "--heading-channel", "AERLOC_PRIOR"}, {"--heading-channel must differ"});
  expect_refused({"--grid", "g", "--heading-flat-sigmas", "-1"}, {"--heading-flat-sigmas"});
  expect_refused({"--grid", "g", "--heading-channel", ""}, {"channel names must not be empty"});
  EXPECT_NE(aerloc_node::help_text().find("--heading-channel NAME"), std::string::npos);
}

TEST(ParseOptions, InconsistentCombinationsAreRefused) {
  expect_refused({"--grid", "g", "--measurement", "brief"}, {"--terrain-map"});
  expect_refused({"--grid", "g", "--terrain-map", "t"}, {"--terrain-map is used only"});
  expect_refused({"--grid", "g", "--recovery-alpha-slow", "0.5", "--recovery-alpha-fast", "0.4"},
                 {"--recovery-alpha-slow must be below"});
  expect_refused({"--grid", "g", "--log-in", "a"}, {"--log-in and --log-out go together"});
  expect_refused({"--grid", "g", "--log-in", "a", "--log-out", "b", "--lcm-url", "memq://"}, {"--lcm-url"});
  expect_refused({"--grid", "g", "--log-in", "a?b", "--log-out", "b"}, {"must not contain '?'"});
  expect_refused({"--grid", "g", "--pose-channel", ""}, {"channel names must not be empty"});
  expect_refused({"--grid", "g", "--max-tilt-deg", "10"}, {"need --camera"});
  expect_refused({"--grid", "g", "--odometry-max-tilt-deg", "40"}, {"need --camera"});
  expect_refused({"--grid", "g", "--camera", "c.yaml", "--odometry-max-tilt-deg", "90"}, {"--odometry-max-tilt-deg"});
  expect_refused({"--grid", "g", "--camera", "c.yaml", "--attitude-channel", "AERLOC_IMAGE"},
                 {"--attitude-channel must differ"});
}

TEST(ParseOptions, ParticleCloudOptionsAreChecked) {
  expect_refused({"--grid", "g", "--particles-channel", "C", "--particles-max", "0"}, {"--particles-max", "[1,"});
  expect_refused({"--grid", "g", "--particles-channel", "C", "--particles-max", "x"}, {"--particles-max"});
  expect_refused({"--grid", "g", "--particles-max", "10"}, {"--particles-max needs --particles-channel"});
  expect_refused({"--grid", "g", "--particles-channel", ""}, {"channel names must not be empty"});
}

TEST(HelpText, DocumentsEveryOptionWithTheStructDefaults) {
  const std::string help = aerloc_node::help_text();
  for (const char* option : {"--grid", "--model", "--max-images", "--log-in", "--log-out", "--particles ",
                             "--particles-channel", "--particles-max", "--seed", "--camera", "--recovery-tolerance",
                             "--recovery-doubt-tolerance"})
    EXPECT_NE(help.find(option), std::string::npos) << option;
  const aerloc::LocaliserParams d;
  EXPECT_NE(help.find("(default " + std::to_string(d.filter.initial_particles) + ")"), std::string::npos);
  EXPECT_NE(help.find("(default 500)"), std::string::npos);  // --particles-max
  EXPECT_NE(help.find(aerloc_node::kDefaultLcmUrl), std::string::npos);
}

}  // namespace

namespace {

TEST(ParseOptions, PriorIsParsedAndChecked) {
  const ParsedOptions p = parse({"--grid", "g", "--prior", "40.5,-74.25,150,90,10", "--prior-channel", "FIX"});
  ASSERT_EQ(p.error, "");
  ASSERT_TRUE(p.options.prior);
  EXPECT_EQ(p.options.prior->radius_m, 150.0);
  EXPECT_TRUE(p.options.prior->has_yaw);
  EXPECT_EQ(p.options.prior_channel, "FIX");
  EXPECT_FALSE(parse({"--grid", "g"}).options.prior);
  EXPECT_EQ(parse({"--grid", "g"}).options.prior_channel, "AERLOC_PRIOR");
  expect_refused({"--grid", "g", "--prior", "40.5,-74.25"}, {"--prior", "3 or 5 numbers"});
  expect_refused({"--grid", "g", "--prior", "40.5,-74.25,0"}, {"--prior", "radius"});
  expect_refused({"--grid", "g", "--prior", "95,-74.25,10"}, {"--prior", "latitude"});
  expect_refused({"--grid", "g", "--prior-channel", "AERLOC_IMAGE"}, {"--prior-channel must differ"});
  expect_refused({"--grid", "g", "--prior-channel", ""}, {"channel names must not be empty"});
}

}  // namespace

namespace {

TEST(ParseOptions, InitialisationIsParsedAndChecked) {
  using aerloc::GlobalInitialisation;
  // The embedding's default is retrieval; the second paper's measurements cannot search the
  // grid and start uniformly unless told otherwise (which is refused).
  EXPECT_EQ(parse({"--grid", "g"}).options.localiser.global_initialisation, GlobalInitialisation::kRetrieval);
  EXPECT_EQ(parse({"--grid", "g", "--init", "uniform"}).options.localiser.global_initialisation,
            GlobalInitialisation::kUniform);
  const ParsedOptions brief = parse({"--grid", "g", "--measurement", "brief", "--terrain-map", "t"});
  ASSERT_TRUE(brief.error.empty()) << brief.error;
  EXPECT_EQ(brief.options.localiser.global_initialisation, GlobalInitialisation::kUniform);
  EXPECT_EQ(brief.options.localiser.recovery_injection, aerloc::RecoveryInjection::kUniform);
  const ParsedOptions p =
      parse({"--grid", "g", "--init", "retrieval", "--retrieval-share", "0.02", "--retrieval-uniform", "0.3"});
  ASSERT_TRUE(p.error.empty()) << p.error;
  EXPECT_EQ(p.options.localiser.global_initialisation, GlobalInitialisation::kRetrieval);
  EXPECT_DOUBLE_EQ(p.options.localiser.retrieval.share_of_entries, 0.02);
  EXPECT_DOUBLE_EQ(p.options.localiser.retrieval.uniform_share, 0.3);
  expect_refused({"--grid", "g", "--init", "gps"}, {"--init", "uniform or retrieval"});
  expect_refused({"--grid", "g", "--retrieval-uniform", "1.5"}, {"--retrieval-uniform"});
  expect_refused({"--grid", "g", "--retrieval-share", "0"}, {"--retrieval-share"});
  expect_refused({"--grid", "g", "--init", "retrieval", "--measurement", "brief", "--terrain-map", "t"},
                 {"--init retrieval needs --measurement embedding"});
  EXPECT_NE(aerloc_node::help_text().find("--init uniform|retrieval"), std::string::npos);
  EXPECT_EQ(parse({"--grid", "g", "--recovery-injection", "retrieval"}).options.localiser.recovery_injection,
            aerloc::RecoveryInjection::kRetrieval);
  EXPECT_EQ(parse({"--grid", "g"}).options.localiser.recovery_injection, aerloc::RecoveryInjection::kRetrieval);
  EXPECT_EQ(parse({"--grid", "g", "--recovery-injection", "uniform"}).options.localiser.recovery_injection,
            aerloc::RecoveryInjection::kUniform);
  expect_refused({"--grid", "g", "--recovery-injection", "gps"}, {"--recovery-injection", "uniform or retrieval"});
  expect_refused({"--grid", "g", "--recovery-injection", "retrieval", "--measurement", "brief", "--terrain-map", "t"},
                 {"--recovery-injection retrieval needs --measurement embedding"});
  EXPECT_DOUBLE_EQ(parse({"--grid", "g", "--retrieval-search", "0.05"}).options.localiser.search.share, 0.05);
  expect_refused({"--grid", "g", "--retrieval-search", "1.5"}, {"--retrieval-search"});
  expect_refused({"--grid", "g", "--retrieval-search", "0.05", "--measurement", "brief", "--terrain-map", "t"},
                 {"--retrieval-search needs --measurement embedding"});
}

TEST(ParseOptions, ConfidenceAlphaIsParsedAndChecked) {
  EXPECT_DOUBLE_EQ(parse({"--grid", "g", "--confidence-alpha", "0.3"}).options.localiser.confidence.alpha, 0.3);
  expect_refused({"--grid", "g", "--confidence-alpha", "0"}, {"--confidence-alpha"});
  expect_refused({"--grid", "g", "--confidence-alpha", "1.5"}, {"--confidence-alpha"});
  EXPECT_TRUE(parse({"--grid", "g"}).options.localiser.confidence.frame_above_floor);
  EXPECT_FALSE(parse({"--grid", "g", "--confidence-frame-floor", "off"}).options.localiser.confidence.frame_above_floor);
  expect_refused({"--grid", "g", "--confidence-frame-floor", "maybe"}, {"--confidence-frame-floor", "on or off"});
  EXPECT_TRUE(parse({"--grid", "g"}).options.localiser.confidence.hold_needs_odometry);
  EXPECT_FALSE(parse({"--grid", "g", "--confidence-hold-odometry", "off"}).options.localiser.confidence.hold_needs_odometry);
  expect_refused({"--grid", "g", "--confidence-hold-odometry", "1"}, {"--confidence-hold-odometry", "on or off"});
}

TEST(ParseOptions, OdometryFailureWindowAndRecoveryGateAreParsedAndChecked) {
  const auto defaults = parse({"--grid", "g"}).options.localiser;
  EXPECT_EQ(defaults.motion.failure_window, 10);
  EXPECT_TRUE(defaults.recovery_gate.enabled);
  EXPECT_EQ(parse({"--grid", "g", "--odometry-failure-window", "1"}).options.localiser.motion.failure_window, 1);
  expect_refused({"--grid", "g", "--odometry-failure-window", "0"}, {"--odometry-failure-window"});
  expect_refused({"--grid", "g", "--odometry-failure-window", "2.5"}, {"--odometry-failure-window"});
  EXPECT_EQ(defaults.motion.failure_prior, aerloc::MotionPrior::kRecentMean);
  EXPECT_EQ(parse({"--grid", "g", "--odometry-failure-turn", "mean"}).options.localiser.motion.failure_prior,
            aerloc::MotionPrior::kRecentMean);
  EXPECT_EQ(parse({"--grid", "g", "--odometry-failure-turn", "shrunk"}).options.localiser.motion.failure_prior,
            aerloc::MotionPrior::kRecentMeanShrunkTurn);
  expect_refused({"--grid", "g", "--odometry-failure-turn", "zero"}, {"--odometry-failure-turn", "mean or shrunk"});
  EXPECT_FALSE(parse({"--grid", "g", "--recovery-gate", "off"}).options.localiser.recovery_gate.enabled);
  expect_refused({"--grid", "g", "--recovery-gate", "yes"}, {"--recovery-gate", "on or off"});
  const std::string help = aerloc_node::help_text();
  EXPECT_NE(help.find("--odometry-failure-window N"), std::string::npos);
  EXPECT_NE(help.find("valid steps, noise inflated (default 10;"), std::string::npos);
  EXPECT_NE(help.find("not flown on (default mean;"), std::string::npos);
  EXPECT_NE(help.find("--recovery-gate on|off"), std::string::npos);
  EXPECT_FALSE(defaults.recovery_gate.open_at_floor);
  EXPECT_TRUE(parse({"--grid", "g", "--recovery-gate-floor", "on"}).options.localiser.recovery_gate.open_at_floor);
  expect_refused({"--grid", "g", "--recovery-gate-floor", "1"}, {"--recovery-gate-floor", "on or off"});
  EXPECT_NE(help.find("--recovery-gate-floor on|off"), std::string::npos);
  EXPECT_EQ(defaults.recovery_gate.max_estimate_log_ratio, -0.15);
  EXPECT_EQ(parse({"--grid", "g", "--recovery-gate-ratio", "-0.05"}).options.localiser.recovery_gate.max_estimate_log_ratio, -0.05);
  expect_refused({"--grid", "g", "--recovery-gate-ratio", "nan"}, {"--recovery-gate-ratio"});
  EXPECT_NE(help.find("--recovery-gate-ratio R"), std::string::npos);
  EXPECT_EQ(parse({"--grid", "g", "--recovery-doubt-tolerance", "0.8"}).options.localiser.filter.recovery.doubt_tolerance, 0.8);
  expect_refused({"--grid", "g", "--recovery-doubt-tolerance", "0"}, {"--recovery-doubt-tolerance"});
}

TEST(ParseOptions, PriorRegionIsParsedAndChecked) {
  EXPECT_TRUE(parse({"--grid", "g"}).options.localiser.reachable.enabled);
  EXPECT_FALSE(parse({"--grid", "g", "--prior-region", "off"}).options.localiser.reachable.enabled);
  expect_refused({"--grid", "g", "--prior-region", "maybe"}, {"--prior-region", "on or off"});
  EXPECT_NE(aerloc_node::help_text().find("grown by the distance flown (default on)"), std::string::npos);
}

TEST(ParseOptions, ConcurrentObservationIsParsedAndChecked) {
  EXPECT_TRUE(parse({"--grid", "g"}).options.localiser.concurrent_observation);
  EXPECT_FALSE(parse({"--grid", "g", "--concurrent-observation", "off"}).options.localiser.concurrent_observation);
  expect_refused({"--grid", "g", "--concurrent-observation", "2"}, {"--concurrent-observation", "on or off"});
  const std::string help = aerloc_node::help_text();
  EXPECT_NE(help.find("--concurrent-observation on|off"), std::string::npos);
  EXPECT_NE(help.find("on two or more cores (default on;"), std::string::npos);
}

TEST(ParseOptions, ConvergedMeasureEveryIsParsedAndChecked) {
  EXPECT_EQ(parse({"--grid", "g"}).options.localiser.thinning.converged_every,
            aerloc::MeasurementThinningParams{}.converged_every);
  EXPECT_EQ(parse({"--grid", "g", "--converged-measure-every", "1"}).options.localiser.thinning.converged_every, 1);
  EXPECT_EQ(parse({"--grid", "g", "--converged-measure-every", "3"}).options.localiser.thinning.converged_every, 3);
  expect_refused({"--grid", "g", "--converged-measure-every", "0"}, {"--converged-measure-every", "[1, 1000]"});
  expect_refused({"--grid", "g", "--converged-measure-every", "1.5"}, {"--converged-measure-every"});
  EXPECT_NE(aerloc_node::help_text().find("--converged-measure-every N"), std::string::npos);
}

TEST(ParseOptions, FollowRatioIsParsedAndChecked) {
  EXPECT_DOUBLE_EQ(parse({"--grid", "g"}).options.localiser.filter.follow_switch_ratio, 2.0);
  EXPECT_DOUBLE_EQ(parse({"--grid", "g", "--follow-ratio", "1"}).options.localiser.filter.follow_switch_ratio, 1.0);
  expect_refused({"--grid", "g", "--follow-ratio", "0.5"}, {"--follow-ratio"});
  EXPECT_NE(aerloc_node::help_text().find("--follow-ratio R"), std::string::npos);
}

}  // namespace
